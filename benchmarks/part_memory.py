"""Each part's memory in a running fleet, three ways (``/proc/<pid>/smaps_rollup``).

- **resident** (Rss): every page the process has in memory, its own and the shared libraries'
  (numba's LLVM, Python, NumPy, Zenoh) alike — what `top` shows;
- **proportional** (Pss): shared pages split between the processes that share them — the parts
  of one fleet sum to what the fleet takes;
- **private** (Private_Clean + Private_Dirty): the pages only this process has — what one more
  agent process costs the machine.

`fleet_memory(n_cars)` runs the default scenario under the realtime clock, reads every part once
its run is under way, and returns the median per kind of part. `numba_floor_mb()` is the least a
process that calls one compiled kernel can be resident: Python, NumPy, numba and its compiler's
first use, with nothing of tidemark.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import DEFAULT_SCENARIO, child_pids

RUN_S = 20.0
"""The measured run [s simulated, realtime]."""
READ_AT_S = 15.0
"""When the parts are read [s wall from the launcher's start], start-up (about 5 s) long over."""
FIELDS = {
    "Rss": "resident",
    "Pss": "proportional",
    "Private_Clean": "private",
    "Private_Dirty": "private",
}
"""smaps_rollup's lines → the figure they add to."""
KINDS = ("resident", "proportional", "private")


def part_kind(pid: int) -> str | None:
    """``router``, ``world``, ``station`` or ``agent`` from a part's command line."""
    try:
        words = (Path("/proc") / str(pid) / "cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    names = {b"router": "router", b"sim": "world", b"station": "station", b"agent": "agent"}
    return next((names[w] for w in words if w in names), None)


def part_mb(pid: int) -> dict[str, float] | None:
    """The three figures of one process [MB], or None when it is gone."""
    found = dict.fromkeys(KINDS, 0.0)
    try:
        lines = (Path("/proc") / str(pid) / "smaps_rollup").read_text().splitlines()
    except OSError:
        return None
    for line in lines:
        name, _, rest = line.partition(":")
        if name in FIELDS:
            found[FIELDS[name]] += int(rest.split()[0]) / 1024
    return found


def fleet_memory(n_cars: int) -> dict[str, dict[str, float]]:
    """Kind of part → figure → MB (the median over the parts of that kind)."""
    with tempfile.TemporaryDirectory() as out:
        command = [
            *(sys.executable, "-m", "deploy.cli", "run", str(DEFAULT_SCENARIO)),
            *("--cars", str(n_cars), "--clock", "realtime", "--duration", str(RUN_S)),
            *("--out", out, "--no-record"),
        ]
        launcher = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(READ_AT_S)
            readings: dict[str, list[dict[str, float]]] = {}
            for pid in child_pids(launcher.pid):
                kind, mb = part_kind(pid), part_mb(pid)
                if kind is not None and mb is not None:
                    readings.setdefault(kind, []).append(mb)
            launcher.wait(timeout=RUN_S + 120)
        finally:
            if launcher.poll() is None:
                launcher.terminate()
                launcher.wait(timeout=30)
    return {
        kind: {f: statistics.median(r[f] for r in rs) for f in KINDS}
        for kind, rs in readings.items()
    }


KERNEL = "from numba import njit\n\n\n@njit(cache=True)\ndef plus_one(x):\n    return x + 1.0\n"
CALL_AND_READ = (
    "import one_kernel; one_kernel.plus_one(1.0); "
    "print(next(l for l in open('/proc/self/status') if l.startswith('VmRSS')).split()[1])"
)


def numba_floor_mb() -> float:
    """Resident MB of a process that has called one cached numba kernel (its second run, so
    the kernel is loaded from the cache as an agent's are)."""
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "one_kernel.py").write_text(KERNEL)
        env = {"PYTHONPATH": folder, "NUMBA_CACHE_DIR": folder, "PATH": "/usr/bin:/bin"}
        for _ in range(2):
            done = subprocess.run(
                [sys.executable, "-c", CALL_AND_READ],
                capture_output=True,
                text=True,
                env=env,
                timeout=120,
                check=True,
            )
    return int(done.stdout.split()[-1]) / 1024
