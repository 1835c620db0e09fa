"""A drifting boundary (`world.boundary_motion`): the world reads the tape where it lies at each
sample, the truth metrics measure it there, the recording draws it there."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rrd_reading import load, sim_time_s, temporal

from deploy.inprocess import RECORDING_NAME, InProcessRun
from scenario.boundary import ellipse
from scenario.model import load_scenario
from sim_world.boundary_motion import STILL, BoundaryMotion
from sim_world.build import build_motion, build_surface
from sim_world.kinematics import CarPhysics
from sim_world.metrics import car_metrics
from sim_world.sensor import AdcLevels
from sim_world.surface import TapeSurface
from sim_world.world import CarSetup, SensorParams, World
from tidemark.scenario_error import ScenarioError

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
DRIFT = BoundaryMotion(velocity_mps=(0.03, -0.01), angular_rate_rad_s=0.05, pivot_m=(0.1, 0.2))


def test_to_boundary_undoes_to_world_and_still_is_the_identity():
    rng = np.random.default_rng(1)
    xy = rng.uniform(-1, 1, (50, 2))
    t_s = rng.uniform(0, 30, 50)
    back = DRIFT.to_boundary(DRIFT.to_world(xy, t_s), t_s)
    np.testing.assert_allclose(back, xy, atol=1e-12)
    assert STILL.still and np.array_equal(STILL.to_boundary(xy, t_s), xy)
    # The pivot turns and is carried: at 10 s it lies 0.3 m along x and 0.1 m down.
    np.testing.assert_allclose(DRIFT.to_world(np.array(DRIFT.pivot_m), 10.0), [0.4, 0.1])
    origin, rotation = DRIFT.transforms(np.array([0.0, 10.0]))
    np.testing.assert_allclose(rotation, [0.0, 0.5])
    p = np.array([0.7, -0.3])
    turned = np.array([[math.cos(0.5), -math.sin(0.5)], [math.sin(0.5), math.cos(0.5)]]) @ p
    np.testing.assert_allclose(turned + origin[1], DRIFT.to_world(p, 10.0), atol=1e-12)


def world(motion: BoundaryMotion, x_m: float, y_m: float) -> World:
    """One standing car at (x_m, y_m) over the default ellipse."""
    cars = CarSetup(
        car_ids=np.array([1]),
        start_x_m=np.array([x_m]),
        start_y_m=np.array([y_m]),
        start_heading_rad=np.array([0.0]),
        speed_bias=np.zeros(1),
        adc_gain=np.ones(1),
        adc_offset=np.zeros(1),
    )
    surface = TapeSurface(ellipse(0.8, 0.55))
    return World(surface, cars, SensorParams(levels=AdcLevels()), CarPhysics(), 7, motion)


def test_a_standing_car_reads_the_tape_where_it_has_drifted_to():
    """Each reading of a drifting world is the reading of a still one with the car put where
    it stands in the boundary's own frame at that sample's time (the same noise draws)."""
    x_m, y_m = 0.78, 0.0
    moving = world(DRIFT, x_m, y_m)
    moving.reset()
    for _ in range(100):
        obs = moving.step(0.0, 0.0)
        b = DRIFT.to_boundary(np.array([x_m, y_m]), obs.t_s)
        still = world(STILL, *b)
        still.reset()
        still.step_index = obs.step - 1
        assert still.step(0.0, 0.0).z_raw[0] == obs.z_raw[0]


def test_the_tape_runs_out_from_under_a_standing_car():
    """The car stands on the teal strip; the tape drifts 5 cm/s away along x, so after 2 s
    the car reads the asphalt (noise off)."""
    x_m, y_m = 0.79, 0.0
    motion = BoundaryMotion(velocity_mps=(-0.05, 0.0))
    w = world(motion, x_m, y_m)
    w.sensor = SensorParams(levels=AdcLevels(), noise_std=0.0, spike_prob=0.0)
    w.reset()
    readings = [w.step(0.0, 0.0).z_raw[0] for _ in range(100)]
    levels = AdcLevels()
    assert readings[0] == pytest.approx(levels.teal, abs=2)
    assert readings[-1] == pytest.approx(levels.grey, abs=2)


def test_metrics_measure_the_edge_where_it_lay_at_each_sample():
    surface = TapeSurface(ellipse(0.8, 0.55))
    t_s = np.arange(0, 20, 0.02)
    arc = 0.3 * t_s
    edge_xy, _ = surface.curve.point_at(arc)
    xy = DRIFT.to_world(edge_xy, t_s)  # exactly on the drifting edge
    args = (np.ones(len(t_s)), np.zeros(len(t_s), bool), surface, AdcLevels(), 0.0025, 525.0)
    moving = car_metrics(xy[:, 0], xy[:, 1], *args, 0.02, t_s=t_s, motion=DRIFT)
    still = car_metrics(xy[:, 0], xy[:, 1], *args, 0.02)
    assert moving["max_cross_track_m"] < 1e-3
    assert still["max_cross_track_m"] > 0.3


def test_the_scenario_key_builds_the_motion_and_names_a_bad_value(tmp_path):
    path = tmp_path / "drift.toml"
    path.write_text(
        "[world.boundary_motion]\nvelocity_mps = [0.01, 0.0]\nangular_rate_deg_s = 1.0\n"
    )
    scenario = load_scenario(path)
    curve = build_surface(scenario).curve
    motion = build_motion(scenario, curve)
    assert motion.velocity_mps == (0.01, 0.0)
    assert motion.angular_rate_rad_s == pytest.approx(math.radians(1.0))
    np.testing.assert_allclose(motion.pivot_m, curve.points_m.mean(axis=0))
    assert build_motion(load_scenario(DEFAULT), curve) is STILL
    path.write_text("[world.boundary_motion]\nvelocity_mps = [0.01]\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.key.startswith("world.boundary_motion.velocity_mps"), str(info.value)
    path.write_text("[world.boundary_motion]\nspeed = 0.01\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "world.boundary_motion" in str(info.value)


def test_a_drifting_runs_recording_carries_the_tape_along(tmp_path):
    """The recording moves `world/tape` and `world/boundary` with the tape, ten times a
    second of simulated time, by the motion's own placement."""
    sets = [
        "world.boundary_motion.velocity_mps=[0.02, 0.01]",
        "world.boundary_motion.angular_rate_deg_s=2.0",
    ]
    scenario = load_scenario(DEFAULT, sets, duration_s=3.0, cars=1)
    run = InProcessRun(scenario)
    path = tmp_path / RECORDING_NAME
    run.record_to(path)
    run.run()
    run.close_recording()
    tables = temporal(load(path))
    motion = run.world.motion
    for entity in ("/world/tape", "/world/boundary"):
        table = tables[entity]
        t_s = sim_time_s(table)
        assert len(t_s) == pytest.approx(30, abs=1)
        assert np.all(np.diff(t_s) == pytest.approx(0.1, abs=0.021))
        column = table.column("Transform3D:translation").combine_chunks().flatten()
        translation = np.asarray(column.flatten().to_numpy()).reshape(-1, 3)
        origin, _ = motion.transforms(t_s)
        np.testing.assert_allclose(translation[:, :2], origin, atol=1e-6)
    metrics = run.metrics()
    assert metrics["cars"]["1"]["max_cross_track_m"] < 0.05  # measured on the moving edge
