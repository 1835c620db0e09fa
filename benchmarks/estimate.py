"""`python -m benchmarks estimate [OPTIONS]`: how well the fleet's crossings place the boundary.

Runs in process (the agents' own crossing points, the station's estimator), 1, 3 and 10 cars
on an ellipse, a rounded polygon with 0.30 m corners and an irregular smooth curve with a
0.36 m tightest bend (generated shapes, shape seed = noise seed), and measures the estimate
against the true edge once a second of simulated time: the mean, p95 and max distance of its
covered samples from the edge, and the share of the edge it covers (sim_world.estimate_error).
The table gives the figures at **two laps of the fleet** (2 × the edge's length / speed):
the median over seeds of the mean distance, the worst max, the least coverage, and when the
estimate first closed. Floors (issue 16): mean ≤ 1.5 cm and max ≤ 5 cm after two laps.

Seeds 0–4 were used while building the estimator; the default seeds, 100–109, were not.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks.common import DEFAULT_SCENARIO, add_seed_arguments, machine_text

SHAPES = {
    "ellipse": ("ellipse", 0.8),
    "polygon r0.30": ("polygon", 0.30),
    "smooth r0.36": ("smooth", 0.36),
}
CARS = (1, 3, 10)
MEAN_FLOOR_M = 0.015
MAX_FLOOR_M = 0.05
LAPS = 2.0
MARGIN_S = 6.0
"""The run goes on this long past two laps [s]."""


def generated_boundary(family: str, seed: int, parameter: float) -> str:
    """The `--set` of a generated boundary of `family` with its parameter, shape seed `seed`."""
    from scenario.world_config import GENERATED_FAMILY_KEYS

    key = GENERATED_FAMILY_KEYS[family]
    return (
        f'world.boundary={{kind = "generated", family = "{family}", shape_seed = {seed}, '
        f"{key} = {parameter!r}}}"
    )


def one(job: tuple[str, int, int, tuple[str, ...]]) -> dict:
    """One run: the estimate's error against the true edge once a second."""
    from base_station.boundary_estimate import Crossing
    from base_station.build import build_estimator
    from deploy.inprocess import InProcessRun
    from scenario.boundary_families import generate
    from scenario.model import load_scenario
    from sim_world.estimate_error import estimate_error

    shape, cars, seed, overrides = job
    family, parameter = SHAPES[shape]
    length_m = generate(family, seed, parameter).length_m
    sets = [generated_boundary(family, seed, parameter), *overrides]
    scenario = load_scenario(DEFAULT_SCENARIO, sets, seed=seed, cars=cars)
    two_laps_s = LAPS * length_m / scenario.agent.speed
    scenario = load_scenario(
        DEFAULT_SCENARIO, sets, seed=seed, cars=cars, duration_s=two_laps_s + MARGIN_S
    )
    run = InProcessRun(scenario)
    run.feed = None  # fed here, so that it is asked for an estimate every second
    estimator = build_estimator(scenario)
    rows, due_s = [], 1.0
    while not run.done:
        t_s = run.obs.t_s
        run.step()
        for i in np.flatnonzero(run.log.crossed[run.log.n_steps - 1]):
            p = run.agent.crossing_point(int(i), t_s)
            if math.isfinite(p.x_m):
                car = int(run.cars.car_ids[i])
                estimator.add(Crossing(p.t_s, p.x_m, p.y_m, car, p.side, p.sigma_m))
        if t_s >= due_s:
            due_s += 1.0
            error = estimate_error(estimator.update(t_s), run.surface)
            rows.append((t_s, error))
    return {"shape": shape, "cars": cars, "seed": seed, "two_laps_s": two_laps_s, "rows": rows}


def at_two_laps(result: dict) -> dict:
    """The figures of the last estimate made by two laps of the fleet."""
    before = [e for t, e in result["rows"] if t <= result["two_laps_s"]]
    closed = [t for t, e in result["rows"] if e.get("closed")]
    last = before[-1] if before else {"estimated": False}
    return {**last, "closed_at_s": closed[0] if closed else math.inf}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks estimate", description=__doc__)
    add_seed_arguments(parser, "100-109")
    parser.add_argument("--plot", type=Path, default=None, help="write error-vs-time PNG here")
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override"
    )
    args = parser.parse_args(argv)
    seeds = args.seeds
    print(machine_text())
    print(
        f"\nboundary estimate against the true edge, in process, seeds {seeds.start}-{seeds[-1]}; "
        f"at two laps "
        f"of the fleet (floors: mean <= {100 * MEAN_FLOOR_M:g} cm, max <= {100 * MAX_FLOOR_M:g} cm)"
    )
    header = (
        f"  {'shape':<14} {'cars':>4}  {'mean [cm]':>9}  {'p95 [cm]':>8}  {'max [cm]':>8}  "
        f"{'covered':>7}  {'closed at [s] p50/max':>21}  verdict"
    )
    print(header)
    jobs = [(s, c, seed, tuple(args.set)) for s in SHAPES for c in CARS for seed in seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(one, jobs))
    below = 0
    for shape in SHAPES:
        for cars in CARS:
            mine = [at_two_laps(r) for r in results if r["shape"] == shape and r["cars"] == cars]
            print(_row(shape, cars, mine))
            below += _verdict(mine) != "ok"
    if args.plot is not None:
        plot(results, args.plot)
        print(f"\nplot: {args.plot}")
    return 0 if below == 0 else 1


def _verdict(mine: list[dict]) -> str:
    if not all(m.get("estimated") for m in mine):
        return "BELOW (no estimate)"
    mean = np.median([m["mean_m"] for m in mine])
    worst = max(m["max_m"] for m in mine)
    return "ok" if mean <= MEAN_FLOOR_M and worst <= MAX_FLOOR_M else "BELOW"


def _row(shape: str, cars: int, mine: list[dict]) -> str:
    got = [m for m in mine if m.get("estimated")]
    if not got:
        return f"  {shape:<14} {cars:>4}  no estimate"
    mean = 100 * np.median([m["mean_m"] for m in got])
    p95 = 100 * np.median([m["p95_m"] for m in got])
    worst = 100 * max(m["max_m"] for m in got)
    covered = min(m["covered_fraction"] for m in got)
    closed = [m["closed_at_s"] for m in mine]
    closed_text = f"{np.median(closed):.0f} / {max(closed):.0f}"
    return (
        f"  {shape:<14} {cars:>4}  {mean:>9.2f}  {p95:>8.2f}  {worst:>8.2f}  {covered:>7.2f}  "
        f"{closed_text:>21}  {_verdict(mine)}"
    )


def plot(results: list[dict], path: Path) -> None:
    """Mean and max distance against time in laps of the fleet, median over seeds, per shape
    (one panel each) and car count (one colour each)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazy: matplotlib
    from matplotlib.figure import Figure

    figure = Figure(figsize=(11.0, 3.6), dpi=110)
    FigureCanvasAgg(figure)
    axes = figure.subplots(1, len(SHAPES), sharey=True)
    for ax, shape in zip(axes, SHAPES, strict=True):
        for n, cars in enumerate(CARS):
            mine = [r for r in results if r["shape"] == shape and r["cars"] == cars]
            laps = np.arange(0.25, LAPS + 0.3, 0.25)
            for key, style in (("mean_m", "-"), ("max_m", ":")):
                values = []
                for lap in laps:
                    at = []
                    for r in mine:
                        t_end = lap * r["two_laps_s"] / LAPS
                        rows = [e for t, e in r["rows"] if t <= t_end and e.get("estimated")]
                        at.append(100 * rows[-1][key] if rows else np.nan)
                    values.append(np.nanmedian(at) if np.any(np.isfinite(at)) else np.nan)
                label = f"{cars} car{'s' if cars > 1 else ''}, {key[:-2]}"
                ax.plot(laps, values, style, color=f"C{n}", label=label)
        ax.axhline(100 * MEAN_FLOOR_M, color="grey", lw=0.8)
        ax.axhline(100 * MAX_FLOOR_M, color="grey", lw=0.8, ls=":")
        ax.set_title(shape)
        ax.set_xlabel("laps of the fleet")
        ax.set_yscale("log")
    axes[0].set_ylabel("distance from the true edge [cm]")
    axes[-1].legend(fontsize=7, loc="upper right")
    figure.suptitle("Boundary estimate error against time (median over seeds)", fontsize=10)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
