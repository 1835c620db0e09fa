"""The convoy as separate processes: the same run as in one process, and cars that drop out.

Real processes over a real router (the launcher's). A car's agent is killed with SIGKILL in the
middle of a lockstep run of convoy3 (front to back: cars 3, 2, 1); the test reads the world's
trajectory and metrics afterwards.
"""

from __future__ import annotations

import json
import os
import re
import signal
import sys
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np
import pytest
from zenoh_procs import REPO_ROOT, start_process, wait_until

from deploy import build
from deploy.scenario import load_scenario
from sim_world.metrics import convoy_gaps

CONVOY3 = REPO_ROOT / "deploy" / "scenarios" / "convoy3.toml"
START_S = 90.0
TRIES = 2
FOLLOW_WITHIN_S = 40.0
"""A follower whose car ahead dropped out closes up on the next one within this [s sim]."""


def tidemark(*args: str) -> list[str]:
    return [sys.executable, "-m", "deploy.cli", *args]


def read_columns(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True)


def by_car(columns: np.ndarray, name: str, car: int) -> np.ndarray:
    return columns[name][columns["car"] == car]


def true_gap(columns: np.ndarray, scenario, ahead: int, behind: int) -> np.ndarray:
    """The true gap along the boundary from car `behind` forward to car `ahead`, per step [m]."""
    surface = build.build_surface(scenario)
    arcs = [
        surface.locate(np.column_stack([by_car(columns, "x", c), by_car(columns, "y", c)]))[1]
        for c in (ahead, behind)
    ]
    return convoy_gaps(np.column_stack(arcs), surface.curve.length_m)[:, 0]


def wait_for(path: Path, pattern: str, timeout_s: float = START_S) -> re.Match:
    return wait_until(
        lambda: path.exists() and re.search(pattern, path.read_text()),
        timeout_s,
        message=f"{pattern!r} in {path}",
    )


def world_time_s(endpoint: str) -> float:
    """The world's latest sim time, as `tidemark status` sees it."""
    status = start_process(
        tidemark("status", "--fleet", "convoy3", "--connect", endpoint, "--json", "--listen", "0.3")
    )
    try:
        assert status.wait(timeout=30) == 0, status.output
    finally:
        status.close_output()
    parts = {p["part"]: p for p in json.loads(status.lines[-1])}
    return parts.get("world", {}).get("last_sim_time_s") or 0.0


def test_the_convoy_as_processes_matches_the_in_process_run(processes, tmp_path):
    common = [str(CONVOY3), "--duration", "20", "--no-record"]
    for mode, out in (([], "procs"), (["--in-process"], "inproc")):
        proc = processes.add(
            start_process(tidemark("run", *common, *mode, "--out", str(tmp_path / out)))
        )
        assert proc.wait(timeout=180) == 0, proc.output
        proc.close_output()
    separate = (tmp_path / "procs" / "trajectory.csv").read_bytes()
    assert separate == (tmp_path / "inproc" / "trajectory.csv").read_bytes()
    speeds = read_columns(tmp_path / "procs" / "trajectory.csv")["speed"]
    assert speeds.max() > 0.33  # the law sped a car up (nominal 0.30, bias ±10 %)


def judged_run(
    run_once: Callable[[Path], dict], out: Path, stayed: tuple[int, ...]
) -> tuple[Path, dict]:
    """The output directory and metrics of a drop-out run in which the cars that stayed kept
    the tape.

    The boundary follower loses the tape now and then on its own (single cars at 0.34-0.36 m/s:
    a loss in 2 of 32 five-minute runs; docs/convoy.md §9), which says nothing about a drop-out,
    so a run where a car that stayed lost it is run once more; losses in both fail the test.
    """
    for attempt in range(1, TRIES + 1):
        run_dir = out / f"run-{attempt}"
        metrics = run_once(run_dir)
        lost = {c: metrics["cars"][str(c)]["lost_events"] for c in stayed}
        if not any(lost.values()):
            return run_dir, metrics
        print(f"run {attempt}: lost events of the cars that stayed {lost}")
    pytest.fail(f"cars {stayed} lost the tape in each of {TRIES} runs")


def kill_an_agent_at_20_s(processes, out: Path, duration_s: int, car: int):
    """convoy3 in lockstep for `duration_s`, car `car`'s agent killed at about 20 s simulated;
    the launcher and the router's endpoint."""
    launcher = processes.add(
        start_process(
            tidemark(
                "run",
                str(CONVOY3),
                "--duration",
                str(duration_s),
                "--tick-timeout",
                "0.5",
                "--no-record",
                "--out",
                str(out),
            )
        )
    )
    pid = int(wait_for(out / "logs" / f"agent-{car}.log", r"\(pid (\d+)\)").group(1))
    wait_for(out / "logs" / "world.log", r"tidemark sim:")
    endpoint = wait_for(out / "logs" / "router.log", r"listening on (\S+)").group(1)
    wait_until(lambda: world_time_s(endpoint) > 20.0, START_S, message="20 s of the run")
    os.kill(pid, signal.SIGKILL)
    return launcher, endpoint


def metrics_at_the_end(launcher, out: Path) -> dict:
    assert launcher.wait(timeout=240) == 0, launcher.output
    launcher.close_output()
    return json.loads((out / "metrics.json").read_text())


def run_with_car_2_dropping_out(processes, out: Path) -> dict:
    """convoy3 in lockstep: car 2's agent killed at about 20 s, started again at about 80 s."""
    launcher, endpoint = kill_an_agent_at_20_s(processes, out, 150, car=2)
    wait_until(lambda: world_time_s(endpoint) > 80.0, START_S, message="80 s of the run")
    again = processes.add(
        start_process(
            tidemark(
                "agent",
                "--car",
                "2",
                str(CONVOY3),
                "--duration",
                "150",
                "--fleet",
                "convoy3",
                "--connect",
                endpoint,
            )
        )
    )
    again.wait_for_line("joined fleet", START_S)
    metrics = metrics_at_the_end(launcher, out)
    again.terminate()  # started by hand, it outlives the fleet it joined
    again.wait(timeout=10)
    again.close_output()
    return metrics


@pytest.mark.timeout(600)
def test_a_car_that_drops_out_is_stopped_passed_on_and_rejoins(processes, tmp_path):
    run = partial(run_with_car_2_dropping_out, processes)
    out, metrics = judged_run(run, tmp_path, stayed=(1, 3))
    events = [(e["part"], e["event"]) for e in metrics["fleet"]["presence_events"]]
    assert events == [("car/2", "left"), ("car/2", "joined")], events
    left_s, joined_s = (e["sim_time_s"] for e in metrics["fleet"]["presence_events"])

    columns = read_columns(out / "trajectory.csv")
    t = by_car(columns, "t", 1)
    speed_2 = by_car(columns, "speed", 2)
    scenario = load_scenario(CONVOY3)
    timeout_s = scenario.car.cmd_timeout_s
    gone = (t > left_s + timeout_s + 0.5) & (t < joined_s)
    assert gone.any() and np.all(speed_2[gone] == 0.0)  # the world's watchdog stopped it
    assert speed_2[t > joined_s + 10.0].max() > 0.2  # and it drives again once rejoined

    # Car 1 follows car 3 while car 2 is gone: their gap closes into the band.
    gap = true_gap(columns, scenario, ahead=3, behind=1)
    low, high = build.gap_band(scenario)
    following = (t > left_s + FOLLOW_WITHIN_S) & (t < joined_s)
    assert following.sum() > 250  # over 5 s of it
    assert np.all((gap[following] > low) & (gap[following] < high)), gap[following]
    before = t < left_s
    assert np.all(gap[before] > 2 * low)  # two cars' gaps apart while car 2 drove between


def run_with_the_lead_dropping_out(processes, out: Path) -> dict:
    """convoy3 in lockstep: the lead's (car 3's) agent killed at about 20 s, for good."""
    launcher, _ = kill_an_agent_at_20_s(processes, out, 90, car=3)
    return metrics_at_the_end(launcher, out)


@pytest.mark.timeout(600)
def test_when_the_lead_drops_out_the_next_car_leads_and_the_convoy_holds(processes, tmp_path):
    run = partial(run_with_the_lead_dropping_out, processes)
    out, metrics = judged_run(run, tmp_path, stayed=(1, 2))
    [left] = metrics["fleet"]["presence_events"]
    assert (left["part"], left["event"]) == ("car/3", "left")
    columns = read_columns(out / "trajectory.csv")
    t = by_car(columns, "t", 2)
    scenario = load_scenario(CONVOY3)
    gap = true_gap(columns, scenario, ahead=2, behind=1)
    low, high = build.gap_band(scenario)
    after = t > left["sim_time_s"] + 5.0
    assert after.sum() > 1000  # over 20 s of it
    assert np.all((gap[after] > low) & (gap[after] < high)), gap[after]
    assert by_car(columns, "speed", 2)[after].max() > 0.25  # the new lead drives on
