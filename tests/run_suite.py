"""`make test`: the realtime tier, and beside it the in-process tier on the CPU it leaves
idle; then the tier that starts processes (docs/testing.md, "Tiers at once").

The realtime tests (marker ``realtime``) run one at a time at the normal priority: their
figures — deadline misses, latencies, cars on the edge on the wall clock — depend on the host's
load. A realtime fleet keeps about 40 % of two cores busy, so the in-process tests (neither
``process`` nor ``realtime``: computation only, deterministic whatever the load, and no wait on
the wall clock but pytest's own timeout) run beside it over ``--workers`` processes in Linux's
idle scheduling class (``SCHED_IDLE``): the kernel gives them a core only when no
normal-priority process wants it. Once the realtime tests end, the tests that start processes
(lockstep fleets, routers, the command line: deterministic in what they check, but with
start-up waits and deadlines on the wall clock that a starved process could miss) run at the
normal priority, the in-process ones going on beside them in the idle class if not done.
Where the idle class cannot be had, the suite runs in two passes, the realtime one alone last.

Each pass writes to its own log and temporary folder; a pass's log is printed when it ends,
with its wall time. The exit code is the first failing pass's (0 if every pass passes). Every
wait is bounded: a pass still running after ``--timeout`` seconds is ended, with what it
started.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import suppress
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 1800.0
STOP_GRACE_S = 10.0
POLL_S = 0.5


def idle_class() -> None:
    """In a child before it runs: the idle scheduling class."""
    os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))


def idle_class_available() -> bool:
    """Whether this process may put a child in the idle class (a container may refuse it)."""
    check = "import os, sys; sys.exit(os.sched_getscheduler(0) != os.SCHED_IDLE)"
    try:
        probe = subprocess.run(
            [sys.executable, "-c", check], preexec_fn=idle_class, capture_output=True, timeout=30
        )
    except (subprocess.SubprocessError, OSError):
        return False
    return probe.returncode == 0


class Pass:
    """One `pytest` run of the suite, its output in a log file."""

    def __init__(self, name: str, args: list[str], folder: Path, idle: bool):
        self.name = name
        self.idle = idle
        slug = name.replace(" ", "-")
        self.log = folder / f"{slug}.log"
        basetemp = folder / f"{slug}-tmp"
        command = [sys.executable, "-m", "pytest", *args, f"--basetemp={basetemp}"]
        self.started = time.monotonic()
        self.ended: float | None = None
        with self.log.open("w") as sink:
            self.proc = subprocess.Popen(
                command,
                cwd=REPO,
                stdin=subprocess.DEVNULL,
                stdout=sink,
                stderr=subprocess.STDOUT,
                process_group=0,
                preexec_fn=idle_class if idle else None,
            )

    def poll(self) -> int | None:
        code = self.proc.poll()
        if code is not None and self.ended is None:
            self.ended = time.monotonic()
        return code

    def stop(self) -> None:
        """End the pass and whatever it started (its process group), by its PID."""
        with suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGTERM)
        try:
            self.proc.wait(timeout=STOP_GRACE_S)
        except subprocess.TimeoutExpired:
            with suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=STOP_GRACE_S)
        self.poll()

    def report(self) -> None:
        took_s = (self.ended or time.monotonic()) - self.started
        priority = ", in the idle class" if self.idle else ""
        print(
            f"\n=== {self.name}{priority}: exit {self.proc.returncode}, {took_s:.0f} s ===",
            flush=True,
        )
        sys.stdout.write(self.log.read_text())
        sys.stdout.flush()


def run(workers: int, serial: bool, timeout_s: float) -> int:
    xdist = ["-n", str(workers), "--dist", "loadfile"]
    realtime = ["-m", "realtime", "-p", "no:cacheprovider"]
    together = not serial and idle_class_available()
    if not serial and not together:
        print("run_suite: the idle scheduling class is refused here: one pass after the other")
    folder = Path(tempfile.mkdtemp(prefix="tidemark-suite-"))
    deadline = time.monotonic() + timeout_s
    if together:
        first = Pass("realtime", realtime, folder, idle=False)
        in_process = ["-m", "not process and not realtime", *xdist]
        beside = Pass("in-process", in_process, folder, idle=True)
        order = _wait_for([first, beside], deadline, until=first)
        with_processes = ["-m", "process and not realtime", *xdist]
        processes = Pass("processes", with_processes, folder, idle=False)
        order += _wait_for([p for p in (beside, processes) if p not in order], deadline)
    else:
        rest = Pass("the rest", ["-m", "not realtime", *xdist], folder, idle=False)
        order = _wait_for([rest], deadline)
        order += _wait_for([Pass("realtime", realtime, folder, idle=False)], deadline)
    codes = []
    for finished in order:
        finished.report()
        codes.append(finished.proc.returncode)
    failed = [code for code in codes if code != 0]
    if failed:
        print(f"run_suite: a pass failed; its files are in {folder}", flush=True)
        return failed[0]
    shutil.rmtree(folder, ignore_errors=True)
    return 0


def _wait_for(passes: list[Pass], deadline: float, until: Pass | None = None) -> list[Pass]:
    """The passes that ended, in the order they did, once `until` has (None: all of them);
    those still running at `deadline` are ended."""
    awaited = passes if until is None else [until]
    order: list[Pass] = []
    while not all(p in order for p in awaited):
        for p in passes:
            if p not in order and p.poll() is not None:
                order.append(p)
        if time.monotonic() > deadline:
            for p in passes:
                if p not in order:
                    print(f"run_suite: {p.name} still running at the timeout: ended", flush=True)
                    p.stop()
                    order.append(p)
        time.sleep(POLL_S)
    return order


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="processes for the rest (xdist)")
    parser.add_argument("--serial", action="store_true", help="one pass after the other")
    parser.add_argument("--timeout", type=float, default=TIMEOUT_S, help="seconds, all passes")
    args = parser.parse_args()
    if args.workers < 1 or not 0 < args.timeout < float("inf"):
        parser.error("--workers must be at least 1 and --timeout a positive number of seconds")
    return run(args.workers, args.serial, args.timeout)


if __name__ == "__main__":
    sys.exit(main())
