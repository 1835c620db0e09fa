"""The third level: grey asphalt told from the black strip on the sensor's own noise model, and
a car that reads teal or white never takes itself for set down on the asphalt."""

from pathlib import Path

import numpy as np
import pytest

from scenario.agent_params import AgentParams
from scenario.model import load_scenario
from sim_world.build import build_sensor
from sim_world.sensor import sample_adc
from vehicle_agent import acquisition, asphalt_level
from vehicle_agent.agent import AgentCore

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
WITHIN_SAMPLES = 20
"""The test must decide within this many samples (0.4 s, 12 cm of path at 0.3 m/s)."""


def _readings(level: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """n raw readings over a surface of noise-free `level`, with the default scenario's noise."""
    sensor = build_sensor(load_scenario(DEFAULT))
    return sample_adc(
        np.full(n, level),
        rng,
        sensor.noise_std,
        sensor.spike_prob,
        sensor.spike_amplitude,
        1.0,
        0.0,
    )


def _decision(p: AgentParams, z: np.ndarray) -> int:
    walk = 0.0
    for value in z:
        walk = asphalt_level.walk_step(walk, value, p.level_black, p.level_grey, p.level_clip)
        level = asphalt_level.decide(walk, p.level_h)
        if level != asphalt_level.UNDECIDED:
            return level
    return asphalt_level.UNDECIDED


@pytest.mark.parametrize(
    ("level_name", "truth"), [("grey", asphalt_level.GREY), ("black", asphalt_level.STRIP)]
)
def test_asphalt_test_tells_grey_from_the_black_strip_within_20_samples(level_name, truth):
    p = AgentParams()
    level = {"grey": p.level_grey, "black": p.level_black}[level_name]
    rng = np.random.default_rng(14)
    decisions = [_decision(p, _readings(level, WITHIN_SAMPLES, rng)) for _ in range(400)]
    right = np.mean([d == truth for d in decisions])
    wrong = np.mean([d == -truth for d in decisions])
    assert right >= 0.90, f"{level_name}: right in {right:.0%} of 400 tries"
    assert wrong <= 0.05, f"{level_name}: wrong in {wrong:.0%} of 400 tries"


def _phases(z: np.ndarray) -> np.ndarray:
    """The acquisition phase after each of the samples z, fed to one car from its start."""
    agent = AgentCore(AgentParams(), 1)
    phases = []
    for k, value in enumerate(z):
        agent.on_sample(0.02 * k, np.array([value]))
        phases.append(int(agent.states["acq_phase"][0]))
    return np.array(phases)


def test_grey_asphalt_starts_the_search_within_1p5_s():
    rng = np.random.default_rng(3)
    phases = _phases(_readings(AgentParams().level_grey, 75, rng))
    assert acquisition.SEARCH in phases, "a car set down on grey asphalt never searched in 1.5 s"
    # Not before the car has read black for a second without a crossing.
    assert np.argmax(phases == acquisition.SEARCH) >= acquisition.IDLE_SAMPLES - 1


@pytest.mark.parametrize("surface", ["teal", "white", "black strip"])
def test_teal_white_or_the_black_strip_never_start_a_search(surface):
    p = AgentParams()
    rng = np.random.default_rng(5)
    if surface == "white":
        z = np.full(300, 1023.0)  # the ADC saturated
    else:
        z = _readings(p.level_teal if surface == "teal" else p.level_black, 300, rng)
    phases = _phases(z)
    assert acquisition.SEARCH not in phases
