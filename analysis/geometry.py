"""From the detection delay to how far a car runs past the edge, and the cross-track error
the improved law (eq. 2) can reach on a straight edge."""

from __future__ import annotations

import math


def overshoot_m(
    speed_mps: float,
    delay_samples: float,
    sample_period_s: float,
    angle_rad: float,
    step_rate_rad_s: float,
) -> float:
    """How far past the edge the sensor goes at a crossing at angle θ to it [m]: v·τ·sin θ
    before the crossing is declared (τ = delay × period), then eq. 2's step turns the car at
    ω_s (radius v/ω_s) until it runs along the edge, (v/ω_s)·(1 − cos θ) more."""
    delay_s = delay_samples * sample_period_s
    radius_m = speed_mps / step_rate_rad_s
    return speed_mps * delay_s * math.sin(angle_rad) + radius_m * (1.0 - math.cos(angle_rad))


def zigzag_rms_m(overshoot: float) -> float:
    """The rms distance from the edge of a path that zigzags across it at a steady angle,
    reaching `overshoot` either side: a triangle wave's, overshoot/√3 [m]."""
    return overshoot / math.sqrt(3.0)
