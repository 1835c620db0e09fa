"""The Rerun recording of a run (DESIGN §5), a shell around its own `RecordingStream`.

The recorder takes plain arrays: the world's true poses each step, each agent's signals, camera
poses and events, keyed by car id. It buffers them as rows and writes them column-wise
(`send_columns`) to one `.rrd` file at least every `flush_period_s` of wall time and on
`close()`, which also writes the file's footer. Every row carries the sender's simulated time on
the `sim_time` timeline (a duration) and its world step on `tick` (a sequence).

Entity paths, per car id `<id>`:

- static: `world/boundary` (the black/teal edge), `world/tape/black`, `world/tape/teal`;
  a drifting tape (`tape_motion`) also gets, every `tape_period_s` of simulated time, the
  transform that carries `world/tape` and `world/boundary` to where they lie then;
- each world step: `world/cars/<id>` (true position), `world/cars/<id>/heading` (arrow),
  `cars/<id>/speed` [m/s], `convoy/gap/<a>_<b>` [m, straight line between consecutive cars];
- every `trail_period_s` of simulated time: `world/cars/<id>/trail`, the car's path over the
  last `trail_window_s`;
- each agent step: `cars/<id>/sensor/raw`, `cars/<id>/sensor/filtered`, `cars/<id>/cusum/u`,
  `cars/<id>/cusum/l` [ADC counts], `cars/<id>/side` (+1 teal, −1 black, 0 unknown),
  `cars/<id>/steer` [rad/s];
- each camera frame: `world/camera/<id>` (measured position and heading);
- each boundary estimate: `world/estimate` (the fleet's curve) and `world/estimate/band` (the
  two edges of its uncertainty band);
- each event: `events/<id>` (text log).

With `viewer_port` the recording is also served on 127.0.0.1 to Rerun viewers while it is
written (a gRPC server in this process, `viewer_url`); a viewer that connects late gets
everything logged before, up to `VIEWER_MEMORY_LIMIT`.
"""

from __future__ import annotations

import errno
import logging
import math
import socket
import time
from collections.abc import Callable, Iterable, Sequence
from os import PathLike

import numpy as np
import rerun as rr

from sim_world import recording_style as style
from sim_world.boundary_motion import STILL, BoundaryMotion
from sim_world.drawing import TapeDrawing, swept_bounds_m
from sim_world.recording_blueprint import recording_blueprint
from sim_world.recording_rows import (
    SIM_TIME,
    TICK,
    Rows,
    TimeIndex,
    Trails,
    as_values,
    by_car,
    first_in_slot,
    slot,
)
from sim_world.recording_static import log_static_styles

APPLICATION_ID = "tidemark"
TOP_VIEW_MARGIN_M = 0.08
"""Asphalt shown around the tape in the top view [m]."""
VIEWER_HOST = "127.0.0.1"
"""The live viewer's server listens on loopback only."""
VIEWER_MEMORY_LIMIT = "1GiB"
"""What the live viewer's server keeps for viewers that connect late; past it the oldest rows
are dropped from the server (never from the file), static ones never."""

_AGENT_PATHS = ("sensor/raw", "sensor/filtered", "cusum/u", "cusum/l", "side", "steer")
"""Entity path under cars/<id> of each column of the agent rows."""


_LOG = logging.getLogger(__name__)
_FLUSH_TIMEOUT_S = 30.0
_EVENT_LEVELS = {"lost": "WARN"}
"""Level of each event kind; any other kind is INFO."""


class Recorder:
    """Writes one run's recording to `path` for the cars `car_ids` (their colours follow this
    order). `convoy_order` (car ids, front to back) names the gaps recorded; `name` titles the
    recording in the viewer. `clock` [s] is only read to decide when to flush.

    Several processes can write parts of one recording, one file each (merged afterwards with
    `rerun rrd merge`): give them the same `recording_id`, and the `drawing` to one of them
    only; that one logs the static world, the styles and the blueprint.

    `viewer_port` (a free TCP port) also serves the recording on 127.0.0.1 there, for a Rerun
    viewer (`viewer_url`); an `OSError` names the port when it is taken. `tape_motion` moves
    the drawn tape with the world's steps (give it to the writer of the world steps); the
    top view then takes in where it goes until `tape_until_s` [s] (the run's end).
    """

    def __init__(
        self,
        path: str | PathLike[str],
        car_ids: Sequence[int],
        drawing: TapeDrawing | None,
        *,
        recording_id: str,
        convoy_order: Sequence[int] = (),
        name: str | None = None,
        flush_period_s: float = 0.8,
        trail_period_s: float = 0.25,
        trail_window_s: float = 4.0,
        trail_spacing_s: float = 0.1,
        strict: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
        viewer_port: int | None = None,
        tape_motion: BoundaryMotion = STILL,
        tape_period_s: float = 0.1,
        tape_until_s: float = 0.0,
    ):
        ids = [int(c) for c in car_ids]
        if len(set(ids)) != len(ids) or not ids:
            raise ValueError(f"car_ids must be distinct and not empty, got {list(car_ids)}")
        unknown = [c for c in convoy_order if int(c) not in ids]
        if unknown:
            raise ValueError(f"convoy_order names cars not recorded: {unknown}")
        for label, value in (
            ("flush_period_s", flush_period_s),
            ("trail_period_s", trail_period_s),
            ("trail_window_s", trail_window_s),
            ("trail_spacing_s", trail_spacing_s),
            ("tape_period_s", tape_period_s),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{label} must be finite and > 0, got {value}")
        self.path = path
        self.car_ids = tuple(ids)
        self._index = {car_id: i for i, car_id in enumerate(ids)}
        order = [self._index[int(c)] for c in convoy_order]
        self._gap_pairs = np.array(list(zip(order[:-1], order[1:], strict=True)), int).reshape(
            -1, 2
        )
        self._gap_paths = [f"convoy/gap/{ids[a]}_{ids[b]}" for a, b in self._gap_pairs]
        self.flush_period_s = float(flush_period_s)
        self._strict = strict
        self._clock = clock
        self._last_flush_s = clock()
        self._closed = False
        self.flushed_through_t_s = -math.inf
        """Simulated time of the newest world step written to the file so far [s]."""
        self._newest_t_s = -math.inf
        self._newest_tick = -1

        self._world = Rows(4, len(ids))  # x, y, heading, speed
        self._agent = Rows(6, len(ids))  # raw, filtered, U, L, side, steer
        self._camera = Rows(3, len(ids))  # x, y, heading
        self._events: list[tuple[int, float, int, str, str]] = []
        self._obstacles: dict[int, list[float]] = {}
        """Cars left without an agent: [since, until] [s] (`mark_obstacle`)."""
        self._trail = Trails(len(ids), trail_window_s, trail_spacing_s, trail_period_s)
        self._tape_motion = tape_motion
        self._tape_period_s = float(tape_period_s)
        self._last_tape_slot = -math.inf

        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
        self.viewer_url: str | None = None
        """Where a Rerun viewer connects to watch the recording live (None: not served)."""
        if viewer_port is None:
            self._rec.save(path)
        else:
            _check_port_free(viewer_port)
            server = rr.RelayServerSink(
                VIEWER_HOST, int(viewer_port), server_memory_limit=VIEWER_MEMORY_LIMIT
            )
            self._rec.set_sinks(rr.FileSink(path), server)
            self.viewer_url = server.uri
        if name:
            self._rec.send_recording_name(name)
        if drawing is not None:
            x_range, y_range = swept_bounds_m(drawing, tape_motion, tape_until_s, TOP_VIEW_MARGIN_M)
            self._rec.send_blueprint(recording_blueprint(ids, x_range, y_range, self._gap_paths))
            log_static_styles(self._log, drawing, self.car_ids, self._gap_paths)
        # The static world and the layout go first into the file: a writer killed early
        # still leaves a recording that shows the tape.
        self._rec.flush(timeout_sec=_FLUSH_TIMEOUT_S)

    # ------------------------------------------------------------------------------- input

    def add_world_step(
        self,
        tick: int,
        t_s: float,
        x_m,
        y_m,
        heading_rad,
        speed_mps,
        car_ids: Iterable[int] | None = None,
    ) -> None:
        """True poses of every car after world step `tick` at t_s [s]: arrays [m, m, rad, m/s]
        of one value per car, in `car_ids` order (default: the recorder's own order; any order
        of every car is taken)."""
        columns = self._every_car((x_m, y_m, heading_rad, speed_mps), car_ids)
        self._world.add(tick, t_s, None, columns)
        self._newest_t_s, self._newest_tick = float(t_s), int(tick)
        self._maybe_flush()

    def add_world_steps(
        self,
        ticks,
        t_s,
        x_m,
        y_m,
        heading_rad,
        speed_mps,
        car_ids: Iterable[int] | None = None,
    ) -> None:
        """Several world steps at once: ticks and t_s [s] of shape (m,), the poses (m, cars)."""
        columns = self._every_car((x_m, y_m, heading_rad, speed_mps), car_ids)
        self._world.add_block(ticks, t_s, None, columns)
        if len(ticks):
            self._newest_t_s, self._newest_tick = float(t_s[-1]), int(ticks[-1])
        self._maybe_flush()

    def add_agent_step(
        self,
        tick: int,
        t_s: float,
        *,
        z_raw,
        z_filt,
        upper,
        lower,
        side,
        steer_rad_s,
        car_ids: Iterable[int] | None = None,
    ) -> None:
        """One sample through the agents of `car_ids` (default: every car), one value per car
        in each: raw and filtered IR sample [counts], U and L [counts], declared side (+1 teal,
        −1 black, 0 unknown), commanded turn rate [rad/s]."""
        columns = (z_raw, z_filt, upper, lower, side, steer_rad_s)
        self._agent.add(tick, t_s, self._indices(car_ids), columns)
        self._maybe_flush()

    def add_agent_steps(
        self,
        ticks,
        t_s,
        *,
        z_raw,
        z_filt,
        upper,
        lower,
        side,
        steer_rad_s,
        car_ids: Iterable[int] | None = None,
    ) -> None:
        """Several agent steps at once: ticks and t_s [s] of shape (m,), each signal of shape
        (m, cars) (as in `add_agent_step`)."""
        columns = (z_raw, z_filt, upper, lower, side, steer_rad_s)
        self._agent.add_block(ticks, t_s, self._indices(car_ids), columns)
        self._maybe_flush()

    def add_camera(
        self, tick: int, t_s: float, x_m, y_m, heading_rad, car_ids: Iterable[int] | None = None
    ) -> None:
        """Measured poses [m, m, rad] of `car_ids` (default: every car) captured at t_s [s],
        one value per car in each; NaN where a car was not seen."""
        self._camera.add(tick, t_s, self._indices(car_ids), (x_m, y_m, heading_rad))
        self._maybe_flush()

    def add_camera_frames(
        self, ticks, t_s, x_m, y_m, heading_rad, car_ids: Iterable[int] | None = None
    ) -> None:
        """Several camera frames at once: ticks and capture times t_s [s] of shape (m,), the
        poses (m, cars) (as in `add_camera`)."""
        self._camera.add_block(ticks, t_s, self._indices(car_ids), (x_m, y_m, heading_rad))
        self._maybe_flush()

    def add_event(self, tick: int, t_s: float, car_id: int, kind: str, text: str = "") -> None:
        """An event of one car (`kind`: crossing, lost, recovered, ...), logged as
        ``"<kind>: <text>"``; lost events at level WARN, others INFO."""
        index = self._indices([car_id])[0]
        message = f"{kind}: {text}" if text else kind
        self._events.append(
            (int(tick), float(t_s), int(index), message, _EVENT_LEVELS.get(kind, "INFO"))
        )
        self._maybe_flush()

    def add_events(self, ticks, t_s, car_ids, kinds, texts) -> None:
        """Several events at once: one tick, time [s], car id, kind and text each (as in
        `add_event`)."""
        index = self._indices(car_ids)
        n = len(index)
        if not len(ticks) == len(t_s) == len(kinds) == len(texts) == n:
            raise ValueError(
                f"expected one tick, time, car, kind and text per event, got {len(ticks)}, "
                f"{len(t_s)}, {n}, {len(kinds)} and {len(texts)}"
            )
        for tick, t, i, kind, text in zip(ticks, t_s, index, kinds, texts, strict=True):
            message = f"{kind}: {text}" if text else kind
            self._events.append(
                (int(tick), float(t), int(i), message, _EVENT_LEVELS.get(kind, "INFO"))
            )
        self._maybe_flush()

    def mark_obstacle(self, tick: int, t_s: float, car_id: int) -> None:
        """The car's agent has left at `t_s`: the car stands on the track, an obstacle. From
        then on its position is drawn inside a pale ring labelled "no agent" as well
        (``world/cars/<id>/obstacle``), until `clear_obstacle`."""
        self._check_open()
        self._obstacles[int(car_id)] = [float(t_s), math.inf]

    def clear_obstacle(self, tick: int, t_s: float, car_id: int) -> None:
        """The car's agent is back at `t_s`: the ring goes."""
        self._check_open()
        if int(car_id) in self._obstacles:
            self._obstacles[int(car_id)][1] = float(t_s)
        self._send(
            f"world/cars/{car_id}/obstacle",
            TimeIndex()(np.array([tick]), np.array([t_s])),
            # An empty batch, not a Clear: the entity keeps one schema (Points2D only).
            rr.Points2D.columns(positions=np.zeros((0, 2))).partition([0]),
        )

    def add_estimate(self, tick: int, t_s: float, x_m, y_m, band_m, closed: bool) -> None:
        """The fleet's boundary estimate at t_s [s]: its samples along the curve [m] and the
        half-width of its uncertainty band at each [m]. Logged at once (a few a second)."""
        self._check_open()
        xy = np.column_stack([np.asarray(x_m, float), np.asarray(y_m, float)])
        if closed:
            xy = np.vstack([xy, xy[:1]])
            band = np.append(np.asarray(band_m, float), float(band_m[0]))
        else:
            band = np.asarray(band_m, float)
        tangent = np.gradient(xy, axis=0)
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        edges = [xy + band[:, None] * normal, xy - band[:, None] * normal]
        self._rec.set_time(TICK, sequence=int(tick))
        self._rec.set_time(SIM_TIME, duration=float(t_s))
        try:
            self._log(
                "world/estimate",
                rr.LineStrips2D(
                    [xy],
                    radii=style.ESTIMATE_RADIUS_M,
                    colors=[style.ESTIMATE_RGBA],
                    draw_order=3.0,
                ),
                static=False,
            )
            self._log(
                "world/estimate/band",
                rr.LineStrips2D(
                    edges,
                    radii=style.ESTIMATE_BAND_RADIUS_M,
                    colors=[style.ESTIMATE_BAND_RGBA],
                    draw_order=3.0,
                ),
                static=False,
            )
        finally:
            self._rec.reset_time()

    # ------------------------------------------------------------------------------ output

    def flush_due(self) -> bool:
        """Whether the next call that adds rows will flush (a feeder that hands rows over in
        blocks asks, so that its rows reach the file in time)."""
        return self._clock() - self._last_flush_s >= self.flush_period_s

    def flush_if_due(self) -> None:
        """Flush if `flush_period_s` has passed: for a feeder's idle loop, so that rows do not
        wait for the next ones to reach the file."""
        self._maybe_flush()

    def flush(self) -> None:
        """Write every buffered row and wait until the file holds them."""
        self._check_open()
        self._write_buffers()
        self._rec.flush(timeout_sec=_FLUSH_TIMEOUT_S)
        self._last_flush_s = self._clock()
        self.flushed_through_t_s = self._newest_t_s
        _LOG.info(
            "recording %s flushed through sim_time %.3f s (tick %d)",
            self.path,
            self._newest_t_s,
            self._newest_tick,
        )

    def close(self) -> None:
        """Write everything and the file's footer; closing twice is harmless."""
        if self._closed:
            return
        try:
            self.flush()
        finally:
            self._closed = True
            self._rec.disconnect()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ----------------------------------------------------------------------------- private

    def _indices(self, car_ids: Iterable[int] | None) -> np.ndarray | None:
        """Indices of car_ids in `car_ids` order; None for every car."""
        if car_ids is None:
            return None
        try:
            return np.array([self._index[int(c)] for c in np.atleast_1d(car_ids)], int)
        except KeyError as exc:
            raise ValueError(f"car {exc.args[0]} is not recorded (cars {self.car_ids})") from None

    def _every_car(self, columns, car_ids: Iterable[int] | None):
        """`columns` (one value per car of `car_ids` in the last axis) in the recorder's order."""
        if car_ids is None:
            return columns
        index = self._indices(car_ids)
        if sorted(index.tolist()) != list(range(len(self.car_ids))):
            raise ValueError(f"a world step holds every car {self.car_ids}, got {list(car_ids)}")
        values = as_values(columns)
        ordered = np.empty_like(values)
        ordered[..., index] = values
        return ordered

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"recording {self.path} is closed")

    def _maybe_flush(self) -> None:
        self._check_open()
        if self.flush_due():
            self.flush()

    def _log(self, path: str, *parts, static: bool = True) -> None:
        self._rec.log(path, *parts, static=static, strict=self._strict)

    def _send(self, path: str, index: list[rr.TimeColumn], columns) -> None:
        self._rec.send_columns(path, indexes=index, columns=columns, strict=self._strict)

    def _write_buffers(self) -> None:
        self._write_world()
        ids = self.car_ids
        index = TimeIndex()
        for i, ticks, times, v in self._agent.take():
            base = f"cars/{ids[i]}"
            rows = index(ticks, times)
            for column, path in enumerate(_AGENT_PATHS):
                self._send(f"{base}/{path}", rows, rr.Scalars.columns(scalars=v[:, column]))
        for i, ticks, times, v in self._camera.take():
            seen = np.all(np.isfinite(v), axis=1)
            if not np.any(seen):
                continue
            xy = v[seen, :2]
            direction = _unit_vectors(v[seen, 2])
            self._send(
                f"world/camera/{ids[i]}",
                index(ticks[seen], times[seen]),
                [
                    *rr.Points2D.columns(positions=xy),
                    *rr.Arrows2D.columns(
                        origins=xy, vectors=0.6 * style.HEADING_LENGTH_M * direction
                    ),
                ],
            )
        for i, rows in by_car(self._events):
            ticks, times, texts, levels = zip(
                *((r[0], r[1], r[3], r[4]) for r in rows), strict=True
            )
            self._send(
                f"events/{ids[i]}",
                index(np.array(ticks), np.array(times)),
                rr.TextLog.columns(text=list(texts), level=list(levels)),
            )
        self._events = []

    def _write_world(self) -> None:
        taken = self._world.take_every_car()
        if taken is None:
            return
        ticks, times, v = taken  # v: (steps, 4, cars)
        rows = TimeIndex()(ticks, times)
        x, y = v[:, 0], v[:, 1]
        for i, car_id in enumerate(self.car_ids):
            car = f"world/cars/{car_id}"
            xy = np.column_stack([x[:, i], y[:, i]])
            direction = _unit_vectors(v[:, 2, i])
            self._send(car, rows, rr.Points2D.columns(positions=xy))
            self._send(
                f"{car}/heading",
                rows,
                rr.Arrows2D.columns(origins=xy, vectors=style.HEADING_LENGTH_M * direction),
            )
            self._send(f"cars/{car_id}/speed", rows, rr.Scalars.columns(scalars=v[:, 3, i]))
        for car_id, (since_s, until_s) in list(self._obstacles.items()):
            standing = (times >= since_s) & (times < until_s)
            if np.any(standing):
                i = self._index[car_id]
                self._send(
                    f"world/cars/{car_id}/obstacle",
                    TimeIndex()(ticks[standing], times[standing]),
                    rr.Points2D.columns(
                        positions=np.column_stack([x[standing, i], y[standing, i]])
                    ),
                )
            if until_s <= times[-1]:
                del self._obstacles[car_id]
        for (a, b), path in zip(self._gap_pairs, self._gap_paths, strict=True):
            gap_m = np.hypot(x[:, b] - x[:, a], y[:, b] - y[:, a])
            self._send(path, rows, rr.Scalars.columns(scalars=gap_m))
        if not self._tape_motion.still:
            self._write_tape_pose(ticks, times)
        strip_rows, strips = self._trail.add(times, np.stack([x, y], axis=-1))
        if len(strip_rows):
            trail_rows = TimeIndex()(ticks[strip_rows], times[strip_rows])
            for i, car_id in enumerate(self.car_ids):
                self._send(
                    f"world/cars/{car_id}/trail",
                    trail_rows,
                    rr.LineStrips2D.columns(strips=strips[:, i]),
                )

    def _write_tape_pose(self, ticks: np.ndarray, times: np.ndarray) -> None:
        """The drifting tape's placement at the first step of each `tape_period_s` slot."""
        rows = np.flatnonzero(first_in_slot(times, self._tape_period_s, self._last_tape_slot))
        self._last_tape_slot = slot(times[-1], self._tape_period_s)
        if not len(rows):
            return
        origin_m, rotation_rad = self._tape_motion.transforms(times[rows])
        placement = rr.Transform3D.columns(
            translation=np.column_stack([origin_m, np.zeros(len(rows))]),
            rotation_axis_angle=[rr.RotationAxisAngle([0, 0, 1], radians=a) for a in rotation_rad],
        )
        index = TimeIndex()(ticks[rows], times[rows])
        for path in ("world/tape", "world/boundary"):
            self._send(path, index, placement)


def _check_port_free(port: int) -> None:
    """Raise an OSError naming the port if nothing can listen on it on 127.0.0.1 (Rerun's
    server would only fail later, at the first flush)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((VIEWER_HOST, int(port)))
        except OSError as exc:
            raise OSError(
                exc.errno or errno.EADDRINUSE,
                f"the live viewer's port {port} on {VIEWER_HOST} is not free: {exc.strerror}",
            ) from None


def _unit_vectors(heading_rad: np.ndarray) -> np.ndarray:
    """(m, 2) unit vectors along headings [rad; counter-clockwise from +x]."""
    return np.column_stack([np.cos(heading_rad), np.sin(heading_rad)])
