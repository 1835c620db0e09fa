"""The children of one run: each part started in a process group of its own (on its host,
through the host's launch prefix, on a run across hosts), stopped by PID, and, when one exits
mid-run, what replaces it (deploy/launcher.py supervises them)."""

from __future__ import annotations

import ctypes
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path

from deploy import stop_request
from deploy.cli_parser import ROUTER_LISTENING
from deploy.hosts import Host, RouterSeat
from tidemark.membership import EXIT_INJECTED

log = logging.getLogger(__name__)

ROUTER_START_S = 20.0
"""Longest wait for the router to accept connections [s]."""
ROUTER_RESTARTS = 3
"""A router that exits during a run is started again on the same port (the parts, Zenoh
clients, reconnect by themselves) this many times at most; then the fleet stops."""
AGENT_RESTARTS = 3
"""With ``--restart agents``: a car's agent that fails (any exit but 0 and an injected
outage's) is started again this many times at most."""
GRACE_S = 5.0
"""Time a child has to exit after SIGTERM before its process group is killed [s]."""
POLL_S = 0.05
PR_SET_PDEATHSIG = 1
# Looked up here, not in the child between fork and exec.
_prctl = ctypes.CDLL(None, use_errno=True).prctl if sys.platform == "linux" else None


@dataclass
class Child:
    """One process the launcher started."""

    name: str
    role: str
    command: list[str]
    proc: subprocess.Popen
    car_id: int | None = None
    killed: bool = False
    host: str | None = None
    """The host it runs on, on a run across hosts (``--hosts``)."""

    @property
    def pid(self) -> int:
        return self.proc.pid


def planned_exit(child: Child) -> bool:
    """Whether `child` ended as its ``--agent-outage`` asked (an injected exit)."""
    return child.role == "agent" and child.proc.returncode == EXIT_INJECTED


def accepts(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.settimeout(0.2)
        return sock.connect_ex(("127.0.0.1", port)) == 0


def die_with_parent() -> None:
    """In a child before it runs: SIGTERM to it when the launcher dies (Linux
    ``PR_SET_PDEATHSIG``), so a killed launcher leaves no part behind."""
    if _prctl is not None:
        _prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class Fleet:
    """The children of one run, started and stopped together."""

    def __init__(self, out_dir: Path):
        self.out_dir = out_dir
        self.children: list[Child] = []
        (out_dir / "logs").mkdir(parents=True, exist_ok=True)
        (out_dir / "parts").mkdir(parents=True, exist_ok=True)

    def start(
        self,
        name: str,
        role: str,
        args: list[str],
        car_id: int | None = None,
        host: Host | None = None,
    ) -> Child:
        """Part `name` started (on `host`, through its launch prefix, when one is given)."""
        command = [*host.launch] if host is not None else []
        command += (
            [*host.command] if host and host.command else [sys.executable, "-m", "deploy.cli"]
        )
        command += [*args, "--report", str(self.out_dir / "parts" / f"{name}.json")]
        with open(self.out_dir / "logs" / f"{name}.log", "w") as log_file:
            proc = subprocess.Popen(
                command,
                stdin=subprocess.DEVNULL,
                stdout=log_file,
                stderr=subprocess.STDOUT,
                # Its own process group, out of reach of the tty's ^C, but in the launcher's
                # session: a session of its own would also be a scheduling group of its own
                # (Linux autogroups), and the fleet's wake-up chain ran 10-20 % slower so.
                process_group=0,
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
                preexec_fn=die_with_parent,
            )
        child = Child(name, role, command, proc, car_id, host=host.name if host else None)
        self.children.append(child)
        log.info("started %s (pid %d)%s", name, proc.pid, f" on {host.name}" if host else "")
        return child

    def stop(self, children: list[Child] | None = None, grace_s: float = GRACE_S) -> None:
        """SIGTERM each running child, wait up to `grace_s`, then SIGKILL their groups."""
        children = self.children if children is None else children
        for child in children:
            if child.proc.poll() is None:
                with suppress(ProcessLookupError):
                    child.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for child in children:
            with suppress(subprocess.TimeoutExpired):
                child.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        for child in children:
            if child.proc.poll() is None:
                child.killed = True
                log.warning(
                    "%s (pid %d) did not stop within %.1f s: killed", child.name, child.pid, grace_s
                )
            # The group also holds anything the child started; empty groups raise.
            with suppress(ProcessLookupError, PermissionError):
                os.killpg(child.pid, signal.SIGKILL)
            with suppress(subprocess.TimeoutExpired):
                child.proc.wait(timeout=grace_s)

    def records(self) -> list[dict]:
        return [
            {
                "name": c.name,
                "role": c.role,
                "car_id": c.car_id,
                "pid": c.pid,
                "exit_code": c.proc.returncode,
                "killed_after_grace": c.killed,
                "host": c.host,
                "command": c.command,
            }
            for c in self.children
        ]


class StartUpStopped(Exception):
    """A stop signal was noted while the fleet was starting."""


def stop_starting(stop: stop_request.StopRequest) -> None:
    """Between two parts of the start: stop now if a stop signal was noted."""
    if stop.signal is not None:
        raise StartUpStopped


class Replacements:
    """What replaces a part that exits mid-run: a router, on its host and port (its parts
    reconnect by themselves), up to `ROUTER_RESTARTS` times each; with ``--restart agents`` a
    car's agent that failed, up to `AGENT_RESTARTS` times a car. Nothing else."""

    def __init__(
        self,
        fleet: Fleet,
        routers: Sequence[RouterSeat],
        part_args: Callable[[Host | None], list[str]],
        car_hosts: Mapping[int, Host | None],
        restart_agents: bool,
        stop: stop_request.StopRequest,
        router_args: Sequence[str] = (),
    ):
        self.fleet = fleet
        self.routers = list(routers)
        self.router_args = list(router_args)
        self.part_args = part_args
        self.car_hosts = car_hosts
        self.restart_agents = restart_agents
        self.stop = stop
        self.router_starts: dict[str, int] = {}
        """Starts so far, per router seat."""
        self.seat_of: dict[str, RouterSeat] = {}
        """The seat of each router started, by part name."""
        self.agents: dict[int, int] = {}
        """Restarts so far, per car."""

    def start_routers(self) -> None:
        """Every router, the hub first, each once it is listening."""
        for seat in self.routers:
            self.start_router(seat)

    def start_router(self, seat: RouterSeat) -> Child:
        """The router of `seat` (`router`, then `router-2`, …), once it is listening: on this
        machine once its port accepts connections, on another host once it has said so."""
        n = self.router_starts.get(seat.name, 0) + 1
        self.router_starts[seat.name] = n
        name = seat.name if n == 1 else f"{seat.name}-{n}"
        args = ["router", *seat.options, *self.router_args]
        router = self.fleet.start(name, "router", args, host=seat.host)
        self.seat_of[name] = seat
        log_path = self.fleet.out_dir / "logs" / f"{name}.log"
        here = seat.host is None or seat.host.local
        deadline = time.monotonic() + ROUTER_START_S
        while not (accepts(seat.port) if here else _says_listening(log_path)):
            if self.stop.signal is not None:
                raise StartUpStopped
            if router.proc.poll() is not None or time.monotonic() > deadline:
                where = f" on host {seat.host.name}" if seat.host else ""
                raise RuntimeError(
                    f"the router did not start on {seat.parts_connect}{where}; see logs/{name}.log"
                )
            time.sleep(POLL_S)
        return router

    def replace(self, child: Child) -> Child | None:
        """The part started in place of `child`, which has exited; None when nothing is."""
        if child.role == "router":
            return self._router_again(self.seat_of[child.name])
        failed = child.proc.returncode != 0 and not planned_exit(child)
        if child.role == "agent" and failed and self.restart_agents:
            return self._agent_again(child.car_id)
        return None

    def _router_again(self, seat: RouterSeat) -> Child | None:
        if self.router_starts[seat.name] > ROUTER_RESTARTS:
            return None
        print(
            f"tidemark: the router exited; starting it again on {seat.parts_connect}",
            file=sys.stderr,
        )
        try:
            return self.start_router(seat)
        except (RuntimeError, StartUpStopped) as exc:
            print(f"tidemark: {exc or 'stopped while the router restarted'}", file=sys.stderr)
            return None

    def _agent_again(self, car_id: int) -> Child | None:
        n = self.agents.get(car_id, 0) + 1
        if n > AGENT_RESTARTS:
            return None
        self.agents[car_id] = n
        print(f"tidemark: starting car {car_id}'s agent again", file=sys.stderr)
        host = self.car_hosts.get(car_id)
        args = ["agent", "--car", str(car_id), *self.part_args(host)]
        return self.fleet.start(f"agent-{car_id}-restart-{n}", "agent", args, car_id, host)


def _says_listening(log_path: Path) -> bool:
    """Whether a router's log holds its line ``tidemark router listening on …``."""
    try:
        return ROUTER_LISTENING in log_path.read_text(errors="replace")
    except OSError:
        return False
