"""The circling check (vehicle_agent/circling.py): a path that winds round on the spot is
told from one that follows any feasible bend, at any speed."""

import math

import numpy as np
import pytest

from scenario.agent_params import AgentParams
from vehicle_agent import acquisition, circling, dead_reckoning, recovery
from vehicle_agent.agent import AgentCore
from vehicle_agent.state import HISTORY, initial_state, params_record


def drive(p: AgentParams, curvature_1_m, distance_m: float, speed_mps: float | None = None):
    """Dead-reckon a car along a path of curvature ``curvature_1_m(s)`` for ``distance_m``,
    noting headings as the agent does; the share of eq. 1's ω/v the check measures at the end."""
    rec = params_record(p)[0]
    state = initial_state(p, 1)
    c = state[0]
    rows = np.zeros((HISTORY, 4))
    v = speed_mps or p.speed_mps
    dt = p.sample_period_s
    while rows[c["k"] % HISTORY][3] < distance_m:
        s = rows[c["k"] % HISTORY][3]
        c["k"] = dead_reckoning.advance(rows, c["k"], v * curvature_1_m(s), v, dt)
        circling.note(rec, c, rows)
    return (
        circling.mean_curvature_share(rec, c, rows, circling.window_m(rec)),
        circling.is_circling(rec, c, rows),
    )


P = AgentParams()
ARC_1_M = P.turn_rate_rad_s / P.speed_mps
"""Eq. 1's arc: curvature ω/v [1/m]."""


def test_eq_1s_arc_is_circling():
    share, circling_now = drive(P, lambda s: ARC_1_M, 4.0)
    assert share == pytest.approx(1.0, abs=0.02)
    assert circling_now


def test_loops_with_a_zig_zag_in_them_are_circling():
    # Most of each loop on the arc, a fifth of it turning back the other way.
    loop_m = 2 * math.pi / ARC_1_M

    def curvature(s):
        return -ARC_1_M if (s % loop_m) < 0.1 * loop_m else ARC_1_M

    share, circling_now = drive(P, curvature, 4.0)
    assert 0.7 < share < 0.9
    assert circling_now


@pytest.mark.parametrize("radius_over_arc", [2.0, 3.0, 10.0])
def test_following_a_feasible_circle_is_not(radius_over_arc):
    radius_m = radius_over_arc / ARC_1_M
    share, circling_now = drive(P, lambda s: 1.0 / radius_m, 6.0)
    assert share == pytest.approx(1.0 / radius_over_arc, rel=0.02)
    assert not circling_now


def test_the_zig_zag_of_eq_2_along_a_straight_is_not():
    share, circling_now = drive(P, lambda s: ARC_1_M if (s % 0.3) < 0.15 else -ARC_1_M, 6.0)
    assert share < 0.1
    assert not circling_now


def test_the_check_is_the_same_at_another_speed():
    # The agent scales the arc's turn rate with its speed setpoint: the path is the same.
    slow = drive(P, lambda s: ARC_1_M, 4.0, speed_mps=0.5 * P.speed_mps)
    assert slow[0] == pytest.approx(1.0, abs=0.02) and slow[1]


def test_nothing_is_decided_before_a_whole_window_is_driven():
    window_m = circling.window_m(params_record(P)[0])
    share, circling_now = drive(P, lambda s: ARC_1_M, 0.9 * window_m)
    assert math.isnan(share)
    assert not circling_now


def test_share_zero_turns_the_check_off():
    share, circling_now = drive(AgentParams(circling_share=0.0), lambda s: ARC_1_M, 4.0)
    assert share > 0.9
    assert not circling_now


@pytest.mark.parametrize(
    ("field", "value"),
    [("circling_share", -0.1), ("circling_share", math.nan), ("circling_window_turns", 0.0)],
)
def test_bad_circling_parameters_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        AgentParams(**{field: value})


def loop_on_the_asphalt(p: AgentParams, duration_s: float = 20.0) -> np.ndarray:
    """A car that reads black, so eq. 1's arc circles it, but for a short stretch of teal each
    loop (a crossing and back, so the lost check never fires); its counters."""
    agent = AgentCore(p, 1)
    rng = np.random.default_rng(1)
    t = 0.0
    while t < duration_s:
        t += p.sample_period_s
        teal = (t % 0.8) < 0.2  # every 0.8 s: more often than lost_after_s (2.36 s)
        agent.on_sample(t, [700.0 if teal else 300.0 + rng.normal(0.0, 5.0)])
    return agent.states


def test_a_car_that_loops_while_crossing_is_declared_lost():
    without = loop_on_the_asphalt(AgentParams(circling_share=0.0))
    assert without["lost_events"][0] == 0 and without["crossings"][0] > 30
    states = loop_on_the_asphalt(AgentParams())
    assert states["circling_events"][0] >= 1
    assert states["lost_events"][0] >= states["circling_events"][0]


def test_a_car_that_circled_searches_round_where_it_is_and_gives_up_after_one_turn():
    """After the circling check the car searches as from a start off the tape (the lost check
    waits meanwhile); a car that has seen the boundary knows it is near, so a search that
    finds nothing in its first turn ends in the recovery, homing to the nearest point seen."""
    p = AgentParams()
    agent = AgentCore(p, 1)
    rng = np.random.default_rng(2)
    t = 0.0
    phases, modes = [], []
    while t < 60.0:
        t += p.sample_period_s
        if round(t / p.sample_period_s) % 3 == 0:  # a camera frame now and then, fixed pose
            agent.on_camera(t, [0.2], [0.1], [0.0])
        looping = agent.states["circling_events"][0] == 0
        teal = looping and (t % 0.8) < 0.2
        agent.on_sample(t, [700.0 if teal else 300.0 + rng.normal(0.0, 5.0)])
        phases.append(int(agent.states["acq_phase"][0]))
        modes.append(int(agent.states["mode"][0]))
    c = agent.states[0]
    assert c["circling_events"] == 1 and c["seen_n"] > 0
    first = phases.index(acquisition.SEARCH)
    assert modes[first] == recovery.TRACKING  # searching, not (yet) lost
    assert recovery.RECOVERING in modes[first:]  # the search gave up ...
    assert c["lost_events"] == 2  # ... and that is the second lost event
    assert not np.isfinite(c["home_direction_rad"])  # homing to the point, not along a line
