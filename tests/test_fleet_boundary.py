"""A lost car heads for the fleet's boundary estimate (vehicle_agent.fleet_boundary), and the
estimate vetoes a recovery's crossing far from it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.come_back import FLOOR_S, one
from scenario.agent_params import AgentParams
from vehicle_agent.agent import AgentCore
from vehicle_agent.fleet_boundary import (
    FleetBoundary,
    far_from,
    home_on,
    turn_back_heading_rad,
)
from vehicle_agent.state import initial_state


def circle(radius_m=0.5, n=400) -> FleetBoundary:
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return FleetBoundary(radius_m * np.cos(a), radius_m * np.sin(a), closed=True)


def test_the_nearest_sample_and_the_direction_the_samples_run():
    x, y, direction, distance = circle().nearest(1.0, 0.0)
    assert (x, y) == pytest.approx((0.5, 0.0), abs=0.005)
    assert distance == pytest.approx(0.5, abs=0.005)
    assert direction == pytest.approx(math.pi / 2, abs=0.02)  # counter-clockwise at +x


def test_a_lost_car_is_pointed_at_the_estimate_and_judged_by_its_distance():
    state = initial_state(AgentParams(), 1)[0]
    boundary = circle()
    assert not home_on(state, boundary)  # no camera pose yet
    state["camera_x_m"], state["camera_y_m"] = 0.0, -0.9
    assert home_on(state, boundary)
    assert (state["boundary_x_m"], state["boundary_y_m"]) == pytest.approx((0.0, -0.5), abs=0.01)
    assert state["homing"]
    assert far_from(state, boundary, 0.15)
    state["camera_y_m"] = -0.45
    assert not far_from(state, boundary, 0.15)


def test_inside_a_closed_estimate_is_the_teal_side():
    boundary = circle()
    inside = boundary.inside_of(np.array([0.0, 0.0]), np.array([0.3, -0.8]))
    assert inside == pytest.approx([0.2, -0.3], abs=0.005)
    line = FleetBoundary([0.0, 1.0], [0.0, 0.0], closed=False)
    assert math.isnan(line.inside_of(np.array([0.5]), np.array([0.1]))[0])


def test_turned_back_a_car_heads_out_to_the_estimate_ahead_of_its_nearest_point():
    state = initial_state(AgentParams(), 1)[0]
    state["camera_x_m"], state["camera_y_m"] = 0.3, 0.0  # 0.2 m inside, at +x
    state["camera_heading_rad"] = math.pi  # heading for the centre
    # The path frame's heading differs from the world's by 1 rad: the answer is in it.
    heading = turn_back_heading_rad(state, circle(), pose_heading_rad=math.pi + 1.0)
    world = heading - 1.0
    # Toward (0.5, 0.15): out and counter-clockwise, the way the estimate runs.
    assert world % (2 * math.pi) == pytest.approx(math.atan2(0.15, 0.2), abs=0.03)


def test_a_boundary_estimate_needs_two_finite_samples():
    with pytest.raises(ValueError, match="two finite samples"):
        FleetBoundary([0.0, math.nan], [0.0, 1.0], closed=False)


def test_repeated_samples_of_an_estimate_are_dropped():
    """An estimate with samples heaped at one place: its windows are measured between distinct
    samples (a median step of zero, or of 1e-13 m in a closed estimate of four samples the base
    station published, made them infinitely long and crashed the agent)."""
    a = np.linspace(0.0, 2.0 * math.pi, 200, endpoint=False)
    x, y = np.repeat(0.5 * np.cos(a), 3), np.repeat(0.5 * np.sin(a), 3)
    heaped, plain = FleetBoundary(x, y, closed=True), circle(0.5, 200)
    j = np.array([0, 50, 120])
    assert np.allclose(heaped.curvature_at(j, 0.1, 0.05), plain.curvature_at(j, 0.1, 0.05))
    with pytest.raises(ValueError, match="two distinct samples"):
        FleetBoundary([0.3, 0.3, 0.3], [0.1, 0.1, 0.1], closed=True)
    with pytest.raises(ValueError, match="two distinct samples"):  # seen from the station
        FleetBoundary([0.3, 0.3 + 2e-13, 0.3, 0.3 - 1e-13], [0.1, 0.1, 0.1 + 1e-13, 0.1], True)


def test_an_unusable_estimate_leaves_the_last_one_in_place():
    agent = AgentCore(AgentParams(), 1)
    agent.on_estimate(
        0.5 * np.cos(np.linspace(0, 6.2, 100)), 0.5 * np.sin(np.linspace(0, 6.2, 100)), True
    )
    kept = agent.map_use.fleet_boundary
    agent.on_estimate([0.3, 0.3, 0.3], [0.1, 0.1, 0.1], True)
    assert agent.map_use.fleet_boundary is kept and agent.map_use.estimates_unusable == 1


@pytest.mark.parametrize("seed", [0, 1])
def test_a_car_lost_across_the_shape_holds_the_edge_again_with_the_estimate(seed):
    assert one((seed, "the fleet's estimate", 0.5)) <= FLOOR_S


def test_no_closed_estimate_collapses_to_a_point(monkeypatch, tmp_path):
    """A run whose cars strewed crossings far from the tape (a wide search off it) once made
    the station refit its closed estimate into four samples 1e-13 m apart, and the next fit
    divided by its length; a closed refit shorter than `min_closed_m` now leaves the last
    estimate in place."""
    import dataclasses

    from deploy import inprocess
    from deploy.inprocess import InProcessRun
    from deploy.suite_command import BASE_SCENARIO
    from deploy.suite_plan import OFF_TAPE, Case, RunSpec
    from deploy.suite_runs import scenario_of
    from scenario.agent_build import build_agent

    plain = build_agent
    monkeypatch.setattr(
        inprocess,
        "build_agent",
        lambda s: dataclasses.replace(plain(s), acquire_radius_m=1.1, acquire_pitch_m=0.55),
    )
    base = tmp_path / "base.toml"
    base.write_text(BASE_SCENARIO)
    spec = RunSpec(Case("smooth", 0.36, 0.30, True, OFF_TAPE), 5, 5, 5, 30.0)
    run = InProcessRun(scenario_of(spec, base, ())[0])
    min_closed_m = run.scenario.estimate.settings(0.3, 2.36).min_closed_m
    lengths = []
    while not run.done:
        run.step()
        if run.estimate is not None and run.estimate.closed:
            lengths.append(run.estimate.length_m)
    assert run.done  # the collapsed refit had ended the run (a division by its zero length)
    assert all(length >= min_closed_m for length in lengths)
