"""A command that takes longer to act (`car.command_delay_s`, a radio link's latency): the world
applies each command that many steps after the step it arrived for, and nothing sooner."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scenario.model import load_scenario
from sim_world.build import build_world
from tidemark.scenario_error import ScenarioError

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
DELAY_STEPS = 2


def _world(delay_s: float):
    world = build_world(load_scenario(DEFAULT, [f"car.command_delay_s={delay_s}"]))
    world.reset()
    return world


def test_a_delayed_world_drives_as_a_prompt_one_given_the_commands_later():
    delayed, prompt = _world(DELAY_STEPS / 50.0), _world(0.0)
    assert delayed.physics.command_delay_steps == DELAY_STEPS
    n = delayed.n_cars
    rng = np.random.default_rng(3)
    commands = [(rng.uniform(-2, 2, n), np.full(n, 0.3)) for _ in range(120)]
    nothing = (np.zeros(n), np.zeros(n), np.zeros(n, bool))  # no command reached the cars yet
    late = [nothing] * DELAY_STEPS + [(t, v, np.ones(n, bool)) for t, v in commands]
    for k, (turn, speed) in enumerate(commands):
        a = delayed.step(turn, speed)
        b = prompt.step(*late[k])
        np.testing.assert_array_equal(a.z_raw, b.z_raw)
        np.testing.assert_array_equal(delayed.state.x_m, prompt.state.x_m)
        np.testing.assert_array_equal(delayed.state.heading_rad, prompt.state.heading_rad)
    assert np.ptp(delayed.state.heading_rad) > 0.1  # the commands did steer the cars


def test_a_world_reset_forgets_the_commands_in_flight():
    world = _world(DELAY_STEPS / 50.0)
    n = world.n_cars
    world.step(np.full(n, 2.0), np.full(n, 0.3))
    world.reset()
    for _ in range(DELAY_STEPS):
        world.step(np.zeros(n), np.full(n, 0.3))
        assert np.all(world.state.speed_cmd == 0.0)  # the command before the reset never acts


def test_a_negative_command_delay_is_refused_naming_the_key():
    with pytest.raises(ScenarioError, match="car.command_delay_s"):
        load_scenario(DEFAULT, ["car.command_delay_s=-0.02"])
