"""A long realtime run of many cars: crashes, deadline misses and each part's memory over time.

`python -m benchmarks soak [--cars N] [--duration S] [--every S]` starts `tidemark run` on the
default scenario with N cars (default 30) on the realtime clock for S seconds (default 600). It
reads the resident memory of every part the launcher started (Rss in
``/proc/<pid>/smaps_rollup``, benchmarks/part_memory.py) every few seconds, and prints:

- the run's outcome and its faults;
- the fleet's deadline-miss rate;
- per kind of part (router, world, station, agents), the memory at the first sample after the
  warm-up, at the end, and the slope of a straight line fitted through the samples [MB/min].

Not a test and not among the default benchmarks: it takes the whole duration, on every core.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import DEFAULT_SCENARIO, child_pids, machine_text
from benchmarks.part_memory import part_kind, part_mb

SLIP_ALLOWANCE = 2.0
"""A world behind the wall clock slips its clock (docs/processes.md): an overloaded run takes up
to this many times its duration before the soak gives it up."""
WARM_UP_S = 60.0
"""Memory before this [s wall] is not fitted: compiled kernels, buffers and caches fill."""


def soak(cars: int, duration_s: float, every_s: float, out: Path) -> dict:
    """One soak run; the samples, metrics and manifest."""
    command = [
        *(sys.executable, "-m", "deploy.cli", "run", str(DEFAULT_SCENARIO)),
        *("--cars", str(cars), "--clock", "realtime", "--duration", str(duration_s)),
        *("--out", str(out), "--no-record"),
    ]
    samples: dict[int, list[tuple[float, float]]] = {}
    kinds: dict[int, str] = {}
    with open(out.parent / "soak.log", "w") as log:
        launcher = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
        start = time.monotonic()
        try:
            while launcher.poll() is None:
                if time.monotonic() - start > SLIP_ALLOWANCE * duration_s + 300:
                    raise TimeoutError("the soak run did not end")
                now_s = time.monotonic() - start
                for pid in child_pids(launcher.pid):
                    kind = kinds.get(pid) or part_kind(pid)
                    mb = part_mb(pid)
                    if kind is None or mb is None:
                        continue
                    mb = mb["resident"]
                    kinds[pid] = kind
                    samples.setdefault(pid, []).append((now_s, mb))
                time.sleep(every_s)
        finally:
            if launcher.poll() is None:
                launcher.kill()
            launcher.wait()
    return {
        "exit_code": launcher.returncode,
        "samples": samples,
        "kinds": kinds,
        "metrics": json.loads((out / "metrics.json").read_text()),
        "manifest": json.loads((out / "manifest.json").read_text()),
    }


def memory_rows(run: dict) -> list[str]:
    """Per kind of part: memory after the warm-up and at the end, and the fitted slope."""
    by_kind: dict[str, list[tuple[float, float, float]]] = {}
    for pid, points in run["samples"].items():
        kept = np.array([p for p in points if p[0] >= WARM_UP_S])
        if len(kept) < 3:
            continue
        slope_mb_min = 60 * np.polyfit(kept[:, 0], kept[:, 1], 1)[0]
        by_kind.setdefault(run["kinds"][pid], []).append((kept[0, 1], kept[-1, 1], slope_mb_min))
    rows = []
    for kind, parts in sorted(by_kind.items()):
        first, last, slope = (np.median([p[i] for p in parts]) for i in range(3))
        worst = max(p[2] for p in parts)
        rows.append(
            f"  {kind:8} x{len(parts):<3} {first:7.1f} MB -> {last:7.1f} MB   "
            f"slope median {slope:+6.2f} MB/min, highest {worst:+6.2f}"
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks soak", description=__doc__)
    parser.add_argument("--cars", type=int, default=30)
    parser.add_argument("--duration", type=float, default=600.0, metavar="S")
    parser.add_argument("--every", type=float, default=5.0, metavar="S")
    args = parser.parse_args(argv)
    print(machine_text())
    with tempfile.TemporaryDirectory() as folder:
        run = soak(args.cars, args.duration, args.every, Path(folder) / "run")
    fleet = run["metrics"]["fleet"]
    print(
        f"soak: {args.cars} cars, realtime, {args.duration:g} s: exit {run['exit_code']}, "
        f"outcome {run['manifest']['outcome']}, faults {run['manifest']['faults']}"
    )
    print(
        f"  deadline misses {fleet['deadline_misses']} of {fleet['steps'] * args.cars} "
        f"car-steps ({100 * fleet['deadline_miss_rate']:.3f} %), lost events "
        f"{fleet['lost_events']}, world overruns {fleet.get('world_overruns')}"
    )
    print(f"  memory (after {WARM_UP_S:g} s of warm-up; median over the parts of a kind):")
    for row in memory_rows(run):
        print(row)
    return 0
