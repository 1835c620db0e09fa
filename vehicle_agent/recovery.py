"""What a car does once it has lost the boundary, and when it is lost.

The paper's two remedies, in order: drive back to the last known boundary point (where the
overhead camera saw the car at its last detected crossing), then search on circles that grow
by `growth` each revolution ("retry the path using a slightly different circle"). A detected
crossing ends the recovery once the new side has held for `recovery_confirm_s`: grey asphalt
reads close enough to B that noise now and then declares teal for a sample or two.
"""

import math

import numpy as np
from numba import njit

from vehicle_agent import seen_boundary
from vehicle_agent.steering import wrap_angle

TRACKING = 0
RECOVERING = 1


@njit(cache=True)
def is_lost(t_s, last_crossing_t_s, lost_after_s):
    """Lost: no crossing detected for `lost_after_s`."""
    return (t_s - last_crossing_t_s) > lost_after_s


@njit(cache=True)
def homing_turn_rate(x_m, y_m, heading_rad, target_x_m, target_y_m, max_turn_rate, gain):
    """Turn rate that points the car at a target: ω = clip(k·(bearing − ψ), ±ω_max)."""
    bearing = math.atan2(target_y_m - y_m, target_x_m - x_m)
    error = wrap_angle(bearing - heading_rad)
    return min(max(gain * error, -max_turn_rate), max_turn_rate)


@njit(cache=True)
def search_turn_rate(turn_rate, circles_done, growth):
    """Counter-clockwise search spiral whose radius grows `growth` times each full turn."""
    return turn_rate / growth**circles_done


@njit(cache=True)
def start(c):
    """Enter recovery: head home if a boundary point is known, else search."""
    c.mode = RECOVERING
    c.lost_events += 1
    c.homing = np.isfinite(c.boundary_x_m)
    c.home_direction_rad = np.nan
    age = seen_boundary.nearest(c, c.camera_x_m, c.camera_y_m)
    if c.homing and age >= 0:
        # The nearest point of the boundary seen, and the boundary's direction there.
        c.boundary_x_m, c.boundary_y_m = seen_boundary.point(c, age)
        c.home_direction_rad = seen_boundary.direction_rad(c, age)
    c.search_turned_rad = 0.0
    c.search_circles = 0.0
    drop_steering(c)


@njit(cache=True)
def drop_steering(c):
    """A car that has lost the edge: eq. 2's step still to turn, the hold, an approach after a
    gap and a black side held against noise all end (the search ends at any crossing)."""
    c.step_left_rad = 0.0
    c.hold_until_m = -np.inf
    c.approach_until_m = np.nan
    c.black_held = False


@njit(cache=True)
def on_probation(c, until_s, crossing_t_s):
    """A crossing during recovery: track again, but provisionally until `until_s`."""
    c.mode = TRACKING
    c.probation_until_s = until_s
    c.pending_fix_t_s = crossing_t_s


@njit(cache=True)
def confirm(c):
    """The side held: the recovery is over and the crossing a known boundary point."""
    c.recoveries += 1
    c.homing = False
    c.fix_t_s = c.pending_fix_t_s
    c.probation_until_s = np.nan
    c.pending_fix_t_s = np.nan


@njit(cache=True)
def reject(c):
    """The side flipped back at once: noise on asphalt; resume the search where it was."""
    c.mode = RECOVERING
    c.probation_until_s = np.nan
    c.pending_fix_t_s = np.nan
    c.step_left_rad = 0.0
    c.hold_until_m = -np.inf


@njit(cache=True)
def turn_rate(p, c, t_s):
    """The recovery turn command: home to the boundary point, then the search spiral.

    Homing steers by the camera's pose of the car; without a recent one the car searches.
    """
    if c.homing and (t_s - c.camera_t_s) <= p.camera_max_age_s:
        dx = c.boundary_x_m - c.camera_x_m
        dy = c.boundary_y_m - c.camera_y_m
        target_x, target_y = c.boundary_x_m, c.boundary_y_m
        off_m = math.hypot(dx, dy)
        if np.isfinite(c.home_direction_rad):
            # Along the boundary's line there: aim ahead of the car's foot on it.
            ux, uy = math.cos(c.home_direction_rad), math.sin(c.home_direction_rad)
            along_m = -(dx * ux + dy * uy)
            off_m = abs(dx * uy - dy * ux)
            target_x = c.boundary_x_m + (along_m + p.recovery_lead_m) * ux
            target_y = c.boundary_y_m + (along_m + p.recovery_lead_m) * uy
        if off_m < p.recovery_arrive_m:
            c.homing = False
        else:
            return homing_turn_rate(
                c.camera_x_m,
                c.camera_y_m,
                c.camera_heading_rad,
                target_x,
                target_y,
                2.0 * p.turn_rate_rad_s,
                3.0,
            )
    turns = c.search_circles + c.search_turned_rad / (2.0 * math.pi)
    rate = search_turn_rate(p.turn_rate_rad_s, turns, p.recovery_radius_growth)
    c.search_turned_rad += rate * p.sample_period_s
    if c.search_turned_rad >= 2.0 * math.pi:
        c.search_circles += 1.0
        c.search_turned_rad = 0.0
    return rate
