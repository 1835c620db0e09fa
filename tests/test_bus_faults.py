"""Faults reported (issue 15), real fleets on loopback: a part that dies makes the run end
"degraded" (exit code `EXIT_DEGRADED`) and says which and when; a killed station leaves the
cars driving, a killed world fails the run, a SIGKILLed launcher leaves no part behind; a
killed router is started again on its port, and a killed agent with ``--restart agents``."""

from __future__ import annotations

import json
import os
import re
import signal
import time
from contextlib import suppress
from pathlib import Path

import numpy as np
import pytest
from zenoh_procs import REPO_ROOT, hold_up, is_alive, start_process, tidemark, wait_until

from deploy.launcher import EXIT_DEGRADED

pytestmark = pytest.mark.realtime  # realtime fleets: their figures depend on the host's load

DEFAULT = REPO_ROOT / "deploy" / "scenarios" / "default.toml"
START_S = 90.0


def line_in(path: Path, pattern: str) -> re.Match | None:
    try:
        return re.search(pattern, path.read_text())
    except OSError:
        return None


def ticking_realtime_run(processes, out: Path, duration_s: float):
    """A realtime `tidemark run` of the default scenario into `out`, once its world ticks."""
    launcher = processes.add(
        start_process(
            tidemark(
                *("run", str(DEFAULT), "--duration", str(duration_s), "--clock", "realtime"),
                *("--no-record", "--out", str(out)),
            )
        )
    )
    world_log = out / "logs" / "world.log"
    wait_until(lambda: line_in(world_log, r"tidemark sim:"), START_S, message="the world ticks")
    return launcher


def children_of(pid: int) -> list[int]:
    """The processes whose parent is `pid` (from /proc)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry))
    return found


def run_killing_agent_2(processes, out: Path, *run_args: str) -> tuple[str, dict]:
    """`tidemark run` of the default scenario with `run_args`, car 2's agent SIGKILLed once
    the world ticks; the launcher's output and the run's manifest."""
    launcher = processes.add(
        start_process(tidemark("run", str(DEFAULT), *run_args, "--no-record", "--out", str(out)))
    )
    agent_log, world_log = out / "logs" / "agent-2.log", out / "logs" / "world.log"
    pid = int(wait_until(lambda: line_in(agent_log, r"\(pid (\d+)\)"), START_S).group(1))
    wait_until(lambda: line_in(world_log, r"tidemark sim:"), START_S, message="the world ticks")
    os.kill(pid, signal.SIGKILL)
    assert launcher.wait(timeout=120) == EXIT_DEGRADED, launcher.output
    launcher.close_output()
    return launcher.output, json.loads((out / "manifest.json").read_text())


def test_a_part_killed_mid_run_makes_the_run_end_degraded(processes, tmp_path):
    output, manifest = run_killing_agent_2(
        processes, tmp_path, "--duration", "20", "--tick-timeout", "0.5"
    )
    assert "ended degraded: agent-2" in output
    assert manifest["outcome"] == "degraded"
    [fault] = manifest["faults"]
    assert fault["part"] == "agent-2" and fault["exit_code"] == -signal.SIGKILL
    assert fault["after_s"] > 0
    assert_no_child_alive(manifest)
    # Its car stood on the track from then on: an obstacle in the metrics, and out of the
    # convoy's gaps from its leaving on.
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    car = metrics["cars"]["2"]
    assert car["obstacle"] and 0 < car["without_agent_s"] <= 20.0, car
    assert "obstacle" not in metrics["cars"]["1"]
    gaps = metrics["fleet"]["gaps"]
    steps = metrics["fleet"]["steps"]
    excluded = gaps["1_2"]["steps_without_agent"]
    assert 0 < excluded == gaps["2_3"]["steps_without_agent"] <= steps
    assert ("mean_m" in gaps["1_2"]) == (excluded < steps), gaps
    # ... and car 3 follows car 1 across it: that gap is measured over the same steps.
    assert metrics["fleet"]["gaps_across_absent"]["1_3"]["steps"] == excluded


def test_a_killed_launcher_leaves_no_part_behind(processes, tmp_path):
    launcher = ticking_realtime_run(processes, tmp_path, 600.0)
    parts = children_of(launcher.pid)
    assert len(parts) == 6, parts  # router, station, three agents, world
    launcher.send_signal(signal.SIGKILL)
    launcher.wait(timeout=10)
    launcher.close_output()
    deadline = time.monotonic() + 30.0
    while any(is_alive(p) for p in parts) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert_none_alive(parts)


def child_running(launcher_pid: int, command: str) -> int:
    """The PID of the launcher's child that runs `tidemark COMMAND` (router, station, sim)."""
    for pid in children_of(launcher_pid):
        with suppress(OSError):
            if command.encode() in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0"):
                return pid
    raise AssertionError(f"no {command} among the children of {launcher_pid}")


def kill_in_a_realtime_run(processes, out: Path, command: str, duration_s: float):
    """A realtime `tidemark run` of the default scenario whose child running `command` is
    SIGKILLed 2 s after the world ticks; the launcher's exit code and output, the run's
    manifest, and the PIDs of every part it had."""
    launcher = ticking_realtime_run(processes, out, duration_s)
    time.sleep(2.0)  # the cars' first crossings
    parts = children_of(launcher.pid)
    os.kill(child_running(launcher.pid, command), signal.SIGKILL)
    code = launcher.wait(timeout=duration_s + 60)
    launcher.close_output()
    return code, launcher.output, json.loads((out / "manifest.json").read_text()), parts


def assert_none_alive(parts: list[int]) -> None:
    alive = [p for p in parts if is_alive(p)]
    for p in alive:  # do not leave them to the next test
        os.kill(p, signal.SIGKILL)
    assert not alive, f"parts outlived their run: {alive}"


def assert_no_child_alive(manifest: dict) -> None:
    """No process the launcher started (a replacement too, by the manifest's PIDs) outlived
    the run."""
    assert_none_alive([child["pid"] for child in manifest["processes"]])


def test_a_killed_station_ends_a_realtime_run_degraded_with_the_cars_driving_on(
    processes, tmp_path
):
    code, output, manifest, parts = kill_in_a_realtime_run(processes, tmp_path, "station", 10.0)
    assert code == EXIT_DEGRADED, output
    assert "ended degraded: station" in output
    assert manifest["outcome"] == "degraded"
    [fault] = manifest["faults"]
    assert fault["part"] == "station" and fault["exit_code"] == -signal.SIGKILL
    assert_none_alive(parts)
    # Without camera frames and the fleet's estimate the agents steer on their sensors alone.
    driving = driving_at_the_end(tmp_path / "trajectory.csv")
    assert all(share >= 0.9 for share in driving.values()), driving


def test_a_killed_agent_ends_a_realtime_run_degraded_and_leaves_no_part_behind(processes, tmp_path):
    code, output, manifest, parts = kill_in_a_realtime_run(processes, tmp_path, "agent", 10.0)
    assert code == EXIT_DEGRADED, output
    [fault] = manifest["faults"]
    assert fault["part"].startswith("agent-") and fault["exit_code"] == -signal.SIGKILL
    assert f"ended degraded: {fault['part']}" in output
    assert_none_alive(parts)
    assert_no_child_alive(manifest)
    # Its car stands where it was, an obstacle in the metrics; the others drive on.
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    dead = fault["part"].removeprefix("agent-")
    assert metrics["cars"][dead]["obstacle"], metrics["cars"][dead]
    driving = driving_at_the_end(tmp_path / "trajectory.csv")
    assert all(share >= 0.9 for car, share in driving.items() if str(car) != dead), driving


def test_a_killed_world_fails_a_realtime_run_and_leaves_no_part_behind(processes, tmp_path):
    code, output, manifest, parts = kill_in_a_realtime_run(processes, tmp_path, "sim", 600.0)
    assert code == 1, output
    assert manifest["outcome"] == "failed"
    world = next(p for p in manifest["processes"] if p["role"] == "world")
    assert world["exit_code"] == -signal.SIGKILL
    assert_none_alive(parts)


def test_a_killed_router_is_started_again_and_the_cars_drive_on(processes, tmp_path):
    duration_s = 14.0
    launcher = ticking_realtime_run(processes, tmp_path, duration_s)
    time.sleep(3.0)  # the cars' first crossings
    os.kill(child_running(launcher.pid, "router"), signal.SIGKILL)
    assert launcher.wait(timeout=duration_s + 60) == EXIT_DEGRADED, launcher.output
    launcher.close_output()
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    again = f"starting it again on {manifest['router_endpoint']}"
    assert again in launcher.output, launcher.output
    assert manifest["outcome"] == "degraded"
    [fault] = manifest["faults"]
    assert fault["part"] == "router" and fault["exit_code"] == -signal.SIGKILL
    assert fault["replaced_by"] == "router-2"
    assert (tmp_path / "logs" / "router-2.log").exists()
    assert_no_child_alive(manifest)  # the new router too
    # Every part reconnected and declared itself anew, and every car drives on its agent's
    # commands again (a car without them stands: its firmware's command timeout).
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    events = [(e["part"], e["event"]) for e in metrics["fleet"]["presence_events"]]
    for part in ("station", "car/1", "car/2", "car/3"):
        assert events.index((part, "left")) < events.index((part, "joined")), events
    driving = driving_at_the_end(tmp_path / "trajectory.csv")
    assert all(share >= 0.9 for share in driving.values()), driving


def test_a_killed_agent_is_started_again_with_restart_agents(processes, tmp_path):
    output, manifest = run_killing_agent_2(
        processes, tmp_path, "--duration", "15", "--clock", "realtime", "--restart", "agents"
    )
    assert "starting car 2's agent again" in output, output
    world_log = tmp_path / "logs" / "world.log"
    assert manifest["outcome"] == "degraded"
    [fault] = manifest["faults"]
    assert fault["part"] == "agent-2" and fault["replaced_by"] == "agent-2-restart-1"
    assert_no_child_alive(manifest)
    report = json.loads((tmp_path / "parts" / "agent-2-restart-1.json").read_text())
    assert report["health"]["handler_errors"] == 0, report
    # The new agent took car 2 up again (it stood while none drove it): it drove on its
    # commands for most of the run, to the end. Tracking from where the car stood is not
    # promised (docs/processes.md).
    assert "car/2 joined" in world_log.read_text()
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    driven = {c: metrics["cars"][c]["distance_driven_m"] for c in ("1", "2")}
    assert driven["2"] > 0.5 * driven["1"], driven
    driving = driving_at_the_end(tmp_path / "trajectory.csv")
    assert all(share >= 0.9 for share in driving.values()), driving


def driving_at_the_end(trajectory: Path, last_s: float = 5.0) -> dict[int, float]:
    """Per car, the share of the run's last `last_s` seconds it drove (speed above 0.1 m/s)."""
    rows = np.genfromtxt(trajectory, delimiter=",", names=True)
    last = rows[rows["t"] >= rows["t"].max() - last_s]
    return {int(c): float(np.mean(last[last["car"] == c]["speed"] > 0.1)) for c in (1, 2, 3)}


def test_a_world_that_stood_two_seconds_slips_its_clock_and_counts_no_part_gone(
    processes, tmp_path
):
    """SIGSTOP of the world for 2 s in a realtime run (longer than the session's lease: the
    router drops its link, and its view of every other part's token goes): the world notes
    its own stall, slips its clock instead of driving the missed steps blind, and books the
    tokens that went as "out of reach", not as parts gone — no car an obstacle."""
    launcher = ticking_realtime_run(processes, tmp_path, 12.0)
    time.sleep(3.0)
    hold_up(child_running(launcher.pid, "sim"), 2.0)
    assert launcher.wait(timeout=90) == 0, launcher.output
    launcher.close_output()
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["outcome"] == "finished" and manifest["faults"] == []
    fleet = json.loads((tmp_path / "metrics.json").read_text())
    stalls = fleet["fleet"]["world_stalls"]
    assert max(stall["wall_s"] for stall in stalls) >= 1.9, stalls
    assert fleet["fleet"]["world_clock_slipped_s"] >= 1.5, fleet["fleet"]
    events = [(e["part"], e["event"]) for e in fleet["fleet"]["presence_events"]]
    assert all(event in ("out of reach", "back in reach") for _, event in events), events
    for part in {p for p, _ in events}:
        assert events.count((part, "out of reach")) == events.count((part, "back in reach"))
    for car in ("1", "2", "3"):
        assert "obstacle" not in fleet["cars"][car], fleet["cars"][car]
        assert fleet["cars"][car]["lost_events"] == 0, fleet["cars"][car]
    driving = driving_at_the_end(tmp_path / "trajectory.csv")
    assert all(share >= 0.9 for share in driving.values()), driving


def test_an_agent_that_stood_says_so_in_the_runs_metrics(processes, tmp_path):
    """SIGSTOP of car 2's agent for 0.3 s in a realtime run: longer than its car's turn timeout,
    so its car drove on its firmware's rules meanwhile (docs/processes.md, "An agent that
    stands"); the agent's stall watch notes it, metrics.json lists it under the agent, and its
    catch-up loses no telemetry row at the router."""
    launcher = ticking_realtime_run(processes, tmp_path, 8.0)
    time.sleep(3.0)  # the cars on the edge
    hold_up(agent_of_car(launcher.pid, 2), 0.3)
    assert launcher.wait(timeout=60) == 0, launcher.output
    launcher.close_output()
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    part = metrics["processes"]["agent-2"]
    stood = [s for s in part["stalls"] if s["wall_s"] >= 0.3]
    assert stood and part["stall_count"] >= len(stood), part["stalls"]
    assert all(0.0 < s["sim_time_s"] < 8.0 for s in stood), stood
    # Its catch-up's telemetry passed the router's cap whole (the batches 20 ms apart at least).
    rows = {car: m["telemetry_rows"] for car, m in metrics["cars"].items()}
    assert rows["2"] >= rows["1"] - 5, rows
    capped = metrics["routers"]["router"]["capped_by_key"]  # its late commands may be
    assert not [key for key in capped if key.endswith("/telemetry")], capped


def agent_of_car(launcher_pid: int, car: int) -> int:
    """The PID of the launcher's child that runs car `car`'s agent."""
    for pid in children_of(launcher_pid):
        with suppress(OSError):
            args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            if b"agent" in args and args[args.index(b"--car") + 1] == str(car).encode():
                return pid
    raise AssertionError(f"no agent of car {car} among the children of {launcher_pid}")
