"""Crossings as points of the edge (vehicle_agent.crossing_point), against the world's truth."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from deploy.inprocess import InProcessRun
from scenario.model import load_scenario
from vehicle_agent import recovery

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"


def crossing_points(overrides=(), seed=3, duration_s=30.0):
    scenario = load_scenario(DEFAULT, list(overrides), seed=seed, duration_s=duration_s)
    run = InProcessRun(scenario)
    points = []
    while not run.done:
        t_s = run.obs.t_s
        run.step()
        if run.log.crossed[run.log.n_steps - 1, 0]:
            points.append(run.agent.crossing_point(0, t_s))
    return run, points


def test_a_crossing_point_lies_on_the_true_edge_within_millimetres():
    run, points = crossing_points()
    assert len(points) > 40
    xy = np.array([(p.x_m, p.y_m) for p in points])
    across_m = run.surface.locate(xy)[0]
    assert np.median(np.abs(across_m)) < 0.005
    assert np.percentile(np.abs(across_m), 95) < 0.015
    assert all(0.002 < p.sigma_m < 0.02 for p in points)
    assert all(p.margin >= 0.0 for p in points)
    # The sides alternate, and each point is dated back by the expected detection delay.
    sides = [p.side for p in points]
    assert all(a == -b for a, b in zip(sides, sides[1:], strict=False))
    delay_s = run.agent_params.delay_samples * run.agent_params.sample_period_s
    detected_t_s = run.log.t[: run.log.n_steps][run.log.crossed[: run.log.n_steps, 0]]
    assert np.allclose([p.t_s for p in points], detected_t_s - delay_s)


def test_without_a_camera_pose_a_crossing_has_no_position():
    _, points = crossing_points(["camera.dropout_prob=1.0"], duration_s=10.0)
    assert points
    assert all(math.isnan(p.x_m) and math.isnan(p.y_m) and math.isnan(p.sigma_m) for p in points)


def test_only_a_tracking_car_past_probation_gives_the_estimate_a_point():
    run, points = crossing_points(duration_s=10.0)
    t_s = float(run.log.t[run.log.n_steps - 1])
    assert math.isfinite(points[-1].x_m)
    state = run.agent.states[0]
    assert math.isfinite(run.agent.crossing_point(0, t_s).x_m)  # tracking, as it is
    state["probation_until_s"] = t_s + 1.0
    on_probation = run.agent.crossing_point(0, t_s)
    assert math.isnan(on_probation.x_m) and math.isnan(on_probation.sigma_m)
    assert on_probation.side == points[-1].side  # still a crossing, with its time and side
    state["probation_until_s"] = math.nan
    state["mode"] = recovery.RECOVERING
    assert math.isnan(run.agent.crossing_point(0, t_s).y_m)
