"""Determinism (DESIGN §2.4): same scenario and seed, same bytes; and a car steps the same in a
batch of a thousand as alone (batch-friendly math, §2.2). The world refuses a step before reset."""

from __future__ import annotations

import numpy as np
import pytest

from deploy.inprocess import run_in_process
from scenario.agent_build import build_agent
from scenario.model import load_scenario
from sim_world.build import build_physics, build_sensor, build_surface
from sim_world.world import CarSetup, World
from vehicle_agent.agent import AgentCore

DURATION_S = 20.0


def _run(path, out_dir, seed):
    run_in_process(load_scenario(path, seed=seed, duration_s=DURATION_S, cars=3), out_dir)
    return (out_dir / "trajectory.csv").read_bytes(), (out_dir / "metrics.json").read_bytes()


def test_same_seed_same_bytes_other_seed_other_run(empty_scenario, tmp_path):
    first_csv, first_metrics = _run(empty_scenario, tmp_path / "a", seed=4)
    again_csv, again_metrics = _run(empty_scenario, tmp_path / "b", seed=4)
    other_csv, _ = _run(empty_scenario, tmp_path / "c", seed=5)

    assert len(first_csv.splitlines()) == 1 + 3 * round(DURATION_S * 50)
    assert first_csv == again_csv
    assert first_metrics == again_metrics
    assert first_csv != other_csv
    # the start poses are the same, the noise is not: the seeds differ in the samples
    first_rows = first_csv.splitlines()[1:4]
    other_rows = other_csv.splitlines()[1:4]
    assert [row.split(b",")[2:5] for row in first_rows] == [
        row.split(b",")[2:5] for row in other_rows
    ]
    assert [row.split(b",")[6] for row in first_rows] != [row.split(b",")[6] for row in other_rows]


# ---------------------------------------------------------------------------- batch of 1,000

N_CARS = 1000
N_STEPS = 200


def _setup(surface, car_ids: np.ndarray) -> CarSetup:
    """Cars spread evenly along the boundary, heading along it, each with its own constants;
    a car's values depend on its id only, not on the batch it is in."""
    i = car_ids - 1
    xy, heading = surface.curve.point_at(i * (surface.curve.length_m / N_CARS))
    return CarSetup(
        car_ids=car_ids,
        start_x_m=xy[:, 0],
        start_y_m=xy[:, 1],
        start_heading_rad=heading,
        speed_bias=0.04 * np.sin(1.7 * i),
        adc_gain=1.0 + 0.05 * np.cos(0.9 * i),
        adc_offset=10.0 * np.sin(0.3 * i),
    )


def _closed_loop(scenario, surface, car_ids: np.ndarray) -> dict[str, np.ndarray]:
    world = World(
        surface,
        _setup(surface, car_ids),
        build_sensor(scenario),
        build_physics(scenario),
        scenario.seed,
    )
    agent = AgentCore(build_agent(scenario), len(car_ids))
    names = ("z_raw", "x", "y", "heading", "turn_rate_cmd", "speed_cmd")
    rows = {name: [] for name in names}
    obs = world.reset()
    for _ in range(N_STEPS):
        out = agent.on_sample(obs.t_s, obs.z_raw)
        s = world.state
        for name, value in zip(
            names,
            (obs.z_raw, s.x_m, s.y_m, s.heading_rad, out.turn_rate_cmd, out.speed_cmd),
            strict=True,
        ):
            rows[name].append(np.array(value, dtype=float))
        obs = world.step(out.turn_rate_cmd, out.speed_cmd)
    return {name: np.array(values) for name, values in rows.items()}


@pytest.fixture(scope="module")
def default_scenario(empty_scenario):
    scenario = load_scenario(empty_scenario, seed=7)
    return scenario, build_surface(scenario)


@pytest.fixture(scope="module")
def big_batch(default_scenario):
    scenario, surface = default_scenario
    return _closed_loop(scenario, surface, np.arange(1, N_CARS + 1))


@pytest.mark.parametrize("car_id", [1, 500, N_CARS])
def test_a_car_steps_the_same_alone_and_in_a_batch_of_1000(default_scenario, big_batch, car_id):
    scenario, surface = default_scenario
    alone = _closed_loop(scenario, surface, np.array([car_id]))
    # the cars really moved and turned, on samples that carry noise
    driven_m = np.sum(np.hypot(np.diff(alone["x"][:, 0]), np.diff(alone["y"][:, 0])))
    assert driven_m > 1.0 and np.ptp(alone["turn_rate_cmd"]) > 0.5
    assert len(np.unique(alone["z_raw"])) > 50
    for name, values in alone.items():
        np.testing.assert_array_equal(big_batch[name][:, car_id - 1], values[:, 0], err_msg=name)


def test_world_step_before_reset_is_refused(default_scenario):
    scenario, surface = default_scenario
    world = World(
        surface,
        _setup(surface, np.array([1])),
        build_sensor(scenario),
        build_physics(scenario),
        scenario.seed,
    )
    with pytest.raises(RuntimeError, match="reset"):
        world.step(np.zeros(1), np.full(1, 0.3))
    world.reset()
    world.step(np.zeros(1), np.full(1, 0.3))


def test_a_world_reset_with_another_seed_draws_what_a_world_built_with_it_draws(default_scenario):
    scenario, surface = default_scenario
    ids = np.array([1, 2, 3])

    def world(seed):
        setup = _setup(surface, ids)
        return World(surface, setup, build_sensor(scenario), build_physics(scenario), seed)

    def samples(w, first):
        z = [first.z_raw]
        for _ in range(200):
            z.append(w.step(np.full(3, 0.4), np.full(3, 0.3)).z_raw)
        return np.array(z)

    reused = world(4)
    seed_4 = samples(reused, reused.reset())
    seed_9 = samples(reused, reused.reset(seed=9))
    fresh = world(9)
    np.testing.assert_array_equal(seed_9, samples(fresh, fresh.reset()))
    assert reused.seed == 9 and not np.array_equal(seed_4, seed_9)
    again = world(4)
    np.testing.assert_array_equal(seed_4, samples(again, again.reset()))
