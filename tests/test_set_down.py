"""A car set down off the tape while its fleet tracks heads for the fleet's estimate instead of
searching (`vehicle_agent.fleet_boundary.take_edge_from`, `AgentCore.restart`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from benchmarks.set_down import one
from scenario.agent_params import AgentParams
from vehicle_agent import acquisition, recovery
from vehicle_agent.agent import AgentCore

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
GREY_COUNTS = 400.0
"""What the sensor reads on the asphalt (noise-free)."""


def fleet_with_circle(home_set_down=True) -> AgentCore:
    agent = AgentCore(AgentParams(), 1)
    agent.map_use.home_set_down = home_set_down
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
    assert agent.map_use.set_down_homed[0] == 1 and c["lost_events"] == 0  # not a lost event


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
    assert c["acq_phase"] == acquisition.IDLE and agent.map_use.set_down_homed[0] == 0


def test_a_car_that_has_taken_the_edge_is_not_set_down():
    """A tracking car far from the estimate is the lost check's and the circling check's."""
    agent = fleet_with_circle()
    agent.states[0]["acq_phase"] = acquisition.OVER
    set_down_at(agent, 0.0, -1.2, samples=5)
    assert agent.states[0]["mode"] == recovery.TRACKING and agent.map_use.set_down_homed[0] == 0


def test_a_restart_starts_the_car_afresh_and_keeps_the_counts_and_the_estimate():
    agent = fleet_with_circle()
    set_down_at(agent, 0.0, -1.2)
    c = agent.states[0]
    c["crossings"], c["lost_events"], c["k"] = 7, 2, 40
    boundary = agent.map_use.fleet_boundary
    agent.restart(0)
    c = agent.states[0]
    assert (c["crossings"], c["lost_events"], c["k"]) == (7, 2, 0)
    assert c["mode"] == recovery.TRACKING and c["acq_phase"] == acquisition.IDLE
    assert math.isnan(c["camera_x_m"]) and agent.map_use.fleet_boundary is boundary
    set_down_at(agent, 1.5, 0.0)  # the same camera time as before the restart
    assert agent.states[0]["homing"] and agent.map_use.set_down_homed[0] == 2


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
        assert agent.map_use.homed_on_estimate[0] == loss and agent.map_use.set_down_homed[0] == 0


# ----------------------------------------------------------------- a map from an earlier run

ROUND = "world.boundary={a_m = 0.9, b_m = 0.8}"
OUTSIDE = (1.6, 0.0)
"""0.7 m outside ROUND's edge (its nearest point (0.9, 0))."""
HEADINGS_DEG = (0.0, 90.0, 180.0, 270.0)


@pytest.fixture(scope="module")
def round_prior(tmp_path_factory) -> Path:
    """The closed estimate of an earlier run of ROUND: three cars on the edge, 60 s."""
    from deploy.inprocess import run_in_process
    from scenario.model import load_scenario

    out = tmp_path_factory.mktemp("prior")
    run_in_process(load_scenario(DEFAULT, [ROUND], seed=500, duration_s=60.0), out, record=False)
    prior = out / "boundary_estimate.csv"
    assert prior.read_text().startswith("# tidemark boundary estimate: closed")
    return prior


def _alone_outside(prior: Path, duration_s: float):
    """One car per heading set down 0.7 m outside ROUND, the convoy off, holding `prior`: each
    car's time to the edge, and the run."""
    from benchmarks.acquisition import time_to_edge_s
    from deploy.inprocess import InProcessRun
    from scenario.model import load_scenario

    cars = ", ".join(
        f"{{id = {i + 1}, start = {{x_m = {OUTSIDE[0]}, y_m = {OUTSIDE[1]}, heading_deg = {h}}}}}"
        for i, h in enumerate(HEADINGS_DEG)
    )
    overrides = [ROUND, "convoy.enabled=false", f"cars=[{cars}]", f"estimate.prior={prior}"]
    run = InProcessRun(load_scenario(DEFAULT, overrides, seed=14, duration_s=duration_s))
    run.run()
    n = run.log.n_steps
    x, y = run.log.column("x")[:n], run.log.column("y")[:n]
    times = [
        time_to_edge_s(
            run.log.t[:n], run.surface.signed_distance_m(np.stack([x[:, i], y[:, i]], -1))
        )
        for i in range(len(HEADINGS_DEG))
    ]
    return times, run


def test_a_car_set_down_alone_with_an_earlier_runs_map_holds_the_edge_within_15_s(round_prior):
    """The case tests/test_acquisition.py marks as issue 14's unmet floor (0.7 m outside, no
    fleet), with the map an earlier run left."""
    times, run = _alone_outside(round_prior, duration_s=20.0)
    assert all(t <= 15.0 for t in times), times
    assert list(run.agent.map_use.set_down_homed) == [1, 1, 1, 1]


def test_a_map_that_no_longer_fits_costs_a_search_not_the_edge(tmp_path, round_prior):
    """The same map moved 0.4 m (the boundary has drifted since): every car still takes the
    edge, and the map vetoes at most `PRIOR_VETOES` crossings of a car."""
    from vehicle_agent.map_use import PRIOR_VETOES

    lines = round_prior.read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("x_m"))
    moved = lines[: header + 1]
    for line in lines[header + 1 :]:
        x, y, *rest = line.split(",")
        moved.append(",".join([f"{float(x) + 0.4:.6f}", y, *rest]))
    stale = tmp_path / "moved.csv"
    stale.write_text("\n".join(moved) + "\n")
    times, run = _alone_outside(stale, duration_s=50.0)
    assert all(t <= 45.0 for t in times), times
    assert all(v <= PRIOR_VETOES for v in run.agent.map_use.vetoed_by_estimate)


def test_an_open_estimate_is_no_prior(tmp_path):
    from scenario.model import load_scenario
    from tidemark.scenario_error import ScenarioError

    open_estimate = tmp_path / "open.csv"
    open_estimate.write_text("# tidemark boundary estimate: open\nx_m,y_m\n0,0\n1,0\n1,1\n")
    with pytest.raises(ScenarioError, match="estimate.prior"):
        load_scenario(DEFAULT, [f"estimate.prior={open_estimate}"])


def test_with_home_lost_off_a_lost_car_does_not_head_for_the_estimate():
    """`estimate.home_lost = false`: a car lost far from the estimate recovers as without it
    (it has seen no boundary point: it searches), at every camera pose."""
    agent = fleet_with_circle()
    agent.map_use.home_lost = False
    agent.on_sample(0.0, [GREY_COUNTS])
    c = agent.states[0]
    c["acq_phase"], c["last_cross_t_s"] = acquisition.OVER, -10.0
    for k in range(100):
        t_s = 0.02 * (k + 1)
        if k % 2 == 0:
            agent.on_camera(t_s - 0.01, [0.0], [-1.2], [0.0])
        agent.on_sample(t_s, [GREY_COUNTS])
    c = agent.states[0]
    assert c["lost_events"] == 1 and c["mode"] == recovery.RECOVERING
    assert not c["homing"] and math.isnan(c["boundary_x_m"])
    assert agent.map_use.homed_on_estimate[0] == 0
