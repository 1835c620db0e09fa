"""The boundary suite's runs: one run in process (`run_one`), and all of them over the cores
with a progress bar (`run_all`)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from deploy.inprocess import InProcessRun
from deploy.suite_figures import run_figures
from deploy.suite_plan import EDGE, OFF_TAPE_BLIND, RunSpec
from deploy.suite_starts import off_tape_start
from deploy.worker_pool import worker_context
from scenario.boundary_families import generate
from scenario.model import Scenario, load_scenario
from scenario.world_config import GENERATED_FAMILY_KEYS
from tidemark.scenario_error import ScenarioError

BLIND_CAMERA = "camera.dropout_prob=1.0"
"""Without camera fixes: every frame is dropped."""


def scenario_of(
    spec: RunSpec, base: Path, overrides: Sequence[str] = ()
) -> tuple[Scenario, dict | None]:
    """The run's scenario (the base, `overrides`, then the run's own keys), and its off-tape
    start (None on the edge)."""
    case = spec.case
    key = GENERATED_FAMILY_KEYS[case.family]
    own = [
        f'world.boundary={{kind = "generated", family = "{case.family}", '
        f"shape_seed = {spec.shape_seed}, {key} = {case.parameter!r}}}",
        f"agent.speed={case.speed_m_s!r}",
        f"agent.prefilter={'true' if case.prefilter else 'false'}",
    ]
    start = None
    if case.start != EDGE:
        curve = generate(case.family, spec.shape_seed, case.parameter)
        start = off_tape_start(curve, spec.index % 2 == 0, spec.noise_seed, spec.band_m)
        own.append(
            f"cars[0].start={{x_m = {start['x_m']!r}, y_m = {start['y_m']!r}, "
            f"heading_deg = {start['heading_deg']!r}}}"
        )
    if case.start == OFF_TAPE_BLIND:
        own.append(BLIND_CAMERA)
    scenario = load_scenario(
        base, [*overrides, *own], seed=spec.noise_seed, duration_s=spec.duration_s
    )
    return scenario, start


def run_one(job: tuple[RunSpec, Path, tuple[str, ...]]) -> dict:
    """One run's record: what it ran and its figures (`deploy.suite_figures.run_figures`)."""
    spec, base, overrides = job
    try:
        scenario, start = scenario_of(spec, base, overrides)
    except ScenarioError as exc:  # this shape seed's boundary does not fit the arena
        return skipped_record(spec, exc.problem)
    except ValueError as exc:  # ... found as the off-tape start is placed on it
        return skipped_record(spec, str(exc))
    run = InProcessRun(scenario)
    run.run()
    car_id = str(int(run.cars.car_ids[0]))
    car = run.metrics()["cars"][car_id]
    xy = np.stack([run.log.column("x")[:, 0], run.log.column("y")[:, 0]], axis=-1)
    cross_track_m = run.surface.locate(xy)[0]
    curve = run.surface.curve
    figures = run_figures(cross_track_m, 1.0 / scenario.sensor.rate_hz, car)
    return {
        **_identity(spec),
        "duration_s": spec.duration_s,
        "tightest_radius_m": curve.min_radius_of_curvature_m(),
        "arc_radius_m": scenario.agent.speed / scenario.agent.turn_rate_rad_s,
        "start": start,
        **figures,
    }


def skipped_record(spec: RunSpec, reason: str) -> dict:
    """The record of a run that could not start: a family's parameter that fits the arena for
    some shape seeds and not for this one (`--families` checks the first seed only, since
    finding that a shape does not fit can take minutes)."""
    return {**_identity(spec), "skipped": reason}


def _identity(spec: RunSpec) -> dict:
    """What names a run in its record: its row, case, place in the row and seeds."""
    return {
        "row": spec.case.key,
        "case": dataclasses.asdict(spec.case),
        "index": spec.index,
        "shape_seed": spec.shape_seed,
        "noise_seed": spec.noise_seed,
    }


def run_all(
    specs: Sequence[RunSpec],
    base: Path,
    overrides: Sequence[str],
    jobs: int,
    progress: bool = True,
) -> tuple[list[dict], float]:
    """Every run's record, in the order of `specs`, and the wall time [s]; `jobs` processes
    (1: in this one)."""
    work = [(spec, base, tuple(overrides)) for spec in specs]
    started = time.perf_counter()
    records: list[dict] = []
    if jobs == 1:
        with _bar(len(work), progress) as bar:
            for job in work:
                records.append(run_one(job))
                bar.update()
        return records, time.perf_counter() - started
    with worker_context(["deploy.suite_runs"]).Pool(jobs) as pool:
        with _bar(len(work), progress) as bar:
            for record in pool.imap(run_one, work, chunksize=1):
                records.append(record)
                bar.update()
    return records, time.perf_counter() - started


def _bar(total: int, progress: bool) -> tqdm:
    return tqdm(total=total, unit="run", desc="suite", disable=not progress, smoothing=0.05)
