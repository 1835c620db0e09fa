"""The search for the edge from off the tape (vehicle_agent/acquisition.py): its spiral, its
speed, and the turn round of a car that meets the edge on the search's circle from outside,
going against the tracking sense (docs/acquisition.md, "The search's sense")."""

import math
from pathlib import Path

import numpy as np
import pytest

from benchmarks.acquisition import time_to_edge_s
from deploy.inprocess import InProcessRun
from scenario.agent_params import AgentParams
from scenario.model import load_scenario
from tidemark.scenario_error import ScenarioError
from tidemark.trust import command_limits
from vehicle_agent import acquisition, first_contact, search_path
from vehicle_agent.state import initial_state, params_record

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
P = AgentParams()
ROUND = "world.boundary={a_m = 0.9, b_m = 0.8}"
OUTSIDE = (1.6, 0.0)
"""0.7 m outside ROUND's edge (nearest point (0.9, 0))."""
HEADINGS_DEG = (0.0, 90.0, 180.0, 270.0)
"""One car set down at OUTSIDE per heading (a run's noise depends on how many cars it has)."""


def fresh():
    return params_record(P)[0], initial_state(P, 1)[0]


@pytest.mark.parametrize("leg", [P.acquire_radius_m, P.acquire_again_radius_m])
def test_the_spiral_widens_by_its_pitch_each_turn(leg):
    p, _ = fresh()
    assert search_path.radius_m(p, leg, 0.0) == pytest.approx(leg)
    assert search_path.radius_m(p, leg, leg) == pytest.approx(leg)
    # Archimedes' spiral: one turn from r₀ is 2π·(r₀ + pitch/2) of path, and ends at r₀ + pitch.
    first_turn_m = 2.0 * math.pi * (leg + 0.5 * P.acquire_pitch_m)
    r1 = search_path.radius_m(p, leg, leg + first_turn_m)
    assert r1 == pytest.approx(leg + P.acquire_pitch_m)
    second_turn_m = 2.0 * math.pi * (r1 + 0.5 * P.acquire_pitch_m)
    r2 = search_path.radius_m(p, leg, leg + first_turn_m + second_turn_m)
    assert r2 == pytest.approx(leg + 2.0 * P.acquire_pitch_m)


@pytest.mark.parametrize("beta_deg", [20.0, 45.0, 65.0])
def test_the_turn_round_approaches_the_edge_its_way_from_outside(beta_deg):
    """Edge along +x (the tracking sense), inside to its left. A car that met it on the
    search's circle from outside came going clockwise, heading π − β, and turns round
    counter-clockwise to the edge's direction plus the approach angle."""
    p, c = fresh()
    beta = math.radians(beta_deg)
    path_m = P.tape_width_m / math.sin(beta)
    c["acq_teal_samples"] = round(path_m / (P.speed_mps * P.sample_period_s))
    flip_heading = math.pi - first_contact.strip_angle_rad(p, c["acq_teal_samples"])
    c["acq_heading_rad"] = flip_heading
    now = np.array([0.0, 0.05, flip_heading + 0.3, 1.0])  # turned a little since the flip
    first_contact.reverse(p, c, now)
    target = c["acq_heading_rad"]
    assert c["acq_phase"] == acquisition.REVERSE
    assert now[2] < target < now[2] + 2.0 * math.pi  # counter-clockwise, less than a turn
    wrapped = math.remainder(target, 2.0 * math.pi)
    assert wrapped == pytest.approx(first_contact.REVERSE_APPROACH_RAD)


def _round_run(headings_deg, duration_s=25.0, extra=()):
    cars = ", ".join(
        f"{{id = {i + 1}, start = {{x_m = {OUTSIDE[0]}, y_m = {OUTSIDE[1]}, heading_deg = {h}}}}}"
        for i, h in enumerate(headings_deg)
    )
    scenario = load_scenario(
        DEFAULT,
        [ROUND, "convoy.enabled=false", f"cars=[{cars}]", *extra],
        seed=14,
        duration_s=duration_s,
    )
    run = InProcessRun(scenario)
    phases, speeds, senses = [], [], []
    while not run.done:
        run.step()
        phases.append(run.agent.states["acq_phase"].copy())
        speeds.append(run.agent.states["speed_mps"].copy())
        senses.append(run.agent.states["sense"].copy())
    run.senses = np.array(senses)
    return run, np.array(phases), np.array(speeds)


def _winding_rad(run, i, last_s=8.0):
    """How far car i went round the origin over the run's last `last_s` (counter-clockwise
    positive) [rad]."""
    n = run.log.n_steps
    t = run.log.t[:n]
    x, y = run.log.column("x")[:n, i], run.log.column("y")[:n, i]
    last = t >= t[-1] - last_s
    winding = np.unwrap(np.arctan2(y[last], x[last]))
    return winding[-1] - winding[0]


def _held_within_s(run, i):
    n = run.log.n_steps
    x, y = run.log.column("x")[:n, i], run.log.column("y")[:n, i]
    signed = run.surface.signed_distance_m(np.stack([x, y], axis=-1))
    return time_to_edge_s(run.log.t[:n], signed)


def test_a_car_met_from_outside_on_the_circle_tracks_clockwise():
    """Set down 0.7 m outside heading 90° or 270°, the car meets the edge on its search's
    circle going clockwise, tracks it that way (its sense −1, vehicle_agent/sense.py) and
    holds the edge within 15 s; the car set down facing the edge meets it on its straight
    leg and keeps the counter-clockwise sense."""
    run, phases, _ = _round_run(HEADINGS_DEG)
    for i in (1, 3):
        assert not np.any(phases[:, i] == acquisition.REVERSE)
        assert run.senses[-1, i] == -1.0
        assert _held_within_s(run, i) <= 15.0
        assert _winding_rad(run, i) < -1.0  # clockwise round the boundary
    assert np.all(run.senses[:, 2] == 1.0)


def test_with_one_sense_a_car_met_from_outside_turns_round_and_tracks_its_way():
    """`agent.either_sense = false` (as in a convoy): the same cars turn round instead
    (`REVERSE`), hold the edge within 15 s, and go counter-clockwise."""
    run, phases, _ = _round_run(HEADINGS_DEG, extra=["agent.either_sense=false"])
    for i in (1, 3):
        assert np.any(phases[:, i] == acquisition.REVERSE)
        assert _held_within_s(run, i) <= 15.0
        assert _winding_rad(run, i) > 1.0  # counter-clockwise round the boundary
    assert np.all(run.senses == 1.0)


def test_the_search_drives_at_its_speed_and_the_edge_at_the_setpoint():
    _, phases, speeds = _round_run(HEADINGS_DEG, duration_s=16.0)
    searching = phases[:, 0] == acquisition.SEARCH
    # The first sample of a search (and of each blip's return to it) is still at the setpoint.
    assert np.mean(speeds[searching, 0] == P.acquire_speed_mps) > 0.95
    after = phases[:, 0] != acquisition.SEARCH
    after &= np.cumsum(phases[:, 0] == acquisition.CROSS_TEAL) > 0
    assert np.all(speeds[after, 0] == P.speed_mps)


def test_the_command_limits_allow_the_search_speed():
    scenario = load_scenario(DEFAULT, ["agent.acquire_speed=0.55"])
    assert command_limits(scenario).max_speed_mps == pytest.approx(0.55)
    # Slower than the setpoint, the search drives at the setpoint: the limit is as without it.
    slower = load_scenario(DEFAULT, ["agent.acquire_speed=0.2"])
    nominal = load_scenario(DEFAULT, [f"agent.acquire_speed={slower.agent.speed}"])
    assert command_limits(slower) == command_limits(nominal)


def test_a_search_speed_that_is_not_positive_is_refused():
    with pytest.raises(ScenarioError, match="acquire_speed"):
        load_scenario(DEFAULT, ["agent.acquire_speed=0"])
