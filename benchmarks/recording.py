"""What the Rerun recording costs: in-process speed of the 3-car demo with and without it, and
the size of run.rrd.

Both runs step the default scenario (three cars, 50 Hz) for `DURATION_S` simulated seconds.
The run without a recording times `InProcessRun.run()`; the run with one also times opening the
recording (`record_to`: static geometry, blueprint) and closing it (last rows and footer), so
the figure is the whole cost. The two kinds alternate within each repeat, so a change of load on
the machine hits both alike. Building the run is not timed.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from benchmarks.common import DEFAULT_SCENARIO, Row, table
from deploy.inprocess import RECORDING_NAME, InProcessRun
from deploy.scenario import Scenario, load_scenario

DURATION_S = 120.0
FLOOR_COST_PERCENT = 25.0


def demo_scenario(duration_s: float = DURATION_S) -> Scenario:
    return load_scenario(DEFAULT_SCENARIO, duration_s=duration_s)


def real_time_factor(scenario: Scenario, folder: Path | None) -> tuple[float, int]:
    """Simulated seconds per wall second of one fresh run, recording into `folder` unless it
    is None; and the recording's size [bytes] (0 without one)."""
    run = InProcessRun(scenario)
    sim_s = run.n_steps / scenario.sensor.rate_hz
    start = time.perf_counter()
    if folder is not None:
        run.record_to(folder / RECORDING_NAME)
    run.run()
    run.close_recording()
    wall_s = time.perf_counter() - start
    size = (folder / RECORDING_NAME).stat().st_size if folder is not None else 0
    return sim_s / wall_s, size


def run(repeats: int = 5) -> list[Row]:
    scenario = demo_scenario()
    n_cars = len(scenario.cars)
    plain, recorded, sizes = [], [], []
    with tempfile.TemporaryDirectory(prefix="tidemark-bench-") as tmp:
        for k in range(repeats):
            plain.append(real_time_factor(scenario, None)[0])
            folder = Path(tmp) / str(k)
            folder.mkdir()
            speed, size = real_time_factor(scenario, folder)
            recorded.append(speed)
            sizes.append(size)
    without_x = statistics.median(plain)
    with_x = statistics.median(recorded)
    cost = 100.0 * (1.0 - with_x / without_x)
    minutes = DURATION_S / 60.0
    size_mib = statistics.median(sizes) / 2**20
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
        Row("run.rrd size", size_mib, "MiB", digits=2),
        Row("run.rrd per simulated minute per car", size_mib / (minutes * n_cars), "MiB", digits=2),
    ]


def main(repeats: int = 5) -> list[Row]:
    rows = run(repeats)
    print(table("in-process speed with and without the Rerun recording", rows))
    return rows
