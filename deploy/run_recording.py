"""The recording of an in-process run: feeds a `Recorder` from an `InProcessRun`'s steps.

The trajectory log already holds every step's poses and agent signals; they go to the recorder
in blocks of `RECORD_EVERY_STEPS` steps (or sooner when its next flush is due), with the camera
frames delivered meanwhile and the events, found at each step from the agents' counters.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.lib.recfunctions import structured_to_unstructured

from scenario.model import convoy_order
from sim_world.drawing import tape_drawing
from sim_world.event_texts import EVENT_TEXTS, crossing_text
from sim_world.fleet_recording import record_log_rows
from sim_world.recorder import Recorder

if TYPE_CHECKING:
    from base_station.boundary_estimate import CurveEstimate
    from base_station.camera import CameraCapture
    from scenario.model import Scenario
    from sim_world.surface import TapeSurface
    from sim_world.trajectory import TrajectoryLog
    from sim_world.world import CarSetup, Observation, World
    from vehicle_agent.agent import AgentCore, AgentOutput

RECORD_EVERY_STEPS = 1000
"""The log's rows, the camera frames and the events go to the recorder in blocks of this many
steps, or sooner when its flush is due (asked every `FLUSH_CHECK_STEPS` steps)."""
FLUSH_CHECK_STEPS = 10
EVENT_COUNTERS = ("crossings", "lost_events", "recoveries")
"""The agents' counters whose changes are recorded as events."""


class RecordedRun(Protocol):
    """What the recording reads of the run it records (`deploy.inprocess.InProcessRun`)."""

    scenario: Scenario
    world: World
    surface: TapeSurface
    cars: CarSetup
    agent: AgentCore
    log: TrajectoryLog
    tick0: int


class RunRecording:
    """Records `run` into `path` from its next step on (served live at `viewer_port` too,
    when given)."""

    def __init__(
        self, run: RecordedRun, path: Path, recording_id: str, viewer_port: int | None = None
    ):
        self.run = run
        self.recorder = Recorder(
            path,
            [int(c) for c in run.cars.car_ids],
            tape_drawing(run.surface),
            recording_id=recording_id,
            convoy_order=convoy_order(run.scenario),
            name=run.scenario.name,
            viewer_port=viewer_port,
            tape_motion=run.world.motion,
            tape_until_s=run.scenario.duration_s,
        )
        self._recorded_steps = run.log.n_steps
        self._steps_waiting = 0
        self._frames: list[tuple[int, list[CameraCapture]]] = []
        """(tick of delivery, frames) not yet handed to the recorder."""
        self._events: list[tuple[int, float, int, str, str]] = []
        """(tick, sim time, car id, kind, text) not yet handed to the recorder."""
        # The counters as one (cars, 3) view of the agents' state records, compared as bytes
        # each step (cheap); should the layout allow no view, a copy each step.
        self._counter_view: np.ndarray | None = None
        view = self._read_counts()
        self._counter_view = view if np.shares_memory(view, run.agent.states) else None
        self._counts = view.tobytes()

    def on_step(self, obs: Observation, frames: list[CameraCapture], out: AgentOutput) -> None:
        """After the log took step `obs.step`: its camera frames delivered, its events."""
        if frames:
            self._frames.append((obs.step, frames))
        now = self._read_counts().tobytes()
        if now != self._counts:
            self._note_events(obs, out, now)
        self._steps_waiting += 1
        waiting = self._steps_waiting
        if waiting >= RECORD_EVERY_STEPS or (
            waiting % FLUSH_CHECK_STEPS == 0 and self.recorder.flush_due()
        ):
            self._hand_over()

    def on_estimate(self, obs: Observation, estimate: CurveEstimate) -> None:
        """The fleet's boundary estimate made at step `obs.step`."""
        self.recorder.add_estimate(
            obs.step, obs.t_s, estimate.x_m, estimate.y_m, estimate.band_m, estimate.closed
        )

    def _note_events(self, obs: Observation, out: AgentOutput, counts_now: bytes) -> None:
        """The events of the counters that changed at this step."""
        dtype, shape = self._read_counts().dtype, self._read_counts().shape
        before = np.frombuffer(self._counts, dtype=dtype).reshape(shape)
        now = np.frombuffer(counts_now, dtype=dtype).reshape(shape)
        for i, k in zip(*np.nonzero(now != before), strict=True):
            kind, text = _event_text(EVENT_COUNTERS[k], int(out.side[i]))
            self._events.append((obs.step, obs.t_s, int(self.run.cars.car_ids[i]), kind, text))
        self._counts = counts_now

    def close(self) -> None:
        """Hand over the last rows and close the recorder (writes the file's footer)."""
        self._hand_over()
        self.recorder.close()

    def _read_counts(self) -> np.ndarray:
        if self._counter_view is not None:
            return self._counter_view
        states = self.run.agent.states
        return structured_to_unstructured(states[list(EVENT_COUNTERS)], copy=False)

    def _hand_over(self) -> None:
        """The log's rows not yet recorded (true poses, agent signals), the camera frames
        delivered meanwhile (stamped with their capture times) and the events."""
        rec, log = self.recorder, self.run.log
        if self._events:
            rec.add_events(*zip(*self._events, strict=True))
            self._events = []
        if self._frames:
            ticks = [tick for tick, frames in self._frames for _ in frames]
            frames = [frame for _, delivered in self._frames for frame in delivered]
            rec.add_camera_frames(
                ticks,
                [frame.capture_t_s for frame in frames],
                [frame.x_m for frame in frames],
                [frame.y_m for frame in frames],
                [frame.heading_rad for frame in frames],
            )
            self._frames = []
        lo, hi = self._recorded_steps, log.n_steps
        if hi > lo:
            record_log_rows(rec, log, lo, hi, self.run.tick0)
            self._recorded_steps = hi
        self._steps_waiting = 0


def _event_text(counter: str, side: int) -> tuple[str, str]:
    """(kind, text) of the event a counter's change records."""
    if counter == "crossings":
        return "crossing", crossing_text(side)
    kind = "lost" if counter == "lost_events" else "recovered"
    return kind, EVENT_TEXTS[kind]
