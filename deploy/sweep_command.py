"""`tidemark sweep SCENARIO --grid KEY=V1,V2 ...`: a grid of scenario settings × seeds, in
process over `--jobs` processes; writes table.md, table.csv and a plot per figure into
`--out`, and keeps every finished run in runs.jsonl, so the same command run again (after
Ctrl-C, or with more seeds) does only what is left (docs/sweeps.md). Every option's value is
checked before any run: a bad one is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from deploy.batch_options import (
    UsageError,
    add_batch_options,
    command_line,
    positive,
    usage_failure,
)
from deploy.stop_request import Stopped, exit_code
from deploy.sweep_plan import MAX_SEEDS, parse_grid, plan, settings

EXIT_OK = 0
RUN_KEYS = ("seed", "duration_s")
"""Chosen by --seeds and --duration, not by --grid or --set."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO", help="the scenario every run starts from")
    parser.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a scenario key and the values to sweep it over (repeatable: every combination "
        "runs), e.g. agent.theta_ref_deg=5,10,15",
    )
    parser.add_argument(
        "--seeds", default="20", metavar="N", help="runs per setting, seeds 1..N (default 20)"
    )
    parser.add_argument(
        "--duration", metavar="S", help="simulated length of each run [s] (default: the scenario's)"
    )
    add_batch_options(parser, "runs/sweep-<scenario>")


def options(args: argparse.Namespace) -> dict:
    """The checked option values; UsageError naming the first bad one."""
    if not args.grid:
        raise UsageError("--grid: expected at least one KEY=V1,V2,...")
    grids = []
    for text in args.grid:
        try:
            grids.append(parse_grid(text))
        except ValueError as exc:
            raise UsageError(f"--grid {text}: {exc}") from None
    for text in [*args.grid, *args.set]:
        key = text.split("=", 1)[0].strip()
        if key in RUN_KEYS:
            raise UsageError(f"{text}: {key} is chosen by --seeds and --duration")
    swept = {key for key, _ in grids}
    for text in args.set:
        if text.split("=", 1)[0].strip() in swept:
            raise UsageError(f"--set {text}: the key is swept by --grid")
    try:
        settings(grids)
    except ValueError as exc:
        raise UsageError(f"--grid: {exc}") from None
    seeds = int(positive("--seeds", args.seeds, integer=True))
    if seeds > MAX_SEEDS:
        raise UsageError(f"--seeds: expected at most {MAX_SEEDS}, got {seeds}")
    duration = None if args.duration is None else positive("--duration", args.duration)
    jobs = int(positive("--jobs", args.jobs, integer=True))
    return {"grids": grids, "seeds": seeds, "duration": duration, "jobs": jobs}


def run(args: argparse.Namespace, prog: str = "tidemark sweep") -> int:
    """Run the sweep; 0 when every run is done, 2 on a bad option or scenario, 128 + N when
    stopped by signal N (what finished is kept)."""

    def fail(message: str) -> int:
        return usage_failure(prog, message)

    try:
        o = options(args)
    except UsageError as exc:
        return fail(str(exc))
    from deploy.sweep_report import markdown, rows_of, write_csv, write_plots
    from deploy.sweep_runs import read_done, run_all
    from scenario.model import load_scenario
    from tidemark.scenario_error import ScenarioError

    base = Path(args.scenario)
    try:
        duration = o["duration"] or load_scenario(base).duration_s
        runs = plan(o["grids"], o["seeds"], duration)
        for setting in settings(o["grids"]):  # a bad key or value: before any run
            load_scenario(base, [*args.set, *(f"{k}={v}" for k, v in setting)])
    except ScenarioError as exc:
        return fail(str(exc))
    out_dir = Path(args.out) if args.out else Path("runs") / f"sweep-{base.stem}"
    record_path = out_dir / "runs.jsonl"
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        done = read_done(record_path)
        record_file = record_path.open("a", encoding="utf-8")
    except OSError as exc:
        return fail(f"{exc.filename or out_dir}: cannot write the outputs: {exc.strerror or exc}")
    fixed = tuple(args.set)
    keyed = [(spec, spec.key(str(base), fixed)) for spec in runs]
    todo = [(spec, base, fixed, key) for spec, key in keyed if key not in done]
    if len(todo) < len(runs):
        print(f"{len(runs) - len(todo)} of {len(runs)} runs already done ({record_path})")

    def keep(record: dict) -> None:
        done[record["key"]] = record
        record_file.write(json.dumps(record) + "\n")
        record_file.flush()

    try:
        wall_s = run_all(todo, o["jobs"], keep, progress=not args.no_progress)
    except (KeyboardInterrupt, Stopped) as exc:
        record_file.close()
        finished = sum(key in done for _, key in keyed)
        print(
            f"{prog}: interrupted: {finished} of {len(runs)} runs kept in {record_path}; "
            "the same command goes on from there",
            file=sys.stderr,
        )
        return exc.exit_code if isinstance(exc, Stopped) else exit_code(signal.SIGINT)
    record_file.close()
    records = [done[key] for _, key in keyed]
    rows = rows_of(settings(o["grids"]), records)
    table = markdown(rows)
    try:
        (out_dir / "table.md").write_text(
            f"# Sweep\n\n`{command_line(prog)}`\n\n{len(runs)} runs "
            f"({len(todo)} this time, {wall_s:.0f} s on {o['jobs']} processes), "
            f"{o['seeds']} seeds a setting, {duration:g} s each. Each cell: the median over "
            "the seeds [lower–upper quartile].\n\n" + table + "\n",
            encoding="utf-8",
        )
        write_csv(out_dir / "table.csv", rows)
        plots = write_plots(out_dir, rows)
    except OSError as exc:
        return fail(f"{exc.filename or out_dir}: cannot write the outputs: {exc.strerror or exc}")
    print(table)
    print(f"\n{len(todo)} runs in {wall_s:.0f} s on {o['jobs']} processes")
    for path in [out_dir / "table.md", out_dir / "table.csv", *plots]:
        print(path)
    return EXIT_OK
