"""The IR sensor model: a QRB1134 reflective sensor read by the Atmega8's 10-bit ADC.

The noise-free level is the area-weighted mean reflectance under a disk footprint, the edge
treated as locally straight; a reading adds per-car calibration, Gaussian noise and occasional
impulse spikes, then rounds and clips to 0..1023. Vectorized over cars; the formulas are
compiled in `sensor_kernels` (the world's step uses the very same ones).
"""

from dataclasses import dataclass

import numpy as np

from compiled.arrays import flat_float64, scalar_if_0d
from sim_world import sensor_kernels

ADC_MAX = sensor_kernels.ADC_MAX
"""Largest reading of the 10-bit ADC [counts]."""


@dataclass(frozen=True)
class AdcLevels:
    """Noise-free reading over each surface, before per-car gain and offset [ADC counts]."""

    black: float = 250.0
    teal: float = 800.0
    grey: float = 400.0


def disk_fraction_below(u_m, radius_m) -> np.ndarray:
    """Fraction of a disk of radius radius_m [m] whose coordinate along an axis, relative to the
    centre, is below u_m [m]: 0 for u <= −r, 1 for u >= r, the circular-segment area between,
    F(x) = 1/2 + (x·√(1 − x²) + asin x) / π with x = u/r. Arguments broadcast.
    """
    check_radius(radius_m)
    shape, args = flat_float64(u_m, radius_m)
    return sensor_kernels.disk_fraction_below_each(*args).reshape(shape)


def footprint_level(
    signed_distance_m,
    radius_m,
    black_width_m,
    teal_width_m,
    levels: AdcLevels,
) -> np.ndarray:
    """Noise-free mean level [counts] under a disk footprint of radius radius_m [m] centred at
    signed distance s [m] from the edge (positive inside, on the teal side).

    With P(c) = disk_fraction_below(c − s, r) the share of the footprint at s' < c:
    level = grey·P(−wb) + black·(P(0) − P(−wb)) + teal·(P(wt) − P(0)) + grey·(1 − P(wt)).
    Arguments broadcast.
    """
    check_radius(radius_m)
    shape, args = flat_float64(
        signed_distance_m,
        radius_m,
        black_width_m,
        teal_width_m,
        levels.grey,
        levels.black,
        levels.teal,
    )
    return scalar_if_0d(sensor_kernels.footprint_level_each(*args).reshape(shape))


def adc_reading(
    level,
    normal,
    spike_u,
    sign_u,
    noise_std,
    spike_prob,
    spike_amplitude,
    adc_gain,
    adc_offset,
) -> np.ndarray:
    """ADC reading [counts] from the noise-free level [counts] and given random draws.

    reading = clip(round(gain·level + offset + noise_std·normal + spike), 0, 1023), where the
    spike is ±spike_amplitude if spike_u < spike_prob (negative if sign_u < 0.5), else 0.
    `normal` is a standard normal draw and `spike_u`, `sign_u` uniform draws in [0, 1), one
    per car; every argument broadcasts. Returns float64 holding integers; rounding is half to
    even (as Python's round).
    """
    check_noise(noise_std, spike_prob, spike_amplitude)
    shape, args = flat_float64(
        level, normal, spike_u, sign_u, noise_std, spike_prob, spike_amplitude, adc_gain, adc_offset
    )
    return scalar_if_0d(sensor_kernels.adc_reading_each(*args).reshape(shape))


def sample_adc(
    level,
    rng: np.random.Generator,
    noise_std,
    spike_prob,
    spike_amplitude,
    adc_gain,
    adc_offset,
) -> np.ndarray:
    """ADC readings [counts] for noise-free levels [counts], drawing the noise from rng.

    See `adc_reading` for the model. Draw order, each of the broadcast shape of all arguments:
    standard normals for every car, then uniforms for spike occurrence, then uniforms for spike
    sign. All three are drawn even when noise_std or spike_prob is 0, so the generator advances
    the same way for any parameters; a batch of n cars does not reproduce n single-car calls.
    """
    check_noise(noise_std, spike_prob, spike_amplitude)
    params = (level, noise_std, spike_prob, spike_amplitude, adc_gain, adc_offset)
    shape = np.broadcast_shapes(*map(np.shape, params))
    normal = rng.standard_normal(shape)
    spike_u = rng.random(shape)
    sign_u = rng.random(shape)
    return adc_reading(
        level, normal, spike_u, sign_u, noise_std, spike_prob, spike_amplitude, adc_gain, adc_offset
    )


def check_radius(radius_m) -> None:
    """Raise ValueError unless every footprint radius [m] is > 0."""
    if np.any(~(np.asarray(radius_m, dtype=np.float64) > 0.0)):
        raise ValueError(f"radius_m must be > 0, got {radius_m}")


def check_noise(noise_std, spike_prob, spike_amplitude) -> None:
    """Raise ValueError naming the parameter unless noise_std >= 0, spike_prob in [0, 1] and
    spike_amplitude >= 0 (each may be an array)."""
    if np.any(~(np.asarray(noise_std) >= 0.0)):
        raise ValueError(f"noise_std must be >= 0, got {noise_std}")
    p = np.asarray(spike_prob)
    if np.any(~((p >= 0.0) & (p <= 1.0))):
        raise ValueError(f"spike_prob must be in [0, 1], got {spike_prob}")
    if np.any(~(np.asarray(spike_amplitude) >= 0.0)):
        raise ValueError(f"spike_amplitude must be >= 0, got {spike_amplitude}")
