"""metrics.json of a simulated run: every car's figures and the fleet's, from the true
trajectory (DESIGN.md §5)."""

import numpy as np

from sim_world.boundary_motion import STILL, BoundaryMotion
from sim_world.metrics import (
    car_metrics,
    convoy_gaps,
    gap_statistics,
    gaps_across_absent,
    min_distance,
)
from sim_world.surface import TapeSurface
from sim_world.trajectory import TrajectoryLog
from sim_world.world import SensorParams


def fleet_metrics(
    log: TrajectoryLog,
    surface: TapeSurface,
    sensor: SensorParams,
    threshold_b: float,
    agent_counts: dict[int, dict],
    health: dict,
    convoy_order: list[int] | None = None,
    gap_band_m: tuple[float, float] | None = None,
    absent: np.ndarray | None = None,
    motion: BoundaryMotion = STILL,
) -> dict:
    """metrics.json: one entry per car plus fleet-wide figures.

    With two cars or more, the fleet also gets `min_gap_m` (the smallest straight-line
    distance between any two cars) and, given the convoy's order and the band its gaps should
    stay in, `gaps`: per consecutive pair "<ahead>_<behind>", the statistics of its gap along
    the boundary (`sim_world.metrics.convoy_gaps`), all from the true trajectory.

    `absent` (steps, cars) marks the steps a car had no agent (`sim_world.metrics.
    without_agent`): such a car stands on the track as an obstacle. It gets
    ``without_agent_s`` and ``obstacle: true``; a convoy pair's gap counts only the steps at
    which both of its cars had an agent (``steps_without_agent`` says how many it left out;
    `min_gap_m` still counts every step: a car standing in the way is still in the way).
    The pairs the law joins across absent cars are in `gaps_across_absent`. A drifting tape
    (`motion`) is measured where it lay at each step.
    """
    cars = {}
    arcs = []
    for i, car_id in enumerate(log.car_ids):
        m, arc = car_metrics(
            log.column("x")[:, i],
            log.column("y")[:, i],
            log.column("side")[:, i],
            log.crossed[: log.n_steps, i],
            surface,
            sensor.levels,
            0.5 * sensor.footprint_diameter_m,
            threshold_b,
            1.0 / sensor.rate_hz,
            with_arc=True,
            t_s=log.t[: log.n_steps],
            motion=motion,
        )
        m.update(agent_counts.get(int(car_id), {}))
        if absent is not None and absent[: log.n_steps, i].any():
            m["without_agent_s"] = float(absent[: log.n_steps, i].sum() / sensor.rate_hz)
            m["obstacle"] = True
        cars[str(int(car_id))] = m
        arcs.append(arc)
    fleet = {
        "cars": len(cars),
        "steps": log.n_steps,
        "sim_time_s": float(log.t[log.n_steps - 1]) if log.n_steps else 0.0,
        "lost_events": int(sum(c.get("lost_events", 0) for c in cars.values())),
        **health,
    }
    if len(cars) >= 2 and log.n_steps:
        fleet["min_gap_m"] = min_distance(log.column("x"), log.column("y"))
    if convoy_order is not None and gap_band_m is not None and len(cars) >= 2 and log.n_steps:
        index = {int(car_id): i for i, car_id in enumerate(log.car_ids)}
        columns = np.stack([arcs[index[car_id]] for car_id in convoy_order], axis=1)
        gaps = convoy_gaps(columns, surface.curve.length_m)
        fleet["gap_band_m"] = [float(gap_band_m[0]), float(gap_band_m[1])]
        fleet["gaps"] = {}
        for k, (a, b) in enumerate(zip(convoy_order[:-1], convoy_order[1:], strict=True)):
            both = np.ones(log.n_steps, dtype=bool)
            if absent is not None:
                both = ~(absent[: log.n_steps, index[a]] | absent[: log.n_steps, index[b]])
            stats = gap_statistics(gaps[both, k], gap_band_m) if both.any() else {}
            if not both.all():
                stats["steps_without_agent"] = int((~both).sum())
            fleet["gaps"][f"{a}_{b}"] = stats
        if absent is not None:
            present = ~absent[: log.n_steps, [index[c] for c in convoy_order]]
            across = gaps_across_absent(gaps, present, convoy_order, gap_band_m)
            if across:
                fleet["gaps_across_absent"] = across
    return {"cars": cars, "fleet": fleet}
