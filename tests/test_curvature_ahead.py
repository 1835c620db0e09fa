"""A tracking car bends with the fleet estimate's curvature where it is
(`estimate.curvature_ahead`, docs/estimation.md "Bending with the estimate")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deploy.inprocess import InProcessRun
from scenario.model import load_scenario
from vehicle_agent.fleet_boundary import FleetBoundary

SCENARIO = "deploy/scenarios/fig7_improved_prefilter_030.toml"
ESTIMATE_ON = ["estimate.home_lost=true", "estimate.inner_check=true"]


def curvature_near(boundary: FleetBoundary, x_m: float, y_m: float) -> float:
    """The estimate's curvature 5 cm ahead of the sample nearest (x_m, y_m), over ±5 cm."""
    j, _ = boundary.nearest_of(np.array([x_m]), np.array([y_m]))
    return float(boundary.curvature_at(j, 0.05, 0.05)[0])


def test_the_curvature_of_a_circle_is_its_inverse_radius_signed_by_the_way_it_runs():
    """An open arc keeps the way it runs; a closed curve is taken counter-clockwise, teal (its
    inside) on the left, whichever way its samples ran (vehicle_agent/fleet_boundary.py)."""
    a = np.linspace(0.0, 2.0 * math.pi, 600, endpoint=False)
    counter = FleetBoundary(0.5 * np.cos(a), 0.5 * np.sin(a), closed=True)
    clockwise = FleetBoundary(0.5 * np.cos(-a), 0.5 * np.sin(-a), closed=True)
    assert curvature_near(counter, 0.6, 0.0) == pytest.approx(2.0, rel=1e-3)
    assert curvature_near(clockwise, 0.0, -0.4) == pytest.approx(2.0, rel=1e-3)
    half = a[:300]
    arc_clockwise = FleetBoundary(0.5 * np.cos(-half), 0.5 * np.sin(-half), closed=False)
    assert curvature_near(arc_clockwise, 0.0, -0.4) == pytest.approx(-2.0, rel=1e-3)


def test_a_straight_has_no_curvature_and_an_open_end_is_not_run_past():
    x = np.linspace(0.0, 1.0, 101)
    line = FleetBoundary(x, np.zeros_like(x), closed=False)
    assert curvature_near(line, 0.99, 0.01) == pytest.approx(0.0, abs=1e-9)


def _run(family: str, radius_m: float, overrides: list[str]) -> tuple[InProcessRun, float]:
    """A 60 s run on a generated shape (shape and noise seed 0); the time the estimate first
    closed [s]."""
    boundary = (
        f'{{ kind = "generated", family = "{family}", shape_seed = 0, radius_m = {radius_m} }}'
    )
    scenario = load_scenario(
        SCENARIO, [f"world.boundary={boundary}", *overrides], seed=0, duration_s=60.0
    )
    run = InProcessRun(scenario)
    closed_t_s = math.inf
    while not run.done:
        run.step()
        if math.isinf(closed_t_s) and run.estimate is not None and run.estimate.closed:
            closed_t_s = run.obs.t_s
    return run, closed_t_s


def _cross_track_after_m(run: InProcessRun, t0_s: float) -> np.ndarray:
    xy = np.stack([run.log.column("x")[:, 0], run.log.column("y")[:, 0]], axis=-1)
    cross_track_m = run.surface.locate(xy)[0]
    return cross_track_m[run.log.t[: run.log.n_steps] >= t0_s]


@pytest.mark.timeout(120)
def test_on_a_stadium_the_car_keeps_closer_to_the_edge_once_the_estimate_has_closed():
    with_map, closed_t_s = _run("stadium", 0.30, [*ESTIMATE_ON, "estimate.curvature_ahead=true"])
    without, _ = _run("stadium", 0.30, [*ESTIMATE_ON, "estimate.curvature_ahead=false"])
    assert closed_t_s < 20.0  # one lap
    after = _cross_track_after_m(with_map, closed_t_s)
    before = _cross_track_after_m(without, closed_t_s)
    assert with_map.metrics()["cars"]["1"]["lost_events"] == 0
    assert np.max(np.abs(after)) < 0.10
    rms_with, rms_without = (float(np.sqrt(np.mean(v**2))) for v in (after, before))
    assert rms_with < 0.8 * rms_without, (rms_with, rms_without)


def test_a_cars_answer_does_not_depend_on_the_cars_asked_with_it():
    """The in-process loop asks for every car at once, an agent process for its own car: the
    answers must agree bit for bit (the lockstep identity)."""
    a = np.linspace(0.0, 2.0 * math.pi, 431, endpoint=False)
    boundary = FleetBoundary(0.8 * np.cos(a), 0.55 * np.sin(a), closed=True)
    rng = np.random.default_rng(4)
    x, y = rng.uniform(-1.0, 1.0, 300), rng.uniform(-0.8, 0.8, 300)
    j, d = boundary.nearest_of(x, y)
    inside = boundary.inside_of(x, y)
    curvature = boundary.curvature_at(j, 0.05, 0.05)
    for i in range(0, 300, 37):
        ji, di = boundary.nearest_of(x[i : i + 1], y[i : i + 1])
        assert (ji[0], di[0]) == (j[i], d[i])
        assert boundary.inside_of(x[i : i + 1], y[i : i + 1])[0] == inside[i]
        assert boundary.curvature_at(ji, 0.05, 0.05)[0] == curvature[i]
    assert np.all((inside > 0) == ((x / 0.8) ** 2 + (y / 0.55) ** 2 < 1.0))


@pytest.mark.timeout(120)
def test_once_the_estimate_gives_the_bend_a_shallower_crossing_angle_tightens_the_track():
    """`agent.theta_ref_map_deg` (docs/algorithm.md §3 "On the fleet's estimate"): eq. 2 aims
    at a shallower angle where the estimate gives the bend ahead than θ_ref, which has to
    leave room for the chord estimate's lag."""
    shallow, closed_t_s = _run("stadium", 0.30, ESTIMATE_ON)
    one_angle, _ = _run("stadium", 0.30, [*ESTIMATE_ON, "agent.theta_ref_map_deg=15"])
    assert closed_t_s < 20.0
    cars = [run.metrics()["cars"]["1"] for run in (shallow, one_angle)]
    assert [car["lost_events"] for car in cars] == [0, 0]
    after = [_cross_track_after_m(run, closed_t_s) for run in (shallow, one_angle)]
    rms_shallow, rms_one = (float(np.sqrt(np.mean(v**2))) for v in after)
    assert np.max(np.abs(after[0])) < 0.10
    assert rms_shallow < 0.9 * rms_one, (rms_shallow, rms_one)
    assert cars[0]["progress_efficiency"] > cars[1]["progress_efficiency"] + 0.005
