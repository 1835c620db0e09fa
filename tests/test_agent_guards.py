"""The agent core refuses malformed calls and parameters, and notices a dead sensor."""

import numpy as np
import pytest

from scenario.agent_params import AgentParams
from vehicle_agent.agent import AgentCore


def test_camera_poses_must_match_the_cars():
    agent = AgentCore(AgentParams(), 3)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        agent.on_camera(0.0, [0.1], [0.2], [0.3])


def test_samples_must_match_the_cars():
    agent = AgentCore(AgentParams(), 2)
    with pytest.raises(ValueError, match="expected 2 samples"):
        agent.on_sample(0.0, [500.0])


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("controller", "bangbang", "controller"),
        ("decision", "thresh", "decision"),
        ("gain", 0.0, "gain"),
        ("gain", 1.5, "gain"),
        ("control_hz", -2.0, "control_hz"),
        ("speed_mps", float("nan"), "speed_mps"),
    ],
)
def test_bad_parameters_are_refused(field, value, message):
    with pytest.raises(ValueError, match=message):
        AgentParams(**{field: value})


def test_a_detection_delay_longer_than_the_path_history_is_refused():
    with pytest.raises(ValueError, match="detection delay"):
        AgentCore(AgentParams(detection_delay_samples=40.0), 1)


def test_a_car_whose_sensor_fails_is_declared_lost():
    p = AgentParams()
    agent = AgentCore(p, 1)
    agent.on_sample(0.0, [500.0])
    t = 0.0
    while t < p.lost_after + 1.0:
        t += p.sample_period_s
        out = agent.on_sample(t, [np.nan])
        assert not out.valid[0]
    assert agent.counters.lost_events[0] == 1
    assert agent.counters.samples_rejected[0] > 0


def test_one_sample_is_for_a_core_of_one_car():
    with pytest.raises(ValueError, match="one car"):
        AgentCore(AgentParams(), 2).on_one_sample(0.0, 500.0)


def test_one_sample_gives_what_on_sample_gives():
    """The agent process's one-car path returns the same numbers as the array path."""
    rng = np.random.default_rng(3)
    arrays, scalars = AgentCore(AgentParams(), 1), AgentCore(AgentParams(), 1)
    samples = np.clip(rng.normal(600.0, 250.0, 2000).round(), 0, 1023)
    crossings = 0
    for k, z in enumerate(samples):
        t_s = k / 50
        expected = arrays.on_sample(t_s, np.array([z]))
        got = scalars.on_one_sample(t_s, int(z))
        for name in got._fields:
            assert getattr(got, name) == getattr(expected, name)[0], (k, name)
        assert type(got.turn_rate_cmd) is float and type(got.side) is int
        crossings += got.crossed
    assert crossings > 0  # the samples made the decision flip
