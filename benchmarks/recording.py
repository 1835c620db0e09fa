"""What the Rerun recording costs: the speed of the 3-car default scenario with and without it,
in process and as the fleet of separate processes (the default `tidemark run`, lockstep), and
the size of run.rrd.

Both runs step the default scenario (three cars, 50 Hz) for `DURATION_S` simulated seconds.
The run without a recording times `InProcessRun.run()`; the run with one also times opening the
recording (`record_to`: static geometry, blueprint) and closing it (last rows and footer), so
the figure is the whole cost. The two kinds alternate within each repeat, so a change of load on
the machine hits both alike. Building the run is not timed. The process's CPU time (all its
threads: Rerun encodes and writes on threads of its own) is reported beside the wall time; it
is less sensitive to other work on the machine.
"""

from __future__ import annotations

import resource
import statistics
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

from benchmarks.common import DEFAULT_SCENARIO, Row, table
from benchmarks.fleet import run_fleet_of
from deploy.inprocess import RECORDING_NAME, InProcessRun
from scenario.model import Scenario, load_scenario

DURATION_S = 120.0
FLEET_DURATION_S = 60.0
FLOOR_COST_PERCENT = 25.0
NO_RECORD = "--no-record"


def demo_scenario(duration_s: float = DURATION_S) -> Scenario:
    return load_scenario(DEFAULT_SCENARIO, duration_s=duration_s)


class Measured(NamedTuple):
    speed_x: float
    """Simulated seconds per wall second."""
    cpu_s: float
    """CPU time of the process, every thread [s]."""
    size_bytes: int
    """Size of run.rrd (0 without a recording)."""


def measure(scenario: Scenario, folder: Path | None) -> Measured:
    """One fresh run, recording into `folder` unless it is None."""
    run = InProcessRun(scenario)
    sim_s = run.n_steps / scenario.sensor.rate_hz
    cpu_start = _cpu_s()
    start = time.perf_counter()
    if folder is not None:
        run.record_to(folder / RECORDING_NAME)
    run.run()
    run.close_recording()
    wall_s = time.perf_counter() - start
    cpu_s = _cpu_s() - cpu_start
    size = (folder / RECORDING_NAME).stat().st_size if folder is not None else 0
    return Measured(sim_s / wall_s, cpu_s, size)


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def run(repeats: int = 5) -> list[Row]:
    scenario = demo_scenario()
    n_cars = len(scenario.cars)
    plain: list[Measured] = []
    recorded: list[Measured] = []
    with tempfile.TemporaryDirectory(prefix="tidemark-bench-") as tmp:
        for k in range(repeats):
            plain.append(measure(scenario, None))
            folder = Path(tmp) / str(k)
            folder.mkdir()
            recorded.append(measure(scenario, folder))
    without_x = statistics.median(m.speed_x for m in plain)
    with_x = statistics.median(m.speed_x for m in recorded)
    cost = 100.0 * (1.0 - with_x / without_x)
    cpu_plain = statistics.median(m.cpu_s for m in plain)
    cpu_added = 100.0 * (statistics.median(m.cpu_s for m in recorded) / cpu_plain - 1.0)
    minutes = DURATION_S / 60.0
    size_mib = statistics.median(m.size_bytes for m in recorded) / 2**20
    print(
        f"recording: default scenario, {n_cars} cars for {DURATION_S:g} s simulated at "
        f"{scenario.sensor.rate_hz:g} Hz, median of {repeats} repeats"
    )
    return [
        Row(f"{n_cars} cars, no recording", without_x, "x real time", digits=0),
        Row(f"{n_cars} cars, recording run.rrd", with_x, "x real time", digits=0),
        Row(
            "speed lost to recording",
            cost,
            "%",
            floor=FLOOR_COST_PERCENT,
            higher_is_better=False,
        ),
        Row("CPU time added by recording", cpu_added, "%"),
        Row("run.rrd size", size_mib, "MiB", digits=2),
        Row("run.rrd per simulated minute per car", size_mib / (minutes * n_cars), "MiB", digits=2),
    ]


def fleet_rows(repeats: int) -> list[Row]:
    """The default run (`tidemark run`: separate processes, lockstep; the world records from
    the agents' telemetry) of 3 cars for `FLEET_DURATION_S`, with and without run.rrd,
    alternating; the world's own speed figure (start-up not included)."""
    plain, recorded = [], []
    for _ in range(repeats):
        for flags, into in (((NO_RECORD,), plain), ((), recorded)):
            fleet = run_fleet_of(DEFAULT_SCENARIO, *flags, "--duration", str(FLEET_DURATION_S))
            into.append(fleet["fleet"]["real_time_factor"])
    without_x, with_x = statistics.median(plain), statistics.median(recorded)
    return [
        Row("processes, 3 cars, no recording", without_x, "x real time"),
        Row("processes, 3 cars, recording run.rrd", with_x, "x real time"),
        Row(
            "processes: speed lost to recording",
            100.0 * (1.0 - with_x / without_x),
            "%",
            floor=FLOOR_COST_PERCENT,
            higher_is_better=False,
        ),
    ]


def main(repeats: int = 5) -> list[Row]:
    rows = run(repeats)
    print(table("in-process speed with and without the Rerun recording", rows))
    fleet = fleet_rows(max(1, min(repeats, 3)))  # each repeat is two whole fleet runs
    print(
        table(
            f"the fleet as separate processes (lockstep, {FLEET_DURATION_S:g} s simulated), "
            "with and without the recording",
            fleet,
        )
    )
    return rows + fleet
