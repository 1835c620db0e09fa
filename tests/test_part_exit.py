"""A fleet part ends at once, without the interpreter's teardown, and loses nothing it wrote
(deploy/part_exit.py): its exit code, its standard streams and its log, each to a file, where
Python buffers them in blocks."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from zenoh_procs import Processes, endpoint, free_loopback_port, wait_until

pytestmark = pytest.mark.process

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "deploy" / "scenarios" / "default.toml"
WAIT_S = 30.0

ENDS_AT_ONCE = """
import logging, sys
from deploy import part_exit
logging.basicConfig(filename=sys.argv[1], level=logging.INFO)
logging.getLogger("part").info("the last line it logged")
sys.stdout.write("the last words it printed")
sys.stderr.write("the last words it said")
part_exit.note_part()
part_exit.end_now(7)
print("after the end")
"""


def test_ending_at_once_keeps_the_code_the_streams_and_the_log(tmp_path):
    log, out, err = tmp_path / "part.log", tmp_path / "out.txt", tmp_path / "err.txt"
    with out.open("w") as stdout, err.open("w") as stderr:
        code = subprocess.run(
            [sys.executable, "-c", ENDS_AT_ONCE, str(log)],
            stdout=stdout,
            stderr=stderr,
            cwd=REPO,
            timeout=WAIT_S,
        ).returncode
    assert code == 7
    assert out.read_text() == "the last words it printed"
    assert err.read_text() == "the last words it said"
    assert "the last line it logged" in log.read_text()


def _agent(port: int, report: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        *("-m", "deploy.cli", "agent", str(DEFAULT), "--clock", "realtime"),
        *("--fleet", "part-exit", "--connect", endpoint(port), "--report", str(report)),
        *extra,
    ]


def test_an_agent_started_as_the_launcher_starts_it_ends_with_its_report_and_its_code(
    processes: Processes, tmp_path
):
    port = free_loopback_port()
    processes.router(port)
    # A bad car: the one-line error and exit 2, through a file as the launcher's logs are.
    log = tmp_path / "bad.log"
    with log.open("w") as sink:
        bad = subprocess.run(
            _agent(port, tmp_path / "bad.json", "--car", "9"),
            stdout=sink,
            stderr=subprocess.STDOUT,
            cwd=REPO,
            timeout=WAIT_S,
        )
    assert bad.returncode == 2
    assert "no car 9" in log.read_text()
    # A good one, stopped as the launcher stops it: exit 0, its report and its greeting kept.
    written = _agent_stopped_by(signal.SIGTERM, port, tmp_path)
    assert written["role"] == "agent" and written["car_id"] == 1 and written["exit_code"] == 0


def test_an_agent_hung_up_ends_as_one_stopped_by_sigterm(processes: Processes, tmp_path):
    """SIGHUP is what a part on another host gets when the launcher ends its ``ssh -tt``
    (docs/hosts.md): the agent writes its report and exits 0, as on SIGTERM."""
    port = free_loopback_port()
    processes.router(port)
    assert _agent_stopped_by(signal.SIGHUP, port, tmp_path)["exit_code"] == 0


def _agent_stopped_by(signum: int, port: int, tmp_path) -> dict:
    """Car 1's agent started, greeted, sent `signum`: asserted to exit 0; its report."""
    log, report = tmp_path / "agent.log", tmp_path / "agent.json"
    with log.open("w") as sink:
        agent = subprocess.Popen(
            _agent(port, report, "--car", "1"), stdout=sink, stderr=subprocess.STDOUT, cwd=REPO
        )
    try:
        wait_until(lambda: "joined fleet" in log.read_text(), WAIT_S, message="its greeting")
        agent.send_signal(signum)
        assert agent.wait(timeout=WAIT_S) == 0
    finally:
        if agent.poll() is None:
            agent.kill()
            agent.wait(timeout=WAIT_S)
    return json.loads(report.read_text())
