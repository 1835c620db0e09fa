"""Figs. 3–5 from one run's raw IR samples: the pre-filter and the crossing decisions replayed.

The paper records the ADC over two passes across the tape (Fig. 3 top), pre-filters the same
data (eqs. 5–6, Fig. 3 bottom), and runs the CUSUM pair (eqs. 3–4) and the steering decision
on each (Figs. 4 and 5). Here the samples are a run's `z_raw` column, fed sample by sample
through the core's own `PreFilter` and `Cusum` (vehicle_agent), so the raw-data CUSUM replayed
on a run that had the pre-filter off is exactly what the car computed. The truth is the side
of the noise-free footprint reading against B (`sim_world.metrics.true_side`); a decision that
no true flip explains is a false one (`match_crossings`, the metric's own rule).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deploy.figures.errors import FiguresError
from deploy.inprocess import InProcessRun
from sim_world.metrics import MATCH_WINDOW_S, match_crossings, true_side
from sim_world.sensor import footprint_level
from vehicle_agent.cusum import (
    UNKNOWN,
    Cusum,
    cusum_lower_step,
    cusum_upper_step,
    threshold_side,
)
from vehicle_agent.prefilter import PreFilter


@dataclass(frozen=True)
class Decisions:
    """One crossing-decision rule over a run's samples, one entry per sample."""

    z: np.ndarray
    """The samples the rule saw [ADC counts]."""
    upper: np.ndarray
    """U after each sample [ADC counts] (NaN for a rule without the CUSUM)."""
    lower: np.ndarray
    """L after each sample [ADC counts] (NaN for a rule without the CUSUM)."""
    upper_eq3: np.ndarray
    """U(k) as eq. 3 gives it at each sample, before the reset that a change of side makes:
    the value that crossed +h (what Figs. 4–5 plot)."""
    lower_eq4: np.ndarray
    """L(k) as eq. 4 gives it at each sample, before the reset."""
    side: np.ndarray
    """Declared side: +1 teal, −1 black, 0 before the first decision."""
    crossed: np.ndarray
    """A crossing was declared at this sample (a change of side after the first)."""
    false: np.ndarray
    """A declared crossing that no true crossing explains."""

    def steer_rad(self, theta_ref_rad: float) -> np.ndarray:
        """The steering decision of eq. 1: u = −θ_ref on teal (z > B), +θ_ref on black [rad]
        (0 before the first decision)."""
        return -self.side * theta_ref_rad


@dataclass(frozen=True)
class SensorStudy:
    """Everything Figs. 3–5 draw, over the whole run (`window` selects the plotted part)."""

    t_s: np.ndarray
    level: np.ndarray
    """Noise-free reading under the footprint, with the car's calibration [ADC counts]."""
    truth: np.ndarray
    """True side: +1 while the noise-free reading is above B (teal), −1 otherwise."""
    raw: Decisions
    """The CUSUM on the raw samples (Fig. 4)."""
    filtered: Decisions
    """The CUSUM on the pre-filtered samples (Fig. 5)."""
    threshold: Decisions
    """The raw samples against B alone, no CUSUM (eq. 1's test taken literally)."""
    threshold_b: float
    flip_threshold: float
    gain: float
    theta_ref_rad: float
    window: slice
    """The samples plotted: two passes over the teal strip (Fig. 3's two crossings)."""

    @property
    def window_shows(self) -> str:
        """What the plotted window holds of the raw-data CUSUM's false decisions: "a false
        positive", "a false decision" (a true crossing declared early or late) or "none"."""
        dt = float(self.t_s[1] - self.t_s[0])
        clear = clear_false(self.raw.false, self.truth, round(MATCH_WINDOW_S / dt))
        if np.any(clear[self.window]):
            return "a false positive"
        return "a false decision" if np.any(self.raw.false[self.window]) else "none"

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) + float(self.t_s[1] - self.t_s[0])


def prefilter_series(z_raw, gain: float) -> np.ndarray:
    """ẑ after each sample of z_raw, by `PreFilter` (eqs. 5–6; ẑ starts at the first sample)."""
    pre = PreFilter(gain)
    return np.array([pre.step(z)[0] for z in np.asarray(z_raw, dtype=float)])


def cusum_series(z, threshold_b, drift_up, drift_low, flip_threshold):
    """U, L, side and crossed after each sample of z, by `Cusum` (eqs. 3–4 and the crossing
    rule of docs/algorithm.md §2: both sums reset at a change of side)."""
    cusum = Cusum(threshold_b, drift_up, drift_low, flip_threshold)
    z = np.asarray(z, dtype=float)
    upper, lower = np.empty(len(z)), np.empty(len(z))
    side, crossed = np.empty(len(z), dtype=np.int64), np.zeros(len(z), bool)
    for k, value in enumerate(z):
        before = cusum.side[0]
        changed = cusum.step([value])[0]
        upper[k], lower[k], side[k] = cusum.upper[0], cusum.lower[0], cusum.side[0]
        crossed[k] = changed and before != UNKNOWN
    return upper, lower, side, crossed


def sums_before_reset(z, upper, lower, threshold_b, drift_up, drift_low):
    """U(k) and L(k) by eqs. 3–4 from the state after the previous sample (0 before the first),
    before the crossing rule resets them: where a flip was declared, the sum that caused it."""
    z = np.asarray(z, dtype=float)
    upper_prev = np.concatenate(([0.0], np.asarray(upper, dtype=float)[:-1]))
    lower_prev = np.concatenate(([0.0], np.asarray(lower, dtype=float)[:-1]))
    return (
        cusum_upper_step(upper_prev, z, threshold_b, drift_up),
        cusum_lower_step(lower_prev, z, threshold_b, drift_low),
    )


def threshold_series(z, threshold_b):
    """Side and crossed after each sample when the side is z > B alone (`threshold_side`)."""
    side = np.asarray(threshold_side(np.asarray(z, dtype=float), threshold_b), dtype=np.int64)
    crossed = np.concatenate(([False], side[1:] != side[:-1]))
    return side, crossed


def teal_visits(truth) -> list[tuple[int, int]]:
    """(first, last + 1) sample indices of each stretch the truth is on teal, in order."""
    on = np.concatenate(([False], np.asarray(truth) > 0, [False]))
    edges = np.flatnonzero(np.diff(on.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def clear_false(false, truth, clear_samples: int) -> np.ndarray:
    """False decisions more than clear_samples from every true flip: false positives, not a
    true crossing detected early or late."""
    flips = np.flatnonzero(np.diff(np.asarray(truth)) != 0) + 1
    at = np.flatnonzero(false)
    clear = np.zeros(len(false), bool)
    if len(flips) == 0:
        clear[at] = True
        return clear
    nearest = np.searchsorted(flips, at)
    before = np.abs(at - flips[np.clip(nearest - 1, 0, len(flips) - 1)])
    after = np.abs(flips[np.clip(nearest, 0, len(flips) - 1)] - at)
    clear[at[np.minimum(before, after) > clear_samples]] = True
    return clear


def choose_window(
    t_s, truth, false_raw, settle_s: float, margin_s: float, clear_s: float = MATCH_WINDOW_S
) -> slice:
    """Two consecutive passes over teal, as Fig. 3 shows, with margin_s before and after.

    Of the pairs of visits that start after settle_s, the first whose span holds a false
    positive of the raw-data CUSUM (a false decision more than clear_s from every true flip:
    what Fig. 4 is there to show); else the first holding any false decision; else the first.
    FiguresError when the run has fewer than two visits after settle_s.
    """
    t = np.asarray(t_s)
    dt = float(t[1] - t[0])
    pad = int(round(margin_s / dt))
    visits = [v for v in teal_visits(truth) if t[v[0]] >= settle_s]
    if len(visits) < 2:
        raise FiguresError(
            f"Figs. 3-5: the run has {len(visits)} pass(es) over teal after {settle_s:g} s; "
            "two are needed (run longer: a larger --duration-scale)"
        )
    pairs = [
        slice(max(0, a[0] - pad), min(len(t), b[1] + pad))
        for a, b in zip(visits[:-1], visits[1:], strict=True)
    ]
    false_raw = np.asarray(false_raw, bool)
    for wanted in (clear_false(false_raw, truth, round(clear_s / dt)), false_raw):
        at = np.flatnonzero(wanted)
        for window in pairs:
            if np.any((at >= window.start) & (at < window.stop)):
                return window
    return pairs[0]


def sensor_study(run: InProcessRun, car_index: int = 0, margin_s: float = 0.3) -> SensorStudy:
    """Replay a finished run's raw samples of one car through the pre-filter and the decisions.

    The window's settle time is the first 10 % of the run (at most 5 s): the start, where the
    first declaration of a side is made, is left out.
    """
    p = run.agent_params
    log, surface, sensor = run.log, run.surface, run.sensor
    n = log.n_steps
    t = log.t[:n].copy()
    z_raw = log.column("z_raw")[:, car_index].copy()
    xy = np.stack([log.column("x")[:, car_index], log.column("y")[:, car_index]], axis=-1)
    signed_m, _ = surface.locate(xy)
    level = footprint_level(
        signed_m,
        0.5 * sensor.footprint_diameter_m,
        surface.black_width_m,
        surface.teal_width_m,
        sensor.levels,
    )
    truth = true_side(level, p.threshold_b)  # as the metrics define it: before calibration
    level = level * run.cars.adc_gain[car_index] + run.cars.adc_offset[car_index]
    window_samples = max(1, round(MATCH_WINDOW_S * sensor.rate_hz))

    def decisions(z, upper, lower, side, crossed, before_reset) -> Decisions:
        explained = match_crossings(side, crossed, truth, window_samples)
        return Decisions(z, upper, lower, *before_reset, side, crossed, crossed & ~explained)

    def cusum_decisions(z) -> Decisions:
        upper, lower, side, crossed = cusum_series(
            z, p.threshold_b, p.drift_up, p.drift_low, p.flip_threshold
        )
        before = sums_before_reset(z, upper, lower, p.threshold_b, p.drift_up, p.drift_low)
        return decisions(z, upper, lower, side, crossed, before)

    raw = cusum_decisions(z_raw)
    z_filt = prefilter_series(z_raw, p.gain)
    filtered = cusum_decisions(z_filt)
    nan = np.full(n, np.nan)
    side, crossed = threshold_series(z_raw, p.threshold_b)
    threshold = decisions(z_raw, nan, nan, side, crossed, (nan, nan))
    settle_s = t[0] + min(5.0, 0.1 * (t[-1] - t[0]))
    return SensorStudy(
        t_s=t,
        level=level,
        truth=truth,
        raw=raw,
        filtered=filtered,
        threshold=threshold,
        threshold_b=p.threshold_b,
        flip_threshold=p.flip_threshold,
        gain=p.gain,
        theta_ref_rad=p.theta_ref_rad,
        window=choose_window(t, truth, raw.false, settle_s, margin_s),
    )


def noise_rms(z, level, steady_samples: int = 5) -> float:
    """RMS of z − the noise-free level [ADC counts], over samples whose level has not changed
    for `steady_samples` samples (so the pre-filter's lag after a step does not count as
    noise)."""
    level = np.asarray(level, dtype=float)
    z = np.asarray(z, dtype=float)
    changed = np.concatenate(([True], np.abs(np.diff(level)) > 1e-9))
    since = np.zeros(len(level), dtype=np.int64)
    for k in range(1, len(level)):
        since[k] = 0 if changed[k] else since[k - 1] + 1
    steady = since >= steady_samples
    if not np.any(steady):
        return float("nan")
    return float(np.sqrt(np.mean((z[steady] - level[steady]) ** 2)))
