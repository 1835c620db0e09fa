"""`python -m benchmarks acquisition`: how soon a car set down off the tape holds the edge.

Cars are set down on the asphalt 0.5–1 m from the edge (inside or outside, any heading, drawn
from a seeded generator) on several boundaries, with and without the overhead camera, and run
in process (all starts of one boundary and seed in one run: the cars do not interact with the
convoy law off). A car **holds the edge** from the first time after which its sensor stays
within `BAND_M` (10 cm) of the black/teal edge for `HOLD_S` (5 s) without a break; its time to
the edge is that time (measured from the true trajectory). The table gives the median, p90 and
max over the starts (inf: not by `SEARCH_S`) and the shares within 15 s and 30 s (the floors
of issue 14: 90 % within 15 s, all within 30 s), for all starts and by camera, side and shape.
Starts, seeds and shapes are split into a tuning set and a report set (`TUNE`, `REPORT`); the
benchmark prints the report set.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from benchmarks.common import DEFAULT_SCENARIO, Row, table

BAND_M = 0.10
"""Holding the edge: the sensor within this distance of it [m] (issue 14's 10 cm)."""
HOLD_S = 5.0
"""... for this long [s]."""
SEARCH_S = 45.0
"""Starts not holding the edge by then count as never [s]."""
NEAR_M = (0.5, 1.0)
"""Distances from the edge a car is set down at [m]."""
NO_CAMERA = "camera.dropout_prob=1.0"


@dataclass(frozen=True)
class Case:
    """One boundary, one noise seed, one start seed, with or without the camera."""

    boundary: str
    seed: int
    start_seed: int
    camera: bool


BOUNDARIES = {
    "ellipse": "{}",
    "smooth-0": '{kind = "generated", family = "smooth", shape_seed = 0}',
    "smooth-1": '{kind = "generated", family = "smooth", shape_seed = 1}',
    "smooth-2": '{kind = "generated", family = "smooth", shape_seed = 2}',
    "stadium-0": '{kind = "generated", family = "stadium", shape_seed = 0}',
    "stadium-1": '{kind = "generated", family = "stadium", shape_seed = 1}',
    "polygon-0": '{kind = "generated", family = "polygon", shape_seed = 0, radius_m = 0.35}',
    "polygon-1": '{kind = "generated", family = "polygon", shape_seed = 1, radius_m = 0.35}',
    "ellipse-gen-1": '{kind = "generated", family = "ellipse", shape_seed = 1}',
}
TUNE = [
    Case(b, seed, seed + 100, camera)
    for b in ("ellipse", "smooth-0", "stadium-0", "polygon-0")
    for seed in range(1, 13)
    for camera in (True, False)
]
REPORT = [
    Case(b, seed, seed + 200, camera)
    for b in ("ellipse", "smooth-1", "smooth-2", "stadium-1", "polygon-1", "ellipse-gen-1")
    for seed in (11, 12)
    for camera in (True, False)
]
CARS_PER_RUN = 8
"""Starts per case: half inside, half outside the edge."""


def start_poses(surface, n: int, rng: np.random.Generator) -> list[tuple[float, float, float]]:
    """n poses (x_m, y_m, heading_deg) on the asphalt between `NEAR_M` of the edge, half inside
    and half outside (as many inside as the shape has room for), headings uniform."""
    lo, hi = NEAR_M
    pts = surface.curve.points_m
    box_lo, box_hi = pts.min(axis=0) - hi, pts.max(axis=0) + hi
    candidates = rng.uniform(box_lo, box_hi, size=(20000, 2))
    signed = surface.signed_distance_m(candidates)
    near = (np.abs(signed) >= lo) & (np.abs(signed) <= hi)
    inside = candidates[near & (signed > 0)]
    outside = candidates[near & (signed < 0)]
    n_in = min(n // 2, len(inside))
    chosen = np.concatenate([inside[:n_in], outside[: n - n_in]])
    headings = rng.uniform(-180.0, 180.0, size=len(chosen))
    return [(float(x), float(y), float(h)) for (x, y), h in zip(chosen, headings, strict=True)]


def time_to_edge_s(t_s: np.ndarray, signed_m: np.ndarray) -> float:
    """The first time from which |signed_m| stays within `BAND_M` for `HOLD_S` [s]; inf if none
    by `SEARCH_S`."""
    dt = float(t_s[1] - t_s[0])
    window = int(round(HOLD_S / dt))
    bad = np.flatnonzero(np.abs(signed_m) > BAND_M)
    # Runs of good samples: from one bad sample (exclusive) to the next.
    starts = np.concatenate(([0], bad + 1))
    ends = np.concatenate((bad, [len(signed_m)]))
    long_enough = (ends - starts) >= window
    if not np.any(long_enough):
        return np.inf
    t = float(t_s[starts[np.argmax(long_enough)]] - t_s[0])
    return t if t <= SEARCH_S else np.inf


def case_overrides(case: Case, poses) -> list[str]:
    cars = ", ".join(
        f"{{id = {i + 1}, start = {{x_m = {x}, y_m = {y}, heading_deg = {h}}}}}"
        for i, (x, y, h) in enumerate(poses)
    )
    overrides = [
        f"world.boundary={BOUNDARIES[case.boundary]}",
        "convoy.enabled=false",
        f"cars=[{cars}]",
    ]
    return overrides + ([] if case.camera else [NO_CAMERA])


def run_case(case: Case, extra: tuple[str, ...] = ()) -> list[tuple[float, bool]]:
    """Time to the edge of each start of `case` [s] (inf: not by `SEARCH_S`), and whether it
    was set down inside the edge."""
    from deploy.inprocess import InProcessRun
    from scenario.model import load_scenario
    from sim_world.build import build_surface

    plain = load_scenario(DEFAULT_SCENARIO, [f"world.boundary={BOUNDARIES[case.boundary]}"], cars=1)
    surface = build_surface(plain)
    poses = start_poses(surface, CARS_PER_RUN, np.random.default_rng(case.start_seed))
    scenario = load_scenario(
        DEFAULT_SCENARIO,
        [*case_overrides(case, poses), *extra],
        seed=case.seed,
        duration_s=SEARCH_S + HOLD_S,
    )
    run = InProcessRun(scenario)
    run.run()
    n = run.log.n_steps
    t = run.log.t[:n]
    x, y = run.log.column("x")[:n], run.log.column("y")[:n]
    times = []
    for i in range(len(poses)):
        signed = surface.signed_distance_m(np.stack([x[:, i], y[:, i]], axis=-1))
        times.append((time_to_edge_s(t, signed), bool(signed[0] > 0.0)))
    return times


def run_cases(cases: list[Case], extra: tuple[str, ...] = (), workers: int = 2) -> list[list]:
    """`run_case` over cases in `workers` processes."""
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(run_case, cases, [extra] * len(cases)))


def summary(times: list[float]) -> dict[str, float]:
    """Median, p90, max [s] and shares within 15 s and 30 s of times to the edge."""
    a = np.asarray(times, dtype=float)
    return {
        "starts": len(a),
        "median_s": float(np.median(a)),
        "p90_s": float(np.quantile(a, 0.9, method="higher")),
        "max_s": float(np.max(a)),
        "within_15s": float(np.mean(a <= 15.0)),
        "within_30s": float(np.mean(a <= 30.0)),
    }


def summary_text(label: str, s: dict[str, float]) -> str:
    return (
        f"{label:<16} starts {s['starts']:3d}  median {s['median_s']:5.1f} s  "
        f"p90 {s['p90_s']:5.1f} s  max {s['max_s']:5.1f} s  "
        f"within 15 s {100 * s['within_15s']:3.0f} %  within 30 s {100 * s['within_30s']:3.0f} %"
    )


ON_EDGE_SEEDS = tuple(range(1, 11))


def on_edge_text() -> str:
    """The default scenario's cars, started on the edge, over `ON_EDGE_SEEDS` (180 s): what
    acquisition must leave as it was."""
    from deploy.inprocess import InProcessRun
    from scenario.model import load_scenario

    cars = []
    for seed in ON_EDGE_SEEDS:
        run = InProcessRun(load_scenario(DEFAULT_SCENARIO, seed=seed, duration_s=180.0))
        run.run()
        cars += list(run.metrics()["cars"].values())
    rms = [m["rms_cross_track_m"] for m in cars]
    return (
        f"on the edge (default scenario, seeds {ON_EDGE_SEEDS[0]}-{ON_EDGE_SEEDS[-1]}, 180 s, "
        f"{len(cars)} car-runs): rms {100 * np.mean(rms):.2f} cm (worst {100 * max(rms):.2f}), "
        f"max {100 * max(m['max_cross_track_m'] for m in cars):.1f} cm, efficiency "
        f"{np.mean([m['progress_efficiency'] for m in cars]):.3f}, lost events "
        f"{sum(m['lost_events'] for m in cars)}"
    )


def main(repeats: int) -> list[Row]:
    del repeats  # deterministic: one run per case
    results = run_cases(REPORT, workers=1)
    starts = [(c, t, inside) for c, run in zip(REPORT, results, strict=True) for t, inside in run]
    flat = [t for _, t, _ in starts]
    groups = {
        "camera": lambda c, inside: c.camera,
        "no camera": lambda c, inside: not c.camera,
        "inside": lambda c, inside: inside,
        "outside": lambda c, inside: not inside,
    }
    for b in dict.fromkeys(c.boundary for c in REPORT):
        groups[b] = lambda c, inside, b=b: c.boundary == b
    print(summary_text("all", summary(flat)))
    for label, chosen in groups.items():
        times = [t for c, t, inside in starts if chosen(c, inside)]
        print(summary_text(label, summary(times)))
    s = summary(flat)
    rows = [
        Row("median time to the edge", s["median_s"], "s"),
        Row("p90 time to the edge", s["p90_s"], "s"),
        Row("starts within 15 s", 100 * s["within_15s"], "%", floor=90.0),
        Row("starts within 30 s", 100 * s["within_30s"], "%", floor=100.0),
    ]
    print(table("time to the edge from 0.5-1 m off the tape (report starts)", rows))
    print(on_edge_text())
    return rows
