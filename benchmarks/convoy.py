"""Convoy gap statistics in process: how well eq. 7 holds 10 and 30 cars together.

The convoy3 scenario grown to N cars (ids 1..N, the order ascending), each car with its own
speed error drawn uniformly from ±10 % (a seeded generator: seed i for repeat i), on the
default ellipse scaled up until its length is at least twice the convoy's (N·D_critical), for
120 s simulated. The figures come from the true trajectory (metrics.json's fleet figures),
pooled over the consecutive pairs of a run whose two cars held the tape (a car that loses the
tape drops out of the convoy, and its gaps say nothing of the law), and are medians over the
repeats (one seed each). The table's heading says how many pairs held.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from benchmarks.common import Row, table
from deploy.inprocess import InProcessRun
from scenario.curve import build_curve
from scenario.model import Scenario, load_scenario, resolved_dict

CONVOY3 = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "convoy3.toml"
SIZES = (10, 30)
DURATION_S = 120.0
BIAS = 0.10
FLOOR_IN_BAND = 0.95
TAPE_M = 0.10
"""A car further than this from the edge at any time has left the tape pair (10 cm wide)."""


def convoy_scenario(n_cars: int, seed: int, duration_s: float = DURATION_S) -> Scenario:
    """convoy3 with `n_cars` cars of speed errors uniform in ±BIAS, on an ellipse long enough."""
    base = load_scenario(CONVOY3, seed=seed, duration_s=duration_s, cars=n_cars)
    raw = resolved_dict(base)
    convoy_m = n_cars * base.convoy.d_critical_m
    scale = max(1.0, 2.0 * convoy_m / build_curve(base.world.boundary).length_m)
    boundary = raw["world"]["boundary"]
    boundary["a_m"] *= scale
    boundary["b_m"] *= scale
    biases = np.random.default_rng(seed).uniform(-BIAS, BIAS, n_cars)
    for car, bias in zip(raw["cars"], biases, strict=True):
        car["speed_bias"] = round(float(bias), 4)
    return Scenario.model_validate(raw)


def measure(n_cars: int, seed: int) -> dict:
    """One run's figures: gap statistics pooled over the pairs whose two cars held the tape
    (no lost event, never more than TAPE_M off the edge), the closest two cars, its speed."""
    scenario = convoy_scenario(n_cars, seed)
    run = InProcessRun(scenario)
    start = time.perf_counter()
    run.run()
    wall_s = time.perf_counter() - start
    metrics = run.metrics()
    cars, fleet = metrics["cars"], metrics["fleet"]
    held = {
        car_id
        for car_id, m in cars.items()
        if m["lost_events"] == 0 and m["max_cross_track_m"] < TAPE_M
    }
    gaps = [g for pair, g in fleet["gaps"].items() if set(pair.split("_")) <= held]
    return {
        "pairs": len(fleet["gaps"]),
        "held_pairs": len(gaps),
        "mean_m": statistics.fmean(g["mean_m"] for g in gaps),
        "std_m": statistics.fmean(g["std_m"] for g in gaps),
        "min_m": min(g["min_m"] for g in gaps),
        "max_m": max(g["max_m"] for g in gaps),
        "in_band": statistics.fmean(g["in_band_fraction"] for g in gaps),
        "min_distance_m": fleet["min_gap_m"],
        "x_real_time": DURATION_S / wall_s,
        "band": tuple(fleet["gap_band_m"]),
    }


def run(repeats: int = 5) -> list[Row]:
    rows = []
    for n_cars in SIZES:
        runs = [measure(n_cars, seed) for seed in range(1, repeats + 1)]
        band = runs[0]["band"]

        def median(key: str, runs=runs) -> float:
            return statistics.median(r[key] for r in runs)

        held = sum(r["held_pairs"] for r in runs)
        pairs = sum(r["pairs"] for r in runs)
        print(
            f"convoy: {n_cars} cars, speed errors uniform in ±{BIAS:.0%}, {DURATION_S:g} s "
            f"simulated, median of {repeats} seeds; band [{band[0]:g}, {band[1]:g}] m; "
            f"pairs whose cars held the tape: {held} of {pairs}"
        )
        rows += [
            Row(f"{n_cars} cars: mean gap", median("mean_m"), "m", digits=3),
            Row(f"{n_cars} cars: gap std", median("std_m"), "m", digits=3),
            Row(f"{n_cars} cars: smallest gap", median("min_m"), "m", digits=3),
            Row(f"{n_cars} cars: largest gap", median("max_m"), "m", digits=3),
            Row(
                f"{n_cars} cars: time in band",
                median("in_band"),
                "fraction",
                floor=FLOOR_IN_BAND,
                digits=4,
            ),
            Row(f"{n_cars} cars: closest two cars", median("min_distance_m"), "m", digits=3),
            Row(f"{n_cars} cars: speed", median("x_real_time"), "x real time", digits=1),
        ]
    return rows


def main(repeats: int = 5) -> list[Row]:
    rows = run(repeats)
    print(table("convoy gaps in process (eq. 7), from the true trajectory", rows))
    return rows
