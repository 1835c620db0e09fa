"""`tidemark suite` (and `python -m benchmarks tracking`): the boundary suite.

Families × seeds × speeds × pre-filter on/off × starts (on the edge, off the tape with and
without the camera), in process, over `--jobs` processes; prints the tables and writes
table.md, results.json and lost_rate.png into `--out` (docs/boundary-suite.md). Every option's
value is checked here, so that a bad one is one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from deploy.batch_options import (
    UsageError,
    add_batch_options,
    command_line,
    positive,
    usage_failure,
)
from deploy.suite_figures import HOLD_S
from deploy.suite_plan import (
    DEFAULT_DURATION_S,
    DEFAULT_OFF_TAPE_BAND_M,
    DEFAULT_OFF_TAPE_DURATION_S,
    DEFAULT_SEEDS,
    DEFAULT_SPEEDS_M_S,
    MAX_SEEDS,
    SPLIT_BASES,
    parse_band,
    parse_families,
    plan,
)
from scenario.boundary_families import FAMILIES

EXIT_OK = 0
BASE_SCENARIO = """\
# The scenario every run of the boundary suite starts from (all defaults, one car); each run
# sets its boundary, speed, pre-filter, seed, duration and, off the tape, its start and camera.
name = "suite"
"""


RUN_KEYS = ("seed", "duration_s", "cars", "world.boundary", "agent.speed", "agent.prefilter")
"""Keys every run sets itself (`deploy.suite_runs.scenario_of`); --set may not."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--split",
        default="report",
        metavar="|".join(SPLIT_BASES),
        help="seeds to run: tune (shape and noise seeds 0..), report (1000..; the default) or "
        "all (both)",
    )
    parser.add_argument(
        "--families",
        default=",".join(FAMILIES),
        metavar="LIST",
        help="comma-separated families, each optionally family:parameter "
        f"(default: all, {', '.join(f'{n}:{p:g}' for n, p in parse_families(','.join(FAMILIES)))})",
    )
    parser.add_argument(
        "--speeds",
        default=",".join(f"{v:.2f}" for v in DEFAULT_SPEEDS_M_S),
        metavar="LIST",
        help="comma-separated speeds [m/s] (default %(default)s)",
    )
    parser.add_argument(
        "--seeds",
        default=str(DEFAULT_SEEDS),
        metavar="N",
        help=f"runs per row from each split's seeds, 1..{MAX_SEEDS} (default %(default)s)",
    )
    parser.add_argument(
        "--duration",
        default=f"{DEFAULT_DURATION_S:g}",
        metavar="S",
        help="simulated length of a run set down on the edge [s] (default %(default)s)",
    )
    parser.add_argument(
        "--off-tape-duration",
        default=f"{DEFAULT_OFF_TAPE_DURATION_S:g}",
        metavar="S",
        help=f"length of a run set down off the tape [s], more than {HOLD_S:g}; 0: no off-tape "
        "rows (default %(default)s)",
    )
    parser.add_argument(
        "--off-tape-band",
        default="{:g}-{:g}".format(*DEFAULT_OFF_TAPE_BAND_M),
        metavar="LO-HI",
        help="distances from the edge [m] that off-tape starts are drawn from, 0 for on the "
        "tape (default %(default)s)",
    )
    parser.add_argument(
        "--scenario",
        metavar="PATH",
        help="scenario every run starts from (default: all defaults, one car)",
    )
    add_batch_options(parser, "runs/suite-<split>")


def options(args: argparse.Namespace) -> dict:
    """The checked option values; UsageError naming the first bad one."""
    if args.split not in SPLIT_BASES:
        raise UsageError(f"--split: expected one of {', '.join(SPLIT_BASES)}, got {args.split!r}")
    try:
        families = parse_families(args.families)
    except ValueError as exc:
        raise UsageError(f"--families: {exc}") from None
    speeds = [positive("--speeds", item.strip()) for item in args.speeds.split(",")]
    seeds = int(positive("--seeds", args.seeds, integer=True))
    if seeds > MAX_SEEDS:
        raise UsageError(f"--seeds: expected at most {MAX_SEEDS}, got {seeds}")
    duration = positive("--duration", args.duration)
    off_tape = positive("--off-tape-duration", args.off_tape_duration, zero=True)
    if 0 < off_tape <= HOLD_S:
        raise UsageError(
            f"--off-tape-duration: expected 0 or more than {HOLD_S:g} s (a car takes the edge "
            f"by holding it {HOLD_S:g} s), got {args.off_tape_duration!r}"
        )
    try:
        band = parse_band(args.off_tape_band)
    except ValueError as exc:
        raise UsageError(f"--off-tape-band: {exc}") from None
    jobs = int(positive("--jobs", args.jobs, integer=True))
    for text in args.set:
        key = text.split("=", 1)[0].strip()
        if any(key == k or key.startswith((f"{k}.", f"{k}[")) for k in RUN_KEYS):
            raise UsageError(
                f"--set {text}: {key} is set by the suite in every run "
                "(--families, --speeds, --seeds, --duration choose it)"
            )
    for family, parameter in families:
        try:
            FAMILIES[family].make(parameter, 0)
        except ValueError as exc:
            raise UsageError(f"--families: {family}:{parameter:g}: {exc}") from None
    return {
        "families": families,
        "speeds": speeds,
        "seeds": seeds,
        "duration": duration,
        "off_tape": off_tape or None,
        "band": band,
        "jobs": jobs,
    }


def skipped_shapes(skipped_records: list[dict]) -> list[dict]:
    """The shapes whose runs could not start, once each, with a line saying so."""
    shapes: dict[tuple, dict] = {}
    for r in skipped_records:
        case = r["case"]
        key = (case["family"], case["parameter"], r["shape_seed"])
        shape = shapes.setdefault(
            key,
            {
                "family": case["family"],
                "parameter": case["parameter"],
                "shape_seed": r["shape_seed"],
                "reason": r["skipped"],
                "runs": 0,
            },
        )
        shape["runs"] += 1
    for shape in shapes.values():
        shape["note"] = (
            f"{shape['family']}:{shape['parameter']:g}, shape seed {shape['shape_seed']}: "
            f"{shape['reason']}; its {shape['runs']} runs left out"
        )
    return list(shapes.values())


def run(args: argparse.Namespace, prog: str = "tidemark suite") -> int:
    """Run the suite; 0 when it ran, 2 on a bad option or scenario."""

    def fail(message: str) -> int:
        return usage_failure(prog, message)

    try:
        o = options(args)
    except UsageError as exc:
        return fail(str(exc))
    # lazy: the whole simulator and matplotlib, once the options are known to be good
    from deploy.suite_report import edge_table, machine, off_tape_table, rows_of, write_outputs
    from deploy.suite_runs import run_all, scenario_of
    from tidemark.scenario_error import ScenarioError

    out_dir = Path(args.out) if args.out else Path("runs") / f"suite-{args.split}"
    specs = plan(
        o["families"], o["speeds"], args.split, o["seeds"], o["duration"], o["off_tape"], o["band"]
    )
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        if args.scenario:
            base = Path(args.scenario)
        else:
            base = out_dir / "base.toml"
            base.write_text(BASE_SCENARIO, encoding="utf-8")
    except OSError as exc:
        return fail(f"{exc.filename or out_dir}: cannot write the outputs: {exc.strerror or exc}")
    try:
        scenario_of(specs[-1], base, args.set)  # a bad base or --set: before any run
    except ScenarioError as exc:
        if exc.key != "world.boundary":  # a shape that does not fit: that shape's runs skip it
            return fail(str(exc))
    done, wall_s = run_all(specs, base, args.set, o["jobs"], progress=not args.no_progress)
    records = [r for r in done if "skipped" not in r]
    skipped = skipped_shapes([r for r in done if "skipped" in r])
    for shape in skipped:
        print(f"{prog}: {shape['note']}", file=sys.stderr)
    if not records:
        return fail("no run could start: no shape of the families asked for fits the arena")
    header = {
        "command": command_line(prog),
        "split": args.split,
        "seeds_per_row": o["seeds"],
        "runs": len(records),
        "skipped": skipped,
        "off_tape_band_m": list(o["band"]),
        "jobs": o["jobs"],
        "wall_time_s": wall_s,
        "machine": machine(),
        "scenario": str(base),
        "overrides": list(args.set),
    }
    try:
        paths = write_outputs(out_dir, records, header)
    except OSError as exc:
        return fail(f"{exc.filename or out_dir}: cannot write the outputs: {exc.strerror or exc}")
    rows = rows_of(records)
    print(edge_table(rows))
    if o["off_tape"]:
        print()
        print(off_tape_table(rows))
    print(f"\n{len(records)} runs in {wall_s:.0f} s on {o['jobs']} processes")
    for path in paths:
        print(path)
    return EXIT_OK
