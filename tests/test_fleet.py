"""The fleet as separate OS processes over Zenoh (`tidemark run` without ``--in-process``).

Real processes on loopback: the launcher starts a router, the world, the base station and one
agent per car; these tests read what they write (trajectory.csv, metrics.json, manifest.json)
and check that every process the launcher started is gone afterwards.
"""

from __future__ import annotations

import json
import os
import re
import signal
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from rrd_reading import rows_per_path, static_paths
from test_recording import load, scalars, temporal, ticks
from zenoh_procs import REPO_ROOT, Processes, hold_up, is_alive, start_process, tidemark, wait_until

from benchmarks.common import StealMeter, child_pids

DEFAULT = REPO_ROOT / "deploy" / "scenarios" / "default.toml"
CONVOY3 = REPO_ROOT / "deploy" / "scenarios" / "convoy3.toml"
RUN_TIMEOUT_S = 180.0
REALTIME_TRIES = 2
"""A realtime run whose misses reach 1 % is run once more only when a host stall explains them
(`host_stall`): a stall of the virtual machine's host makes every car miss at once, for as long
as it lasts, and says nothing of tidemark. Misses of one car alone fail at once."""
STALL_STEAL_PERCENT = 5.0
"""Steal above this share of the run's CPU time is a host stall [%]."""
ALIKE_SHARE = 0.5
"""Misses are the host's when every car missed at least this share of the worst car's."""


def host_stall(steal_percent: float, misses_by_car: dict[str, int]) -> str | None:
    """Why a realtime run's misses are the host's and not tidemark's, or None if they are not."""
    if steal_percent > STALL_STEAL_PERCENT:
        return f"the host stole {steal_percent:.1f} % of the CPU time"
    counts = list(misses_by_car.values())
    if len(counts) > 1 and min(counts) >= ALIKE_SHARE * max(counts) > 0:
        return f"every car missed alike {misses_by_car}: the whole machine stalled"
    return None


class RunAgain(UserWarning):
    """A realtime run was run once more for a host stall: in the warnings summary at the end
    of the pass, so that the log of a green pass still shows it."""


def say_run_again(text: str) -> None:
    print(text)
    warnings.warn(text, RunAgain, stacklevel=2)


def run_to_end(processes: Processes, *args: str, timeout_s: float = RUN_TIMEOUT_S) -> int:
    with tempfile.TemporaryDirectory(prefix="xdg-") as config:  # Rerun's analytics settings
        proc = processes.add(start_process(tidemark(*args), env={"XDG_CONFIG_HOME": config}))
        try:
            code = proc.wait(timeout=timeout_s)
        except Exception:
            print(proc.output)
            raise
        proc.close_output()
    assert code == 0, proc.output
    return code


def read(path: Path) -> dict:
    return json.loads(path.read_text())


def children_of(manifest: dict) -> list[dict]:
    return manifest["processes"]


def assert_all_ended(manifest: dict) -> None:
    alive = [(p["name"], p["pid"]) for p in children_of(manifest) if is_alive(p["pid"])]
    assert not alive, f"children still alive after the run: {alive}"


def test_lockstep_processes_write_the_in_process_trajectory_bit_for_bit(processes, tmp_path):
    common = [str(DEFAULT), "--duration", "12", "--seed", "11"]
    run_to_end(processes, "run", *common, "--out", str(tmp_path / "procs"))
    run_to_end(processes, "run", *common, "--in-process", "--out", str(tmp_path / "inproc"))

    separate = (tmp_path / "procs" / "trajectory.csv").read_bytes()
    together = (tmp_path / "inproc" / "trajectory.csv").read_bytes()
    assert separate.count(b"\n") == 1 + 3 * 600  # header + 3 cars × 600 steps
    assert separate == together

    manifest = read(tmp_path / "procs" / "manifest.json")
    assert manifest["mode"] == "processes" and manifest["clock"] == "lockstep"
    children = children_of(manifest)
    roles = sorted(p["role"] for p in children)
    assert roles == ["agent", "agent", "agent", "router", "station", "world"]
    pids = [p["pid"] for p in children]
    assert len(set(pids)) == len(pids) and os.getpid() not in pids
    assert manifest["launcher_pid"] not in pids
    assert all(p["exit_code"] == 0 for p in children), children
    assert sorted(p["car_id"] for p in children if p["role"] == "agent") == [1, 2, 3]
    assert_all_ended(manifest)

    metrics = read(tmp_path / "procs" / "metrics.json")
    fleet = metrics["fleet"]
    assert fleet["deadline_misses"] == 0
    assert fleet["messages_invalid"] == 0
    assert set(metrics["processes"]) == {"world", "station", "agent-1", "agent-2", "agent-3"}
    for name, part in metrics["processes"].items():
        assert part["messages_received"] > 0, name
        assert part["exit_code"] == 0, name
        assert part["handler_errors"] == 0, name

    # The world recorded the run from its own steps and the agents' telemetry.
    assert manifest["recording"] == "complete"
    tables = temporal(load(tmp_path / "procs" / "run.rrd"))
    columns = np.genfromtxt(tmp_path / "procs" / "trajectory.csv", delimiter=",", names=True)
    for car in (1, 2, 3):
        rows = columns[columns["car"] == car]
        np.testing.assert_array_equal(ticks(tables[f"/world/cars/{car}"]), np.arange(600))
        for path, column in (("cusum/u", "u_cusum"), ("cusum/l", "l_cusum")):
            recorded = scalars(tables[f"/cars/{car}/{path}"])
            np.testing.assert_allclose(recorded, rows[column], atol=1e-3, err_msg=path)
        assert len(tables[f"/world/camera/{car}"]) > 300  # 30 Hz for 12 s, a few tags missed
        assert f"/events/{car}" in tables

    # One recording, however the run was made: the same entities, drawn alike, with the same
    # rows (camera frames at their delivery steps: one delivered after the last step is in
    # neither).
    separate_rrd, together_rrd = tmp_path / "procs" / "run.rrd", tmp_path / "inproc" / "run.rrd"
    assert static_paths(load(separate_rrd)) == static_paths(load(together_rrd))
    assert rows_per_path(separate_rrd) == rows_per_path(together_rrd)

    # The station's boundary estimate from the agents' crossings: recorded about once a second
    # and measured against the true edge.
    assert len(tables["/world/estimate"]) >= 8
    estimate = metrics["boundary_estimate"]
    assert estimate["estimated"] and estimate["mean_m"] < 0.015, estimate
    assert (tmp_path / "procs" / "boundary_estimate.csv").exists()


def test_a_car_searching_off_the_tape_as_processes_is_the_in_process_car(processes, tmp_path):
    """A car set down outside the edge searches at `agent.acquire_speed`, above its setpoint
    (docs/acquisition.md): the world's command limits allow that speed, so nothing is clamped
    and the lockstep processes write the in-process trajectory bit for bit."""
    common = [
        str(DEFAULT),
        "--duration",
        "12",
        "--seed",
        "14",
        "--no-record",
        "--set",
        "world.boundary={a_m = 0.9, b_m = 0.8}",
        "--set",
        "convoy.enabled=false",
        "--set",
        "cars=[{id = 1, start = {x_m = 1.6, y_m = 0.0, heading_deg = 270.0}}]",
    ]
    run_to_end(processes, "run", *common, "--out", str(tmp_path / "procs"))
    run_to_end(processes, "run", *common, "--in-process", "--out", str(tmp_path / "inproc"))
    separate = (tmp_path / "procs" / "trajectory.csv").read_bytes()
    assert separate.count(b"\n") == 1 + 600
    assert separate == (tmp_path / "inproc" / "trajectory.csv").read_bytes()
    columns = np.genfromtxt(tmp_path / "procs" / "trajectory.csv", delimiter=",", names=True)
    nominal = 0.30
    assert np.mean(columns["speed"] > 1.3 * nominal) > 0.2  # searching at 0.48 m/s
    metrics = read(tmp_path / "procs" / "metrics.json")
    assert metrics["processes"]["world"]["messages_clamped"] == 0
    assert metrics["fleet"]["deadline_misses"] == 0


ESTIMATE_STEERS = (
    "--set",
    "estimate.home_lost=true",
    "--set",
    "estimate.inner_check=true",
    "--set",
    "estimate.curvature_ahead=true",
)


def test_lockstep_processes_steer_by_the_estimate_of_the_same_tick_as_in_process(
    processes, tmp_path
):
    """The station's estimate n reaches every agent at the tick the in-process loop hands it
    over (tidemark/estimate_schedule.py): with the cars bending with it, the trajectories
    agree bit for bit, and differ from a run whose cars do not use it."""
    common = [str(DEFAULT), "--duration", "20", "--seed", "11", "--no-record"]
    run_to_end(processes, "run", *common, *ESTIMATE_STEERS, "--out", str(tmp_path / "procs"))
    run_to_end(
        processes, "run", *common, *ESTIMATE_STEERS, "--in-process", "--out", str(tmp_path / "in")
    )
    unused = [flag.replace("=true", "=false") for flag in ESTIMATE_STEERS]
    run_to_end(
        processes, "run", *common, *unused, "--in-process", "--out", str(tmp_path / "unused")
    )
    separate = (tmp_path / "procs" / "trajectory.csv").read_bytes()
    assert separate.count(b"\n") == 1 + 3 * 1000
    assert separate == (tmp_path / "in" / "trajectory.csv").read_bytes()
    assert separate != (tmp_path / "unused" / "trajectory.csv").read_bytes()
    metrics = read(tmp_path / "procs" / "metrics.json")
    assert metrics["fleet"]["deadline_misses"] == 0
    assert metrics["processes"]["station"]["messages_dropped"] == 0


@pytest.mark.slow
def test_six_lockstep_cars_as_processes_write_the_in_process_trajectory_bit_for_bit(
    processes, tmp_path
):
    """Identity beyond the three cars of default.toml: six agent processes (convoy3 grown to
    six, so the convoy law couples every agent to its neighbours' peer states)."""
    common = [str(CONVOY3), "--cars", "6", "--duration", "4", "--seed", "5", "--no-record"]
    run_to_end(processes, "run", *common, "--out", str(tmp_path / "procs"))
    run_to_end(processes, "run", *common, "--in-process", "--out", str(tmp_path / "inproc"))
    separate = (tmp_path / "procs" / "trajectory.csv").read_bytes()
    assert separate.count(b"\n") == 1 + 6 * 200  # header + 6 cars × 200 steps
    assert separate == (tmp_path / "inproc" / "trajectory.csv").read_bytes()
    roles = sorted(p["role"] for p in children_of(read(tmp_path / "procs" / "manifest.json")))
    assert roles.count("agent") == 6


@pytest.mark.realtime
def test_a_realtime_run_of_three_cars_tracks_with_few_deadline_misses(processes, tmp_path):
    for attempt in range(1, REALTIME_TRIES + 1):
        out = tmp_path / f"rt-{attempt}"
        steal = StealMeter()
        run_to_end(
            processes,
            "run",
            str(DEFAULT),
            "--clock",
            "realtime",
            "--duration",
            "20",
            "--out",
            str(out),
        )
        metrics = read(out / "metrics.json")
        fleet = metrics["fleet"]
        assert fleet["steps"] == 1000
        misses = {c: car.get("deadline_misses") or 0 for c, car in metrics["cars"].items()}
        stolen = steal.percent()
        print(
            f"realtime run {attempt}: miss rate {fleet['deadline_miss_rate']:.4f}, per car "
            f"{misses}, the host's steal {stolen:.1f} %"
        )
        if fleet["deadline_miss_rate"] < 0.01:
            break
        stall = host_stall(stolen, misses)
        assert stall is not None, f"1 % or more deadline misses, not a host stall: {misses}"
        say_run_again(f"realtime run {attempt} is run once more: {stall}")
    else:
        pytest.fail(f"1 % or more deadline misses in each of {REALTIME_TRIES} realtime runs")
    for car_id, car in metrics["cars"].items():
        assert car["lost_events"] == 0, (car_id, car)
        assert car["on_tape_fraction"] > 0.9, (car_id, car)
    for name in ("agent-1", "agent-2", "agent-3"):
        part = metrics["processes"][name]
        assert part["latency_samples"] >= 900, part  # the agent answered nearly every sample
    assert_all_ended(read(out / "manifest.json"))


def test_only_a_host_stall_earns_a_second_realtime_run():
    assert host_stall(12.0, {"1": 0, "2": 40, "3": 0}) is not None
    assert host_stall(0.5, {"1": 30, "2": 22, "3": 41}) is not None
    assert host_stall(0.5, {"1": 0, "2": 40, "3": 1}) is None  # one car's own defect
    assert host_stall(float("nan"), {"1": 0, "2": 0, "3": 0}) is None


def pid_in_log(path: Path) -> int:
    found = wait_until(
        lambda: path.exists() and re.search(r"\(pid (\d+)\)", path.read_text()),
        90.0,
        message=f"a pid in {path}",
    )
    return int(found.group(1))


@pytest.mark.realtime
def test_realtime_counts_a_held_up_agent_as_missing_but_not_a_held_up_world(processes, tmp_path):
    out = tmp_path / "held"
    args = ["run", str(DEFAULT), "--clock", "realtime", "--duration", "8", "--no-record"]
    proc = processes.add(start_process(tidemark(*args, "--out", str(out))))
    world = pid_in_log(out / "logs" / "world.log")  # printed as its first step goes out
    agent_2 = pid_in_log(out / "logs" / "agent-2.log")
    time.sleep(1.0)
    hold_up(world, 0.3)  # 15 steps late: it catches up, every car still answering each step
    time.sleep(1.0)
    hold_up(agent_2, 0.3)  # 15 samples unanswered
    assert proc.wait(timeout=RUN_TIMEOUT_S) == 0, proc.output
    proc.close_output()
    metrics = read(out / "metrics.json")
    assert metrics["fleet"]["world_overruns"] >= 1, metrics["fleet"]
    misses = {car_id: car["deadline_misses"] for car_id, car in metrics["cars"].items()}
    print("deadline misses by car:", misses)
    # Counted against the cars, the world's 15 late steps would be 15 misses of each; a busy
    # host adds a few misses of its own to every car.
    assert 10 <= misses["2"] <= 25, misses
    assert misses["1"] < 8 and misses["3"] < 8, misses


@pytest.mark.realtime
def test_cars_override_and_sigint_stop_the_whole_fleet(processes, tmp_path):
    out = tmp_path / "stopped"
    proc = processes.add(
        start_process(
            tidemark(
                "run",
                str(DEFAULT),
                "--cars",
                "2",
                "--clock",
                "realtime",
                "--duration",
                "600",
                "--out",
                str(out),
            )
        )
    )
    world_log = out / "logs" / "world.log"
    wait_until(
        lambda: world_log.exists() and "tidemark sim:" in world_log.read_text(),
        90.0,
        message="the world ticking",
    )
    parts = child_pids(proc.pid)
    assert len(parts) == 5, parts  # router, station, two agents, world
    for pid in parts:
        # A process group of its own (the terminal's ^C reaches the launcher only), in the
        # launcher's session (one scheduling group for the fleet: docs/processes.md).
        assert os.getpgid(pid) == pid
        assert os.getsid(pid) == os.getsid(proc.pid)
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=30)
    proc.close_output()
    assert code == 128 + signal.SIGINT, proc.output  # stopped before the end of the scenario
    manifest = read(out / "manifest.json")
    assert manifest["outcome"] == "stopped"
    children = children_of(manifest)
    assert sorted(p["car_id"] for p in children if p["role"] == "agent") == [1, 2]
    assert all(p["exit_code"] is not None for p in children)
    assert not any(p["killed_after_grace"] for p in children), children
    assert_all_ended(manifest)


def test_a_bad_scenario_starts_nothing(processes, tmp_path):
    proc = processes.add(
        start_process(
            tidemark("run", str(DEFAULT), "--set", "agent.gain=7", "--out", str(tmp_path / "bad"))
        )
    )
    assert proc.wait(timeout=60) == 2
    proc.close_output()
    assert "agent.gain" in proc.output
    assert not (tmp_path / "bad" / "manifest.json").exists()


def test_a_killed_world_leaves_a_repaired_recording_and_no_children(processes, tmp_path):
    out = tmp_path / "killed"
    config = tmp_path / "xdg"
    proc = processes.add(
        start_process(
            tidemark("run", str(DEFAULT), "--duration", "600", "--out", str(out)),
            env={"XDG_CONFIG_HOME": str(config)},
        )
    )
    world_log = out / "logs" / "world.log"
    line = wait_until(
        lambda: world_log.exists() and re.search(r"\(pid (\d+)\)", world_log.read_text()),
        90.0,
        message="the world ticking",
    )
    time.sleep(2.5)  # a couple of the recorder's flushes
    os.kill(int(line.group(1)), signal.SIGKILL)
    assert proc.wait(timeout=60) == 1, proc.output
    proc.close_output()
    manifest = read(out / "manifest.json")
    assert manifest["outcome"] == "failed" and manifest["recording"] == "repaired"
    world = next(p for p in children_of(manifest) if p["role"] == "world")
    assert world["exit_code"] == -signal.SIGKILL
    assert_all_ended(manifest)
    tables = temporal(load(out / "run.rrd"))
    assert len(tables["/world/cars/1"]) > 50  # the rows flushed before the kill


SET_DOWN_OFF_THE_TAPE = (
    "convoy.enabled=false",
    "cars=[{id = 1, start = {x_m = 1.4, y_m = 0.0, heading_deg = 90.0}}, "
    "{id = 2, start = {x_m = -1.4, y_m = 0.1, heading_deg = 0.0}}, "
    "{id = 3, start = {x_m = 0.0, y_m = 1.2, heading_deg = 180.0}}]",
)
"""Three cars set down 0.6–0.65 m outside the default ellipse."""


def test_lockstep_agents_hold_an_earlier_runs_map_as_in_process(processes, tmp_path):
    """Each agent process reads `estimate.prior` itself: cars set down off the tape head for
    it as in process, bit for bit, and not as without it."""
    earlier = tmp_path / "earlier"
    run_to_end(
        processes,
        "run",
        str(DEFAULT),
        "--duration",
        "60",
        "--seed",
        "500",
        "--in-process",
        "--no-record",
        "--out",
        str(earlier),
    )
    prior = f"estimate.prior={earlier / 'boundary_estimate.csv'}"
    common = [str(DEFAULT), "--duration", "10", "--seed", "12", "--no-record"]
    sets = [w for flag in (*SET_DOWN_OFF_THE_TAPE, prior) for w in ("--set", flag)]
    run_to_end(processes, "run", *common, *sets, "--out", str(tmp_path / "procs"))
    run_to_end(processes, "run", *common, *sets, "--in-process", "--out", str(tmp_path / "in"))
    alone = [w for flag in SET_DOWN_OFF_THE_TAPE for w in ("--set", flag)]
    run_to_end(processes, "run", *common, *alone, "--in-process", "--out", str(tmp_path / "none"))
    separate = (tmp_path / "procs" / "trajectory.csv").read_bytes()
    assert separate.count(b"\n") == 1 + 3 * 500
    assert separate == (tmp_path / "in" / "trajectory.csv").read_bytes()
    assert separate != (tmp_path / "none" / "trajectory.csv").read_bytes()
    for car in (1, 2, 3):  # each agent's own report
        report = read(tmp_path / "procs" / "parts" / f"agent-{car}.json")
        assert report["set_down_homed"] == 1, report
