"""`tidemark figures --out DIR [--duration-scale F | --short] [--results [PATH]]`."""

from __future__ import annotations

import argparse
from pathlib import Path

from deploy.cli_numbers import scale
from tidemark.error_line import print_error

SHORT_DURATION_SCALE = 0.05
"""`--short`: every run this share of its scenario's duration (6 s of 120 s)."""
DEFAULT_RESULTS = Path("docs") / "results.md"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", metavar="DIR", required=True, help="folder for the PNGs and metrics.md"
    )
    length = parser.add_mutually_exclusive_group()
    length.add_argument(
        "--duration-scale",
        type=scale,
        default=1.0,
        metavar="F",
        help="run each scenario for F times its duration_s (default 1)",
    )
    length.add_argument(
        "--short",
        action="store_const",
        dest="duration_scale",
        const=SHORT_DURATION_SCALE,
        help=f"a quick look: --duration-scale {SHORT_DURATION_SCALE:g}",
    )
    parser.add_argument(
        "--results",
        nargs="?",
        const=str(DEFAULT_RESULTS),
        metavar="PATH",
        help=f"also write the results document (default path {DEFAULT_RESULTS})",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run(args: argparse.Namespace) -> int:
    """Make the figures; 0 on success, 2 on bad input or an output that cannot be written."""
    from deploy.figures.errors import FiguresError
    from deploy.figures.pipeline import make_figures  # lazy: matplotlib and the simulator
    from tidemark.scenario_error import ScenarioError

    try:
        out = make_figures(
            Path(args.out),
            args.duration_scale,
            Path(args.results) if args.results else None,
            progress=not args.no_progress,
        )
    except (FiguresError, ScenarioError) as exc:
        print_error(str(exc), "tidemark: figures")
        return 2
    except OSError as exc:
        print_error(
            f"{exc.filename or args.out}: cannot write the figures: {exc.strerror or exc}",
            "tidemark: figures",
        )
        return 2
    for path in out.figures.values():
        print(path)
    print(out.metrics_table)
    if out.results is not None:
        print(out.results)
    for c in out.comparisons:
        print(f"Fig. {c.figure}: {c.verdict}")
    return 0
