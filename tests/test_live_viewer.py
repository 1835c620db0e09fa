"""`tidemark run --viewer`: the recording served live on 127.0.0.1 while run.rrd is written.

A real Rerun client connects to the URL the run prints: ``rerun --save live.rrd URL``, the
command line tool streaming what the server sends into a file (the viewer's own gRPC reader,
without a window). When the run closes its recording the server ends the stream and the client
saves. What the client got must be the whole recording: every entity path with as many rows as
in the run's file, which verifies. Every process is ended by its PID, every wait is bounded.
"""

from __future__ import annotations

import re
import signal
import socket
import sys
import time
from pathlib import Path

import pytest
from rrd_reading import rows_per_path
from zenoh_procs import OutputProcess, free_loopback_port, start_process

from deploy.cli import main as tidemark
from sim_world.rrd_files import rerun_cli, verify_recording

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "deploy" / "scenarios" / "default.toml"
LIVE = re.compile(r"watch it with: (?P<command>\S+ --connect (?P<url>rerun\+http://\S+/relay))")
URL = re.compile(r"^rerun\+http://127\.0\.0\.1:(?P<port>\d+)/relay$")
CARS = 2

pytestmark = pytest.mark.timeout(180)


def tidemark_process(*args: str) -> OutputProcess:
    return start_process([sys.executable, "-m", "deploy.cli", "--log-level", "info", *args])


def live_url(proc: OutputProcess, timeout_s: float) -> tuple[str, int]:
    """The URL (and its port) in the line that tells how to watch the run."""
    match = LIVE.search(proc.wait_for_line("watch it with:", timeout_s))
    assert match, proc.output
    url = match["url"]
    port = URL.match(url)
    assert port, url
    assert match["command"] == f"{Path(sys.executable).parent / 'rerun'} --connect {url}"
    return url, int(port["port"])


def watch(url: str, out: Path) -> OutputProcess:
    """A Rerun client streaming the live recording into `out` until the stream ends (its own
    server, which the tool always starts, on loopback and a free port)."""
    return start_process(
        [rerun_cli(), "--save", str(out), "--bind", "127.0.0.1", "--port"]
        + [str(free_loopback_port()), url]
    )


def listens_on_loopback_only(port: int) -> bool:
    """Whether every listening TCP socket on `port` is bound to 127.0.0.1 (/proc/net/tcp*)."""
    addresses = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.rsplit(":", 1)
            if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                addresses.append(address)
    return bool(addresses) and all(a == "0100007F" for a in addresses)


def the_same_recording(live: Path, written: Path) -> None:
    check = verify_recording(written)
    assert check.ok, check.output
    got, want = rows_per_path(live), rows_per_path(written)
    for car in range(1, CARS + 1):
        assert want[f"/world/cars/{car}"] > 0 and want[f"/cars/{car}/cusum/u"] > 0
    assert got == want


def test_an_in_process_run_is_served_live_while_its_file_is_written(tmp_path, processes):
    out = tmp_path / "run"
    run = processes.add(
        tidemark_process(
            "run",
            str(DEFAULT),
            "--in-process",
            "--viewer",
            "--out",
            str(out),
            "--duration",
            "3600",  # never reached: stopped below
            "--cars",
            str(CARS),
        )
    )
    url, port = live_url(run, timeout_s=60)
    assert listens_on_loopback_only(port)
    client = processes.add(watch(url, tmp_path / "live.rrd"))
    client.wait_for_line("Saving incoming log stream", 30)
    # Rows keep coming while the client is connected: two flushes after it started.
    seen = len([line for line in run.lines if "flushed through" in line])
    deadline = time.monotonic() + 60
    while len([line for line in run.lines if "flushed through" in line]) < seen + 2:
        assert run.poll() is None and time.monotonic() < deadline, run.output
        time.sleep(0.05)
    run.send_signal(signal.SIGTERM)
    assert run.wait(timeout=60) == 128 + signal.SIGTERM, run.output
    assert client.wait(timeout=30) == 0, client.output
    assert "Log stream disconnected" in client.output
    the_same_recording(tmp_path / "live.rrd", out / "run.rrd")


def test_a_fleet_run_is_served_live_from_the_world_process(tmp_path, processes):
    out = tmp_path / "fleet"
    port = free_loopback_port()
    launcher = processes.add(
        tidemark_process(
            "run",
            str(DEFAULT),
            "--viewer-port",
            str(port),
            "--out",
            str(out),
            "--duration",
            "4",
            "--cars",
            str(CARS),
        )
    )
    url, printed_port = live_url(launcher, timeout_s=90)
    assert printed_port == port and listens_on_loopback_only(port)
    client = processes.add(watch(url, tmp_path / "live.rrd"))
    assert launcher.wait(timeout=120) == 0, launcher.output
    assert client.wait(timeout=30) == 0, client.output
    the_same_recording(tmp_path / "live.rrd", out / "run.rrd")
    assert (out / "logs" / "world.log").read_text().count(f"live at {url}") == 1


def test_viewer_options_that_cannot_work_are_refused(tmp_path, capsys):
    common = ["run", str(DEFAULT), "--in-process", "--duration", "1", "--out", str(tmp_path)]
    assert tidemark([*common, "--viewer", "--no-record"]) == 2
    assert "cannot go with --no-record" in capsys.readouterr().err


def test_a_taken_viewer_port_is_refused(tmp_path, capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        common = ["run", str(DEFAULT), "--in-process", "--duration", "1", "--out", str(tmp_path)]
        assert tidemark([*common, "--viewer-port", str(port)]) == 2
    assert f"--viewer-port {port}: cannot listen on 127.0.0.1" in capsys.readouterr().err
    assert not (tmp_path / "run.rrd").exists()
