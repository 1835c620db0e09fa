"""A car drives slower until the fleet holds a closed map of the boundary
(`estimate.unmapped_speed_factor`, `MapUse.before_sample`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from deploy.inprocess import InProcessRun
from scenario.agent_params import AgentParams
from scenario.model import load_scenario
from vehicle_agent import recovery
from vehicle_agent.agent import AgentCore

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
TEAL_COUNTS = 800.0


def core(factor: float) -> AgentCore:
    agent = AgentCore(AgentParams(), 2)
    agent.map_use.unmapped_speed_factor = factor
    return agent


def commanded_speeds(agent: AgentCore, samples: int = 3) -> np.ndarray:
    for k in range(samples):
        out = agent.on_sample(0.02 * (k + 1), [TEAL_COUNTS, TEAL_COUNTS])
    return out.speed_cmd


def test_a_car_the_camera_sees_drives_slower_until_the_map_closes():
    agent = core(0.5)
    nominal = agent.params.speed_mps
    assert commanded_speeds(agent).tolist() == [nominal, nominal]  # no camera pose yet
    agent.on_camera(0.0, [0.5, math.nan], [0.0, math.nan], [0.0, math.nan])
    assert commanded_speeds(agent).tolist() == [0.5 * nominal, nominal]  # car 2 not seen
    a = np.linspace(0.0, 2.0 * math.pi, 400, endpoint=False)
    agent.on_estimate(0.5 * np.cos(a), 0.5 * np.sin(a), True)
    assert commanded_speeds(agent).tolist() == [nominal, nominal]


def test_a_prior_is_a_map_from_the_start_and_factor_one_is_off():
    with_prior = core(0.5)
    a = np.linspace(0.0, 2.0 * math.pi, 400, endpoint=False)
    with_prior.on_prior(0.5 * np.cos(a), 0.5 * np.sin(a))
    off = core(1.0)
    for agent in (with_prior, off):
        agent.on_camera(0.0, [0.5, 0.6], [0.0, 0.0], [0.0, 0.0])
        nominal = agent.params.speed_mps
        assert commanded_speeds(agent).tolist() == [nominal, nominal]


def _speeds_and_map_time(overrides: list[str]) -> tuple[np.ndarray, np.ndarray, float]:
    scenario = load_scenario(DEFAULT, overrides, cars=1, duration_s=40.0, seed=2)
    run = InProcessRun(scenario)
    mapped_t_s = math.inf
    times, speeds = [], []
    while not run.done:
        run.step()
        t_s = run.obs.t_s
        if math.isinf(mapped_t_s) and run.agent.map_use.fleet_boundary is not None:
            mapped_t_s = t_s
        times.append(t_s)
        speeds.append(float(run.agent.states["speed_mps"][0]))
    return np.array(times), np.array(speeds), mapped_t_s


def test_in_a_run_the_car_speeds_up_when_its_own_crossings_close_the_estimate():
    times, speeds, mapped_t_s = _speeds_and_map_time([])
    nominal = 0.30
    assert 5.0 < mapped_t_s < 35.0
    before = speeds[(times > 1.0) & (times < mapped_t_s - 0.1)]
    after = speeds[times > mapped_t_s + 0.1]
    assert before.size > 200 and after.size > 200
    assert before == pytest.approx(0.67 * nominal) and after == pytest.approx(nominal)


def test_without_the_camera_or_the_estimate_the_car_keeps_its_speed():
    for overrides in (["camera.dropout_prob=1.0"], ["estimate.enabled=false"]):
        times, speeds, mapped_t_s = _speeds_and_map_time(overrides)
        assert math.isinf(mapped_t_s)
        assert speeds[times > 1.0] == pytest.approx(0.30), overrides


def test_a_car_that_searched_for_the_edge_keeps_the_nominal_speed():
    start = "cars[0].start={x_m = 0.0, y_m = 0.0, heading_deg = 0.0}"  # inside the ellipse
    times, speeds, mapped_t_s = _speeds_and_map_time([start])
    assert np.isfinite(mapped_t_s)  # it took the edge and mapped it
    assert not np.any(np.isclose(speeds, 0.67 * 0.30)), "slowed after its search"
    assert speeds.max() == pytest.approx(0.48)  # it searched, at the search's speed


def test_a_slowed_car_that_is_lost_when_the_map_closes_speeds_up_too():
    agent = core(0.5)
    agent.on_camera(0.0, [0.5, 0.6], [0.0, 0.0], [0.0, 0.0])
    commanded_speeds(agent, 6)
    agent.states["mode"][0] = recovery.RECOVERING  # lost, at the slow speed
    a = np.linspace(0.0, 2.0 * math.pi, 400, endpoint=False)
    agent.on_estimate(0.5 * np.cos(a), 0.5 * np.sin(a), True)
    agent.on_sample(0.2, [TEAL_COUNTS, TEAL_COUNTS])
    assert agent.states["speed_mps"].tolist() == [agent.params.speed_mps] * 2
