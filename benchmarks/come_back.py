"""`python -m benchmarks come_back [OPTIONS]`: how soon a car lost away from the boundary
holds it again, heading for the fleet's estimate or for its own last crossings.

The default scenario's three cars run in process for `LOST_AT_S` (the estimate has closed by
then). Then car 1 is set down `--off` metres outside the edge (0.5 m), across the shape
from where it was (the edge's point half its length further on, the car's heading drawn from
the seed), and declared lost 0.1 s later, once the camera has seen it there (later if the
asphalt's noise passes for a crossing meanwhile). From that declaration, it **holds the edge**
from the first time after which it stays within `OFF_EDGE_M` of it for `HOLD_S`. One run per
seed and arm, the same in all else: without the estimate (the car heads for the nearest of
its own last crossings, today's recovery), with `estimate.home_lost` (for the estimate's
nearest point), and with `estimate.inner_check` as well (a tracking car that believes black
well inside the estimate turns back to it). The table
gives the time to hold the edge, median and worst over the seeds (inf: not within `AFTER_S`).
Nothing in the estimator or the recovery was tuned on these runs.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from benchmarks.common import DEFAULT_SCENARIO, add_seed_arguments, machine_text

LOST_AT_S = 30.0
AFTER_S = 40.0
"""The run goes on this long after the car is set down [s]."""
SEEN_AFTER_S = 0.1
"""The camera's latency and frame interval are 33 ms each."""
OFF_EDGE_M = 0.10
HOLD_S = 3.0
FLOOR_S = 10.0
"""Issue 16: held again within 10 s, median and worst over 20 seeds."""


NOTHING_BUT = (
    "estimate.home_lost=false",
    "estimate.home_set_down=false",
    "estimate.inner_check=false",
    "estimate.curvature_ahead=false",
)
"""Every use of the estimate off (the agents do not hold it); each arm turns its own on."""
ARMS = {
    "its own last crossings": NOTHING_BUT,
    "the fleet's estimate": (*NOTHING_BUT, "estimate.home_lost=true"),
    "the estimate, inner check on": (
        *NOTHING_BUT,
        "estimate.home_lost=true",
        "estimate.inner_check=true",
    ),
}
"""What the lost car heads for, and the scenario keys that say so."""


def one(job: tuple[int, str, float]) -> float:
    """Time from being declared lost to holding the edge [s] (inf if not by the run's end)."""
    from deploy.inprocess import InProcessRun
    from scenario.model import load_scenario

    seed, arm, off_m = job
    overrides = list(ARMS[arm])
    scenario = load_scenario(DEFAULT_SCENARIO, overrides, seed=seed, duration_s=LOST_AT_S + AFTER_S)
    run = InProcessRun(scenario)
    while run.obs.t_s < LOST_AT_S:
        run.step()
    set_down(run, 0, off_m, np.random.default_rng(seed))
    lost_before = int(run.agent.states[0]["lost_events"])
    dt_s = 1.0 / scenario.sensor.rate_hz
    near, t_s, lost_at_s = [], [], math.inf
    while not run.done:
        run.step()
        if lost_at_s == math.inf and run.agent.states[0]["lost_events"] > lost_before:
            lost_at_s = run.obs.t_s
        xy = np.array([[run.world.state.x_m[0], run.world.state.y_m[0]]])
        near.append(abs(run.surface.locate(xy)[0][0]) <= OFF_EDGE_M)
        t_s.append(run.obs.t_s)
    near, t_s = np.array(near), np.array(t_s)
    need = round(HOLD_S / dt_s)
    for k in np.flatnonzero(t_s >= lost_at_s):
        if k + need <= len(near) and near[k : k + need].all():
            return t_s[k] - lost_at_s
    return math.inf


def set_down(run, i: int, off_m: float, rng: np.random.Generator) -> None:
    """Car i off_m outside the edge, across the shape from where it is, heading anywhere;
    its agent takes itself for lost `SEEN_AFTER_S` later, once the camera has seen it there."""
    state, curve = run.world.state, run.surface.curve
    _, arc = run.surface.locate(np.array([[state.x_m[i], state.y_m[i]]]))
    xy, heading = curve.point_at(np.array([arc[0] + 0.5 * curve.length_m]))
    outward = heading[0] - 0.5 * math.pi  # the interior is on the curve's left
    state.x_m[i] = xy[0, 0] + off_m * math.cos(outward)
    state.y_m[i] = xy[0, 1] + off_m * math.sin(outward)
    state.heading_rad[i] = rng.uniform(-math.pi, math.pi)
    agent = run.agent.states[i]
    agent["last_cross_t_s"] = run.obs.t_s - run.agent_params.lost_after + SEEN_AFTER_S


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks come_back", description=__doc__)
    add_seed_arguments(parser, "0-19")
    parser.add_argument("--off", type=float, default=0.5, help="metres outside the edge (0.5)")
    args = parser.parse_args(argv)
    seeds = args.seeds
    print(machine_text())
    print(
        f"\na car set down {args.off:g} m outside the edge across the shape and declared lost "
        f"at {LOST_AT_S:g} s, default scenario (3 cars), seeds {seeds.start}-{seeds[-1]}; "
        f"time until it stays "
        f"within {100 * OFF_EDGE_M:g} cm of the edge for {HOLD_S:g} s (floor: {FLOOR_S:g} s)"
    )
    print(f"  {'heads for':<30} {'runs':>4}  {'median [s]':>10}  {'worst [s]':>9}  within")
    for label in ARMS:
        jobs = [(seed, label, args.off) for seed in seeds]
        with ProcessPoolExecutor(args.workers) as pool:
            times = np.array(list(pool.map(one, jobs)))
        within = np.mean(times <= FLOOR_S)
        print(
            f"  {label:<30} {len(times):>4}  {np.median(times):>10.1f}  {times.max():>9.1f}  "
            f"{100 * within:>5.0f}%"
        )
    return 0
