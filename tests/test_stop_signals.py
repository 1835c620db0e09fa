"""Ctrl-C and SIGTERM to `tidemark run`, in each phase of a run, and to a fleet part
(docs/processes.md).

Every phase of a run ends the same way: exit 128 + N, no traceback, every child the launcher started
ended by PID, and what exists written. Each test waits for the launcher's own log line of the
phase, freezes the launcher (SIGSTOP) so that the signal is pending before it takes another
step, sends the signal and lets it go on: the signal lands in that phase, not near it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest
from zenoh_procs import (
    REPO_ROOT,
    OutputProcess,
    Processes,
    free_loopback_port,
    is_alive,
    start_process,
    start_router,
)

from deploy import warm_up
from tidemark import jit_cache

DEFAULT = REPO_ROOT / "deploy" / "scenarios" / "default.toml"
PHASE_TIMEOUT_S = 120.0
MANY_CARS = 20
END_TIMEOUT_S = 60.0


def _launch(processes: Processes, out) -> OutputProcess:
    command = [sys.executable, "-m", "deploy.cli", "--log-level", "info", "run", str(DEFAULT)]
    command += ["--cars", "1", "--duration", "600", "--out", str(out)]
    return processes.add(start_process(command))


def _signal_in_phase(proc: OutputProcess, line: str, signum: int) -> None:
    proc.wait_for_line(line, PHASE_TIMEOUT_S)
    os.kill(proc.pid, signal.SIGSTOP)
    try:
        os.kill(proc.pid, signum)
    finally:
        os.kill(proc.pid, signal.SIGCONT)


def _ended(proc: OutputProcess) -> int:
    code = proc.wait(timeout=END_TIMEOUT_S)
    proc.close_output()
    assert "Traceback" not in proc.output, proc.output
    return code


def _manifest(out) -> dict:
    return json.loads((out / "manifest.json").read_text())


def _assert_children_ended(manifest: dict) -> list[str]:
    children = manifest["processes"]
    alive = [(p["name"], p["pid"]) for p in children if is_alive(p["pid"])]
    assert not alive, alive
    assert all(p["exit_code"] is not None for p in children), children
    return sorted(p["role"] for p in children)


def test_ctrl_c_while_the_kernels_warm_up_starts_nothing(processes, tmp_path):
    jit_cache.forget_warm(warm_up.compiled_package_dirs())  # so that this launch warms them
    out = tmp_path / "warm"
    proc = _launch(processes, out)
    _signal_in_phase(proc, "warming the compiled kernels", signal.SIGINT)
    assert _ended(proc) == 128 + signal.SIGINT, proc.output
    assert "tidemark: SIGINT: stopped" in proc.output
    assert "started router" not in proc.output
    assert not (out / "manifest.json").exists()


def test_ctrl_c_while_the_router_starts_stops_the_router(processes, tmp_path):
    out = tmp_path / "router"
    proc = _launch(processes, out)
    _signal_in_phase(proc, "started router", signal.SIGINT)
    assert _ended(proc) == 128 + signal.SIGINT, proc.output
    assert "SIGINT: stopping the fleet" in proc.output
    assert "did not start" not in proc.output  # the old report: a failure, not a stop
    manifest = _manifest(out)
    assert manifest["outcome"] == "stopped"
    assert _assert_children_ended(manifest) == ["router"]


def test_sigterm_while_the_agents_start_starts_no_more_of_them(processes, tmp_path):
    """A fleet of many cars stops between two agents' starts, not after the last: noted as
    the first agent starts (the launcher goes straight on to the next, so the signal lands a
    few agents later at most), neither the other agents nor the world start."""
    out = tmp_path / "parts"
    command = [sys.executable, "-m", "deploy.cli", "--log-level", "info", "run", str(DEFAULT)]
    command += ["--cars", str(MANY_CARS), "--duration", "600", "--no-record", "--out", str(out)]
    proc = processes.add(start_process(command))
    _signal_in_phase(proc, "started agent-1 ", signal.SIGTERM)
    assert _ended(proc) == 128 + signal.SIGTERM, proc.output
    assert "SIGTERM: stopping the fleet" in proc.output
    manifest = _manifest(out)
    assert manifest["outcome"] == "stopped"
    roles = _assert_children_ended(manifest)
    assert "world" not in roles
    assert 1 <= roles.count("agent") < MANY_CARS, roles


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_while_the_fleet_runs_stops_every_part(processes, tmp_path, signum):
    out = tmp_path / "running"
    proc = _launch(processes, out)
    _signal_in_phase(proc, "the fleet is running", signum)
    assert _ended(proc) == 128 + signum, proc.output
    manifest = _manifest(out)
    assert manifest["outcome"] == "stopped"
    assert _assert_children_ended(manifest) == ["agent", "router", "station", "world"]


def test_a_second_signal_during_teardown_changes_nothing(processes, tmp_path):
    out = tmp_path / "teardown"
    proc = _launch(processes, out)
    _signal_in_phase(proc, "the fleet is running", signal.SIGTERM)
    _signal_in_phase(proc, "SIGTERM: stopping the fleet", signal.SIGINT)
    assert _ended(proc) == 128 + signal.SIGTERM, proc.output
    manifest = _manifest(out)
    assert manifest["outcome"] == "stopped"
    assert not any(p["killed_after_grace"] for p in manifest["processes"])
    _assert_children_ended(manifest)


@pytest.mark.process
def test_a_forked_worker_of_a_command_dies_of_sigterm_without_a_traceback(tmp_path):
    """The suite's worker pool is forked from the command: its workers inherit the handler,
    and a pool's SIGTERM must end them the default way, not raise `Stopped` in them."""
    script = (
        "import multiprocessing, os, signal, sys, time\n"
        "from deploy import stop_request\n"
        "def work(ready):\n"
        "    ready.set()\n"
        "    time.sleep(30)\n"
        "with stop_request.raising():\n"
        "    fork = multiprocessing.get_context('fork')\n"
        "    ready = fork.Event()\n"
        "    child = fork.Process(target=work, args=(ready,))\n"
        "    child.start()\n"
        "    ready.wait(10)\n"  # a signal before the child runs Python is cleared by the fork
        "    os.kill(child.pid, signal.SIGTERM)\n"
        "    child.join(10)\n"
        "    print('child exit', child.exitcode)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert f"child exit {-signal.SIGTERM}" in done.stdout
    assert "Traceback" not in done.stderr and "Stopped" not in done.stderr


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "Ctrl-C"])
def test_a_fleet_part_stopped_by_a_signal_ends_cleanly_with_exit_0(processes, signum):
    """A part's normal end is a signal (the launcher's, or an operator's): it exits 0, not
    128 + N, as the run it belongs to does when cut short (docs/processes.md)."""
    router = processes.add(start_router(free_loopback_port()))
    os.kill(router.pid, signum)
    assert _ended(router) == 0, router.output
