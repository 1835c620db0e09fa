"""What a lost car does (vehicle_agent/recovery.py), rule by rule: when it is lost, homing to
the boundary it saw, the growing search spiral, and probation after a crossing."""

import math

import numpy as np
import pytest

from scenario.agent_params import AgentParams
from vehicle_agent import recovery
from vehicle_agent.state import initial_state, params_record

P = AgentParams()


def fresh():
    return params_record(P)[0], initial_state(P, 1)[0]


def test_lost_only_after_the_time_without_a_crossing():
    assert not recovery.is_lost(10.0, 8.0, 2.36)
    assert recovery.is_lost(10.4, 8.0, 2.36)


@pytest.mark.parametrize(
    ("bearing", "expected"), [(0.0, 0.0), (0.1, 0.3), (math.pi / 2, 1.0), (-math.pi / 2, -1.0)]
)
def test_homing_turns_toward_the_target_within_its_limit(bearing, expected):
    target = (math.cos(bearing), math.sin(bearing))
    rate = recovery.homing_turn_rate(0.0, 0.0, 0.0, *target, 1.0, 3.0)
    assert rate == pytest.approx(expected)


def test_the_search_spiral_widens_by_the_growth_each_turn():
    assert recovery.search_turn_rate(2.0, 0.0, 1.5) == pytest.approx(2.0)
    assert recovery.search_turn_rate(2.0, 2.0, 1.5) == pytest.approx(2.0 / 1.5**2)


def test_a_car_that_saw_no_boundary_searches_and_its_circles_count():
    p, c = fresh()
    c["camera_t_s"] = -np.inf
    recovery.start(c)
    assert c["mode"] == recovery.RECOVERING and c["lost_events"] == 1 and not c["homing"]
    rates = []
    steps = 0
    while c["search_circles"] < 2 and steps < 100_000:
        rates.append(recovery.turn_rate(p, c, 0.0))
        steps += 1
    assert c["search_circles"] == 2
    # The first turn at eq. 1's rate, then slower (a wider circle) turn by turn.
    assert rates[0] == pytest.approx(P.turn_rate_rad_s)
    assert rates[-1] < rates[0] / P.recovery_radius_growth * 1.01


def test_a_car_that_saw_the_boundary_homes_to_it_with_a_recent_camera_pose():
    p, c = fresh()
    c["boundary_x_m"], c["boundary_y_m"] = 1.0, 1.0
    c["camera_x_m"], c["camera_y_m"], c["camera_heading_rad"] = 0.0, 0.0, 0.0
    c["camera_t_s"] = 5.0
    recovery.start(c)
    assert c["homing"]
    rate = recovery.turn_rate(p, c, 5.0)
    assert rate > 0.0  # the point lies to the left
    # Without a recent pose it searches instead (and the search counts its turning).
    recovery.turn_rate(p, c, 5.0 + P.camera_max_age_s + 1.0)
    assert c["search_turned_rad"] > 0.0


def test_probation_then_confirm_or_reject():
    p, c = fresh()
    recovery.start(c)
    recovery.on_probation(c, 12.0, 11.5)
    assert c["mode"] == recovery.TRACKING and c["probation_until_s"] == 12.0
    recovery.confirm(c)
    assert c["recoveries"] == 1 and c["fix_t_s"] == 11.5 and math.isnan(c["probation_until_s"])
    recovery.start(c)
    recovery.on_probation(c, 20.0, 19.5)
    recovery.reject(c)
    assert c["mode"] == recovery.RECOVERING and c["recoveries"] == 1
    assert math.isnan(c["pending_fix_t_s"])
