"""`python -m benchmarks prior_map`: cars set down off the tape with no fleet tracking yet,
holding the map an earlier run left (`estimate.prior`), against none, and against a map of
another boundary (a map that no longer fits).

The starts are `benchmarks.acquisition`'s report set (eight cars set down at once, 0.5–1 m off
the tape, with and without the camera; 45 s). Each boundary's map is the closed
`boundary_estimate.csv` of an earlier in-process run of it: the default scenario's three cars
on the edge for 90 s, seed 500 (no seed of the starts). The stale arm gives each boundary the
next one's map. Times to hold the edge as in `benchmarks.acquisition`.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from benchmarks.acquisition import BOUNDARIES, REPORT, run_case, summary, summary_text
from benchmarks.common import DEFAULT_SCENARIO, machine_text

MAP_RUN_S = 90.0
MAP_SEED = 500


def make_map(boundary: str, folder: Path) -> Path:
    """The earlier run's closed estimate of `boundary`."""
    out = folder / boundary
    command = [sys.executable, "-m", "deploy.cli", "run", str(DEFAULT_SCENARIO), "--in-process"]
    command += ["--no-record", "--duration", f"{MAP_RUN_S:g}", "--seed", str(MAP_SEED)]
    command += ["--set", f"world.boundary={BOUNDARIES[boundary]}", "--out", str(out)]
    subprocess.run(command, check=True, capture_output=True, timeout=600)
    return out / "boundary_estimate.csv"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks prior_map", description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    print(machine_text())
    shapes = list(dict.fromkeys(c.boundary for c in REPORT))
    with tempfile.TemporaryDirectory() as folder:
        maps = {b: make_map(b, Path(folder)) for b in shapes}
        stale = {b: maps[shapes[(i + 1) % len(shapes)]] for i, b in enumerate(shapes)}
        arms = {
            "no map": lambda b: (),
            "its own map": lambda b: (f"estimate.prior={maps[b]}",),
            "another boundary's map": lambda b: (f"estimate.prior={stale[b]}",),
        }
        for arm, extra in arms.items():
            with ProcessPoolExecutor(args.workers) as pool:
                runs = list(pool.map(run_case, REPORT, [extra(c.boundary) for c in REPORT]))
            starts = [
                (c, t, inside) for c, run in zip(REPORT, runs, strict=True) for t, inside in run
            ]
            print(f"\n{arm} ({len(starts)} starts, report set)")
            groups = {
                "all": lambda c, inside: True,
                "camera": lambda c, inside: c.camera,
                "no camera": lambda c, inside: not c.camera,
                "camera, inside": lambda c, inside: c.camera and inside,
                "camera, outside": lambda c, inside: c.camera and not inside,
            }
            for label, chosen in groups.items():
                times = [t for c, t, inside in starts if chosen(c, inside)]
                print(summary_text(label, summary(times)))
    return 0
