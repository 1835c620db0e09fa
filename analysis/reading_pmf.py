"""The exact distribution of one reading of the sensor model (`sim_world.sensor.adc_reading`):
reading = clip(round(gain·level + offset + σ·N + spike), 0, 1023), the spike ±A with
probability p/2 each and 0 otherwise."""

from __future__ import annotations

import math

import numpy as np

ADC_MAX = 1023
"""The largest reading [counts]."""


def normal_cdf(x: np.ndarray) -> np.ndarray:
    """Φ(x), the standard normal distribution function."""
    erf = np.vectorize(math.erf, otypes=[float])
    return 0.5 * (1.0 + erf(np.asarray(x, dtype=float) / math.sqrt(2.0)))


def rounded_normal_pmf(mean: float, std: float) -> np.ndarray:
    """P(clip(round(mean + std·N), 0, 1023) = n) for n = 0..1023."""
    if std == 0.0:
        pmf = np.zeros(ADC_MAX + 1)
        pmf[int(min(max(round(mean), 0), ADC_MAX))] = 1.0
        return pmf
    cdf = normal_cdf((np.arange(ADC_MAX) + 0.5 - mean) / std)  # P(reading ≤ n), n < 1023
    return np.diff(np.concatenate([[0.0], cdf, [1.0]]))


def reading_pmf(
    level: float,
    noise_std: float,
    spike_prob: float,
    spike_amplitude: float,
    adc_gain: float = 1.0,
    adc_offset: float = 0.0,
) -> np.ndarray:
    """P(reading = n) for n = 0..1023 over a surface of noise-free `level` [counts]."""
    mean = adc_gain * level + adc_offset
    pmf = (1.0 - spike_prob) * rounded_normal_pmf(mean, noise_std)
    if spike_prob > 0.0:
        pmf += 0.5 * spike_prob * rounded_normal_pmf(mean + spike_amplitude, noise_std)
        pmf += 0.5 * spike_prob * rounded_normal_pmf(mean - spike_amplitude, noise_std)
    return pmf


def pmf_mean_std(pmf: np.ndarray) -> tuple[float, float]:
    """Mean and standard deviation of a distribution over 0..1023 [counts]."""
    n = np.arange(len(pmf))
    mean = float(pmf @ n)
    return mean, math.sqrt(max(float(pmf @ (n - mean) ** 2), 0.0))
