"""`tidemark sweep` (deploy/sweep_command.py): the grid, its checks, the table, and a sweep
that goes on where an interrupted one stopped (docs/sweeps.md)."""

from __future__ import annotations

import csv
import json
import os
import signal
import sys
from pathlib import Path

import pytest
from zenoh_procs import REPO_ROOT, start_process, wait_until

from deploy.cli import main
from deploy.sweep_plan import parse_grid, plan, settings

DEFAULT = REPO_ROOT / "deploy" / "scenarios" / "default.toml"
SMALL = ["--seeds", "2", "--duration", "4", "--no-progress"]


def test_a_grid_is_a_key_and_its_values():
    assert parse_grid("agent.gain=0.5, 0.7") == ("agent.gain", ["0.5", "0.7"])
    for bad in ("agent.gain", "=1,2", "agent.gain=", "agent.gain=1,,2", "agent.gain=1,1"):
        with pytest.raises(ValueError):
            parse_grid(bad)


def test_every_combination_runs_the_first_grid_varying_slowest():
    grids = [("a", ["1", "2"]), ("b", ["x", "y", "z"])]
    combos = settings(grids)
    assert combos[0] == (("a", "1"), ("b", "x")) and combos[3] == (("a", "2"), ("b", "x"))
    assert len(combos) == 6
    runs = plan(grids, 3, 10.0)
    assert len(runs) == 18 and [r.seed for r in runs[:4]] == [1, 2, 3, 1]
    with pytest.raises(ValueError):
        settings([("a", ["1"]), ("a", ["2"])])


@pytest.mark.parametrize(
    ("args", "says"),
    [
        ([], "--grid: expected at least one"),
        (["--grid", "agent.gain"], "--grid agent.gain: expected KEY=V1,V2"),
        (["--grid", "seed=1,2"], "seed is chosen by --seeds"),
        (["--grid", "agent.gain=0.5", "--set", "agent.gain=0.6"], "swept by --grid"),
        (["--grid", "agent.gain=0.5", "--seeds", "0"], "--seeds: expected a value > 0"),
        (["--grid", "agent.gain=0.5", "--seeds", "1001"], "--seeds: expected at most 1000"),
        (["--grid", "agent.gain=0.5", "--duration", "nan"], "--duration: expected a value > 0"),
        (["--grid", "agent.gain=0.5", "--jobs", "1.5"], "--jobs: expected an integer"),
        (["--grid", "agent.nonsense=1,2"], "agent.nonsense"),
        (["--grid", "agent.gain=0.5,2"], "agent.gain"),
    ],
)
def test_a_bad_option_or_value_is_one_line_and_exit_2_before_any_run(args, says, tmp_path, capsys):
    code = main(["sweep", str(DEFAULT), *args, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert says in err and err.count("\n") == 1, err
    assert not (tmp_path / "out" / "runs.jsonl").exists()


def _rows(path: Path) -> list[dict]:
    with path.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_a_sweep_writes_its_table_and_plots_and_more_seeds_run_only_the_new_ones(tmp_path, capsys):
    out = tmp_path / "sweep"
    grid = ["--grid", "agent.theta_ref_deg=10,15", "--jobs", "2", "--out", str(out)]
    assert main(["sweep", str(DEFAULT), *grid, *SMALL]) == 0
    rows = _rows(out / "table.csv")
    assert [r["agent.theta_ref_deg"] for r in rows] == ["10", "15"]
    assert all(r["runs"] == "2" for r in rows)
    assert rows[0]["rms_cross_track_m_median"] != rows[1]["rms_cross_track_m_median"]
    for r in rows:
        assert float(r["rms_cross_track_m_p25"]) <= float(r["rms_cross_track_m_median"])
        assert float(r["rms_cross_track_m_median"]) <= float(r["rms_cross_track_m_p75"])
    assert (out / "rms_cross_track_m.png").stat().st_size > 0
    assert "| agent.theta_ref_deg | runs |" in (out / "table.md").read_text()
    capsys.readouterr()

    more = [*grid, "--seeds", "3", "--duration", "4", "--no-progress"]
    assert main(["sweep", str(DEFAULT), *more]) == 0
    assert "4 of 6 runs already done" in capsys.readouterr().out
    lines = (out / "runs.jsonl").read_text().splitlines()
    assert len(lines) == 6
    assert len({json.loads(line)["key"] for line in lines}) == 6
    assert all(r["runs"] == "3" for r in _rows(out / "table.csv"))


def test_an_interrupted_sweep_keeps_what_finished_and_the_same_command_goes_on(processes, tmp_path):
    out = tmp_path / "sweep"
    args = [str(DEFAULT), "--grid", "agent.gain=0.6,0.7", "--seeds", "4", "--duration", "8"]
    args += ["--jobs", "1", "--no-progress", "--out", str(out)]
    record = out / "runs.jsonl"
    proc = processes.add(start_process([sys.executable, "-m", "deploy.cli", "sweep", *args]))
    wait_until(
        lambda: record.exists() and len(record.read_text().splitlines()) >= 2,
        timeout_s=120.0,
        message="two runs finished",
    )
    os.kill(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=60) == 130, proc.output
    proc.close_output()
    kept = record.read_text().splitlines()
    assert 2 <= len(kept) < 8
    assert "interrupted" in proc.output and "runs kept" in proc.output

    again = processes.add(start_process([sys.executable, "-m", "deploy.cli", "sweep", *args]))
    assert again.wait(timeout=180) == 0, again.output
    again.close_output()
    assert f"{len(kept)} of 8 runs already done" in again.output
    lines = record.read_text().splitlines()
    assert lines[: len(kept)] == kept  # nothing finished was run again
    assert len(lines) == 8 and len({json.loads(line)["key"] for line in lines}) == 8


def test_a_sweep_from_a_process_holding_a_zenoh_session_finishes(tmp_path):
    """Its workers come from a fresh server process (deploy/worker_pool.py), not a fork of this
    one: a fork copies the session's threads and locks mid-step, and a forked worker hung."""
    import json as _json

    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", _json.dumps(["tcp/127.0.0.1:0"]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    try:
        publisher = session.declare_publisher("tidemark/worker-pool/busy")
        publisher.put(b"busy")  # the session's threads are running
        out = tmp_path / "out"
        grid = ["--grid", "agent.theta_ref_deg=10,15", "--jobs", "2", "--out", str(out)]
        assert main(["sweep", str(DEFAULT), *grid, *SMALL]) == 0
        assert len((out / "runs.jsonl").read_text().splitlines()) == 4
    finally:
        session.close()
