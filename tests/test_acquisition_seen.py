"""With the camera, a lost car heads for the nearest point of the boundary it has seen, and
meets the boundary along its direction there (vehicle_agent/seen_boundary.py, recovery)."""

import math

import numpy as np
from numba import njit

from scenario.agent_params import AgentParams
from vehicle_agent import recovery, seen_boundary
from vehicle_agent.state import initial_state, params_record


@njit(cache=False)
def _lost_after_seeing(p, states, xs_m, ys_m, car_x_m, car_y_m, heading_rad, t_s):
    """Car 0 has seen boundary points (xs, ys) in that order and is lost at (car_x, car_y)
    heading `heading_rad` as the camera sees it at t_s; returns its first recovery turn rate."""
    c = states[0]
    for j in range(xs_m.shape[0]):
        seen_boundary.remember(c, xs_m[j], ys_m[j])
    c.boundary_x_m = xs_m[-1]  # the last crossing's point, as the camera gave it
    c.boundary_y_m = ys_m[-1]
    c.camera_x_m = car_x_m
    c.camera_y_m = car_y_m
    c.camera_heading_rad = heading_rad
    c.camera_t_s = t_s
    recovery.start(c)
    return recovery.turn_rate(p, c, t_s)


def _lost(xs, ys, car, heading_deg):
    p = AgentParams()
    states = initial_state(p, 1)
    rate = _lost_after_seeing(
        params_record(p)[0],
        states,
        np.asarray(xs, float),
        np.asarray(ys, float),
        car[0],
        car[1],
        math.radians(heading_deg),
        1.0,
    )
    return states[0], rate


def test_heads_for_the_nearest_point_seen_not_the_last():
    # Crossings along y = 0 going +x, then on along a turn far from the car.
    xs = [0.0, 0.03, 0.06, 0.09, 0.5, 0.8]
    ys = [0.0, 0.0, 0.0, 0.0, 0.3, 0.6]
    state, _ = _lost(xs, ys, car=(0.06, -0.3), heading_deg=90.0)
    assert (state["boundary_x_m"], state["boundary_y_m"]) == (0.06, 0.0)
    assert math.isclose(state["home_direction_rad"], 0.0, abs_tol=1e-9)


def test_meets_the_boundary_along_its_direction():
    xs = [0.0, 0.03, 0.06, 0.09, 0.12]
    ys = [0.0] * 5
    # Heading straight at the line from below: it turns to meet it going +x, clockwise.
    _, rate_at_line = _lost(xs, ys, car=(0.06, -0.3), heading_deg=90.0)
    assert rate_at_line < 0.0
    # Heading +x already, below the line: it turns toward it, counter-clockwise, gently.
    _, rate_along = _lost(xs, ys, car=(0.06, -0.1), heading_deg=0.0)
    assert 0.0 < rate_along < 2.0 * AgentParams().turn_rate_rad_s
