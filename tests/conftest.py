"""Shared helpers: an empty scenario file and whole runs of it, several seeds at a time.

`run_seeds(*variants, seeds=..., duration_s=...)` runs the empty scenario with each variant's
`--set`-style overrides once per seed, in a pool of two worker processes (spawned, never forked),
and returns car 1's metrics and logged columns of every run. A worker reuses a surface it already
built for the same `[world]` table: the 20 m straight edge takes seconds to build, and surfaces
are read-only.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings
from zenoh_procs import Processes

# Compiled functions compile on their first call, which can fall inside an example.
settings.register_profile("tidemark", deadline=None)
settings.load_profile("tidemark")


def run_car1(
    path: str, overrides: tuple[str, ...], seed: int, duration_s: float, columns: tuple[str, ...]
) -> dict:
    """One in-process run; car 1's metrics, its `columns` of the log, `t` and `crossed`."""
    from deploy.inprocess import InProcessRun
    from scenario.model import load_scenario

    run = InProcessRun(load_scenario(path, overrides, seed=seed, duration_s=duration_s))
    run.run()
    n = run.log.n_steps
    result = {"metrics": run.metrics()["cars"]["1"], "t": run.log.t[:n].copy()}
    result["crossed"] = run.log.crossed[:n, 0].copy()
    for name in columns:
        result[name] = np.array(run.log.column(name)[:, 0])
    return result


def _run_jobs(path: str, jobs: list[tuple]) -> list[dict]:
    return [run_car1(path, *job) for job in jobs]


class SeedRuns:
    """Runs of one scenario file in a pool of worker processes, one job per run or per batch."""

    def __init__(self, pool: ProcessPoolExecutor, path: Path):
        self._pool = pool
        self._path = str(path)

    def submit(
        self,
        *variants: Sequence[str],
        seeds: Sequence[int],
        duration_s: float,
        columns: Sequence[str] = (),
        one_worker: bool = False,
    ) -> Callable[[], list[list[dict]]]:
        """Start every run now; the returned function waits for them. `one_worker` runs them
        in turn in one worker (which then builds the surface once)."""
        jobs = [(tuple(o), s, duration_s, tuple(columns)) for o in variants for s in seeds]
        if one_worker:
            futures = [self._pool.submit(_run_jobs, self._path, jobs)]
        else:
            futures = [self._pool.submit(_run_jobs, self._path, [job]) for job in jobs]

        def results() -> list[list[dict]]:
            flat = [run for future in futures for run in future.result()]
            n = len(seeds)
            return [flat[i * n : (i + 1) * n] for i in range(len(variants))]

        return results

    def __call__(self, *variants: Sequence[str], **kwargs) -> list[list[dict]]:
        """Per variant (a list of overrides), per seed, a `run_car1` result."""
        return self.submit(*variants, **kwargs)()


@pytest.fixture(scope="session")
def empty_scenario(tmp_path_factory) -> Path:
    """An empty scenario file: every default (one car on the 0.8 × 0.55 m ellipse, 120 s)."""
    path = tmp_path_factory.mktemp("scenario") / "empty.toml"
    path.write_text("", encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def run_seeds(empty_scenario) -> Iterator[SeedRuns]:
    """Runs of the empty scenario in two spawned worker processes (see SeedRuns)."""
    pool = ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn"))
    try:
        yield SeedRuns(pool, empty_scenario)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)  # runs no test is waiting for: dropped


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """A test that takes the `processes` fixture starts processes: it is marked `process`."""
    for item in items:
        if "processes" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.process)


@pytest.fixture(scope="module", autouse=True)
def rerun_config(tmp_path_factory) -> Iterator[None]:
    """The rerun tool keeps its config (analytics) in a folder of each test module's own, not
    in the home folder: every recording a test writes, in this process or a child."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CONFIG_HOME", str(tmp_path_factory.mktemp("xdg")))
        yield


@pytest.fixture
def processes() -> Iterator[Processes]:
    """Every process a test starts (tests/zenoh_procs.py), ended by PID afterwards; the test
    fails if any of them is still alive then."""
    started = Processes()
    try:
        yield started
    finally:
        started.stop_all()
    alive = started.still_alive()
    assert not alive, f"processes still alive after the test: {alive}"
