"""`python -m benchmarks [NAME ...] [--repeats N] [--strict]`: run benchmarks, print tables.

`python -m benchmarks tracking [OPTIONS]` runs the boundary suite instead (benchmarks/tracking.py,
its own options; not among the benchmarks run by default: it takes minutes), and `python -m
benchmarks outage [OPTIONS]` the cars' return after radio outages (benchmarks/outage.py), and
`python -m benchmarks estimate [OPTIONS]` the boundary estimate's error (benchmarks/estimate.py)
and `... come_back` a lost car's return to it (benchmarks/come_back.py), and `... set_down` a
car's taking of the edge when set down beside a tracking fleet (benchmarks/set_down.py), and
`... drop_out` a convoy car whose agent ends (benchmarks/drop_out.py), and `... drift` the
fleet on a drifting boundary (benchmarks/drift.py)."""

from __future__ import annotations

import argparse
import importlib
import sys

from benchmarks import BENCHMARKS
from benchmarks.common import machine_text

SUITES = {
    "tracking": "benchmarks.tracking",
    "outage": "benchmarks.outage",
    "drop_out": "benchmarks.drop_out",
    "estimate": "benchmarks.estimate",
    "drift": "benchmarks.drift",
    "come_back": "benchmarks.come_back",
    "set_down": "benchmarks.set_down",
    "prior_map": "benchmarks.prior_map",
    "bang_bang": "benchmarks.bang_bang",
    "soak": "benchmarks.soak",
}
"""Benchmarks with options of their own, run alone: `python -m benchmarks NAME [OPTIONS]`."""


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in SUITES:
        return importlib.import_module(SUITES[argv[0]]).main(argv[1:])
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks", description="Benchmarks of tidemark's core."
    )
    parser.add_argument(
        "names",
        nargs="*",
        metavar="NAME",
        help=f"benchmarks to run (default: all): {', '.join(BENCHMARKS)}; or alone, with its "
        f"own options: {', '.join(SUITES)}",
    )
    parser.add_argument("--repeats", type=int, default=5, help="repeats per figure (default 5)")
    parser.add_argument(
        "--strict", action="store_true", help="exit 1 when a figure is below its floor"
    )
    args = parser.parse_args(argv)
    unknown = [name for name in args.names if name not in BENCHMARKS]
    if unknown:
        parser.error(f"unknown benchmark {unknown[0]!r}; expected one of {', '.join(BENCHMARKS)}")
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")

    print(machine_text())
    below = []
    for name in args.names or BENCHMARKS:
        print()
        module = importlib.import_module(f"benchmarks.{name}")
        rows = module.main(args.repeats)
        below += [f"{name}: {row.what}" for row in rows if row.verdict == "BELOW"]
    if below:
        print(f"\nbelow floor: {'; '.join(below)}")
    return 1 if (below and args.strict) else 0


if __name__ == "__main__":
    sys.exit(main())
