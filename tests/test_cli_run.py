"""`tidemark run --in-process` end to end, as a user runs it: the console script in a subprocess,
and the three files of DESIGN §5 with their contract."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from scenario.model import load_scenario

pytestmark = pytest.mark.process

REPO = Path(__file__).resolve().parents[1]
HEADER = "t,car,x,y,heading,speed,z_raw,z_filt,u_cusum,l_cusum,side,steer"
CAR_METRICS = {
    "rms_cross_track_m",
    "max_cross_track_m",
    "on_tape_fraction",
    "progress_efficiency",
    "laps",
    "crossings_detected",
    "false_crossings",
    "true_crossings",
    "lost_events",
    "recoveries",
    "samples_rejected",
}
SCENARIO = """\
name = "cli-e2e"
seed = 3
duration_s = 30.0

[sensor]
rate_hz = 40

[[cars]]
id = 1

[[cars]]
id = 2
speed_bias = 0.05

[[cars]]
id = 3
"""
ARGS = ["--seed", "11", "--duration", "10", "--set", "agent.gain=0.6"]
OVERRIDES = ["agent.gain=0.6"]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished `tidemark run`: the process, its output folder and the scenario file."""
    tmp = tmp_path_factory.mktemp("cli")
    path = tmp / "three.toml"
    path.write_text(SCENARIO, encoding="utf-8")
    out = tmp / "out"
    tidemark = Path(sys.executable).parent / "tidemark"  # the installed console script
    proc = subprocess.Popen(
        [str(tidemark), "run", str(path), "--in-process", "--out", str(out), *ARGS],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp,
    )
    stdout, stderr = proc.communicate(timeout=120)
    return proc, stdout, stderr, out, path


def test_the_run_succeeds_and_writes_its_files(finished):
    proc, stdout, stderr, out, _ = finished
    assert proc.returncode == 0, stderr
    for name in ("metrics.json", "trajectory.csv", "manifest.json"):
        assert (out / name).is_file(), name
    assert str(out) in stdout
    for car in (1, 2, 3):
        assert f"car {car}: laps" in stdout


def test_trajectory_has_one_row_per_car_per_step(finished):
    out = finished[3]
    text = (out / "trajectory.csv").read_text()
    lines = text.splitlines()
    assert lines[0] == HEADER
    steps = 10 * 40  # --duration 10 at the file's 40 Hz
    assert len(lines) == 1 + 3 * steps
    rows = list(csv.DictReader(lines))
    assert [int(row["car"]) for row in rows] == [1, 2, 3] * steps
    times = [float(row["t"]) for row in rows[::3]]
    assert times == pytest.approx([k / 40 for k in range(steps)], abs=1e-4)
    for row in rows:
        assert 0 <= int(row["z_raw"]) <= 1023
        assert int(row["side"]) in (-1, 0, 1)


def test_metrics_have_every_key_for_every_car(finished):
    metrics = json.loads((finished[3] / "metrics.json").read_text())
    assert set(metrics["cars"]) == {"1", "2", "3"}
    for car, values in metrics["cars"].items():
        assert CAR_METRICS <= set(values), (car, CAR_METRICS - set(values))
    assert "fleet" in metrics


def test_manifest_holds_the_resolved_scenario_and_the_process(finished):
    proc, _, _, out, path = finished
    manifest = json.loads((out / "manifest.json").read_text())
    scenario = manifest["scenario"]
    assert scenario["name"] == "cli-e2e"
    assert scenario["seed"] == 11 and manifest["seed"] == 11  # --seed over the file's 3
    assert scenario["duration_s"] == 10.0  # --duration over the file's 30
    assert scenario["agent"]["gain"] == 0.6  # --set
    assert scenario["sensor"]["rate_hz"] == 40  # from the file
    assert scenario["agent"]["speed"] == 0.3  # a default
    assert [car["id"] for car in scenario["cars"]] == [1, 2, 3]
    assert scenario["cars"][1]["speed_bias"] == 0.05
    # every parameter, after defaults and overrides: the same scenario as loading it here
    expected = load_scenario(path, OVERRIDES, seed=11, duration_s=10.0)
    assert type(expected).model_validate(scenario) == expected

    processes = manifest["processes"]
    assert [p["exit_code"] for p in processes] == [0] * len(processes)
    assert proc.pid in [p["pid"] for p in processes]
