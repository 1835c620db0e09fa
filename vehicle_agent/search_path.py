"""The path of the search for the edge (vehicle_agent/acquisition.py): out from its centre
along a leg of the search's first radius r₀ (`acquire_radius_m`; `acquire_again_radius_m`
for a search that starts near the tape), then counter-clockwise round the centre on Archimedes'
spiral, r(θ) = r₀ + pitch·θ/2π, the radius growing by `acquire_pitch_m` a turn; steered by
dead reckoning in the car's path frame. Counter-clockwise round a point outside the boundary
it meets the edge going against the tracking sense (docs/acquisition.md, "The search's
sense")."""

import math

from numba import njit

from vehicle_agent.steering import wrap_angle


@njit(cache=True)
def radius_m(p, first_radius_m, driven_m):
    """The search circle's radius after `driven_m` of search path: `first_radius_m` (r₀, also
    the straight leg's length), growing by `acquire_pitch_m` a turn once the leg is done [m]."""
    around_m = max(driven_m - first_radius_m, 0.0)
    # Archimedes' spiral, r(θ) = r₀ + pitch·θ/2π, driven as s = ∫ r dθ.
    return math.sqrt(first_radius_m**2 + p.acquire_pitch_m * around_m / math.pi)


@njit(cache=True)
def turn_rate(p, c, x_m, y_m, heading_rad, driven_m):
    """Out from the search's centre along its heading to the search radius, then
    counter-clockwise round the centre: the circle's own rate v/R plus `acquire_gain_1_s` times
    the heading error to the circle's tangent, bent toward the circle by up to 60° for a radial
    error of 15 cm [rad/s]."""
    radius = radius_m(p, c.acq_radius_m, driven_m)
    dx = x_m - c.acq_x_m
    dy = y_m - c.acq_y_m
    if driven_m < c.acq_radius_m and math.hypot(dx, dy) < radius:
        return p.acquire_gain_1_s * wrap_angle(c.acq_leg_rad - heading_rad)
    bearing = math.atan2(dy, dx)
    off = min(max((math.hypot(dx, dy) - radius) / 0.15, -1.0), 1.0)
    wanted = bearing + 0.5 * math.pi + off * (math.pi / 3.0)
    return c.speed_mps / radius + p.acquire_gain_1_s * wrap_angle(wanted - heading_rad)
