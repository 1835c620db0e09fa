"""What a process that owns the cars' ground truth records of a run, over Zenoh.

The simulated world (``tidemark sim``) and the car emulator behind the radio
(``tidemark emulate-cars``) both know the true trajectory and collect the agents' telemetry
into the same ``trajectory.csv`` and ``metrics.json`` (DESIGN §5): `RunLog` is that record,
`Presence` tells them which parts of the fleet are alive before they start.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from scenario.agent_build import build_agent
from scenario.model import Scenario, convoy_order
from schemas import Telemetry, keys
from sim_world.build import n_steps
from sim_world.fleet_metrics import fleet_metrics
from sim_world.trajectory import TrajectoryLog
from sim_world.world import CarState, World
from tidemark.arrival import Arrival, key_names_car
from tidemark.health import Health
from tidemark.json_file import write_json
from vehicle_agent.build import gap_band

AGENT_COLUMNS = ("z_filt", "u_cusum", "l_cusum", "side", "steer")
"""Columns of trajectory.csv that come from the agents' telemetry: NaN until it arrives, but
``side``, an integer column, 0 (undecided) — a step whose sample never reached its agent (lost
on a radio link) keeps those values."""


@dataclass
class Presence:
    """Which parts are alive, from their liveliness tokens."""

    cars: set[int] = field(default_factory=set)
    station: bool = False
    bridge: bool = False

    def update(self, arrival: Arrival, fleet: str) -> str | None:
        """Take a token's arrival or departure; the part's name when that changed something."""
        tail = arrival.key.removeprefix(f"{keys.ROOT}/{fleet}/alive/")
        alive = not arrival.deleted
        if tail in ("station", "bridge"):
            changed = getattr(self, tail) != alive
            setattr(self, tail, alive)
            return tail if changed else None
        if tail.startswith("car/"):
            try:
                car_id = int(tail.removeprefix("car/"))
            except ValueError:
                return None
            changed = (car_id in self.cars) != alive
            (self.cars.add if alive else self.cars.discard)(car_id)
            return tail if changed else None
        return None


class RunLog:
    """The true trajectory of every car, one row per world step, with the agents' columns
    filled from their telemetry; and the run's metrics."""

    def __init__(
        self,
        scenario: Scenario,
        world: World,
        missing_side: float = 0.0,
        spill_dir: Path | None = None,
    ):
        """`missing_side` is the side column of a step no telemetry came for (the others are
        NaN); with `spill_dir` the log keeps its rows in a file there (`TrajectoryLog`)."""
        self.scenario = scenario
        self.world = world
        self.car_ids = [int(c) for c in world.cars.car_ids]
        self.index_of = {car_id: i for i, car_id in enumerate(self.car_ids)}
        self.dt_s = world.dt_s
        unset = {name: missing_side if name == "side" else np.nan for name in AGENT_COLUMNS}
        self.log = TrajectoryLog(world.cars.car_ids, n_steps(scenario), unset, spill_dir)
        self.telemetry_rows = np.zeros(len(self.car_ids), dtype=int)
        self.last_telemetry: dict[int, Telemetry] = {}

    @property
    def full(self) -> bool:
        """Every step of the scenario's duration has been logged."""
        return self.log.n_steps >= len(self.log.t)

    def add_step(self, t_s: float, state: CarState, z_raw: np.ndarray) -> None:
        """The true state after a world step at ``t_s`` and the samples taken there."""
        s = state
        self.log.add(t_s, x=s.x_m, y=s.y_m, heading=s.heading_rad, speed=s.speed_mps, z_raw=z_raw)

    def car_index(self, arrival: Arrival, car_id: int, health: Health) -> int | None:
        """The index of the car a message is of; None (counted in ``health``) if the key names
        another car or the car is not in the run."""
        if not key_names_car(arrival, car_id):
            health.drop("car id differs from the key's")
            return None
        index = self.index_of.get(car_id)
        if index is None:
            health.drop("unknown car")
        return index

    def on_telemetry(self, tm: Telemetry, index: int, health: Health) -> None:
        """Fill the agent columns of the steps ``tm``'s samples were taken at."""
        for sample in tm.samples:
            step = round(sample.sim_time_s / self.dt_s)
            on_grid = abs(step * self.dt_s - sample.sim_time_s) <= 1e-9
            if not (0 <= step < self.log.n_steps and on_grid):
                health.drop("telemetry for no step of this run")
                continue
            self.log.set_car(
                step,
                index,
                sample.crossed,
                z_filt=sample.z_filt,
                u_cusum=sample.u_cusum,
                l_cusum=sample.l_cusum,
                side=sample.side,
                steer=sample.turn_rate_cmd_rad_s,
            )
            self.telemetry_rows[index] += 1
        previous = self.last_telemetry.get(tm.car_id)
        # By time, not number: an agent started again numbers its telemetry from 0.
        if previous is None or tm.sim_time_s >= previous.sim_time_s:
            self.last_telemetry[tm.car_id] = tm

    def metrics(self, counts: dict[int, dict], health: dict, absent=None) -> dict:
        """metrics.json: per car the tracking metrics, ``counts[car]``, the telemetry rows and
        the agent's last reported counters; ``health`` goes under ``fleet``; ``absent``: the
        steps each car had no agent (`sim_world.fleet_metrics.fleet_metrics`)."""
        per_car = {}
        for c in self.car_ids:
            i = self.index_of[c]
            per_car[c] = {**counts.get(c, {}), "telemetry_rows": int(self.telemetry_rows[i])}
            tm = self.last_telemetry.get(c)
            if tm is not None:
                per_car[c].update(
                    lost_events=tm.lost_events,
                    recoveries=tm.recoveries,
                    samples_rejected=tm.samples_rejected,
                )
        threshold_b = build_agent(self.scenario).threshold_b
        return fleet_metrics(
            self.log,
            self.world.surface,
            self.world.sensor,
            threshold_b,
            per_car,
            health,
            convoy_order(self.scenario),
            gap_band(self.scenario),
            absent,
            motion=self.world.motion,
        )

    def write(self, out_dir: Path, metrics: dict) -> None:
        """trajectory.csv and metrics.json into ``out_dir``."""
        self.log.write_csv(out_dir / "trajectory.csv")
        write_json(out_dir / "metrics.json", metrics)
