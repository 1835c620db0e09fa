"""`tidemark run --in-process`: world, camera and every car's agent in one loop, one process.

The same core objects the separate processes use, stepped in lockstep order: camera frames
due → the convoy law with the cars' reports of themselves (when a frame came) → agents' sensor
samples → commands → world step. A run can feed a Rerun recording (`InProcessRun.record_to`);
`run_in_process` records by default and stops early, writing every output of the part already
run, on SIGTERM or SIGINT.
"""

from __future__ import annotations

import os
import signal
import time
import uuid
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from base_station.boundary_estimate import Crossing, CurveEstimate
from base_station.build import build_camera_model, build_estimate_feed
from base_station.estimate_file import ESTIMATE_NAME, write_estimate_csv
from deploy import live_viewer, stop_request
from deploy.outputs import manifest
from scenario.agent_build import build_agent
from scenario.model import Scenario, convoy_order
from sim_world.build import build_world, n_steps
from sim_world.estimate_error import estimate_error
from sim_world.fleet_metrics import fleet_metrics
from sim_world.trajectory import TrajectoryLog
from tidemark.json_file import write_json
from vehicle_agent.agent import AgentCore
from vehicle_agent.build import build_convoy, gap_band, use_estimate

if TYPE_CHECKING:
    from deploy.run_recording import RunRecording
    from sim_world.recorder import Recorder

RECORDING_NAME = "run.rrd"


class InProcessRun:
    """A whole run in one process; `step()` advances one world step."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.world = build_world(scenario)
        self.surface = self.world.surface
        self.sensor = self.world.sensor
        self.cars = self.world.cars
        self.agent_params = build_agent(scenario)
        self.convoy = build_convoy(scenario)
        self.camera = build_camera_model(scenario, self.cars.car_ids)
        self.agent = AgentCore(
            self.agent_params, len(self.cars.car_ids), self.convoy, self.cars.car_ids
        )
        use_estimate(self.agent, scenario)
        self.n_steps = n_steps(scenario)
        self.log = TrajectoryLog(self.cars.car_ids, self.n_steps)
        self.obs = self.world.reset()
        self.tick0 = self.obs.step
        """World step of the log's first row."""
        self.recording: RunRecording | None = None
        self.feed = build_estimate_feed(scenario)
        self.estimate: CurveEstimate | None = None
        """The last estimate of the boundary: every `estimate.period_s` while recording (to
        draw it) or while the cars use it (`estimate.agents_use`), and at the end
        (`final_estimate`)."""
        self._made: dict[int, CurveEstimate | None] = {}
        """Estimates made and not yet taken by the cars, by index."""
        self._taken = 0

    def record_to(
        self, path: Path, recording_id: str | None = None, viewer_port: int | None = None
    ) -> Recorder:
        """Record every step from now on into the `.rrd` file at `path`, and serve it live on
        127.0.0.1 at `viewer_port` if given; returns the recorder (`close_recording()` writes
        its footer)."""
        from deploy.run_recording import RunRecording  # lazy: runs without one skip rerun

        self.recording = RunRecording(
            self, path, recording_id or str(uuid.uuid4()), viewer_port=viewer_port
        )
        return self.recording.recorder

    def close_recording(self):
        """Hand the last rows to the recorder and close it (writes the file's footer)."""
        if self.recording is not None:
            self.recording.close()

    @property
    def done(self) -> bool:
        return self.log.n_steps >= self.n_steps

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
        if self._made:
            self._take_estimate(obs.t_s)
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
        if self.feed is not None:
            self._estimate_step(obs, out.crossed)
        if self.recording is not None:
            self.recording.on_step(obs, frames, out)
        self.obs = self.world.step(out.turn_rate_cmd, out.speed_cmd)

    def _estimate_step(self, obs, crossed: np.ndarray) -> None:
        """The step's crossings to the feed; an estimate when one is due and wanted
        (`tidemark.estimate_schedule`)."""
        for i in np.flatnonzero(crossed):
            point = self.agent.crossing_point(int(i), obs.t_s)
            if np.isfinite(point.x_m):
                car_id = int(self.cars.car_ids[i])
                self.feed.add(
                    obs.t_s,
                    Crossing(point.t_s, point.x_m, point.y_m, car_id, point.side, point.sigma_m),
                )
        agents_use = self.scenario.estimate.agents_use
        n = self.feed.schedule.made_by(obs.t_s)
        if (self.recording is not None or agents_use) and n > self.feed.made:
            estimate = self.feed.make(n)
            if agents_use:
                self._made[n] = estimate
            if estimate is None:
                return
            self.estimate = estimate
            if self.recording is not None:
                self.recording.on_estimate(obs, estimate)

    def _take_estimate(self, t_s: float) -> None:
        """The cars take the newest estimate due at this step, as each agent process does."""
        due = self.feed.schedule.due_by(t_s)
        if due <= self._taken or due not in self._made:
            return
        estimate = self._made.pop(due)
        for old in [n for n in self._made if n < due]:
            del self._made[old]
        self._taken = due
        if estimate is not None:
            self.agent.on_estimate(estimate.x_m, estimate.y_m, estimate.closed)

    def final_estimate(self) -> CurveEstimate | None:
        """The estimate from every crossing of the run so far (None without one)."""
        if self.feed is None:
            return None
        t_s = float(self.log.t[self.log.n_steps - 1]) if self.log.n_steps else 0.0
        if self.estimate is None or self.estimate.t_s < t_s:
            self.estimate = self.feed.settle(t_s) or self.estimate
        return self.estimate

    def run(self):
        while not self.done:
            self.step()

    def metrics(self) -> dict:
        c = self.agent.counters
        counts = {
            int(car_id): {
                "lost_events": int(c.lost_events[i]),
                "circling_events": int(c.circling_events[i]),
                "off_strip_events": int(c.off_strip_events[i]),
                "recoveries": int(c.recoveries[i]),
                "homed_on_estimate": int(self.agent.map_use.homed_on_estimate[i]),
                "set_down_homed": int(self.agent.map_use.set_down_homed[i]),
                "turned_back_by_estimate": int(self.agent.map_use.turned_back_by_estimate[i]),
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
        metrics = fleet_metrics(
            self.log,
            self.surface,
            self.sensor,
            self.agent_params.threshold_b,
            counts,
            health,
            convoy_order(self.scenario),
            gap_band(self.scenario),
            motion=self.world.motion,
        )
        if self.feed is not None:
            metrics["boundary_estimate"] = estimate_error(
                self.final_estimate(), self.surface, self.world.motion
            )
        return metrics


class RunStopped(Exception):
    """The run was stopped by a signal; its outputs cover the steps run before it."""

    def __init__(self, signal_number: int, metrics: dict):
        self.signal_number = signal_number
        self.metrics = metrics
        self.exit_code = stop_request.exit_code(signal_number)
        super().__init__(f"stopped by {signal.Signals(signal_number).name}")


def run_in_process(
    scenario: Scenario, out_dir: Path, *, record: bool = True, viewer_port: int | None = None
) -> dict:
    """Run the scenario and write metrics.json, trajectory.csv, manifest.json and (with
    `record`) run.rrd into out_dir; returns the metrics. With `viewer_port` the recording is
    served live on 127.0.0.1 there while it is written, and the command that opens a viewer
    on it is printed (stderr).

    SIGTERM or SIGINT ends the run at the next step: the outputs of the steps run so far are
    written, the recording closed with its footer, then RunStopped is raised.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.time()
    extra: dict = {"mode": "in-process"}
    with stop_request.noting() as stop:
        run = InProcessRun(scenario)
        if record:
            extra["recording_id"] = str(uuid.uuid4())
            recorder = run.record_to(out_dir / RECORDING_NAME, extra["recording_id"], viewer_port)
            if recorder.viewer_url is not None:
                extra["viewer_url"] = recorder.viewer_url
                live_viewer.announce(recorder.viewer_url)
        try:
            while not run.done and stop.signal is None:
                run.step()
        finally:
            run.close_recording()
        metrics = run.metrics()
        run.log.write_csv(out_dir / "trajectory.csv")
        if run.estimate is not None:
            write_estimate_csv(out_dir / ESTIMATE_NAME, run.estimate)
        write_json(out_dir / "metrics.json", metrics)
        exit_code = 0
        if stop.signal is not None:
            exit_code = stop_request.exit_code(stop.signal)
            extra["stopped_by"] = signal.Signals(stop.signal).name
        process = {"role": "in-process", "pid": os.getpid(), "exit_code": exit_code}
        extra["wall_time_s"] = time.time() - started
        write_json(out_dir / "manifest.json", manifest(scenario, [process], extra))
    if stop.signal is not None:
        raise RunStopped(stop.signal, metrics)
    return metrics
