"""A car set down off the tape while its fleet tracks heads for the fleet's estimate instead of
searching (`vehicle_agent.fleet_boundary.take_edge_from`, `AgentCore.restart`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.set_down import one
from vehicle_agent import acquisition, recovery
from vehicle_agent.agent import AgentCore
from vehicle_agent.params import AgentParams

GREY_COUNTS = 400.0
"""What the sensor reads on the asphalt (noise-free)."""


def fleet_with_circle(home_set_down=True) -> AgentCore:
    agent = AgentCore(AgentParams(), 1)
    agent.home_set_down = home_set_down
    a = np.linspace(0.0, 2.0 * math.pi, 400, endpoint=False)
    agent.on_estimate(0.5 * np.cos(a), 0.5 * np.sin(a), True)
    return agent


def set_down_at(agent: AgentCore, x_m: float, y_m: float, samples: int = 1) -> None:
    """A camera pose of the car at (x_m, y_m) heading +x, then `samples` asphalt samples."""
    agent.on_camera(0.0, [x_m], [y_m], [0.0])
    for k in range(samples):
        agent.on_sample(0.02 * (k + 1), [GREY_COUNTS])


def test_a_car_set_down_far_from_the_estimate_heads_for_its_nearest_point():
    agent = fleet_with_circle()
    set_down_at(agent, 0.0, -1.2)
    c = agent.states[0]
    assert c["mode"] == recovery.RECOVERING and c["homing"]
    assert (c["boundary_x_m"], c["boundary_y_m"]) == pytest.approx((0.0, -0.5), abs=0.01)
    assert c["home_direction_rad"] == pytest.approx(0.0, abs=0.02)  # counter-clockwise at -y
    assert c["acq_phase"] == acquisition.OVER
    assert agent.set_down_homed[0] == 1 and c["lost_events"] == 0  # not a lost event


@pytest.mark.parametrize(
    ("where", "home_set_down"),
    [((0.0, -0.55), True), ((0.0, -1.2), False)],
    ids=["on the tape", "rule off"],
)
def test_a_car_near_the_estimate_or_with_the_rule_off_starts_as_before(where, home_set_down):
    agent = fleet_with_circle(home_set_down)
    set_down_at(agent, *where, samples=5)
    c = agent.states[0]
    assert c["mode"] == recovery.TRACKING and not c["homing"]
    assert c["acq_phase"] == acquisition.IDLE and agent.set_down_homed[0] == 0


def test_a_car_that_has_taken_the_edge_is_not_set_down():
    """A tracking car far from the estimate is the lost check's and the circling check's."""
    agent = fleet_with_circle()
    agent.states[0]["acq_phase"] = acquisition.OVER
    set_down_at(agent, 0.0, -1.2, samples=5)
    assert agent.states[0]["mode"] == recovery.TRACKING and agent.set_down_homed[0] == 0


def test_a_restart_starts_the_car_afresh_and_keeps_the_counts_and_the_estimate():
    agent = fleet_with_circle()
    set_down_at(agent, 0.0, -1.2)
    c = agent.states[0]
    c["crossings"], c["lost_events"], c["k"] = 7, 2, 40
    boundary = agent.fleet_boundary
    agent.restart(0)
    c = agent.states[0]
    assert (c["crossings"], c["lost_events"], c["k"]) == (7, 2, 0)
    assert c["mode"] == recovery.TRACKING and c["acq_phase"] == acquisition.IDLE
    assert math.isnan(c["camera_x_m"]) and agent.fleet_boundary is boundary
    set_down_at(agent, 1.5, 0.0)  # the same camera time as before the restart
    assert agent.states[0]["homing"] and agent.set_down_homed[0] == 2


@pytest.mark.parametrize(("shape", "seed"), [("smooth-1", 1000), ("stadium-1", 1001)])
def test_a_car_set_down_while_the_fleet_tracks_holds_the_edge_within_15_s(shape, seed):
    """Seed 1000 sets car 1 down inside the shape, 1001 outside (in process, lockstep)."""
    taken_s, inside, closed = one((shape, seed, "heads for the estimate", ()))
    assert closed and inside == (seed % 2 == 0)
    assert taken_s <= 15.0


def test_a_lost_car_is_counted_as_homing_on_the_estimate_once():
    """Each lost event homes once (`homed_on_estimate`), however many samples follow."""
    agent = fleet_with_circle()
    agent.on_sample(0.0, [GREY_COUNTS])  # started
    c = agent.states[0]
    c["acq_phase"] = acquisition.OVER
    for loss in (1, 2):
        c = agent.states[0]
        t0_s = 2.0 * (loss - 1)
        c["mode"], c["last_cross_t_s"] = recovery.TRACKING, t0_s - 10.0  # long uncrossed
        for k in range(100):
            t_s = t0_s + 0.02 * (k + 1)
            if k % 2 == 0:
                agent.on_camera(t_s - 0.01, [0.0], [-1.2], [0.0])
            agent.on_sample(t_s, [GREY_COUNTS])
        assert agent.states[0]["lost_events"] == loss
        assert agent.homed_on_estimate[0] == loss and agent.set_down_homed[0] == 0
