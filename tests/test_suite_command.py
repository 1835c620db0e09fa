"""`tidemark suite`: a tiny suite through the real command, its outputs read back; bad option
values; the tune/report split; the time to take the edge."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from deploy.cli import main
from deploy.suite_figures import HIST_BIN_M, HIST_TOP_M, HOLD_S, OFF_EDGE_M, time_to_take_s
from deploy.suite_plan import MAX_SEEDS, Case, RunSpec, parse_families, plan, seeds_of

pytestmark = pytest.mark.process  # the suite runs as the command line, in a subprocess

REPO = Path(__file__).resolve().parents[1]
TINY = [
    "--families",
    "ellipse,polygon:0.35",
    "--speeds",
    "0.3",
    "--seeds",
    "1",
    "--duration",
    "12",
    "--off-tape-duration",
    "8",
    "--jobs",
    "2",
    "--no-progress",
]


@pytest.fixture(scope="module")
def tiny_suite(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("suite")
    done = subprocess.run(
        [sys.executable, "-m", "deploy.cli", "suite", *TINY, "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    (out / "stdout.txt").write_text(done.stdout)
    return out


def test_tiny_suite_writes_every_runs_figures(tiny_suite):
    results = json.loads((tiny_suite / "results.json").read_text())
    assert (tiny_suite / "lost_rate.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    records = results["records"]
    # 2 families x 1 speed x (pre-filter: edge, off-tape, off-tape blind; raw: edge) x 1 seed
    assert len(records) == 2 * 4
    assert {r["shape_seed"] for r in records} == {r["noise_seed"] for r in records} == {1000}
    off_tape = [r for r in records if r["start"] is not None]
    assert len(off_tape) == 4
    assert all(0.0 < r["start"]["distance_m"] <= 1.0 for r in off_tape)  # run 0 starts inside
    assert {r["duration_s"] for r in off_tape} == {8.0}


def test_a_row_is_its_runs_figures(tiny_suite):
    results = json.loads((tiny_suite / "results.json").read_text())
    key = Case("polygon", 0.35, 0.3, True, "edge").key
    runs = [r for r in results["records"] if r["row"] == key]
    row = next(r for r in results["rows"] if r["row"] == key)
    hours = sum(r["steps"] * r["dt_s"] for r in runs) / 3600.0
    assert row["car_hours"] == pytest.approx(hours) == pytest.approx(12.0 / 3600.0, rel=0.01)
    assert row["lost_per_car_hour"] == pytest.approx(sum(r["lost_events"] for r in runs) / hours)
    assert row["off_s_per_car_hour"] == pytest.approx(sum(r["time_off_s"] for r in runs) / hours)
    assert row["max_m"] == max(r["max_m"] for r in runs)
    pooled = np.zeros(max(len(r["histogram"]) for r in runs))
    for r in runs:
        pooled[: len(r["histogram"])] += r["histogram"]
    p99_bin = int(np.argmax(np.cumsum(pooled) >= 0.99 * pooled.sum()))
    beyond = p99_bin == round(HIST_TOP_M / HIST_BIN_M)  # the last bin: beyond the histogram
    assert row["p99_m"] == (None if beyond else pytest.approx((p99_bin + 1) * HIST_BIN_M))
    rms = math.sqrt(
        sum(r["mean_square_m2"] * r["steps"] for r in runs) / sum(r["steps"] for r in runs)
    )
    assert row["rms_m"] == pytest.approx(rms)
    efficiency = sum(r["progress_m"] for r in runs) / sum(r["distance_driven_m"] for r in runs)
    assert row["progress_efficiency"] == pytest.approx(efficiency)
    # The same figures, as printed in the table.
    line = next(
        line
        for line in (tiny_suite / "table.md").read_text().splitlines()
        if line.startswith("| polygon 0.35 | 0.30 | pre-filter |")
    )
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[9:13] == [
        f"> {100 * HIST_TOP_M:.0f}" if beyond else f"{100 * row['p99_m']:.1f}",
        f"{100 * rms:.1f}",
        f"{100 * row['max_m']:.1f}",
        f"{efficiency:.3f}",
    ]
    assert line in (tiny_suite / "stdout.txt").read_text()


def test_the_records_are_what_the_run_gives(tiny_suite):
    """Run one of the suite's runs again here: its metrics are the ones results.json holds."""
    from deploy.inprocess import InProcessRun
    from deploy.suite_runs import scenario_of

    results = json.loads((tiny_suite / "results.json").read_text())
    record = next(
        r for r in results["records"] if r["row"] == Case("ellipse", 0.8, 0.3, False, "edge").key
    )
    spec = RunSpec(Case("ellipse", 0.8, 0.3, False, "edge"), 0, 1000, 1000, 12.0)
    run = InProcessRun(scenario_of(spec, tiny_suite / "base.toml")[0])
    run.run()
    car = run.metrics()["cars"]["1"]
    assert record["rms_m"] == pytest.approx(car["rms_cross_track_m"], rel=1e-9)
    assert record["max_m"] == pytest.approx(car["max_cross_track_m"], rel=1e-9)
    assert record["lost_events"] == car["lost_events"]
    assert record["progress_efficiency"] == car["progress_efficiency"]


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--split", "both"], "--split: expected one of tune, report, all"),
        (["--families", "ellipse,blob"], "--families: unknown family 'blob'"),
        (["--families", "smooth:0.7"], "--families: smooth:0.7: no smooth curve"),
        (["--speeds", "0.3,fast"], "--speeds: expected a number, got 'fast'"),
        (["--speeds", "-0.3"], "--speeds: expected a value > 0"),
        (["--jobs", "0"], "--jobs: expected a value > 0"),
        (["--seeds", "1001"], f"--seeds: expected at most {MAX_SEEDS}"),
        (["--duration", "nan"], "--duration: expected a value > 0"),
        (["--off-tape-duration", "4"], "--off-tape-duration: expected 0 or more than 5 s"),
        (["--set", "agent.speed=0.4"], "agent.speed is set by the suite"),
        (["--off-tape-band", "0.5"], "--off-tape-band: expected LO-HI in metres"),
        (["--off-tape-band", "1-0.5"], "with 0 <= LO < HI <= 1.5, got '1-0.5'"),
        (["--off-tape-band", "0-2"], "--off-tape-band: expected LO-HI"),
    ],
)
def test_bad_option_values_are_one_line_and_exit_2(argv, fragment, capsys, tmp_path):
    assert main(["suite", *argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("tidemark suite: ")
    assert fragment in err
    assert not (tmp_path / "out").exists()


def test_a_bad_scenario_key_is_one_line_and_exit_2(capsys, tmp_path):
    assert main(["suite", "--set", "agent.gain=7", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "agent.gain: expected <= 1" in err


def test_a_shape_seed_that_does_not_fit_is_left_out_and_said(capsys, tmp_path):
    # corners of 0.4 m: the tune split's non-convex polygons 0-2 fit the arena, 3 does not
    argv = ["suite", "--split", "tune", "--families", "polygon-concave:0.4", "--speeds", "0.3"]
    argv += ["--seeds", "4", "--duration", "6", "--off-tape-duration", "0", "--jobs", "1"]
    assert main([*argv, "--no-progress", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("tidemark suite: polygon-concave:0.4, ")
    assert "shape seed 3: no non-convex polygon with corners of 0.4 m fits" in err
    assert "its 2 runs left out" in err  # on the edge, with the pre-filter and raw
    results = json.loads((tmp_path / "results.json").read_text())
    assert {r["shape_seed"] for r in results["records"]} == {0, 1, 2}
    assert [(s["shape_seed"], s["runs"]) for s in results["skipped"]] == [(3, 2)]
    assert "Left out: polygon-concave:0.4, shape seed 3" in (tmp_path / "table.md").read_text()


def test_a_suite_none_of_whose_shapes_fit_is_exit_2(capsys, tmp_path):
    argv = ["suite", "--families", "polygon-concave:0.4", "--speeds", "0.3", "--seeds", "1"]
    argv += ["--duration", "6", "--off-tape-duration", "0", "--jobs", "1", "--no-progress"]
    assert main([*argv, "--out", str(tmp_path)]) == 2  # the report split's shape 1000
    err = capsys.readouterr().err.splitlines()
    assert "shape seed 1000" in err[0]
    assert err[-1] == (
        "tidemark suite: no run could start: no shape of the families asked for fits the arena"
    )


def test_off_tape_starts_come_from_the_band_asked_for(tmp_path):
    argv = ["suite", "--families", "ellipse,stadium", "--speeds", "0.3", "--seeds", "4"]
    argv += ["--duration", "6", "--off-tape-duration", "6", "--off-tape-band", "0-0.05"]
    assert main([*argv, "--jobs", "1", "--no-progress", "--out", str(tmp_path)]) == 0
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["off_tape_band_m"] == [0.0, 0.05]
    starts = [r["start"] for r in results["records"] if r["start"] is not None]
    assert len(starts) == 2 * 2 * 4  # two families, camera on and off, four seeds
    distances = np.array([s["distance_m"] for s in starts])
    assert np.all(np.abs(distances) <= 0.05)
    assert np.sum(distances > 0) == np.sum(distances < 0) == 8  # even runs inside, odd out
    assert "Starts 0–0.05 m from the edge." in (tmp_path / "table.md").read_text()


def test_the_benchmark_runs_the_same_command():
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks", "tracking", "--jobs", "two"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr == "python -m benchmarks tracking: --jobs: expected an integer, got 'two'\n"


def test_tune_and_report_share_no_seed():
    tune, report = set(seeds_of("tune", MAX_SEEDS)), set(seeds_of("report", MAX_SEEDS))
    assert tune and report and not tune & report
    assert set(seeds_of("all", MAX_SEEDS)) == tune | report
    families = parse_families("smooth,straight")
    runs = {
        split: {(s.shape_seed, s.noise_seed) for s in plan(families, [0.3], split, 20, 9, 9)}
        for split in ("tune", "report")
    }
    assert len(runs["tune"]) == len(runs["report"]) == 20
    assert not runs["tune"] & runs["report"]
    assert not {a for a, _ in runs["tune"]} & {a for a, _ in runs["report"]}


def test_time_to_take_the_edge_is_the_first_hold_of_five_seconds():
    dt_s = 0.02
    on, off = 0.5 * OFF_EDGE_M, 2.0 * OFF_EDGE_M
    hold = round(HOLD_S / dt_s)
    series = np.concatenate(
        [np.full(150, off), np.full(hold - 10, on), [off], np.full(hold + 1, on), [off]]
    )
    assert time_to_take_s(series, dt_s) == pytest.approx((150 + hold - 10 + 1) * dt_s)
    assert time_to_take_s(series[:-2], dt_s) is None  # the last hold is one step short
    assert time_to_take_s(np.full(hold + 1, on), dt_s) == 0.0
