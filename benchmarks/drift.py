"""`python -m benchmarks drift [OPTIONS]`: the fleet on a drifting boundary (a spill carried
by a current, `world.boundary_motion`).

Runs in process, 1, 3 and 10 cars, 120 s, on the boundary suite's families (an ellipse, a
rounded polygon with 0.30 m corners, an irregular smooth curve with a 0.36 m tightest bend,
a stadium, a non-convex polygon; shape seed = noise seed), the edge carried at `--speed`
(1 cm/s) in a direction drawn from the seed and turned at `--turn` (0 deg/s). Once a second
of simulated time the fleet's estimate is measured against the edge where it lies then
(`sim_world.estimate_error`); the cars' tracking against the same moving edge (metrics.json).

Per shape and car count, over the seeds: the median of each run's mean estimate error in the
steady state (from `--steady` s, 60 s, on), the worst p95 of them, the worst max, the drift's
error at the end, lost events per car-hour, the worst rms cross-track. Floor (issue 16):
mean ≤ 3 cm in the steady state. `--set KEY=VALUE` overrides the scenario (e.g.
`--set estimate.track_drift=false --set estimate.forget_s=5`, the estimator without the drift
fit, forgetting instead).

Seeds 1–2 (ellipse, polygon, smooth, 1 cm/s) were used while building the drift fit; the
default seeds, 100–104, and the stadium and non-convex polygon were not.
"""

from __future__ import annotations

import argparse
import math
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks import estimate
from benchmarks.common import DEFAULT_SCENARIO, add_seed_arguments, machine_text

SHAPES = {
    **estimate.SHAPES,
    "stadium r0.40": ("stadium", 0.40),
    "concave r0.35": ("polygon-concave", 0.35),
}
CARS = estimate.CARS
DURATION_S = 120.0
MEAN_FLOOR_M = 0.03


def one(job: tuple) -> dict:
    """One run: the estimate's error against the moving edge once a second, and the cars'
    tracking of it."""
    from deploy.inprocess import InProcessRun
    from scenario.model import load_scenario
    from sim_world.estimate_error import estimate_error

    shape, cars, seed, speed_mps, turn_deg_s, overrides = job
    family, parameter = SHAPES[shape]
    heading = np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi)
    velocity = (speed_mps * math.cos(heading), speed_mps * math.sin(heading))
    sets = [
        estimate.generated_boundary(family, seed, parameter),
        f"world.boundary_motion.velocity_mps=[{velocity[0]!r}, {velocity[1]!r}]",
        f"world.boundary_motion.angular_rate_deg_s={turn_deg_s!r}",
        *overrides,
    ]
    scenario = load_scenario(DEFAULT_SCENARIO, sets, seed=seed, cars=cars, duration_s=DURATION_S)
    run = InProcessRun(scenario)
    rows, due_s = [], 1.0
    while not run.done:
        run.step()
        t_s = run.obs.t_s
        if t_s >= due_s and run.feed is not None:
            due_s += 1.0
            last = run.feed.estimator.last
            if last is not None:
                rows.append((t_s, estimate_error(last, run.surface, run.world.motion)))
    metrics = run.metrics()
    drift = run.feed.estimator.drift if run.feed is not None else None
    return {
        "shape": shape,
        "cars": cars,
        "seed": seed,
        "rows": rows,
        "lost_events": sum(c["lost_events"] for c in metrics["cars"].values()),
        "rms_m": max(c["rms_cross_track_m"] for c in metrics["cars"].values()),
        "drift_error_mps": _drift_error_mps(drift, run.world.motion, run.obs.t_s),
    }


def _drift_error_mps(drift, motion, t_s: float) -> float:
    """How far the fitted drift's velocity at the true pivot (where it lies at t_s) is from
    the true one [m/s]: each names its own pivot, and a turn makes their velocities differ by
    ω × the pivots' offset though both move the edge alike."""
    pivot = motion.to_world(np.array(motion.pivot_m), t_s)
    if drift is None:
        return float(np.hypot(*motion.velocity_mps))
    offset = pivot - drift.pivot_at(t_s)
    fitted = np.array(drift.velocity_mps) + drift.angular_rate_rad_s * np.array(
        [-offset[1], offset[0]]
    )
    return float(np.hypot(*(fitted - np.array(motion.velocity_mps))))


def steady(result: dict, from_s: float) -> dict:
    """A run's estimate error over the steady state: the mean of its per-second means, the
    p95 of them, the largest max; NaN where no estimate was made."""
    got = [e for t, e in result["rows"] if t >= from_s and e.get("estimated")]
    if not got:
        return {"mean_m": math.nan, "p95_m": math.nan, "max_m": math.nan}
    means = np.array([e["mean_m"] for e in got])
    return {
        "mean_m": float(means.mean()),
        "p95_m": float(np.percentile(means, 95)),
        "max_m": float(max(e["max_m"] for e in got)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks drift", description=__doc__)
    add_seed_arguments(parser, "100-104")
    parser.add_argument("--speed", type=float, default=0.01, help="drift speed [m/s] (0.01)")
    parser.add_argument("--turn", type=float, default=0.0, help="turn rate [deg/s] (0)")
    parser.add_argument("--steady", type=float, default=60.0, help="steady state from [s] (60)")
    parser.add_argument("--shapes", nargs="+", choices=list(SHAPES), default=list(SHAPES))
    parser.add_argument("--cars", nargs="+", type=int, default=list(CARS))
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override"
    )
    parser.add_argument("--plot", type=Path, default=None, help="write error-vs-time PNG here")
    args = parser.parse_args(argv)
    seeds = args.seeds
    print(machine_text())
    extra = f"; {' '.join(args.set)}" if args.set else ""
    print(
        f"\na drifting boundary, {100 * args.speed:g} cm/s, {args.turn:g} deg/s, in process, "
        f"{DURATION_S:g} s, seeds {seeds.start}-{seeds[-1]}{extra}; steady state from "
        f"{args.steady:g} s (floor: mean <= {100 * MEAN_FLOOR_M:g} cm)"
    )
    print(
        f"  {'shape':<14} {'cars':>4}  {'mean [cm]':>9}  {'p95 [cm]':>8}  {'max [cm]':>8}  "
        f"{'drift err [mm/s]':>16}  {'lost /car-h':>11}  {'rms [cm]':>8}  verdict"
    )
    jobs = [
        (shape, cars, seed, args.speed, args.turn, tuple(args.set))
        for shape in args.shapes
        for cars in args.cars
        for seed in seeds
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(one, jobs))
    below = 0
    for shape in args.shapes:
        for cars in args.cars:
            mine = [r for r in results if r["shape"] == shape and r["cars"] == cars]
            line, ok = _row(shape, cars, mine, args.steady)
            print(line)
            below += not ok
    if args.plot is not None:
        plot(results, args.plot, args.shapes, args.cars)
        print(f"\nplot: {args.plot}")
    return 0 if below == 0 else 1


def _row(shape: str, cars: int, mine: list[dict], from_s: float) -> tuple[str, bool]:
    figures = [steady(r, from_s) for r in mine]
    mean = np.median([f["mean_m"] for f in figures])
    p95 = max(f["p95_m"] for f in figures)
    worst = max(f["max_m"] for f in figures)
    drift_mm_s = 1000 * max(r["drift_error_mps"] for r in mine)
    car_hours = len(mine) * cars * DURATION_S / 3600.0
    lost = sum(r["lost_events"] for r in mine) / car_hours
    rms = 100 * max(r["rms_m"] for r in mine)
    ok = bool(mean <= MEAN_FLOOR_M)
    return (
        f"  {shape:<14} {cars:>4}  {100 * mean:>9.2f}  {100 * p95:>8.2f}  {100 * worst:>8.2f}  "
        f"{drift_mm_s:>16.2f}  {lost:>11.1f}  {rms:>8.2f}  {'ok' if ok else 'BELOW'}",
        ok,
    )


def plot(results: list[dict], path: Path, shapes: list[str], car_counts: list[int]) -> None:
    """The estimate's mean error against time, median over seeds, per shape (one panel
    each) and car count (one colour each); the floor as a grey line."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazy: matplotlib
    from matplotlib.figure import Figure

    figure = Figure(figsize=(3.0 * len(shapes), 3.4), dpi=110)
    axes = figure.subplots(1, len(shapes), sharey=True, squeeze=False)[0]
    for ax, shape in zip(axes, shapes, strict=True):
        for cars in car_counts:
            mine = [r for r in results if r["shape"] == shape and r["cars"] == cars]
            times = np.arange(1.0, DURATION_S + 1.0)
            curves = []
            for r in mine:
                t = np.array([t for t, e in r["rows"] if e.get("estimated")])
                m = np.array([e["mean_m"] for _, e in r["rows"] if e.get("estimated")])
                curves.append(np.interp(times, t, m, left=np.nan) if len(t) else times * np.nan)
            with warnings.catch_warnings():  # before the first estimate every run is NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                median = np.nanmedian(np.array(curves), axis=0)
            ax.plot(times, 100 * median, label=f"{cars} cars")
        ax.axhline(100 * MEAN_FLOOR_M, color="0.6", lw=1)
        ax.set_yscale("log")
        ax.set_title(shape, fontsize=9)
        ax.set_xlabel("time [s]")
    axes[0].set_ylabel("estimate mean error [cm]")
    axes[-1].legend(fontsize=8)
    figure.tight_layout()
    FigureCanvasAgg(figure).print_png(str(path))
