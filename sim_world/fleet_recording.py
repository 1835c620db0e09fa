"""The recording of a separate-process run, written by the world process (``run.rrd``).

The world knows its own steps at once; the agents' signals reach it in telemetry batches a
fraction of a second later, and the camera's frames from the base station. So the rows go to
the `Recorder` `LAG_STEPS` behind the world (by then a step's telemetry has come; a row that
never comes is recorded as NaN), in blocks, each time the world process looks (at least every
0.1 s of wall time: the recorder flushes every 0.8 s). The `Recorder` works on a thread of
its own (`sim_world.recorder_thread`), so a flush never holds up the world's tick. Events come
from the telemetry: a crossing from each sample's ``crossed``, lost and recovered from the
counters.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from schemas import CameraFrame, Telemetry
from sim_world.boundary_motion import STILL, BoundaryMotion
from sim_world.drawing import tape_drawing
from sim_world.event_texts import EVENT_TEXTS, crossing_text
from sim_world.recorder import Recorder
from sim_world.recorder_thread import RecorderThread
from sim_world.surface import TapeSurface
from sim_world.trajectory import TrajectoryLog

LAG_STEPS = 100
"""Rows are handed over this many world steps behind the newest (2 s at 50 Hz)."""


def record_log_rows(
    rec: Recorder | RecorderThread, log: TrajectoryLog, lo: int, hi: int, tick0: int = 0
) -> None:
    """Rows lo..hi−1 of a trajectory log (true poses and the agents' signals) to `rec`, row k
    on tick ``tick0 + k``."""
    ticks = np.arange(lo, hi) + tick0
    t_s = log.t[lo:hi]
    c = {name: log.columns[name][lo:hi] for name in log.columns}
    rec.add_world_steps(ticks, t_s, c["x"], c["y"], c["heading"], c["speed"])
    rec.add_agent_steps(
        ticks,
        t_s,
        z_raw=c["z_raw"],
        z_filt=c["z_filt"],
        upper=c["u_cusum"],
        lower=c["l_cusum"],
        side=c["side"],
        steer_rad_s=c["steer"],
    )


def tape_recorder(
    path: Path,
    car_ids: list[int],
    surface: TapeSurface,
    *,
    recording_id: str,
    convoy_order: list[int],
    name: str,
    viewer_port: int | None,
    tape_motion: BoundaryMotion = STILL,
    tape_until_s: float = 0.0,
) -> Recorder:
    """A `Recorder` of the cars `car_ids` over the tape of `surface`, drifting by
    `tape_motion` until `tape_until_s` (the fleet's recordings, from the world process or
    from the fleet's messages)."""
    return Recorder(
        path,
        car_ids,
        tape_drawing(surface),
        recording_id=recording_id,
        convoy_order=convoy_order,
        name=name,
        viewer_port=viewer_port,
        tape_motion=tape_motion,
        tape_until_s=tape_until_s,
    )


def frame_poses(frame: CameraFrame, index: dict[int, int]) -> np.ndarray:
    """A camera frame's poses as (3, cars) x [m], y [m], heading [rad] in the order of `index`
    (car id → column); NaN for a car the frame did not see."""
    poses = np.full((3, len(index)), np.nan)
    for pose in frame.poses:
        i = index.get(pose.car_id)
        if i is not None:
            poses[:, i] = (pose.x_m, pose.y_m, pose.heading_rad)
    return poses


class TelemetryEvents:
    """The events in the agents' telemetry, for a recorder: a crossing at each sample that
    crossed, lost and recovered when a car's counter grew (at the batch's last sample)."""

    def __init__(self, dt_s: float):
        self.dt_s = dt_s
        self._counts: dict[int, tuple[int, int]] = {}
        """Per car, the lost and recovery counts already recorded."""

    def record(self, rec: Recorder | RecorderThread, tm: Telemetry) -> None:
        for sample in tm.samples:
            if sample.crossed:
                tick = round(sample.sim_time_s / self.dt_s)
                rec.add_event(
                    tick, sample.sim_time_s, tm.car_id, "crossing", crossing_text(sample.side)
                )
        lost, recovered = self._counts.get(tm.car_id, (0, 0))
        last = tm.samples[-1]
        tick = round(last.sim_time_s / self.dt_s)
        if tm.lost_events > lost:
            rec.add_event(tick, last.sim_time_s, tm.car_id, "lost", EVENT_TEXTS["lost"])
        if tm.recoveries > recovered:
            text = EVENT_TEXTS["recovered"]
            rec.add_event(tick, last.sim_time_s, tm.car_id, "recovered", text)
        self._counts[tm.car_id] = (max(lost, tm.lost_events), max(recovered, tm.recoveries))


class FleetRecording:
    """Feeds a `Recorder` from the world's trajectory log, telemetry and camera frames (served
    live on 127.0.0.1 at `viewer_port`, if given)."""

    def __init__(
        self,
        path: Path,
        log: TrajectoryLog,
        surface: TapeSurface,
        dt_s: float,
        *,
        recording_id: str,
        convoy_order: list[int],
        name: str,
        viewer_port: int | None = None,
        tape_motion: BoundaryMotion = STILL,
        tape_until_s: float = 0.0,
    ):
        self.log = log
        self.dt_s = dt_s
        self.car_ids = [int(c) for c in log.car_ids]
        self._index = {c: i for i, c in enumerate(self.car_ids)}
        self.recorder = RecorderThread(
            tape_recorder(
                path,
                self.car_ids,
                surface,
                recording_id=recording_id,
                convoy_order=convoy_order,
                name=name,
                viewer_port=viewer_port,
                tape_motion=tape_motion,
                tape_until_s=tape_until_s,
            )
        )
        self._recorded = 0
        self._frames: list[tuple[int, float, np.ndarray]] = []
        self._events = TelemetryEvents(dt_s)

    def on_frame(self, frame: CameraFrame) -> None:
        """A camera frame as the agents get it: recorded at its delivery step."""
        poses = frame_poses(frame, self._index)
        self._frames.append((round(frame.sim_time_s / self.dt_s), frame.capture_time_s, poses))

    def on_telemetry(self, tm: Telemetry) -> None:
        """The events in one telemetry batch: crossings, and lost or recovered by the counters."""
        self._events.record(self.recorder, tm)

    def hand_over(self, final: bool = False) -> None:
        """The rows at least `LAG_STEPS` old (all of them when `final`) to the recorder."""
        log, rec = self.log, self.recorder
        hi = log.n_steps if final else log.n_steps - LAG_STEPS
        frames = []
        if self._frames and (final or hi > self._recorded):
            # A frame goes with the rows of its delivery step: one delivered after the run's
            # last step never reached the agents, and is not recorded (as in one process).
            frames = [f for f in self._frames if f[0] < hi]
            self._frames = [] if final else [f for f in self._frames if f[0] >= hi]
        if frames:
            rec.add_camera_frames(
                [f[0] for f in frames],
                [f[1] for f in frames],
                [f[2][0] for f in frames],
                [f[2][1] for f in frames],
                [f[2][2] for f in frames],
            )
        lo = self._recorded
        if hi <= lo:
            return
        record_log_rows(rec, log, lo, hi)
        self._recorded = hi

    def close(self) -> None:
        self.hand_over(final=True)
        self.recorder.close()
