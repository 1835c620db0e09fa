"""Tracking clockwise in the mirror image of the world (vehicle_agent/sense.py): a car with
sense −1 drives the mirror image of what a counter-clockwise car drives, and what it says
in the world frame does not depend on the frame it runs in."""

import math
from pathlib import Path

import numpy as np
import pytest

from deploy.inprocess import InProcessRun
from scenario.agent_params import AgentParams
from scenario.model import load_scenario
from vehicle_agent.agent import AgentCore
from vehicle_agent.convoy import ConvoyParams
from vehicle_agent.fleet_boundary import FleetBoundary, far_from

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
ON_THE_EDGE = (0.8, 0.0)
"""A point of the default ellipse's edge on its axis of symmetry, the x axis."""


def _run(heading_deg, sense, overrides=(), duration_s=30.0):
    x_m, y_m = ON_THE_EDGE
    car = f"{{id = 1, start = {{x_m = {x_m}, y_m = {y_m}, heading_deg = {heading_deg}}}}}"
    scenario = load_scenario(
        DEFAULT,
        ["convoy.enabled=false", f"cars=[{car}]", *overrides],
        seed=3,
        duration_s=duration_s,
    )
    run = InProcessRun(scenario)
    if sense < 0:
        run.agent.mirror(0)
    run.run()
    n = run.log.n_steps
    return run, run.log.column("x")[:n, 0], run.log.column("y")[:n, 0]


def test_a_clockwise_car_drives_the_mirror_image_of_a_counter_clockwise_one():
    """The default ellipse is symmetric about the x axis and the sensor's noise does not
    depend on where the car is: set down on the edge facing clockwise with sense −1, the car
    drives exactly the reflection of the path of one facing counter-clockwise (no camera: its
    noise is not symmetric)."""
    no_camera = ["camera.dropout_prob=1.0"]
    ccw, x_ccw, y_ccw = _run(90.0, +1.0, no_camera)
    cw, x_cw, y_cw = _run(-90.0, -1.0, no_camera)
    assert np.array_equal(x_cw, x_ccw)
    assert np.array_equal(y_cw, -y_ccw)
    winding = np.unwrap(np.arctan2(y_cw, x_cw))
    assert winding[-1] - winding[0] < -2.0 * math.pi  # more than a lap, clockwise
    m_ccw = next(iter(ccw.metrics()["cars"].values()))
    m_cw = next(iter(cw.metrics()["cars"].values()))
    assert m_cw["progress_efficiency"] == pytest.approx(m_ccw["progress_efficiency"])
    assert m_cw["progress_efficiency"] > 0.9  # progress counts in the sense it went round
    assert m_cw["laps"] == m_ccw["laps"] >= 1


def test_with_the_camera_a_clockwise_car_holds_the_edge_as_well():
    ccw, _, _ = _run(90.0, +1.0)
    cw, _, _ = _run(-90.0, -1.0)
    rms = [next(iter(r.metrics()["cars"].values()))["rms_cross_track_m"] for r in (ccw, cw)]
    assert rms[1] < 0.015
    assert rms[1] == pytest.approx(rms[0], abs=0.003)


def test_what_a_car_says_in_the_world_frame_does_not_depend_on_its_sense():
    """Mid-run, the car's crossing point and the estimate's verdict on it read the same
    before and after its frame is mirrored."""
    run, _, _ = _run(90.0, +1.0, duration_s=10.0)
    core = run.agent
    t_s = float(run.log.t[run.log.n_steps - 1])
    before_point = core.crossing_point(0, t_s)
    shape = run.surface.curve.points_m
    estimate = FleetBoundary(shape[:, 0], shape[:, 1], closed=True)
    near = far_from(core.states[0], estimate, 0.05)
    core.mirror(0)
    assert core.states[0]["sense"] == -1.0
    after_point = core.crossing_point(0, t_s)
    assert after_point.x_m == pytest.approx(before_point.x_m, abs=1e-12)
    assert after_point.y_m == pytest.approx(before_point.y_m, abs=1e-12)
    assert far_from(core.states[0], core.map_use.in_frame(estimate, 0), 0.05) == near
    core.mirror(0)
    assert core.states[0]["sense"] == 1.0
    assert core.crossing_point(0, t_s) == before_point


def test_a_closed_estimate_is_taken_counter_clockwise_and_mirrored_stays_so():
    angle = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)
    x_m, y_m = 1.0 + 0.8 * np.cos(angle), 0.3 + 0.5 * np.sin(angle)
    ccw = FleetBoundary(x_m, y_m, closed=True)
    cw = FleetBoundary(x_m[::-1], y_m[::-1], closed=True)
    assert np.allclose(np.sort(cw.xy, axis=0), np.sort(ccw.xy, axis=0))
    for boundary in (ccw, cw, ccw.mirrored()):
        assert np.mean(boundary.curvature_1_m) > 0.0  # teal, the inside, on the left
    mirrored = ccw.mirrored()
    assert np.allclose(np.sort(mirrored.xy[:, 1]), np.sort(-ccw.xy[:, 1]))
    inside = np.array([1.2]), np.array([0.4])
    assert mirrored.inside_of(inside[0], -inside[1]) == pytest.approx(ccw.inside_of(*inside))
    assert ccw.mirrored() is mirrored  # made once


def test_a_convoy_goes_round_one_way():
    params = AgentParams()
    assert params.either_sense
    convoy = ConvoyParams(
        order=(1, 2),
        speed_nominal_mps=params.speed_mps,
        speed_low_mps=0.25,
        speed_high_mps=0.35,
        d_critical_m=0.35,
    )
    assert not AgentCore(params, 2, convoy=convoy).params.either_sense
    assert AgentCore(params, 2).params.either_sense
