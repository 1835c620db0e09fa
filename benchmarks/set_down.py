"""`python -m benchmarks set_down [OPTIONS]`: how soon a car set down off the tape holds the
edge while the rest of its fleet tracks it.

The default scenario's three cars run in process on a boundary for `SET_DOWN_AT_S` (the
fleet's estimate has closed by then). Then car 1 is picked up and set down on the asphalt
0.5–1 m from the edge (inside on even seeds where the shape has room, else outside; heading
anywhere; drawn as `benchmarks.acquisition` draws its starts), and its agent starts afresh
(`AgentCore.restart`, as a restarted process would). From then on it **holds the edge** from
the first time after which its sensor stays within 10 cm of the edge for 5 s (true
trajectory; `benchmarks.acquisition.time_to_edge_s`). Two arms, the same in all else: the car
searches for the tape as a start off the tape does (`estimate.home_set_down = false`), or
heads for the fleet's estimate (the default). The table gives, per arm, the median, p90 and
worst time and the shares within 15 s and 30 s (issue 14's floors: 90 % and all), with the
runs whose estimate had not closed by the set-down counted apart. Nothing was tuned on these
runs: the rule reuses the lost car's homing (`vehicle_agent.fleet_boundary`).
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from benchmarks.acquisition import BOUNDARIES, start_poses, summary, summary_text, time_to_edge_s
from benchmarks.common import DEFAULT_SCENARIO, machine_text

SET_DOWN_AT_S = 30.0
AFTER_S = 36.0
"""The run goes on this long after the set-down: 30 s to take the edge, 5 s to hold it [s]."""
SHAPES = {
    **BOUNDARIES,
    "concave-0": '{kind = "generated", family = "polygon-concave", shape_seed = 0}',
    "concave-1": '{kind = "generated", family = "polygon-concave", shape_seed = 1}',
}
"""`benchmarks.acquisition`'s boundaries, and non-convex rounded polygons (0.30 m corners)."""
TUNE_SHAPES = ("ellipse", "smooth-0", "stadium-0", "polygon-0", "concave-0")
REPORT_SHAPES = (
    "ellipse",
    "smooth-1",
    "smooth-2",
    "stadium-1",
    "polygon-1",
    "ellipse-gen-1",
    "concave-1",
)
ARMS = {
    "searches for the tape": ("estimate.home_set_down=false",),
    "heads for the estimate": (),
}


def one(job: tuple[str, int, str, tuple[str, ...]]) -> tuple[float, bool, bool]:
    """Time from the set-down to holding the edge [s] (inf: not within 30 s), whether the car
    was set down inside, and whether the fleet's estimate had closed by then."""
    from deploy.inprocess import InProcessRun
    from scenario.model import load_scenario
    from sim_world.build import build_surface

    shape, seed, arm, extra = job
    overrides = [f"world.boundary={SHAPES[shape]}", *ARMS[arm], *extra]
    scenario = load_scenario(
        DEFAULT_SCENARIO, overrides, seed=seed, duration_s=SET_DOWN_AT_S + AFTER_S
    )
    run = InProcessRun(scenario)
    while run.obs.t_s < SET_DOWN_AT_S:
        run.step()
    closed = run.agent.map_use.fleet_boundary is not None
    surface = build_surface(scenario)
    poses = start_poses(surface, 2, np.random.default_rng(seed + 300))
    x_m, y_m, heading_deg = poses[seed % len(poses)]
    state = run.world.state
    state.x_m[0], state.y_m[0], state.heading_rad[0] = x_m, y_m, np.radians(heading_deg)
    run.agent.restart(0)
    t_s, xy = [], []
    while not run.done:
        run.step()
        t_s.append(run.obs.t_s)
        xy.append((run.world.state.x_m[0], run.world.state.y_m[0]))
    signed = surface.signed_distance_m(np.array(xy))
    taken_s = time_to_edge_s(np.array(t_s), signed)
    inside = bool(surface.signed_distance_m(np.array([[x_m, y_m]]))[0] > 0.0)
    return (taken_s if taken_s <= 30.0 else np.inf), inside, closed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks set_down", description=__doc__)
    parser.add_argument("--split", choices=("tune", "report"), default="report")
    parser.add_argument("--seeds", type=int, default=10, help="seeds per shape (10)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="a scenario key, both arms"
    )
    args = parser.parse_args(argv)
    shapes = TUNE_SHAPES if args.split == "tune" else REPORT_SHAPES
    first_seed = 0 if args.split == "tune" else 1000
    seeds = range(first_seed, first_seed + args.seeds)
    print(machine_text())
    print(
        f"\ncar 1 of the default scenario set down 0.5-1 m off the tape at {SET_DOWN_AT_S:g} s "
        f"and restarted, the other two tracking; {args.split} split: "
        f"{', '.join(shapes)}; seeds {seeds.start}-{seeds[-1]}; {' '.join(args.set) or 'defaults'}"
    )
    for arm in ARMS:
        jobs = [(shape, seed, arm, tuple(args.set)) for shape in shapes for seed in seeds]
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(one, jobs))
        times = [t for t, _, closed in results if closed]
        print(f"\n{arm} ({len(results) - len(times)} runs without a closed estimate left out)")
        print(summary_text("all", summary(times)))
        for label, side in (("inside", True), ("outside", False)):
            chosen = [t for t, inside, closed in results if closed and inside == side]
            if chosen:
                print(summary_text(label, summary(chosen)))
        for shape in shapes:
            chosen = [
                t
                for (s, *_), (t, _, closed) in zip(jobs, results, strict=True)
                if s == shape and closed
            ]
            print(summary_text(shape, summary(chosen)))
    return 0
