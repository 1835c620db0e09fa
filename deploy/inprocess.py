"""`tidemark run --in-process`: world, camera and every car's agent in one loop, one process.

The same core objects the separate processes use, stepped in lockstep order: camera frames
due → the convoy law with the cars' reports of themselves (when a frame came) → agents' sensor
samples → commands → world step.
"""

import os
import time
from pathlib import Path

import numpy as np

from deploy import build
from deploy.outputs import fleet_metrics, manifest, write_json
from deploy.scenario import Scenario, convoy_order
from deploy.trajectory import TrajectoryLog
from vehicle_agent.agent import AgentCore


class InProcessRun:
    """A whole run in one process; `step()` advances one world step."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.world = build.build_world(scenario)
        self.surface = self.world.surface
        self.sensor = self.world.sensor
        self.cars = self.world.cars
        self.agent_params = build.build_agent(scenario)
        self.convoy = build.build_convoy(scenario)
        self.camera = build.build_camera_model(scenario, self.cars.car_ids)
        self.agent = AgentCore(
            self.agent_params, len(self.cars.car_ids), self.convoy, self.cars.car_ids
        )
        self.n_steps = build.n_steps(scenario)
        self.log = TrajectoryLog(self.cars.car_ids, self.n_steps)
        self.obs = self.world.reset()

    def step(self):
        obs = self.obs
        s = self.world.state
        # Frames due now first, then this step's capture: a frame reaches the agents one step
        # after its capture at the earliest, as it does across processes (base_station.process).
        frames = self.camera.due(obs.t_s)
        for frame in frames:
            self.agent.on_camera(frame.capture_t_s, frame.x_m, frame.y_m, frame.heading_rad)
        if self.convoy is not None and frames:
            # Every car hears every other car's report of itself, as over Zenoh.
            self.agent.update_convoy(obs.t_s, self.agent.peer_states())
        self.camera.capture(obs.t_s, s.x_m, s.y_m, s.heading_rad)
        out = self.agent.on_sample(obs.t_s, obs.z_raw)
        self.log.add(
            obs.t_s,
            crossed=out.crossed,
            x=s.x_m,
            y=s.y_m,
            heading=s.heading_rad,
            speed=s.speed_mps,
            z_raw=obs.z_raw,
            z_filt=out.z_filt,
            u_cusum=out.upper,
            l_cusum=out.lower,
            side=out.side,
            steer=out.turn_rate_cmd,
        )
        self.obs = self.world.step(out.turn_rate_cmd, out.speed_cmd)

    def run(self):
        for _ in range(self.n_steps):
            self.step()

    def metrics(self) -> dict:
        c = self.agent.counters
        counts = {
            int(car_id): {
                "lost_events": int(c.lost_events[i]),
                "recoveries": int(c.recoveries[i]),
                "samples_rejected": int(c.samples_rejected[i]),
            }
            for i, car_id in enumerate(self.cars.car_ids)
        }
        for member in self.agent.members:
            counts[member.car_id]["convoy_stops"] = member.stops
            counts[member.car_id]["peer_reports_rejected"] = member.rejected_total
        health = {
            "deadline_misses": 0,
            "messages_invalid": int(c.samples_rejected.sum()),
            "messages_dropped": sum(m.rejected_total for m in self.agent.members),
        }
        return fleet_metrics(
            self.log,
            self.surface,
            self.sensor,
            self.agent_params.threshold_b,
            counts,
            health,
            convoy_order(self.scenario),
            build.gap_band(self.scenario),
        )


def run_in_process(scenario: Scenario, out_dir: Path) -> dict:
    """Run the scenario and write metrics.json, trajectory.csv and manifest.json into out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.time()
    run = InProcessRun(scenario)
    run.run()
    metrics = run.metrics()
    run.log.write_csv(out_dir / "trajectory.csv")
    write_json(out_dir / "metrics.json", metrics)
    process = {"role": "in-process", "pid": os.getpid(), "exit_code": 0}
    extra = {"mode": "in-process", "wall_time_s": time.time() - started}
    write_json(out_dir / "manifest.json", manifest(scenario, [process], extra))
    return metrics


def trajectory_arrays(run: InProcessRun) -> dict[str, np.ndarray]:
    """The run's columns as (steps, cars) arrays, for tests and figures."""
    return {name: run.log.column(name) for name in run.log.columns}
