"""The compiled IR sensor: its footprint over the tape and the ADC (sim_world/sensor.py's
formulas; the world's step, sim_world/world_step.py, inlines the very same scalar functions)."""

import math

import numpy as np

from compiled.elementwise import clip
from compiled.jit import (
    each,
    jit,
    kernel,
)

ADC_MAX = 1023
"""Largest reading of the 10-bit ADC [counts]."""


@jit
def disk_fraction_below(u_m, radius_m):
    """Share of a disk of radius r [m] whose coordinate along an axis is below u [m]."""
    x = clip(u_m / radius_m, -1.0, 1.0)
    if x <= -1.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    # F(x) = 1/2 + (x·√(1 − x²) + asin x) / π,  x = u/r
    return 0.5 + (x * math.sqrt(1.0 - x * x) + math.asin(x)) / math.pi


@jit
def footprint_level(signed_m, radius_m, black_width_m, teal_width_m, grey, black, teal):
    """Noise-free mean level [counts] under a disk footprint at signed distance s [m]."""
    # P(c) = F((c − s)/r): the share of the footprint at s' < c
    below_black = disk_fraction_below(-black_width_m - signed_m, radius_m)
    below_edge = disk_fraction_below(-signed_m, radius_m)
    below_teal_end = disk_fraction_below(teal_width_m - signed_m, radius_m)
    # level = grey·P(−w_b) + black·(P(0) − P(−w_b)) + teal·(P(w_t) − P(0)) + grey·(1 − P(w_t))
    return (
        grey * below_black
        + black * (below_edge - below_black)
        + teal * (below_teal_end - below_edge)
        + grey * (1.0 - below_teal_end)
    )


@jit
def adc_reading(
    level, normal, spike_u, sign_u, noise_std, spike_prob, spike_amplitude, adc_gain, adc_offset
):
    """ADC reading [counts] of a noise-free level [counts] given the draws (see sensor.py)."""
    # spike = ±A if u_spike < p (− if u_sign < 1/2), else 0
    spike = 0.0
    if spike_u < spike_prob:
        spike = -spike_amplitude if sign_u < 0.5 else spike_amplitude
    # z = clip(round(gain·level + offset + σ·n + spike), 0, 1023), round half to even
    raw = adc_gain * level + adc_offset + noise_std * normal + spike
    return clip(np.rint(raw), 0.0, float(ADC_MAX))


@kernel(each(2))
def disk_fraction_below_each(u_m, radius_m):
    """`disk_fraction_below` of every element of equal-length 1-D arrays."""
    out = np.empty_like(u_m)
    for i in range(len(out)):
        out[i] = disk_fraction_below(u_m[i], radius_m[i])
    return out


@kernel(each(7))
def footprint_level_each(signed_m, radius_m, black_width_m, teal_width_m, grey, black, teal):
    """`footprint_level` of every element of equal-length 1-D arrays."""
    out = np.empty_like(signed_m)
    for i in range(len(out)):
        out[i] = footprint_level(
            signed_m[i], radius_m[i], black_width_m[i], teal_width_m[i], grey[i], black[i], teal[i]
        )
    return out


@kernel(each(9))
def adc_reading_each(
    level, normal, spike_u, sign_u, noise_std, spike_prob, spike_amplitude, adc_gain, adc_offset
):
    """`adc_reading` of every element of equal-length 1-D arrays."""
    out = np.empty_like(level)
    for i in range(len(out)):
        out[i] = adc_reading(
            level[i],
            normal[i],
            spike_u[i],
            sign_u[i],
            noise_std[i],
            spike_prob[i],
            spike_amplitude[i],
            adc_gain[i],
            adc_offset[i],
        )
    return out
