"""The detector's analysis (analysis/, `tidemark analyze`): the reading's exact distribution
against the sensor model's own draws, the Markov chain against cases it must get exactly and
against the agent's own filter code, Siegmund's formula, the geometry, and the command."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from analysis import cusum_chain, monte_carlo
from analysis.cusum_chain import BLACK_SUM, TEAL_SUM, Detector
from analysis.detector_table import neighbourhood
from analysis.geometry import overshoot_m, zigzag_rms_m
from analysis.monte_carlo import Noise
from analysis.reading_pmf import pmf_mean_std, reading_pmf
from analysis.siegmund import BARRIER_CORRECTION, cusum_arl, filtered_std
from scenario.agent_params import AgentParams
from sim_world.sensor import sample_adc

NOISE = Noise()


def pmf(level: float, noise: Noise = NOISE) -> np.ndarray:
    return reading_pmf(level, noise.noise_std, noise.spike_prob, noise.spike_amplitude)


@pytest.mark.parametrize("level", [250.0, 800.0])
def test_the_readings_distribution_is_the_sensor_models(level):
    """Against 400,000 draws of `sim_world.sensor.sample_adc` (teal's top is clipped)."""
    p = pmf(level)
    assert p.sum() == pytest.approx(1.0, abs=1e-12)
    z = sample_adc(np.full(400_000, level), np.random.default_rng(5), 150.0, 0.03, 300.0, 1, 0)
    counts = np.bincount(z.astype(int), minlength=1024) / len(z)
    bins = np.arange(0, 1025, 32)
    drawn = np.add.reduceat(counts, bins[:-1])
    exact = np.add.reduceat(p, bins[:-1])
    assert np.max(np.abs(drawn - exact)) < 0.004
    assert pmf_mean_std(p)[0] == pytest.approx(z.mean(), abs=1.0)


@pytest.mark.parametrize("gain", [None, 0.7])
def test_a_noise_free_sum_passes_h_when_arithmetic_says(gain):
    """x − k_ref = 55 counts a sample passes h = 100 at the second sample, filtered or not."""
    noise_free = pmf(640.0, Noise(0.0, 0.0, 0.0))
    arl = cusum_chain.false_crossing_arl(Detector(gain=gain), TEAL_SUM, 640.0, noise_free)
    assert arl == pytest.approx(2.0, abs=1e-9)


@pytest.mark.parametrize("prefilter", [False, True])
def test_a_noise_free_delay_is_the_agents_own(prefilter):
    """The chain's delay without noise is `AgentParams.delay_samples` (the agent dates its
    crossing points back by it)."""
    params = AgentParams(prefilter=prefilter)
    quiet = Noise(0.0, 0.0, 0.0)
    detector = Detector(gain=0.7 if prefilter else None)
    delay = cusum_chain.detection_delay(detector, TEAL_SUM, 250.0, pmf(250, quiet), pmf(800, quiet))
    assert delay == pytest.approx(params.delay_samples, abs=1e-9)


@pytest.mark.parametrize(
    ("gain", "which", "level", "threshold_b", "noise"),
    [
        (None, TEAL_SUM, 400.0, 525.0, NOISE),
        (0.7, TEAL_SUM, 400.0, 525.0, NOISE),
        (None, BLACK_SUM, 800.0, 525.0, NOISE),
        (0.7, TEAL_SUM, 400.0, 575.0, NOISE),
        (0.7, TEAL_SUM, 250.0, 525.0, Noise(noise_std=200.0)),
    ],
    ids=["raw, grey", "pre-filter, grey", "raw, teal", "B = 575, grey", "σ = 200, black"],
)
def test_the_chain_agrees_with_the_agents_own_filter_code(gain, which, level, threshold_b, noise):
    detector = Detector(threshold_b=threshold_b, gain=gain)
    theory = cusum_chain.false_crossing_arl(detector, which, level, pmf(level, noise))
    measured = monte_carlo.false_crossing_arl(detector, which, level, noise, 3000, 4000, seed=3)
    assert measured.censored == 0
    assert abs(measured.mean - theory) < 4.0 * measured.std_error
    assert measured.mean / theory == pytest.approx(1.0, abs=0.1)


@pytest.mark.parametrize("gain", [None, 0.7])
def test_the_chains_delay_agrees_with_the_agents_own_filter_code(gain):
    detector = Detector(gain=gain)
    theory = cusum_chain.detection_delay(detector, TEAL_SUM, 250.0, pmf(250), pmf(800))
    measured = monte_carlo.detection_delay(detector, TEAL_SUM, 250.0, 800.0, NOISE, 3000, 4)
    assert abs(measured.mean - theory) < max(4.0 * measured.std_error, 0.05)


def test_the_neighbourhood_steps_each_setting_and_the_noise_one_at_a_time():
    base = Detector()
    settings = neighbourhood(base, NOISE)
    labels = [label for label, _, _ in settings]
    for name in ("h = ", "c_u = ", "c_l = ", "B = ", "G = ", "σ = ", "spike rate "):
        assert sum(label.startswith(name) for label in labels) == 2, (name, labels)
    for label, detector, noise in settings:
        moved = [k for k, v in vars(detector).items() if v != vars(base)[k]]
        moved += [k for k, v in vars(noise).items() if v != vars(NOISE)[k]]
        assert len(moved) == (0 if label == "default" else 1), (label, moved)
    assert {n.noise_std for _, _, n in settings} == {100.0, 150.0, 200.0}
    assert {d.threshold_b for _, d, _ in settings} == {475.0, 525.0, 575.0}


def test_false_crossings_grow_rarer_with_h_and_the_delay_longer():
    arls, delays = [], []
    for h in (50.0, 100.0, 150.0):
        d = Detector(flip_threshold=h)
        arls.append(cusum_chain.false_crossing_arl(d, TEAL_SUM, 400.0, pmf(400)))
        delays.append(cusum_chain.detection_delay(d, TEAL_SUM, 250.0, pmf(250), pmf(800)))
    assert arls == sorted(arls) and delays == sorted(delays)


def test_siegmund_at_zero_drift_and_far_below_the_barrier():
    assert cusum_arl(0.0, 1.0, 2.0) == pytest.approx((2.0 + BARRIER_CORRECTION) ** 2)
    assert cusum_arl(-1.0, 1.0, 2.0) < cusum_arl(-2.0, 1.0, 2.0)
    assert math.isinf(cusum_arl(-100.0, 1.0, 10.0))
    assert filtered_std(150.0, 1.0) == pytest.approx(150.0)
    with pytest.raises(ValueError, match="std"):
        cusum_arl(-1.0, 0.0, 1.0)


def test_the_overshoot_past_the_edge():
    assert overshoot_m(0.3, 1.5, 0.02, 0.0, 10.0) == 0.0
    past = overshoot_m(0.3, 1.5, 0.02, math.radians(30.0), 10.0)
    assert past == pytest.approx(0.3 * 0.03 * 0.5 + 0.03 * (1 - math.cos(math.radians(30))))
    assert zigzag_rms_m(math.sqrt(3.0)) == pytest.approx(1.0)


def test_an_unknown_sum_is_refused():
    with pytest.raises(ValueError, match="expected 'teal' or 'black'"):
        Detector().sum_of("grey")


REPO = Path(__file__).resolve().parents[1]


def analyze(*args: str, timeout_s: float = 240.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "deploy.cli", "analyze", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


@pytest.mark.process
@pytest.mark.slow
def test_the_command_writes_its_page_from_what_it_computed(tmp_path):
    done = analyze("--quick", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    text = (tmp_path / "analysis.md").read_text()
    for name in ("arl_grey_vs_h.png", "delay_vs_h.png", "tradeoff.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({name})" in text
    grey = cusum_chain.false_crossing_arl(Detector(), TEAL_SUM, 400.0, pmf(400))
    row = next(line for line in text.splitlines() if "| default | false teal on the grey" in line)
    assert row.split("|")[3].strip() == f"{grey:,.0f}"
    assert "none is beyond issue 20's bounds" in text


@pytest.mark.process
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--set", "agent.decision=threshold"), 'agent.decision: expected "cusum"'),
        (("--mc-budget", "-1"), "--mc-budget: expected a value > 0"),
        (("--set", "agent.flip_threshold=x"), "agent.flip_threshold"),
    ],
    ids=["not a CUSUM", "bad budget", "bad scenario key"],
)
def test_a_bad_option_or_scenario_is_one_line_and_exit_2(tmp_path, args, message):
    done = analyze(*args, "--out", str(tmp_path), timeout_s=60.0)
    assert done.returncode == 2
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "analysis.md").exists()
