"""`tidemark run --in-process`: world, camera and every car's agent in one loop, one process.

The same core objects the separate processes use, stepped in lockstep order: camera frames
due → agents' sensor samples → commands → world step. A run can feed a Rerun recording
(`InProcessRun.record_to`); `run_in_process` records by default and stops early, writing
every output of the part already run, on SIGTERM or SIGINT.
"""

from __future__ import annotations

import os
import signal
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from base_station.camera import Camera
from deploy import build
from deploy.outputs import fleet_metrics, manifest, write_json
from deploy.scenario import Scenario, convoy_order
from deploy.trajectory import TrajectoryLog
from sim_world.world import World
from vehicle_agent.agent import AgentCore

if TYPE_CHECKING:
    from sim_world.recorder import Recorder

RECORDING_NAME = "run.rrd"
RECORD_EVERY_STEPS = 1000
"""The log's rows and the camera frames go to the recorder in blocks of this many steps, or
sooner when the recorder's next flush is due."""
_EVENT_COUNTERS = ("crossings", "lost_events", "recoveries")
_SIDE_NAMES = {1: "teal", -1: "black"}


class InProcessRun:
    """A whole run in one process; `step()` advances one world step."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.surface = build.build_surface(scenario)
        self.sensor = build.build_sensor(scenario)
        self.cars = build.build_cars(scenario, self.surface.curve)
        self.agent_params = build.build_agent(scenario)
        self.world = World(
            self.surface, self.cars, self.sensor, build.build_physics(scenario), scenario.seed
        )
        self.camera = Camera(build.build_camera(scenario), self.cars.car_ids, scenario.seed)
        self.agent = AgentCore(self.agent_params, len(self.cars.car_ids))
        self.n_steps = max(1, round(scenario.duration_s * self.sensor.rate_hz))
        self.log = TrajectoryLog(self.cars.car_ids, self.n_steps)
        self.obs = self.world.reset()
        self._tick0 = self.obs.step
        """World step of the log's first row."""
        self.recorder: Recorder | None = None
        self._counters: tuple[np.ndarray, ...] = ()
        self._counts: list[bytes] = []
        self._recorded_steps = 0
        self._frames: list[tuple[int, object]] = []
        """(tick of delivery, camera frame) not yet handed to the recorder."""

    def record_to(self, path: Path, recording_id: str | None = None) -> Recorder:
        """Record every following step into the `.rrd` file at `path`; returns the recorder
        (`close_recording()` writes its footer)."""
        from sim_world.drawing import tape_drawing
        from sim_world.recorder import Recorder  # lazy: runs without a recording skip rerun

        self.recorder = Recorder(
            path,
            [int(c) for c in self.cars.car_ids],
            tape_drawing(self.surface),
            recording_id=recording_id or str(uuid.uuid4()),
            convoy_order=convoy_order(self.scenario),
            name=self.scenario.name,
        )
        # Views of the agent's counters, compared as bytes each step (cheaper than arrays).
        self._counters = tuple(getattr(self.agent.counters, name) for name in _EVENT_COUNTERS)
        self._counts = [view.tobytes() for view in self._counters]
        return self.recorder

    def close_recording(self):
        """Hand the last rows to the recorder and close it (writes the file's footer)."""
        if self.recorder is not None:
            self._record_log_rows()
            self.recorder.close()

    @property
    def done(self) -> bool:
        return self.log.n_steps >= self.n_steps

    def step(self):
        obs = self.obs
        s = self.world.state
        self.camera.capture(obs.t_s, s.x_m, s.y_m, s.heading_rad)
        frames = self.camera.due(obs.t_s)
        for frame in frames:
            self.agent.on_camera(frame.capture_t_s, frame.x_m, frame.y_m, frame.heading_rad)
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
        if self.recorder is not None:
            self._record(obs, frames, out)
        self.obs = self.world.step(out.turn_rate_cmd, out.speed_cmd)

    def _record(self, obs, frames, out):
        """Camera frames and events of this step; the log's rows in blocks."""
        rec, tick = self.recorder, obs.step
        if frames:
            self._frames.extend((tick, frame) for frame in frames)
        for k, view in enumerate(self._counters):
            now = view.tobytes()
            if now == self._counts[k]:
                continue
            before = np.frombuffer(self._counts[k], dtype=view.dtype)
            for i in np.flatnonzero(view != before):
                car_id = int(self.cars.car_ids[i])
                kind, text = _event_text(_EVENT_COUNTERS[k], int(out.side[i]))
                rec.add_event(tick, obs.t_s, car_id, kind, text)
            self._counts[k] = now
        if self.log.n_steps - self._recorded_steps >= RECORD_EVERY_STEPS or rec.flush_due():
            self._record_log_rows()

    def _record_log_rows(self):
        """The trajectory rows not yet recorded (true poses and the agents' signals) and the
        camera frames delivered meanwhile (stamped with their capture times)."""
        if self._frames:
            frames = [frame for _, frame in self._frames]
            self.recorder.add_camera_frames(
                [tick for tick, _ in self._frames],
                [frame.capture_t_s for frame in frames],
                [frame.x_m for frame in frames],
                [frame.y_m for frame in frames],
                [frame.heading_rad for frame in frames],
            )
            self._frames = []
        lo, hi = self._recorded_steps, self.log.n_steps
        if hi <= lo:
            return
        ticks = np.arange(lo, hi) + self._tick0
        t_s = self.log.t[lo:hi]
        c = {name: self.log.columns[name][lo:hi] for name in self.log.columns}
        self.recorder.add_world_steps(ticks, t_s, c["x"], c["y"], c["heading"], c["speed"])
        self.recorder.add_agent_steps(
            ticks,
            t_s,
            z_raw=c["z_raw"],
            z_filt=c["z_filt"],
            upper=c["u_cusum"],
            lower=c["l_cusum"],
            side=c["side"],
            steer_rad_s=c["steer"],
        )
        self._recorded_steps = hi

    def run(self):
        while not self.done:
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
        health = {
            "deadline_misses": 0,
            "messages_invalid": int(c.samples_rejected.sum()),
            "messages_dropped": 0,
        }
        return fleet_metrics(
            self.log, self.surface, self.sensor, self.agent_params.threshold_b, counts, health
        )


class RunStopped(Exception):
    """The run was stopped by a signal; its outputs cover the steps run before it."""

    def __init__(self, signal_number: int, metrics: dict):
        self.signal_number = signal_number
        self.metrics = metrics
        self.exit_code = 128 + signal_number
        super().__init__(f"stopped by {signal.Signals(signal_number).name}")


def run_in_process(scenario: Scenario, out_dir: Path, *, record: bool = True) -> dict:
    """Run the scenario and write metrics.json, trajectory.csv, manifest.json and (with
    `record`) run.rrd into out_dir; returns the metrics.

    SIGTERM or SIGINT ends the run at the next step: the outputs of the steps run so far are
    written, the recording closed with its footer, then RunStopped is raised.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.time()
    extra: dict = {"mode": "in-process"}
    with _stop_on_signals() as stop:
        run = InProcessRun(scenario)
        if record:
            extra["recording_id"] = str(uuid.uuid4())
            run.record_to(out_dir / RECORDING_NAME, extra["recording_id"])
        try:
            while not run.done and stop.signal_number is None:
                run.step()
        finally:
            run.close_recording()
        metrics = run.metrics()
        run.log.write_csv(out_dir / "trajectory.csv")
        write_json(out_dir / "metrics.json", metrics)
        exit_code = 0
        if stop.signal_number is not None:
            exit_code = 128 + stop.signal_number
            extra["stopped_by"] = signal.Signals(stop.signal_number).name
        process = {"role": "in-process", "pid": os.getpid(), "exit_code": exit_code}
        extra["wall_time_s"] = time.time() - started
        write_json(out_dir / "manifest.json", manifest(scenario, [process], extra))
    if stop.signal_number is not None:
        raise RunStopped(stop.signal_number, metrics)
    return metrics


class _StopRequest:
    signal_number: int | None = None


@contextmanager
def _stop_on_signals() -> Iterator[_StopRequest]:
    """While open, SIGTERM and SIGINT only note that the run should stop (main thread only:
    elsewhere the handlers stay as they were); the previous handlers come back after."""
    stop = _StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def note(signal_number, _frame):
        stop.signal_number = signal_number

    previous = {sig: signal.signal(sig, note) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _event_text(counter: str, side: int) -> tuple[str, str]:
    """(kind, text) of the event a counter's change records."""
    if counter == "crossings":
        return "crossing", f"now on the {_SIDE_NAMES.get(side, 'unknown')} side"
    if counter == "lost_events":
        return "lost", "no crossing for too long; searching for the tape"
    return "recovered", "the tape is found again"


def trajectory_arrays(run: InProcessRun) -> dict[str, np.ndarray]:
    """The run's columns as (steps, cars) arrays, for tests and figures."""
    return {name: run.log.column(name) for name in run.log.columns}
