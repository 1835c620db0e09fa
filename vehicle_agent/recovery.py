"""What a car does once it has lost the boundary, and when it is lost.

The paper's two remedies, in order: drive back to the last known boundary point (where the
overhead camera saw the car at its last detected crossing), then search on circles that grow
by `growth` each revolution ("retry the path using a slightly different circle"). A detected
crossing ends the recovery.
"""

import numpy as np

from vehicle_agent.steering import wrap_angle

TRACKING = 0
RECOVERING = 1


def is_lost(t_s, last_crossing_t_s, lost_after_s):
    """Lost: no crossing detected for `lost_after_s` (more than a full circle of the arc)."""
    return (t_s - last_crossing_t_s) > lost_after_s


def homing_turn_rate(x_m, y_m, heading_rad, target_x_m, target_y_m, max_turn_rate, gain=3.0):
    """Turn rate that points the car at a target: ω = clip(k·(bearing − ψ), ±ω_max)."""
    bearing = np.arctan2(target_y_m - y_m, target_x_m - x_m)
    error = wrap_angle(bearing - heading_rad)
    return np.clip(gain * error, -max_turn_rate, max_turn_rate)


def search_turn_rate(turn_rate, circles_done, growth):
    """Counter-clockwise search circle, `growth` times wider after each full circle."""
    return turn_rate / np.power(growth, circles_done)
