"""The runs of `tidemark sweep`, in process, over worker processes; each finished run is
appended to the sweep's record (runs.jsonl) at once, so an interrupted sweep keeps it."""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from deploy.inprocess import InProcessRun
from deploy.sweep_plan import SweepRun
from deploy.worker_pool import worker_context
from scenario.model import load_scenario

CAR_METRICS = (
    "rms_cross_track_m",
    "max_cross_track_m",
    "on_tape_fraction",
    "progress_efficiency",
    "laps",
    "lost_events",
    "false_crossings",
)
"""What each run reports: the mean over its cars (`lost_events` and `false_crossings`: the sum)."""
SUMMED = ("lost_events", "false_crossings")


def figures_of(metrics: dict) -> dict[str, float]:
    """A run's figures from its metrics.json content (`CAR_METRICS` over its cars)."""
    cars = list(metrics["cars"].values())
    out = {}
    for name in CAR_METRICS:
        values = [float(car[name]) for car in cars]
        out[name] = float(np.sum(values) if name in SUMMED else np.mean(values))
    return out


def run_one(job: tuple[SweepRun, Path, tuple[str, ...], str]) -> dict:
    """One run's record: its key, setting, seed and figures."""
    spec, base, fixed, key = job
    scenario = load_scenario(
        base, [*fixed, *spec.overrides], seed=spec.seed, duration_s=spec.duration_s
    )
    run = InProcessRun(scenario)
    run.run()
    return {
        "key": key,
        "setting": dict(spec.setting),
        "seed": spec.seed,
        "duration_s": spec.duration_s,
        "cars": len(scenario.cars),
        **figures_of(run.metrics()),
    }


def read_done(path: Path) -> dict[str, dict]:
    """The records of runs already finished, by key (a torn last line, from a sweep killed
    mid-write, is left out)."""
    done = {}
    if not path.exists():
        return done
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(record, dict) and "key" in record:
            done[record["key"]] = record
    return done


def run_all(
    jobs_to_run: Sequence[tuple[SweepRun, Path, tuple[str, ...], str]],
    jobs: int,
    on_record: Callable[[dict], None],
    progress: bool = True,
) -> float:
    """Run every job on `jobs` worker processes, handing each record to `on_record` as it
    finishes; the wall time [s]. The workers ignore SIGINT: Ctrl-C (or SIGINT to this
    process) interrupts this loop, here, and the pool's workers are ended with it. (A
    KeyboardInterrupt raised inside the simulator's compiled kernels comes out as a
    SystemError, so no run executes in this process.)"""
    started = time.perf_counter()
    context = worker_context(["deploy.sweep_runs"])
    bar = tqdm(total=len(jobs_to_run), unit="run", desc="sweep", disable=not progress)
    try:
        with context.Pool(jobs, initializer=_ignore_sigint) as pool:
            for record in pool.imap_unordered(run_one, jobs_to_run, chunksize=1):
                on_record(record)
                bar.update()
    finally:
        bar.close()
    return time.perf_counter() - started


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
