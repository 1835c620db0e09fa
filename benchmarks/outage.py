"""`python -m benchmarks outage [OPTIONS]`: how soon cars track again after a radio outage.

The default scenario's three cars run over the radio on a virtual clock (`deploy.radio_loop`:
every part's core, bytes between them), and at each of several times into the run no byte
gets through either way for `--outage` seconds: each car's firmware drives its last command
for 0.1 s, straight on to 0.5 s, then stops. A car is **back** at the first time after its
firmware drives again from which, for `JUDGED_S`, its sensor is over the tape ≥ 90 % of the
steps and its agent detects crossings at half its rate before the outage or more (the rule
of tests/test_bridge.py's outage test). The table gives, per outage time, the share of the
car-outages back within `BACK_WITHIN_S`, and the time back p50 / p90 / max (inf: not before
the run ends, `AFTER_S` after the outage). Seeds 0–59 were used to tune the look after a gap
(vehicle_agent/resume.py); the default seeds, 60–119, were not.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from benchmarks.common import DEFAULT_SCENARIO, add_seed_arguments, machine_text

JUDGED_S = 2.0
"""A car tracks again once it has held the tape this long [s]."""
BACK_WITHIN_S = 2.5
"""... and counts as back if that began this soon after its firmware drove again [s]."""
AFTER_S = 11.0
"""The run goes on this long after the outage began [s]."""


def time_back_s(result: dict, index: int, car: int, resumed_s: float, cut_s: float) -> float:
    """The first time after ``resumed_s`` from which the car tracks for `JUDGED_S`, less
    ``resumed_s`` [s]; inf if never."""
    dt_s = result["dt_s"]
    on_tape = result["on_tape"][:, index]
    crossings = np.asarray(result["crossings_t_s"][car])
    rate_hz = np.sum((crossings >= 1.0) & (crossings < cut_s)) / (cut_s - 1.0)
    end_s = len(on_tape) * dt_s
    t_s = resumed_s
    while t_s + JUDGED_S <= end_s:
        lo, hi = round(t_s / dt_s), round((t_s + JUDGED_S) / dt_s)
        flips = np.sum((crossings >= t_s) & (crossings < t_s + JUDGED_S))
        if flips >= 0.5 * rate_hz * JUDGED_S and np.mean(on_tape[lo:hi]) >= 0.9:
            return t_s - resumed_s
        t_s += 0.1
    return np.inf


def one(job: tuple[int, float, float]) -> list[float]:
    """Each car's time back after one outage of one seed [s]."""
    from deploy import radio_loop
    from radio_bridge.frames import WatchdogState
    from scenario.model import load_scenario

    seed, cut_s, outage_s = job
    sc = load_scenario(
        DEFAULT_SCENARIO, [], seed=seed, duration_s=cut_s + AFTER_S, clock="realtime"
    )
    result = radio_loop.run(sc, outage_s=(cut_s, cut_s + outage_s))
    resumed = {
        c.car_id: c.t_s
        for c in result["changes"]
        if c.before == WatchdogState.WATCHDOG and c.after == WatchdogState.RUNNING
    }
    cars = sorted(result["crossings_t_s"])
    return [
        time_back_s(result, i, car, resumed[car], cut_s) if car in resumed else np.inf
        for i, car in enumerate(cars)
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks outage", description=__doc__)
    add_seed_arguments(parser, "60-119", "noise seeds")
    parser.add_argument(
        "--at", default="4,6,8,10,12", help="outage start times into the run [s] (default 4..12)"
    )
    parser.add_argument("--outage", type=float, default=1.7, help="outage length [s] (1.7)")
    args = parser.parse_args(argv)
    seeds = args.seeds
    cuts = [float(x) for x in args.at.split(",")]
    print(machine_text())
    print(
        f"\nradio outage of {args.outage:g} s, default scenario (3 cars), virtual clock, "
        f"seeds {seeds.start}-{seeds[-1]}; back = tracking again within {BACK_WITHIN_S:g} s"
    )
    print(f"  {'outage at':>9}  {'car-outages':>11}  {'back':>6}  {'p50 / p90 / max [s]':>20}")
    jobs = [(seed, cut, args.outage) for cut in cuts for seed in seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(one, jobs))
    every = []
    for cut in cuts:
        times = np.array(
            [t for job, r in zip(jobs, results, strict=True) if job[1] == cut for t in r]
        )
        every.append(times)
        print(_row(f"{cut:g} s", times))
    print(_row("all", np.concatenate(every)))
    return 0


def _row(label: str, times: np.ndarray) -> str:
    back = np.mean(times <= BACK_WITHIN_S)
    p50, p90, worst = (np.percentile(times, q, method="inverted_cdf") for q in (50, 90, 100))
    spread = f"{p50:.1f} / {p90:.1f} / {worst:.1f}"
    return f"  {label:>9}  {len(times):>11}  {100 * back:>5.0f}%  {spread:>20}"
