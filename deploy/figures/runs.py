"""Run the figures' cases in process, seeded, with one progress bar over all their steps.

Each run writes the outputs of `tidemark run` (metrics.json, trajectory.csv, manifest.json;
no recording) into `<out>/runs/<case key>/`, so every number in the figures and the table can
be traced to a run's own files.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from deploy.figures.cases import Case
from deploy.figures.errors import FiguresError
from deploy.inprocess import InProcessRun
from deploy.outputs import manifest
from scenario.model import Scenario, load_scenario
from sim_world.build import n_steps
from tidemark.json_file import write_json

_PROGRESS_CHUNK_STEPS = 100
"""World steps between two updates of the progress bar."""


@dataclass(frozen=True)
class CaseRun:
    """A finished run of one case."""

    case: Case
    scenario: Scenario
    run: InProcessRun
    metrics: dict
    """The run's metrics.json, as written."""
    out_dir: Path
    """Where its metrics.json, trajectory.csv and manifest.json are."""


def check_duration_scale(duration_scale: float) -> float:
    """The scale, if it is a finite number > 0; FiguresError naming it otherwise."""
    if isinstance(duration_scale, bool) or not isinstance(duration_scale, int | float):
        raise FiguresError(f"--duration-scale: expected a number > 0, got {duration_scale!r}")
    if not (math.isfinite(duration_scale) and duration_scale > 0.0):
        raise FiguresError(f"--duration-scale: expected a number > 0, got {duration_scale!r}")
    return float(duration_scale)


def load_case(case: Case, duration_scale: float = 1.0) -> Scenario:
    """The case's scenario with its `duration_s` times `duration_scale` (raises ScenarioError
    naming the file and key when the file is bad)."""
    scale = check_duration_scale(duration_scale)
    base = load_scenario(case.scenario_path)
    return load_scenario(case.scenario_path, duration_s=base.duration_s * scale)


def run_cases(
    cases: Sequence[Case],
    out_dir: Path,
    duration_scale: float = 1.0,
    *,
    progress: bool = True,
) -> dict[str, CaseRun]:
    """Run every case in order (in process, lockstep, seeded); returns the runs by case key.

    The progress bar (on stderr) counts world steps over all the cases together.
    """
    scenarios = [load_case(case, duration_scale) for case in cases]
    total = sum(n_steps(s) for s in scenarios)
    done: dict[str, CaseRun] = {}
    with tqdm(
        total=total, unit="step", file=sys.stderr, disable=not progress, dynamic_ncols=True
    ) as bar:
        for case, scenario in zip(cases, scenarios, strict=True):
            bar.set_description(case.key)
            done[case.key] = _run_one(case, scenario, Path(out_dir) / "runs" / case.key, bar)
    return done


def _run_one(case: Case, scenario: Scenario, out_dir: Path, bar: tqdm) -> CaseRun:
    started = time.time()
    run = InProcessRun(scenario)
    since_update = 0
    while not run.done:
        run.step()
        since_update += 1
        if since_update == _PROGRESS_CHUNK_STEPS:
            bar.update(since_update)
            since_update = 0
    bar.update(since_update)
    metrics = run.metrics()
    out_dir.mkdir(parents=True, exist_ok=True)
    run.log.write_csv(out_dir / "trajectory.csv")
    write_json(out_dir / "metrics.json", metrics)
    written = json.loads((out_dir / "metrics.json").read_text())
    process = {"role": "in-process", "pid": os.getpid(), "exit_code": 0}
    extra = {"mode": "in-process", "figures": list(case.figures)}
    extra["wall_time_s"] = time.time() - started
    write_json(out_dir / "manifest.json", manifest(scenario, [process], extra))
    return CaseRun(case, scenario, run, written, out_dir)
