"""`tidemark calibrate`: levels recovered from a simulated run of three cars with different
sensor calibrations, a proposal whose measured false-crossing rate is the one asked for, the
fit on its own, and bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from analysis import monte_carlo
from analysis.cusum_chain import Detector
from analysis.detector_table import FALSE_CROSSINGS
from analysis.level_fit import SURFACES, UNKNOWN, fit_levels, surface_labels
from analysis.monte_carlo import Noise
from sim_world.sensor import sample_adc

REPO = Path(__file__).resolve().parents[1]
NOMINAL = {"black": 250.0, "grey": 400.0, "teal": 800.0}
CALIBRATIONS = {1: (1.0, 0.0), 2: (1.1, 20.0), 3: (0.9, -15.0)}
"""Each car's adc_gain and adc_offset."""
SCENARIO = """\
# Three cars whose sensors read differently, set down inside the default ellipse: each reads
# the asphalt until it takes the edge, then both strips, for five minutes. The agent's
# defaults: car 1 is found off the strip once and searches again at 0.48 m/s.
name = "calibration"
seed = 11
duration_s = 300.0

[convoy]
enabled = false
""" + "".join(
    f"""
[[cars]]
id = {car}
adc_gain = {gain}
adc_offset = {offset}
start = {{x_m = {x}, y_m = {y}, heading_deg = {h}}}
"""
    for (car, (gain, offset)), (x, y, h) in zip(
        CALIBRATIONS.items(), [(0.0, 0.0, 30.0), (0.3, 0.2, 200.0), (-0.4, 0.1, 100.0)], strict=True
    )
)


def tidemark(*args: str, timeout_s: float = 240.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "deploy.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("calibrate")
    scenario = folder / "calibration.toml"
    scenario.write_text(SCENARIO)
    done = tidemark("run", str(scenario), "--in-process", "--out", str(folder / "run"))
    assert done.returncode == 0, done.stderr
    # the two calibrations side by side: each spends most of its half minute in the proposal
    sources = {"calibration": "trajectory.csv", "from_the_recording": "run.rrd"}
    running = {
        name: subprocess.Popen(
            [sys.executable, "-m", "deploy.cli", "calibrate", str(folder / "run" / source)]
            + ["--scenario", str(scenario), "--json", str(folder / f"{name}.json")],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name, source in sources.items()
    }
    outputs = {}
    try:
        for name, process in running.items():
            stdout, stderr = process.communicate(timeout=240.0)
            assert process.returncode == 0, stderr
            outputs[name] = stdout
    finally:
        for process in running.values():
            if process.poll() is None:
                process.kill()
                process.wait(timeout=10.0)
    result = json.loads((folder / "calibration.json").read_text())
    result["stdout"] = outputs["calibration"]
    result["from_the_recording"] = json.loads((folder / "from_the_recording.json").read_text())
    return result


def truth(car: int, surface: str) -> float:
    gain, offset = CALIBRATIONS[car]
    return gain * NOMINAL[surface] + offset


@pytest.mark.process
@pytest.mark.slow
def test_each_cars_levels_are_recovered_within_2_percent(calibrated):
    """Every level within 4 of its standard errors, and within 2 % wherever its samples can
    tell 2 % (two standard errors under it): car 3's black, 210 counts from ~4,300 samples of
    σ = 150, has a standard error of 1.2 % and meets 2 % by the luck of the path, one run in
    two or three (docs/calibration.md)."""
    for car in CALIBRATIONS:
        c = calibrated["cars"][str(car)]
        for surface in SURFACES:
            error = c["levels"][surface] - truth(car, surface)
            if 2.0 * c["std_error"][surface] <= 0.02 * truth(car, surface):
                assert abs(error) <= 0.02 * truth(car, surface), (car, surface, error)
            assert abs(error) <= 4.0 * c["std_error"][surface], (car, surface, error)
        assert c["adc_gain"] == pytest.approx(CALIBRATIONS[car][0], rel=0.03)
        # the offset carries the levels' 2 % at the top of the range (teal)
        assert abs(c["adc_offset"] - CALIBRATIONS[car][1]) <= 0.02 * truth(car, "teal"), c
        assert c["noise_std"] == pytest.approx(150.0, rel=0.05)
        assert abs(c["spike_prob"] - 0.03) <= 3.0 * c["spike_prob_std_error"], (car, c)
        assert 0.002 < c["spike_prob_std_error"] < 0.02  # a few samples in a thousand, not 0


@pytest.mark.process
@pytest.mark.slow
def test_the_recordings_samples_placed_by_the_camera_give_the_levels_within_their_noise(
    calibrated,
):
    """From run.rrd, as a radio run of real cars leaves it: the agents' raw samples placed by the
    camera's poses, 13 mm from any border. Fewer samples than from the true positions, so the
    bound is the fit's own standard error (4 of them), and 5 % where two of them lie under it."""
    result = calibrated["from_the_recording"]
    assert result["margin_m"] == pytest.approx(0.0025 + 0.0015 + 3 * 0.003)
    for car in CALIBRATIONS:
        c = result["cars"][str(car)]
        for surface in SURFACES:
            error = c["levels"][surface] - truth(car, surface)
            assert abs(error) <= 4.0 * c["std_error"][surface], (car, surface, error)
            if 2.0 * c["std_error"][surface] <= 0.05 * truth(car, surface):
                assert abs(error) <= 0.05 * truth(car, surface), (car, surface, error)


@pytest.mark.process
@pytest.mark.slow
def test_the_proposal_makes_the_false_crossings_it_was_asked_for(calibrated):
    """Measured through the agent's own filter code on the worst car's true sensor: within a
    factor of two of one false crossing a minute (3,000 samples)."""
    a = calibrated["agent"]
    detector = Detector(a["threshold_b"], a["drift_up"], a["drift_low"], a["flip_threshold"], 0.7)
    car, label = calibrated["set_by"]["car"], calibrated["set_by"]["case"]
    case = next(c for c in FALSE_CROSSINGS if c.label == label)
    max_samples = int(8 * calibrated["target_arl_samples"])
    measured = monte_carlo.false_crossing_arl(
        detector, case.which, truth(car, case.surface), Noise(), 800, max_samples, seed=9
    )
    assert 0.5 <= measured.mean / calibrated["target_arl_samples"] <= 2.0
    fragment = calibrated["stdout"][calibrated["stdout"].index("# tidemark calibrate") :]
    printed = tomllib.loads(fragment)  # a scenario fragment, as the user pastes it
    assert printed["agent"] == pytest.approx(a, abs=0.06)  # printed to 3-4 digits
    assert [c["id"] for c in printed["cars"]] == [1, 2, 3]
    for c in printed["cars"]:
        assert c["adc_gain"] == pytest.approx(calibrated["cars"][str(c["id"])]["adc_gain"], 1e-4)


def test_the_fit_is_unbiased_on_labelled_samples():
    rng = np.random.default_rng(4)
    levels = np.repeat([260.0, 420.0, 830.0], 3000)
    labels = np.repeat([0, 1, 2], 3000)
    z = sample_adc(levels, rng, 150.0, 0.03, 300.0, 1.0, 0.0)
    fit = fit_levels(z, labels)
    for surface, level in zip(SURFACES, (260.0, 420.0, 830.0), strict=True):
        assert abs(fit.levels[surface] - level) <= 4.0 * fit.std_error(surface)
    assert fit.noise_std == pytest.approx(150.0, rel=0.05)


@pytest.mark.slow
def test_the_spike_rates_standard_error_is_its_spread_over_draws():
    """Over 20 draws of the sensor model on labelled samples, the spread of the fitted spike
    rate against the standard error each fit gives: √(χ²₁₉/19) lies in [0.35, 1.9] but with
    probability below 1e-6; the observed information the error comes from is the fit's own."""
    draws = 20
    rates, errors = [], []
    for seed in range(draws):
        rng = np.random.default_rng(300 + seed)
        levels = np.repeat([250.0, 400.0, 800.0], 2000)
        labels = np.repeat([0, 1, 2], 2000)
        fit = fit_levels(sample_adc(levels, rng, 150.0, 0.03, 300.0, 1.0, 0.0), labels)
        rates.append(fit.spike_prob)
        errors.append(fit.spike_prob_std_error)
    ratio = np.std(rates, ddof=1) / np.mean(errors)
    assert 0.35 <= ratio <= 1.9, (ratio, rates, errors)
    assert abs(np.mean(rates) - 0.03) <= 5.0 * np.mean(errors) / math.sqrt(draws)


def test_a_surface_with_too_few_samples_is_not_seen():
    z = sample_adc(np.full(600, 250.0), np.random.default_rng(1), 150.0, 0.03, 300.0, 1.0, 0.0)
    labels = np.zeros(600, dtype=np.int64)
    labels[:50] = 2
    fit = fit_levels(z, labels)
    assert fit.seen("black") and not fit.seen("teal") and np.isnan(fit.levels["teal"])


def test_samples_near_a_border_are_left_out():
    s = np.array([-0.2, -0.06, -0.03, -0.001, 0.001, 0.03, 0.06, 0.2])
    labels = surface_labels(s, 0.05, 0.05, 0.004)
    names = [SURFACES[k] if k != UNKNOWN else None for k in labels]
    assert names == ["grey", "grey", "black", None, None, "teal", "grey", "grey"]


@pytest.mark.process
@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("car,z_raw\n1,300\n", "missing x, y"),
        ("car,z_raw,x,y\n1,300,0.1,0.2\n1,oops,0.1,0.2\n", "line 3: expected numbers"),
        ("car,z_raw,x,y\n", "no samples"),
    ],
    ids=["missing columns", "not a number", "empty"],
)
def test_bad_samples_are_one_line_and_exit_2(tmp_path, text, message):
    samples = tmp_path / "samples.csv"
    samples.write_text(text)
    done = tidemark("calibrate", str(samples), timeout_s=60.0)
    assert done.returncode == 2
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1


@pytest.mark.process
def test_a_file_that_is_no_recording_is_one_line_and_exit_2(tmp_path):
    samples = tmp_path / "run.rrd"
    samples.write_bytes(b"not a recording")
    done = tidemark("calibrate", str(samples), timeout_s=60.0)
    assert done.returncode == 2
    assert "run.rrd" in done.stderr and len(done.stderr.strip().splitlines()) == 1
