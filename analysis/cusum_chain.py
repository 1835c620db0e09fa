"""Run lengths of the CUSUM pair (eqs. 3–4) on the pre-filtered (eqs. 5–6) or raw samples, by
the Markov-chain method of Brook & Evans (1972).

The sum that would declare the other side is a one-sided CUSUM, S(k) = max(0, S(k−1) + x(k) −
k_ref), a false crossing the first S > h:

- declaring teal, U of eq. 3: x = ẑ, k_ref = B + c_u (watched on the black side);
- declaring black, −L of eq. 4: x = −ẑ, k_ref = c_l − B (watched on teal).

On raw samples x(k) are independent, with the reading's exact distribution
(`analysis.reading_pmf`), and S is a Markov chain on its own. The pre-filter's output is AR(1),
ẑ(k+1) = (1 − G)·ẑ(k) + G·z(k): (ẑ, S) together are a Markov chain. Its state is discretised
on a grid of ẑ (`zhat_step` counts) by S (1 count), mass split linearly between neighbouring
grid points; raw samples are the case G = 1 on a grid of 1 count, which is exact for integer
B, c and h. The chain is run forward: the mass not yet absorbed after k samples is P(T > k),
and E[T] = Σ_k P(T > k); once the absorbed share per sample settles (the chain's slowest
mode), the rest of the sum is the geometric tail.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.reading_pmf import ADC_MAX

TEAL_SUM = "teal"
"""U (eq. 3), which declares teal: watched while the car believes black."""
BLACK_SUM = "black"
"""−L (eq. 4), which declares black: watched while the car believes teal."""

MAX_SAMPLES = 20_000
SETTLE_SAMPLES = 200
"""Samples after which the tail is taken as geometric, its ratio from the last sample."""
TINY = 1e-13
WARM_SAMPLES = 60
"""Samples on the first surface before a crossing: the filter and the sum settle."""


@dataclass(frozen=True)
class Detector:
    """The decision's settings (AgentParams' names and defaults) [counts]; gain None: raw
    samples, no pre-filter."""

    threshold_b: float = 525.0
    drift_up: float = 60.0
    drift_low: float = 100.0
    flip_threshold: float = 100.0
    gain: float | None = 0.7

    @property
    def filter_gain(self) -> float:
        return 1.0 if self.gain is None else float(self.gain)

    def sum_of(self, which: str) -> tuple[float, float]:
        """(sign, k_ref) of the sum that declares `which` side: S' = max(0, S + sign·ẑ − k)."""
        if which == TEAL_SUM:
            return 1.0, self.threshold_b + self.drift_up
        if which == BLACK_SUM:
            return -1.0, self.drift_low - self.threshold_b
        raise ValueError(f"expected {TEAL_SUM!r} or {BLACK_SUM!r}, got {which!r}")


def _split(position: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Grid points below each position (clipped to 0..n−1) and the share of the one above."""
    position = np.clip(position, 0.0, n - 1.0)
    lo = np.minimum(np.floor(position).astype(np.int64), n - 2)
    return lo, position - lo


class CusumChain:
    """The chain of (ẑ, S) for one detector and the sum that declares `which` side."""

    def __init__(self, detector: Detector, which: str, zhat_step: float = 4.0):
        self.detector = detector
        self.gain = detector.filter_gain
        step = 1.0 if detector.gain is None else float(zhat_step)
        self.n_zhat = int(math.ceil(ADC_MAX / step)) + 1
        self.zhat = np.linspace(0.0, ADC_MAX, self.n_zhat)
        h = float(detector.flip_threshold)
        self.n_sum = int(math.ceil(h)) + 1
        self.sum_step = h / (self.n_sum - 1)
        self.sign, self.k_ref = detector.sum_of(which)
        # Where S + sign·ẑ' − k lands, in grid units, for each new ẑ' and each old S.
        grid = np.arange(self.n_sum) * self.sum_step
        target = grid[None, :] + (self.sign * self.zhat[:, None] - self.k_ref)
        self._absorbed = target > h
        self._lo, self._share = _split(np.maximum(target, 0.0) / self.sum_step, self.n_sum)
        self._to_lo = (np.arange(self.n_zhat)[:, None] * self.n_sum + self._lo).ravel()

    def transition(self, reading_pmf: np.ndarray) -> np.ndarray:
        """T[j, j']: from ẑ at grid point j to ẑ' = (1 − G)·ẑ + G·z at j', z read with
        reading_pmf."""
        z = np.flatnonzero(reading_pmf > TINY)
        to = (1.0 - self.gain) * self.zhat[:, None] + self.gain * z[None, :]
        lo, share = _split(to * (self.n_zhat - 1) / ADC_MAX, self.n_zhat)
        weight = reading_pmf[z][None, :]
        t = np.zeros((self.n_zhat, self.n_zhat))
        rows = np.broadcast_to(np.arange(self.n_zhat)[:, None], lo.shape)
        np.add.at(t, (rows, lo), weight * (1.0 - share))
        np.add.at(t, (rows, lo + 1), weight * share)
        return t

    def settled_zhat(self, t: np.ndarray, level: float) -> np.ndarray:
        """The distribution of ẑ after the filter has read a surface for long (from ẑ at
        its level)."""
        rho = np.zeros(self.n_zhat)
        lo, share = _split(np.array([level * (self.n_zhat - 1) / ADC_MAX]), self.n_zhat)
        rho[lo[0]], rho[lo[0] + 1] = 1.0 - share[0], share[0]
        for _ in range(WARM_SAMPLES if self.gain < 1.0 else 1):
            rho = t.T @ rho
        return rho

    def step(self, t: np.ndarray, mass: np.ndarray) -> tuple[np.ndarray, float]:
        """One sample: the mass over (ẑ, S) not absorbed, and the mass absorbed (S > h)."""
        if self.gain == 1.0:  # raw samples: ẑ' = z whatever ẑ was (every row of t alike)
            moved = t[0][:, None] * mass.sum(axis=0)[None, :]
        else:
            moved = t.T @ mass  # new ẑ, old S
        absorbed = float(moved[self._absorbed].sum())
        kept = np.where(self._absorbed, 0.0, moved)
        size = self.n_zhat * self.n_sum
        flat = np.bincount(self._to_lo, (kept * (1.0 - self._share)).ravel(), size)
        flat += np.bincount(self._to_lo + 1, (kept * self._share).ravel(), size)
        return flat.reshape(self.n_zhat, self.n_sum), absorbed

    def start(self, rho: np.ndarray) -> np.ndarray:
        """Mass over (ẑ, S): ẑ distributed as rho, S = 0 (the sums reset at each change)."""
        mass = np.zeros((self.n_zhat, self.n_sum))
        mass[:, 0] = rho
        return mass

    def mean_run_length(self, t: np.ndarray, mass: np.ndarray) -> float:
        """E[T], T the samples until S > h, from the (normalised) mass [samples]."""
        alive, total = float(mass.sum()), 0.0
        for k in range(MAX_SAMPLES):
            total += alive
            mass, absorbed = self.step(t, mass)
            if alive <= TINY:
                return total
            rate = absorbed / alive
            alive = float(mass.sum())
            if k >= SETTLE_SAMPLES and rate > 0.0:
                return total + alive / rate  # the geometric tail: Σ alive·(1 − rate)^n
        return math.inf if alive > 1e-3 else total


def false_crossing_arl(
    detector: Detector, which: str, level: float, reading_pmf: np.ndarray, zhat_step=4.0
) -> float:
    """Average run length [samples] to a false crossing of `which` sum on a surface whose
    readings have `reading_pmf`, from a fresh start (S = 0, the filter settled on it)."""
    chain = CusumChain(detector, which, zhat_step)
    t = chain.transition(reading_pmf)
    return chain.mean_run_length(t, chain.start(chain.settled_zhat(t, level)))


def detection_delay(
    detector: Detector,
    which: str,
    level_from: float,
    pmf_from: np.ndarray,
    pmf_to: np.ndarray,
    zhat_step=4.0,
) -> float:
    """Mean samples from a true crossing to its detection by `which` sum: after
    `WARM_SAMPLES` on the surface left (no false crossing among them), the readings switch to
    pmf_to; the crossing falls on average half a sample before its first reading, as in
    `AgentParams.delay_samples` [samples]."""
    chain = CusumChain(detector, which, zhat_step)
    t_from = chain.transition(pmf_from)
    mass = chain.start(chain.settled_zhat(t_from, level_from))
    for _ in range(WARM_SAMPLES):
        mass, _ = chain.step(t_from, mass)
    mass = mass / mass.sum()
    return chain.mean_run_length(chain.transition(pmf_to), mass) - 0.5
