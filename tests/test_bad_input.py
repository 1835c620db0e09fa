"""Bad input never crashes and never goes unnoticed (DESIGN §2.6).

A bad scenario stops the real `tidemark run` process with exit code 2 and one line naming the
file and the key (tests/test_scenario.py covers every message in process). A bad IR sample is
rejected and counted by the agent core, and leaves every other sample's outcome as it would have
been without it.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scenario.agent_build import build_agent
from scenario.model import load_scenario
from vehicle_agent.agent import AgentCore

REPO = Path(__file__).resolve().parents[1]

# ------------------------------------------------------------------------ scenario errors

BAD_SCENARIOS = [
    # (file text, extra arguments, the dotted key the one-line message must name)
    ("[sensor]\nrate = 50\n", [], "sensor.rate"),
    ('[agent]\nspeed = "fast"\n', [], "agent.speed"),
    ("[camera]\nrate_hz = -30\n", [], "camera.rate_hz"),
    (
        "[world]\nboundary = { kind = 'polygon', vertices_m = [] }\n",
        [],
        "world.boundary.vertices_m",
    ),
    ("", ["--set", "agent.control_hz=-2"], "agent.control_hz"),
    ("", ["--set", "agent.prefilter=maybe"], "agent.prefilter"),
]


@pytest.mark.parametrize(
    ("text", "extra", "key"),
    BAD_SCENARIOS,
    ids=["unknown-key", "wrong-type", "negative-rate", "empty-polygon", "set-rate", "set-type"],
)
@pytest.mark.process
def test_bad_scenario_stops_the_process(tmp_path, text, extra, key):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "deploy.cli", "run", str(path), "--in-process", "--out", str(out)]
        + extra,
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"tidemark: {path}: {key}: "), done.stderr
    assert "Traceback" not in done.stderr
    assert not out.exists(), "a rejected scenario must not leave outputs behind"


# ---------------------------------------------------------------------------- bad samples

BAD_SAMPLES = [math.nan, math.inf, -math.inf, -5.0, 1024.5, 5000.0]
DT_S = 0.02


@pytest.fixture(scope="module")
def params(empty_scenario):
    return build_agent(load_scenario(empty_scenario))


def noisy_signal(seed: int, n_samples: int) -> np.ndarray:
    """ADC samples of a car dithering across the edge (black 250, teal 800, σ 150) with a long
    stretch on black in the middle, long enough to be declared lost and to search for a while."""
    rng = np.random.default_rng(seed)
    on_teal = np.zeros(n_samples, dtype=bool)
    k, teal = 0, False
    while k < n_samples:
        stay = int(rng.integers(8, 30))  # 0.16–0.6 s on one side
        on_teal[k : k + stay] = teal
        k, teal = k + stay, not teal
    level = np.where(on_teal, 800.0, 250.0)
    lost = slice(n_samples // 3, n_samples // 3 + 400)  # 8 s
    level[lost] = 250.0
    z = level + rng.normal(0.0, 150.0, n_samples)
    return np.clip(np.rint(z), 0.0, 1023.0)


def _outputs(out, car: int) -> dict[str, float]:
    return {
        name: float(getattr(out, name)[car])
        for name in ("z_filt", "upper", "lower", "side", "turn_rate_cmd", "speed_cmd", "crossed")
    }


@pytest.mark.parametrize("bad", BAD_SAMPLES, ids=str)
def test_a_bad_sample_is_rejected_and_counted(params, bad):
    core = AgentCore(params, 1)
    for k, z in enumerate(noisy_signal(1, 50)):
        core.on_sample(k * DT_S, [z])
    out = core.on_sample(50 * DT_S, [bad])
    assert not out.valid[0]
    assert core.counters.samples_rejected[0] == 1
    for k, value in enumerate((0.0, 1023.0, 512.5), start=51):  # the range's ends are valid
        out = core.on_sample(k * DT_S, [value])
        assert out.valid[0]
        assert core.counters.samples_rejected[0] == 1


def test_bad_samples_change_nothing_for_the_valid_ones(params):
    signal = noisy_signal(2, 1500)
    clean, dirty = AgentCore(params, 1), AgentCore(params, 1)
    expected, got, rejected = [], [], []
    n_bad = 0
    for k, z in enumerate(signal):
        t_s = k * DT_S
        expected.append(_outputs(clean.on_sample(t_s, [z]), 0))
        got.append(_outputs(dirty.on_sample(t_s, [z]), 0))
        if k % 5 == 2:  # a bad sample, with its own time, after every fifth valid one
            bad = BAD_SAMPLES[n_bad % len(BAD_SAMPLES)]
            out = dirty.on_sample(t_s + 0.5 * DT_S, [bad])
            n_bad += 1
            rejected.append((bool(out.valid[0]), int(dirty.counters.samples_rejected[0])))
    assert rejected == [(False, i + 1) for i in range(n_bad)]  # each one counted, once
    assert int(clean.counters.samples_rejected[0]) == 0
    # the signal exercised the agent: many crossings, and a lost car searching
    assert sum(row["crossed"] for row in expected) > 50
    assert int(clean.counters.lost_events[0]) >= 1
    for name in expected[0]:
        np.testing.assert_array_equal(
            [row[name] for row in got], [row[name] for row in expected], err_msg=name
        )


def test_a_bad_sample_for_one_car_leaves_the_other_alone(params):
    signals = np.stack([noisy_signal(3, 1000), noisy_signal(4, 1000)], axis=1)
    clean, dirty = AgentCore(params, 2), AgentCore(params, 2)
    n_bad = 0
    for k, z in enumerate(signals):
        t_s = k * DT_S
        expected = _outputs(clean.on_sample(t_s, z), 1)
        if k % 7 == 3:  # car 0's sample is bad, car 1's is the same
            z = np.array([BAD_SAMPLES[n_bad % len(BAD_SAMPLES)], z[1]])
            n_bad += 1
        out = dirty.on_sample(t_s, z)
        assert out.valid[1], k
        assert out.valid[0] == (k % 7 != 3), k
        assert _outputs(out, 1) == expected, k
    np.testing.assert_array_equal(dirty.counters.samples_rejected, [n_bad, 0])
    np.testing.assert_array_equal(clean.counters.samples_rejected, [0, 0])
