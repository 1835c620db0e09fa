"""A fleet across two hosts (issue 19): the world and the station on one, the agents on the
other, a router on each, the routers linked over a veth pair between two network namespaces
the test makes itself (tests/netns_hosts.py; traffic only between them).

The launch is docs/security.md's recipe, "Across hosts", by hand, or `tidemark run --hosts` with
a hosts file naming the two namespaces (docs/hosts.md). Under the lockstep clock the
run's trajectories are those of the same run on one host (`tidemark run`), byte for byte,
open and secured (mutual TLS between the routers too).
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from netns_hosts import TwoHosts, available
from zenoh_procs import LISTENING, start_process, tidemark

from benchmarks.bus_flood import CONVOY3

pytestmark = pytest.mark.skipif(not available(), reason="needs root and ip netns")

FLEET = "hosts"
PORT = 7447  # each namespace has ports of its own
DURATION_S = 8.0
SEED = 5
RUN_TIMEOUT_S = 180.0
CUT_RUN_S, CUT_AT_S, CUT_S = 20.0, 8.0, 2.0


def scenario_args() -> list[str]:
    return [str(CONVOY3), "--fleet", FLEET, "--duration", str(DURATION_S), "--seed", str(SEED)]


def run_across(hosts: TwoHosts, processes, out: Path, secure: Path | None) -> Path:
    """The fleet on `hosts`; the world's output folder once it has ended."""
    world = start_across(hosts, processes, out, secure)
    assert world.wait(timeout=RUN_TIMEOUT_S) == 0, world.output
    return out


def start_across(
    hosts: TwoHosts, processes, out: Path, secure: Path | None, realtime_s: float | None = None
):
    """The fleet on `hosts` (lockstep, or realtime for `realtime_s`), started; the world."""
    local = f"tcp/127.0.0.1:{PORT}"
    outward = f"tcp/{hosts.address['a']}:{PORT}"
    extra = ["--secure", str(secure)] if secure is not None else []
    loose = ["--allow-non-loopback"]
    routers = {
        "a": tidemark("router", "--listen", local, "--listen", outward, *loose, *extra),
        "b": tidemark("router", "--listen", local, "--connect", outward, *loose, *extra),
    }
    for host, command in routers.items():
        router = processes.add(start_process(hosts.command(host, command)))
        router.wait_for_line(LISTENING, 30.0)
    part = [*scenario_args(), "--connect", local, *extra]
    if realtime_s is not None:
        part += ["--clock", "realtime", "--duration", str(realtime_s)]
    processes.add(start_process(hosts.command("a", tidemark("station", *part))))
    for car in (1, 2, 3):
        agent = tidemark("agent", "--car", str(car), *part)
        processes.add(start_process(hosts.command("b", agent)))
    return processes.add(
        start_process(hosts.command("a", tidemark("sim", *part, "--out", str(out), "--no-record")))
    )


@pytest.fixture(scope="module")
def one_host_trajectory(tmp_path_factory) -> bytes:
    """The run on one host (`tidemark run`), once for the module."""
    out = tmp_path_factory.mktemp("one-host")
    done = subprocess.run(
        tidemark("run", *scenario_args(), "--out", str(out), "--no-record"),
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT_S,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    trajectory = (out / "trajectory.csv").read_bytes()
    assert len(trajectory.splitlines()) == 1 + 3 * round(DURATION_S * 50)
    return trajectory


def secure_folder(hosts: TwoHosts, folder: Path) -> Path:
    """The fleet's identities, its routers' certificate naming host a's address."""
    made = subprocess.run(
        tidemark("secure", "init", str(folder), *scenario_args()[:3])
        + ["--router-host", hosts.address["a"]],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert made.returncode == 0, made.stderr
    return folder


def test_a_lockstep_run_across_two_hosts_by_hand_is_the_one_host_run(
    tmp_path, processes, one_host_trajectory
):
    with TwoHosts() as hosts:
        across = run_across(hosts, processes, tmp_path / "across", None)
        processes.stop_all()
    assert (across / "trajectory.csv").read_bytes() == one_host_trajectory


def hosts_file(hosts: TwoHosts, path: Path) -> Path:
    """The two namespaces as a `--hosts` file: the world and the station on a, the cars on b."""
    text = ""
    for host, name, parts in (("a", "base", '["world", "station"]'), ("b", "cars", '["cars"]')):
        launch = ", ".join(f'"{word}"' for word in hosts.command(host, []))
        text += f'[[hosts]]\nname = "{name}"\naddress = "{hosts.address[host]}"\n'
        text += f"launch = [{launch}]\nparts = {parts}\n\n"
    path.write_text(text)
    return path


@pytest.mark.process
@pytest.mark.parametrize("secured", [False, True], ids=["open", "secured"])
def test_tidemark_run_hosts_starts_the_fleet_across_two_hosts_as_the_one_host_run(
    tmp_path, one_host_trajectory, secured
):
    out = tmp_path / "across"
    with TwoHosts() as hosts:
        extra = ["--secure", str(secure_folder(hosts, tmp_path / "secure"))] if secured else []
        command = tidemark(
            "run",
            *scenario_args(),
            "--hosts",
            str(hosts_file(hosts, tmp_path / "hosts.toml")),
            "--out",
            str(out),
            "--no-record",
            *extra,
        )
        done = subprocess.run(command, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (out / "trajectory.csv").read_bytes() == one_host_trajectory
    manifest = json.loads((out / "manifest.json").read_text())
    where = {p["name"]: p["host"] for p in manifest["processes"]}
    assert where == {
        "router-base": "base",
        "router-cars": "cars",
        "station": "base",
        "agent-1": "cars",
        "agent-2": "cars",
        "agent-3": "cars",
        "world": "base",
    }
    assert all(p["exit_code"] == 0 and not p["killed_after_grace"] for p in manifest["processes"])
    assert [h["name"] for h in manifest["hosts"]] == ["base", "cars"]
    assert manifest["router_endpoint"] == ("tls" if secured else "tcp") + "/127.0.0.1:7447"


def test_a_realtime_fleet_survives_the_link_between_its_hosts_cut_for_2_s(tmp_path, processes):
    """The cable between the hosts out for 2 s: the routers' link goes after its 1 s lease,
    the world sees every agent leave; the cars stop by their watchdog; the link back, the
    agents rejoin at once and the cars drive on. (Whether a car finds the tape again after
    its watchdog drove it off is issue 14's question, not this test's: docs/security.md.)"""
    with TwoHosts() as hosts:
        out = tmp_path / "cut"
        world = start_across(hosts, processes, out, None, realtime_s=CUT_RUN_S)
        world.wait_for_line("tidemark sim:", 90.0)  # its first step is out
        time.sleep(CUT_AT_S)  # the realtime clock: wall seconds are simulated ones
        hosts.cut(CUT_S)
        assert world.wait(timeout=RUN_TIMEOUT_S) == 0, world.output
        assert [p.args for p in processes.started if p.poll() is not None] == [world.args]
        processes.stop_all()
    metrics = json.loads((out / "metrics.json").read_text())
    events = metrics["fleet"]["presence_events"]
    table = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    for car in (1, 2, 3):
        (left,) = [
            e["sim_time_s"] for e in events if e["part"] == f"car/{car}" and e["event"] == "left"
        ]
        (back,) = [
            e["sim_time_s"] for e in events if e["part"] == f"car/{car}" and e["event"] == "joined"
        ]
        assert CUT_AT_S < left < back <= left + CUT_S + 1.0, events
        rows = table[table["car"] == car]
        assert np.any(rows["speed"][(rows["t"] > left) & (rows["t"] < back)] == 0.0), car
        after = rows[rows["t"] > back + 1.0]
        driven_m = np.sum(np.hypot(np.diff(after["x"]), np.diff(after["y"])))
        window_s = after["t"][-1] - after["t"][0]
        assert driven_m > 0.1 * window_s, (car, driven_m, window_s)  # a third of 0.3 m/s
