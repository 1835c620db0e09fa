"""The compiled steering servo and kinematic bicycle (sim_world/kinematics.py's formulas; the
world's step, sim_world/world_step.py, inlines the very same scalar functions)."""

import math

import numpy as np
from numba import types

from compiled.elementwise import clip, maximum
from compiled.jit import (
    F8_1D,
    each,
    jit,
    kernel,
)


@jit
def steer_for_turn_rate(turn_rate_rad_s, speed_mps, wheelbase_m, max_steer_rad):
    """Front-wheel angle [rad] that turns at ω [rad/s] at speed v [m/s] (|v| of at least 0.1)."""
    speed = maximum(abs(speed_mps), 0.1)
    # δ = clip(atan(L·ω / max(|v|, 0.1)), −δ_max, δ_max)
    return clip(math.atan(wheelbase_m * turn_rate_rad_s / speed), -max_steer_rad, max_steer_rad)


@jit
def slew(current, target, max_change):
    """Move `current` toward `target` by at most `max_change` (the servo's rate limit)."""
    # x' = x + clip(target − x, −Δ, Δ)
    return current + clip(target - current, -max_change, max_change)


@jit
def bicycle_step(x_m, y_m, heading_rad, steer_rad, speed_mps, dt_s, wheelbase_m):
    """Rear-axle pose after dt_s along the arc of constant curvature tan(δ)/L [m, m, rad]."""
    # Δψ = v·tan(δ)/L·dt,  d = v·dt
    turn = speed_mps * math.tan(steer_rad) / wheelbase_m * dt_s
    distance = speed_mps * dt_s
    half = 0.5 * turn
    mid = heading_rad + half
    # chord / arc = sin(Δψ/2) / (Δψ/2), 1 on a straight
    chord_factor = math.sin(half) / half if abs(half) > 1e-9 else 1.0
    # (x, y) += d·chord/arc·(cos, sin)(ψ + Δψ/2)
    x_next = x_m + distance * chord_factor * math.cos(mid)
    y_next = y_m + distance * chord_factor * math.sin(mid)
    return x_next, y_next, heading_rad + turn


@kernel(each(4))
def steer_for_turn_rate_each(turn_rate_rad_s, speed_mps, wheelbase_m, max_steer_rad):
    """`steer_for_turn_rate` of every element of equal-length 1-D arrays."""
    out = np.empty_like(turn_rate_rad_s)
    for i in range(len(out)):
        out[i] = steer_for_turn_rate(
            turn_rate_rad_s[i], speed_mps[i], wheelbase_m[i], max_steer_rad[i]
        )
    return out


@kernel(each(3))
def slew_each(current, target, max_change):
    """`slew` of every element of equal-length 1-D arrays."""
    out = np.empty_like(current)
    for i in range(len(out)):
        out[i] = slew(current[i], target[i], max_change[i])
    return out


@kernel(types.UniTuple(F8_1D, 3)(*([F8_1D] * 7)))
def bicycle_step_each(x_m, y_m, heading_rad, steer_rad, speed_mps, dt_s, wheelbase_m):
    """`bicycle_step` of every element of equal-length 1-D arrays."""
    x_next, y_next, heading_next = np.empty_like(x_m), np.empty_like(x_m), np.empty_like(x_m)
    for i in range(len(x_m)):
        x_next[i], y_next[i], heading_next[i] = bicycle_step(
            x_m[i], y_m[i], heading_rad[i], steer_rad[i], speed_mps[i], dt_s[i], wheelbase_m[i]
        )
    return x_next, y_next, heading_next
