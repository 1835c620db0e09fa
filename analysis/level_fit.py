"""A car's surface levels, noise and spike rate from its raw samples and where it was when it
took them (`tidemark calibrate`, docs/analysis.md).

Where the car was says which surface each sample was read on: its position (the overhead
camera's on a real testbed, the true one in a simulated run) against the tape's geometry,
keeping only samples `margin_m` or more from any border of a strip (the footprint and the
position's error blend the two sides there). Grey asphalt and the black strip are one σ apart:
without the positions, a mixture fit of the samples alone cannot tell them apart.

On one surface the sensor model (`sim_world.sensor.adc_reading`) reads μ + σ·N, plus ±A with
probability p/2 each, clipped to 0..1023: a mixture of three normals. A reading at 1023 (or 0)
says only that the value was at least 1022.5 (at most 0.5): it enters the likelihood with its
tail probability and the M-step with a censored normal's conditional moments. The surfaces
share σ and p; each has its μ. Fitted by expectation-maximisation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.reading_pmf import ADC_MAX, normal_cdf

SURFACES = ("black", "grey", "teal")
UNKNOWN = -1
"""A sample too near a border to say which surface it was read on."""
MIN_SAMPLES = 100
"""A surface with fewer samples than this is reported as not seen."""
ITERATIONS = 500
TOLERANCE = 1e-10
"""Stop once the mean log-likelihood per sample changes by less than this."""
SHIFTS = np.array([0.0, 1.0, -1.0])
"""No spike, a spike up, a spike down (times A)."""


@dataclass(frozen=True)
class LevelFit:
    """A car's fitted sensor model [counts]; a surface not seen has NaN for its level."""

    levels: dict[str, float]
    samples: dict[str, int]
    noise_std: float
    spike_prob: float
    spike_prob_std_error: float
    """From the observed information of the whole fit (`_spike_prob_std_error`): a spike of
    ±A = 2σ is hard to tell from a wider σ, so it is several times the binomial √(p(1 − p)/n)."""
    spike_amplitude: float
    iterations: int

    def seen(self, surface: str) -> bool:
        return self.samples[surface] >= MIN_SAMPLES

    def std_error(self, surface: str) -> float:
        """The standard error of a surface's level: the reading's spread (noise and spikes)
        over the root of its samples [counts]."""
        spread = math.sqrt(self.noise_std**2 + self.spike_prob * self.spike_amplitude**2)
        return spread / math.sqrt(max(self.samples[surface], 1))


def surface_labels(
    signed_distance_m: np.ndarray, black_width_m: float, teal_width_m: float, margin_m: float
) -> np.ndarray:
    """The index in `SURFACES` of the surface under each position (signed distance from the
    black/teal edge, positive on the teal side), or `UNKNOWN` within margin_m of a border."""
    s = np.asarray(signed_distance_m, dtype=float)
    labels = np.full(s.shape, UNKNOWN, dtype=np.int64)
    labels[(s >= -black_width_m + margin_m) & (s <= -margin_m)] = SURFACES.index("black")
    labels[(s >= margin_m) & (s <= teal_width_m - margin_m)] = SURFACES.index("teal")
    grey = (s <= -black_width_m - margin_m) | (s >= teal_width_m + margin_m)
    labels[grey] = SURFACES.index("grey")
    return labels


def _normal_pdf(x: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


def fit_levels(
    z: np.ndarray,
    labels: np.ndarray,
    spike_amplitude: float = 300.0,
    initial_noise_std: float = 150.0,
    initial_spike_prob: float = 0.03,
) -> LevelFit:
    """Fit each labelled surface's level, and the shared σ and p, to raw samples z [counts]
    (labels from `surface_labels`; UNKNOWN ones left out). The spikes' amplitude is given (a
    few percent of the samples say little of it, and a wrong one biases the levels)."""
    z = np.asarray(z, dtype=float)
    labels = np.asarray(labels)
    if z.shape != labels.shape or z.ndim != 1:
        raise ValueError(f"expected one label per sample, got {z.shape} and {labels.shape}")
    counts = {s: int(np.sum(labels == k)) for k, s in enumerate(SURFACES)}
    seen = [k for k, s in enumerate(SURFACES) if counts[s] >= MIN_SAMPLES]
    if not seen:
        raise ValueError(f"no surface has {MIN_SAMPLES} samples away from a border: {counts}")
    keep = np.isin(labels, seen)
    z, k_of = z[keep], labels[keep]
    high, low = (z >= ADC_MAX)[:, None], (z <= 0.0)[:, None]
    mu = np.array([np.median(z[k_of == k]) if k in seen else math.nan for k in range(3)])
    sigma, p, a = float(initial_noise_std), float(initial_spike_prob), float(spike_amplitude)
    last, iteration = -np.inf, 0
    for iteration in range(1, ITERATIONS + 1):  # noqa: B007 (reported)
        means = mu[k_of][:, None] + SHIFTS[None, :] * a  # (sample, shift)
        joint, upper, lower, tail_high, tail_low = _joint_likelihood(z, means, sigma, p, high, low)
        total = np.maximum(joint.sum(axis=1), 1e-300)
        loglik = float(np.mean(np.log(total)))
        r = joint / total[:, None]
        lam_high, lam_low = _normal_pdf(upper) / tail_high, _normal_pdf(lower) / tail_low
        x_hat = np.where(
            high, means + sigma * lam_high, np.where(low, means - sigma * lam_low, z[:, None])
        )
        spread = np.where(  # a censored sample's conditional variance; 0 for the others
            high,
            sigma**2 * (1.0 + upper * lam_high) - (sigma * lam_high) ** 2,
            np.where(low, sigma**2 * (1.0 - lower * lam_low) - (sigma * lam_low) ** 2, 0.0),
        )
        p = float(np.clip(r[:, 1:].sum() / len(z), 1e-6, 0.5))
        for k in seen:
            mine = k_of == k
            mu[k] = float((r[mine] * (x_hat[mine] - SHIFTS[None, :] * a)).sum() / mine.sum())
        means = mu[k_of][:, None] + SHIFTS[None, :] * a
        sigma = math.sqrt(max(float((r * (spread + (x_hat - means) ** 2)).sum()) / len(z), 1e-9))
        if abs(loglik - last) < TOLERANCE:
            break
        last = loglik
    levels = {s: (float(mu[k]) if k in seen else math.nan) for k, s in enumerate(SURFACES)}
    p_error = _spike_prob_std_error(z, k_of, seen, mu, sigma, p, a, high, low)
    return LevelFit(levels, counts, sigma, p, p_error, a, iteration)


def _joint_likelihood(z, means, sigma, p, high, low):
    """Each sample's likelihood under each shift times the shift's weight, (sample, shift), and
    the standardised clipping bounds and tail probabilities the M-step uses."""
    weights = np.array([1.0 - p, 0.5 * p, 0.5 * p])[None, :]
    u = (z[:, None] - means) / sigma
    upper, lower = (ADC_MAX - 0.5 - means) / sigma, (0.5 - means) / sigma
    tail_high = np.maximum(1.0 - normal_cdf(upper), 1e-300)
    tail_low = np.maximum(normal_cdf(lower), 1e-300)
    like = np.where(high, tail_high, np.where(low, tail_low, _normal_pdf(u) / sigma))
    return weights * like, upper, lower, tail_high, tail_low


def _spike_prob_std_error(z, k_of, seen, mu, sigma, p, a, high, low) -> float:
    """The standard error of the spike rate: √ of its entry in the inverse of the observed
    information (minus the log-likelihood's Hessian, by central differences) over the seen
    levels, σ and p together; NaN where that matrix is not positive definite. `high`, `low`:
    the samples clipped at the top and at 0, as the fit marks them."""

    def log_likelihood(theta: np.ndarray) -> float:
        levels = mu.copy()
        levels[seen] = theta[: len(seen)]
        means = levels[k_of][:, None] + SHIFTS[None, :] * a
        joint = _joint_likelihood(z, means, theta[-2], theta[-1], high, low)[0]
        return float(np.sum(np.log(np.maximum(joint.sum(axis=1), 1e-300))))

    theta = np.array([*mu[seen], sigma, p])
    steps = np.array([1.0] * len(seen) + [1.0, min(1e-3, 0.25 * p)])
    n = len(theta)
    hessian = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            total = 0.0
            for si, sj, sign in ((1, 1, 1.0), (1, -1, -1.0), (-1, 1, -1.0), (-1, -1, 1.0)):
                shifted = theta.copy()
                shifted[i] += si * steps[i]
                shifted[j] += sj * steps[j]
                total += sign * log_likelihood(shifted)
            hessian[i, j] = hessian[j, i] = total / (4.0 * steps[i] * steps[j])
    try:
        covariance = np.linalg.inv(-hessian)
    except np.linalg.LinAlgError:
        return math.nan
    variance = covariance[-1, -1]
    return math.sqrt(variance) if variance > 0.0 else math.nan
