"""In-process speed of a 50-car convoy: simulated seconds per wall second with eq. 7 on and off.

The `convoy` benchmark's scenario (convoy3 grown to 50 cars, speed errors uniform in ±10 %, the
ellipse scaled to twice the convoy's length), 20 s simulated, no recording; the same run with
`convoy.enabled = false` beside it. `InProcessRun.run()` is timed (the world, the camera, the
station's estimate, every agent and, when on, every car's convoy law); building the run is
not. Repeat i runs seed i, on and off alternately.
"""

from __future__ import annotations

import statistics

from benchmarks.common import Row, table, timed
from benchmarks.convoy import convoy_scenario
from deploy.inprocess import InProcessRun
from scenario.model import Scenario, resolved_dict

N_CARS = 50
DURATION_S = 20.0
FLOOR_ON = 30.0
"""Issue 18: 50 cars with the convoy ≥ 30× real time."""


def without_convoy(scenario: Scenario) -> Scenario:
    raw = resolved_dict(scenario)
    raw["convoy"]["enabled"] = False
    return Scenario.model_validate(raw)


def real_time_factor(scenario: Scenario) -> float:
    run = InProcessRun(scenario)
    return DURATION_S / timed(run.run)


def run(repeats: int = 5) -> list[Row]:
    on, off = [], []
    for seed in range(1, repeats + 1):
        scenario = convoy_scenario(N_CARS, seed, DURATION_S)
        on.append(real_time_factor(scenario))
        off.append(real_time_factor(without_convoy(scenario)))
    print(
        f"convoy_speed: {N_CARS} cars in process, {DURATION_S:g} s simulated, no recording, "
        f"median of {repeats} seeds (on: {', '.join(f'{x:.1f}' for x in on)}; "
        f"off: {', '.join(f'{x:.1f}' for x in off)})"
    )
    ratio = statistics.median(a / b for a, b in zip(on, off, strict=True))
    return [
        Row(f"{N_CARS} cars, convoy on", statistics.median(on), "x real time", floor=FLOOR_ON),
        Row(f"{N_CARS} cars, convoy off", statistics.median(off), "x real time"),
        Row("on / off, pair by pair", ratio, "ratio", digits=2),
    ]


def main(repeats: int = 5) -> list[Row]:
    rows = run(repeats)
    print(table("a convoy's speed in process", rows))
    return rows
