"""The recording of a run nobody simulates (real or emulated cars behind the radio bridge),
written from the fleet's messages alone.

With no world process, nothing knows the cars' trajectory but what is published on Zenoh:

- ``truth/poses`` — the pose source of the base station: for emulated cars the emulator's
  ground truth at every world step, for real cars an overhead tracker's measured poses (the
  best pose there is). They are the rows of ``world/cars/<id>`` (position, heading, trail),
  ``cars/<id>/speed`` (0 where the tracker does not know it) and the convoy gaps; a car missing
  from a message was not seen there and its row is NaN. Without a tracker these paths stay
  empty.
- the agents' telemetry — every sample's raw and filtered reading, U, L, side and turn-rate
  command, and the events (crossings, lost, recovered), as a simulated run records them;
- ``camera/frame`` — the measured poses the agents got (``world/camera/<id>``);
- the parts' liveliness — a car's agent joining or leaving mid-run (``events/<id>``).

Each row's `tick` is its time on the cars' sample clock over the sample period (the emulator's
step index). Rows go to the `Recorder` as they arrive; it buffers and flushes them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from schemas import BoundaryEstimate, CameraFrame, Telemetry, TruthPoses
from sim_world.boundary_motion import STILL, BoundaryMotion
from sim_world.fleet_recording import TelemetryEvents, frame_poses, tape_recorder
from sim_world.surface import TapeSurface


class MessageRecording:
    """Feeds a `Recorder` for the cars `car_ids` from poses, telemetry and camera frames."""

    def __init__(
        self,
        path: Path,
        car_ids: list[int],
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
        self.car_ids = [int(c) for c in car_ids]
        self.dt_s = dt_s
        self._index = {c: i for i, c in enumerate(self.car_ids)}
        self.recorder = tape_recorder(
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
        self._events = TelemetryEvents(dt_s)
        self._last_pose_t_s = -math.inf
        self.counts = {"poses": 0, "telemetry": 0, "frames": 0, "estimates": 0, "refused": 0}
        """Messages recorded, by kind, and those refused (out of order, unknown cars)."""

    def tick(self, t_s: float) -> int:
        """The step a time on the cars' sample clock [s] belongs to."""
        return round(t_s / self.dt_s)

    def on_poses(self, poses: TruthPoses) -> bool:
        """One message of the pose source, if later than the last and of known cars only."""
        seen = {c.car_id: c for c in poses.cars}
        if poses.sim_time_s <= self._last_pose_t_s or not set(seen) <= set(self._index):
            self.counts["refused"] += 1
            return False
        self._last_pose_t_s = poses.sim_time_s
        values = np.full((4, len(self.car_ids)), np.nan)
        for car_id, car in seen.items():
            values[:, self._index[car_id]] = (car.x_m, car.y_m, car.heading_rad, car.speed_mps)
        t_s = poses.sim_time_s
        self.recorder.add_world_step(self.tick(t_s), t_s, *values)
        self.counts["poses"] += 1
        return True

    def on_telemetry(self, tm: Telemetry) -> bool:
        """One agent's telemetry batch: its samples' signals and its events."""
        if tm.car_id not in self._index:
            self.counts["refused"] += 1
            return False
        samples = tm.samples
        t_s = np.array([s.sim_time_s for s in samples])
        column = np.array(
            [
                (s.z_raw, s.z_filt, s.u_cusum, s.l_cusum, s.side, s.turn_rate_cmd_rad_s)
                for s in samples
            ]
        )
        self.recorder.add_agent_steps(
            np.round(t_s / self.dt_s).astype(np.int64),
            t_s,
            z_raw=column[:, 0],
            z_filt=column[:, 1],
            upper=column[:, 2],
            lower=column[:, 3],
            side=column[:, 4],
            steer_rad_s=column[:, 5],
            car_ids=[tm.car_id],
        )
        self._events.record(self.recorder, tm)
        self.counts["telemetry"] += 1
        return True

    def on_frame(self, frame: CameraFrame) -> None:
        """A camera frame as the agents get it: at its delivery step, stamped with its capture
        time."""
        x_m, y_m, heading_rad = frame_poses(frame, self._index)
        self.recorder.add_camera(
            self.tick(frame.sim_time_s), frame.capture_time_s, x_m, y_m, heading_rad
        )
        self.counts["frames"] += 1

    def on_estimate(self, estimate: BoundaryEstimate) -> None:
        """The station's boundary estimate, at the step of its time."""
        self.recorder.add_estimate(
            self.tick(estimate.sim_time_s),
            estimate.sim_time_s,
            estimate.x_m,
            estimate.y_m,
            estimate.band_m,
            estimate.closed,
        )
        self.counts["estimates"] += 1

    def on_presence(self, car_id: int, event: str) -> None:
        """A car's agent joined or left mid-run (at the newest pose's time)."""
        if car_id in self._index and math.isfinite(self._last_pose_t_s):
            t_s = self._last_pose_t_s
            self.recorder.add_event(self.tick(t_s), t_s, car_id, event)

    def flush_if_due(self) -> None:
        self.recorder.flush_if_due()

    def close(self) -> None:
        self.recorder.close()
