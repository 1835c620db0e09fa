"""Helpers for process-level Zenoh tests: free ports, routers and clients as real processes.

Every process is started with `subprocess` (never forked after `zenoh.open`, DESIGN principle 5)
in its own process group, its merged stdout/stderr read line by line on a thread so a test can
wait for a line with a timeout (`OutputProcess.wait_for_line`). `stop_process` ends a process by
its PID: SIGTERM, a grace period, then SIGKILL to its whole process group. `Processes` keeps every
process a test starts and ends them all, even when the test fails.

Everything listens on and connects to 127.0.0.1 only.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import suppress
from pathlib import Path
from typing import Any, TypeVar

from tidemark.loopback import free_loopback_port as free_loopback_port  # for the tests

REPO_ROOT = Path(__file__).resolve().parent.parent
LISTENING = "tidemark router listening on"

T = TypeVar("T")


def tidemark(*args: str) -> list[str]:
    """The command line of `tidemark ARGS` as the launcher runs its parts: this interpreter,
    the package's own entry point."""
    return [sys.executable, "-m", "deploy.cli", *args]


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def wait_until(
    predicate: Callable[[], T], timeout_s: float, interval_s: float = 0.02, message: str = ""
) -> T:
    """Poll `predicate` until it returns something truthy (returned); TimeoutError after
    `timeout_s` seconds."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise TimeoutError(f"not true within {timeout_s} s: {message or predicate}")
        time.sleep(interval_s)


class OutputProcess(subprocess.Popen):
    """A process in its own process group whose stdout and stderr are collected as lines."""

    def __init__(self, args: Sequence[str], **kwargs: Any) -> None:
        env = {**os.environ, "PYTHONUNBUFFERED": "1", **kwargs.pop("env", {})}
        super().__init__(
            list(args),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            # Its own process group (pgid == pid) in the test's session: a session of its own
            # would be a scheduling group of its own too (Linux autogroups), slowing the
            # fleet's wake-up chain (deploy/launcher.py).
            process_group=0,
            cwd=kwargs.pop("cwd", REPO_ROOT),
            env=env,
            **kwargs,
        )
        self._lines: list[str] = []
        self._eof = False
        self._changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, name=f"output-{self.pid}", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.stdout is not None
        for line in self.stdout:
            with self._changed:
                self._lines.append(line.rstrip("\n"))
                self._changed.notify_all()
        with self._changed:
            self._eof = True
            self._changed.notify_all()

    @property
    def lines(self) -> list[str]:
        with self._changed:
            return list(self._lines)

    @property
    def output(self) -> str:
        return "\n".join(self.lines)

    def wait_for_line(self, text: str, timeout_s: float) -> str:
        """The first line containing `text`; TimeoutError (with the output so far) after
        `timeout_s` seconds or when the output ends without one."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while True:
                for line in self._lines:
                    if text in line:
                        return line
                remaining = deadline - time.monotonic()
                if self._eof or remaining <= 0:
                    state = "ended" if self._eof else f"not within {timeout_s} s"
                    raise TimeoutError(
                        f"pid {self.pid}: no line with {text!r} ({state}); output:\n"
                        + "\n".join(self._lines)
                    )
                self._changed.wait(remaining)

    def close_output(self, timeout_s: float = 2.0) -> None:
        """Join the reader thread (the process has ended, so its output reaches EOF)."""
        self._reader.join(timeout_s)


def start_process(args: Sequence[str], **kwargs: Any) -> OutputProcess:
    return OutputProcess(args, **kwargs)


def router_command(port: int) -> list[str]:
    return [sys.executable, "-m", "deploy.cli", "router", "--listen", endpoint(port)]


def start_router(port: int, timeout_s: float = 10.0) -> OutputProcess:
    """``tidemark router`` on 127.0.0.1:`port`, returned once it prints its listening line.

    If it does not, the process is stopped and TimeoutError raised with its output."""
    proc = start_process(router_command(port))
    try:
        proc.wait_for_line(LISTENING, timeout_s)
    except BaseException:
        stop_process(proc)
        raise
    return proc


def start_python(script: str, *args: str) -> OutputProcess:
    """``python -c script args...`` (a tiny client written inline in a test)."""
    return start_process([sys.executable, "-c", script, *args])


def stop_process(proc: subprocess.Popen, grace_s: float = 3.0) -> int | None:
    """End `proc` by its PID: SIGTERM (and SIGCONT, in case it is stopped), up to `grace_s`
    seconds to exit, then SIGKILL to its process group; returns its exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)  # Popen.send_signal: no-op once the process is reaped
        proc.send_signal(signal.SIGCONT)
        with suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=grace_s)
    # The group is named by the leader's PID (process_group=0); this also ends anything it
    # started. ProcessLookupError: the group is already empty.
    with suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=grace_s)
    if isinstance(proc, OutputProcess):
        proc.close_output()
    return proc.returncode


def hold_up(pid: int, for_s: float) -> None:
    """Stop a process for `for_s` wall seconds, as a busy machine would, then let it go on."""
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(for_s)
    finally:
        os.kill(pid, signal.SIGCONT)


def is_alive(pid: int) -> bool:
    """Whether a process with this PID exists (zombies included)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


class Processes:
    """Every process a test starts; `stop_all` ends them, `still_alive` lists any left."""

    def __init__(self) -> None:
        self.started: list[subprocess.Popen] = []

    def add(self, proc: T) -> T:
        self.started.append(proc)  # type: ignore[arg-type]
        return proc

    def router(self, port: int, timeout_s: float = 10.0) -> OutputProcess:
        return self.add(start_router(port, timeout_s))

    def python(self, script: str, *args: str) -> OutputProcess:
        return self.add(start_python(script, *args))

    def stop_all(self, grace_s: float = 3.0) -> None:
        for proc in reversed(self.started):
            stop_process(proc, grace_s)

    def still_alive(self) -> list[int]:
        return [p.pid for p in self.started if p.poll() is None or is_alive(p.pid)]
