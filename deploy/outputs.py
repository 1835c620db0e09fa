"""The files every run writes into its output folder (DESIGN.md §5)."""

import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

from deploy.scenario import Scenario, resolved_dict
from deploy.trajectory import TrajectoryLog
from sim_world.metrics import car_metrics
from sim_world.surface import TapeSurface
from sim_world.world import SensorParams


def git_revision() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None


def tidemark_version() -> str:
    try:
        return metadata.version("tidemark")
    except metadata.PackageNotFoundError:
        return "unknown"


def fleet_metrics(
    log: TrajectoryLog,
    surface: TapeSurface,
    sensor: SensorParams,
    threshold_b: float,
    agent_counts: dict[int, dict],
    health: dict,
) -> dict:
    """metrics.json: one entry per car plus fleet-wide figures."""
    cars = {}
    for i, car_id in enumerate(log.car_ids):
        m = car_metrics(
            log.column("x")[:, i],
            log.column("y")[:, i],
            log.column("side")[:, i],
            log.crossed[: log.n_steps, i],
            surface,
            sensor.levels,
            0.5 * sensor.footprint_diameter_m,
            threshold_b,
            1.0 / sensor.rate_hz,
        )
        m.update(agent_counts.get(int(car_id), {}))
        cars[str(int(car_id))] = m
    fleet = {
        "cars": len(cars),
        "steps": log.n_steps,
        "sim_time_s": float(log.t[log.n_steps - 1]) if log.n_steps else 0.0,
        "lost_events": int(sum(c.get("lost_events", 0) for c in cars.values())),
        **health,
    }
    return {"cars": cars, "fleet": fleet}


def write_json(path: Path, data: dict):
    path.write_text(json.dumps(data, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def manifest(scenario: Scenario, processes: list[dict], extra: dict | None = None) -> dict:
    return {
        "scenario": resolved_dict(scenario),
        "seed": scenario.seed,
        "version": tidemark_version(),
        "git_revision": git_revision(),
        "python": sys.version.split()[0],
        "launcher_pid": os.getpid(),
        "processes": processes,
        **(extra or {}),
    }
