"""Agent core cost per sensor sample: µs per `AgentCore.on_sample` call.

The input is realistic: the raw IR samples one car read during a short in-process run of the
default scenario (so the stream holds real crossings, noise and spikes), fed open loop to a
fresh `AgentCore`. For the batch, every car gets the same stream shifted by its own phase, so
the cars' crossings do not coincide.
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks.common import DEFAULT_SCENARIO, Row, median_of, table
from deploy.inprocess import InProcessRun
from scenario.agent_build import build_agent
from scenario.model import load_scenario
from vehicle_agent.agent import AgentCore

FLOOR_ONE_CAR_US = 20.0
BATCH_CARS = 1000
RECORD_S = 20.0


def record_stream(duration_s: float = RECORD_S):
    """(params, t_s, z_raw, crossings) from one car's in-process run of the default scenario."""
    scenario = load_scenario(DEFAULT_SCENARIO, cars=1, duration_s=duration_s)
    run = InProcessRun(scenario)
    run.run()
    n = run.log.n_steps
    t_s = run.log.t[:n].copy()
    z_raw = run.log.column("z_raw")[:, 0].copy()
    return build_agent(scenario), t_s, z_raw, int(run.log.crossed[:n].sum())


def phase_shifted(z_raw: np.ndarray, n_cars: int) -> np.ndarray:
    """(steps, n_cars): car i reads the stream rolled by i/n_cars of its length."""
    steps = len(z_raw)
    shifts = (np.arange(n_cars) * steps) // n_cars
    index = (np.arange(steps)[:, None] - shifts[None, :]) % steps
    return z_raw[index]


def seconds_per_call(params, t_s: np.ndarray, z: np.ndarray) -> float:
    """Feed `z` (steps, cars) to a fresh AgentCore; wall seconds per on_sample call."""
    agent = AgentCore(params, z.shape[1])
    rows = [np.ascontiguousarray(z[k]) for k in range(len(t_s))]
    times = [float(t) for t in t_s]
    start = time.perf_counter()
    for t, row in zip(times, rows, strict=True):
        agent.on_sample(t, row)
    return (time.perf_counter() - start) / len(times)


def run(repeats: int = 5) -> list[Row]:
    params, t_s, z_raw, crossings = record_stream()
    one = z_raw[:, None]
    batch = phase_shifted(z_raw, BATCH_CARS)
    one_s = median_of(lambda: seconds_per_call(params, t_s, one), repeats)
    batch_s = median_of(lambda: seconds_per_call(params, t_s, batch), repeats)
    print(
        f"agent_core: {len(t_s)} recorded samples ({RECORD_S:g} s at "
        f"{1 / params.sample_period_s:g} Hz, {crossings} crossings detected in the recording), "
        f"median of {repeats} repeats"
    )
    return [
        Row(
            "on_sample, 1 car",
            one_s * 1e6,
            "µs/call",
            floor=FLOOR_ONE_CAR_US,
            higher_is_better=False,
        ),
        Row(f"on_sample, {BATCH_CARS} cars", batch_s * 1e6, "µs/call"),
        Row(
            f"on_sample, {BATCH_CARS} cars, per car", batch_s * 1e6 / BATCH_CARS, "µs/car", digits=2
        ),
    ]


def main(repeats: int = 5) -> list[Row]:
    rows = run(repeats)
    print(table("agent core cost per sensor sample", rows))
    return rows
