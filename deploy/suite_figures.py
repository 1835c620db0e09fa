"""The boundary suite's figures: of one run from its cross-track series, of a row from its runs.

Definitions (docs/boundary-suite.md repeats them):

- cross-track: the sensor's signed distance from the black/teal edge on the true trajectory
  (docs/metrics.md); "off the edge" is |cross-track| > `OFF_EDGE_M`;
- time off: the steps off the edge × the step;
- p99: the 99th percentile of |cross-track|, from a histogram of `HIST_BIN_M` bins (the upper
  edge of the bin where the count reaches 99 %, so at most one bin above the exact value; inf
  when it lies beyond `HIST_TOP_M`); a row's p99 is that of its runs' histograms summed (every
  sample of the row);
- rms: over the run's steps; a row's over all its steps;
- time to take the edge (off-tape starts): the first time t from which the car stays within
  `OFF_EDGE_M` of the edge for `HOLD_S` (every step of [t, t + HOLD_S]); None (never) when the run
  has no such window;
- a row's percentiles of the time to take the edge are nearest-rank (a value one of its runs
  had); a run that never took the edge counts as later than any that did.
"""

from __future__ import annotations

import math

import numpy as np

OFF_EDGE_M = 0.10
HOLD_S = 5.0
HIST_BIN_M = 0.001
HIST_TOP_M = 0.5
"""|cross-track| beyond this goes into the histogram's last bin."""
_N_BINS = round(HIST_TOP_M / HIST_BIN_M) + 1
SECONDS_PER_HOUR = 3600.0


def time_to_take_s(abs_cross_track_m: np.ndarray, dt_s: float) -> float | None:
    """The first time [s from the first step] from which every step of the next `HOLD_S` is
    within `OFF_EDGE_M`; None when there is none."""
    hold = round(HOLD_S / dt_s) + 1  # steps of the closed window [t, t + HOLD_S]
    off = (np.asarray(abs_cross_track_m) > OFF_EDGE_M).astype(np.int64)
    if len(off) < hold:
        return None
    cum = np.concatenate(([0], np.cumsum(off)))
    clean = np.flatnonzero(cum[hold:] - cum[:-hold] == 0)
    return float(clean[0] * dt_s) if len(clean) else None


def histogram(abs_cross_track_m: np.ndarray) -> list[int]:
    """Counts of |cross-track| in bins of `HIST_BIN_M` from 0 (the last bin: all beyond
    `HIST_TOP_M`), trailing empty bins dropped."""
    bins = np.minimum((np.asarray(abs_cross_track_m) / HIST_BIN_M).astype(np.int64), _N_BINS - 1)
    counts = np.bincount(bins, minlength=1)
    last = int(np.flatnonzero(counts)[-1]) + 1 if counts.any() else 0
    return [int(c) for c in counts[:last]]


def quantile_of_histogram_m(counts: list[int], q: float) -> float:
    """The upper edge of the bin where the cumulative count reaches share q [m]; inf in the
    last bin (beyond `HIST_TOP_M`)."""
    cum = np.cumsum(counts)
    k = int(np.searchsorted(cum, q * cum[-1]))
    return math.inf if k >= _N_BINS - 1 else (k + 1) * HIST_BIN_M


def run_figures(cross_track_m: np.ndarray, dt_s: float, car: dict) -> dict:
    """One run's figures from its signed cross-track series [m] and its metrics.json entry."""
    a = np.abs(np.asarray(cross_track_m, dtype=np.float64))
    counts = histogram(a)
    return {
        "steps": len(a),
        "dt_s": dt_s,
        "time_off_s": float(np.count_nonzero(a > OFF_EDGE_M) * dt_s),
        "mean_square_m2": float(np.mean(a * a)),
        "rms_m": float(math.sqrt(np.mean(a * a))),
        "max_m": float(a.max()),
        "p99_m": quantile_of_histogram_m(counts, 0.99),
        "histogram": counts,
        "take_s": time_to_take_s(a, dt_s),
        "lost_events": int(car["lost_events"]),
        "progress_m": float(car["progress_m"]),
        "distance_driven_m": float(car["distance_driven_m"]),
        "progress_efficiency": float(car["progress_efficiency"]),
    }


def nearest_rank(values: list[float], q: float) -> float:
    """The nearest-rank q-quantile (inf for a run that never took the edge)."""
    ordered = sorted(values)
    return ordered[max(0, math.ceil(q * len(ordered)) - 1)]


def row_figures(runs: list[dict]) -> dict:
    """A row's figures from its runs' figures (`run_figures`)."""
    car_hours = sum(r["steps"] * r["dt_s"] for r in runs) / SECONDS_PER_HOUR
    steps = sum(r["steps"] for r in runs)
    width = max(len(r["histogram"]) for r in runs)
    pooled = np.zeros(width, np.int64)
    for r in runs:
        pooled[: len(r["histogram"])] += r["histogram"]
    driven = sum(r["distance_driven_m"] for r in runs)
    takes = [math.inf if r["take_s"] is None else r["take_s"] for r in runs]
    return {
        "runs": len(runs),
        "car_hours": car_hours,
        "lost_events": sum(r["lost_events"] for r in runs),
        "lost_per_car_hour": sum(r["lost_events"] for r in runs) / car_hours,
        "runs_without_lost": sum(1 for r in runs if r["lost_events"] == 0),
        "off_s_per_car_hour": sum(r["time_off_s"] for r in runs) / car_hours,
        "runs_never_off": sum(1 for r in runs if r["time_off_s"] == 0.0),
        "p99_m": quantile_of_histogram_m(pooled.tolist(), 0.99),
        "rms_m": math.sqrt(sum(r["mean_square_m2"] * r["steps"] for r in runs) / steps),
        "max_m": max(r["max_m"] for r in runs),
        "progress_efficiency": sum(r["progress_m"] for r in runs) / driven if driven else 0.0,
        "take_p90_s": nearest_rank(takes, 0.9),
        "take_max_s": max(takes),
        "taken_within_15_s": sum(1 for t in takes if t <= 15.0) / len(takes),
        "taken_within_30_s": sum(1 for t in takes if t <= 30.0) / len(takes),
        "never_taken": sum(1 for t in takes if math.isinf(t)),
    }
