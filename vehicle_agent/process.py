"""``tidemark agent --car ID``: one car's brain as its own OS process (DESIGN §1).

A thin shell over `vehicle_agent.agent.AgentCore` for one car. It reads only what the car would
have: its own sensor samples (``car/<id>/sensor``) and the overhead camera's frames
(``camera/frame``); it never sees ground truth. For every sensor message it publishes its
command (``car/<id>/cmd``) and, when the declared side flips, a crossing event
(``car/<id>/crossing``); its telemetry (``car/<id>/telemetry``) goes out every few samples as
one batch, and whenever it has been idle for a moment.

Under the lockstep clock each sensor message names its tick and how many camera frames are due
by then; the agent acts once it holds those frames (or after a bounded wait, a deadline miss),
and its command answers the tick. Under the realtime clock it acts on each sample as it
arrives and applies camera frames as they arrive.

Samples are taken in order of their ``seq``; one numbered at or below the last is dropped as
stale unless it is also later in time: then its sender started numbering again (a radio bridge
restarted) and it is taken. Samples that never came (a gap in the times: frames lost on the
radio) are driven through on dead reckoning with the last command, for at most the car's
command timeout (``car.cmd_timeout_s``); after that the car stood still, and the lost check's
clock pauses for that time (a bridge restarted after seconds finds its cars where they stopped,
not lost).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time

import numpy as np

from deploy import build
from deploy.part_args import fleet_name, scenario_from_args
from deploy.zenoh_config import config_from_args
from schemas import (
    CameraFrame,
    Command,
    CrossingEvent,
    SensorSamples,
    Telemetry,
    TelemetrySample,
    keys,
)
from tidemark.bus import Arrival, FleetBus
from tidemark.latency import LatencyLog
from tidemark.parts import EXIT_OK, EXIT_USAGE, PartReport, run_part
from tidemark.stop_signals import stop_requested
from vehicle_agent.agent import AgentCore, AgentOutput
from vehicle_agent.recovery import RECOVERING

log = logging.getLogger(__name__)

IDLE_POLL_S = 0.01
FRAME_WAIT_S = 0.5
"""Lockstep: longest wait for a tick's camera frames before acting without them [s wall]."""
PENDING_FRAMES = 64
"""Most camera frames held back while waiting for their tick."""
TELEMETRY_BATCH = {"lockstep": 25, "realtime": 5}
"""Samples per telemetry message (0.5 s and 0.1 s of samples at 50 Hz)."""
IDLE_FLUSH_S = 0.05
"""Telemetry still held after this long without a sample goes out [s wall]."""


def warm_up(params) -> None:
    """Call every compiled function of the core once, on a throwaway core: numba loads cached
    code at a function's first call (tens of milliseconds), which must not delay the first
    command of a realtime run."""
    core = AgentCore(params, 1)
    core.on_sample(0.0, np.array([500.0]))
    core.on_camera(0.0, [0.0], [0.0], [0.0])
    core.on_missed(params.sample_period_s, [1])
    core.on_sample(2 * params.sample_period_s, np.array([500.0]))


class AgentProcess:
    """One car's agent and its traffic."""

    def __init__(self, scenario, bus: FleetBus, fleet: str, car_id: int):
        self.bus = bus
        self.car_id = car_id
        self.lockstep = scenario.clock == "lockstep"
        self.params = build.build_agent(scenario)
        self.core = AgentCore(self.params, 1)
        warm_up(self.params)
        self.cmd_out = bus.sender(keys.car_cmd(fleet, car_id))
        self.telemetry_out = bus.sender(keys.car_telemetry(fleet, car_id))
        self.crossing_out = bus.sender(keys.car_crossing(fleet, car_id))
        self.latency = LatencyLog()
        self.deadline_misses = 0
        self.pending: tuple[SensorSamples, int] | None = None  # lockstep: waiting for frames
        self.waiting_since: float | None = None
        self.ticks_seen = 0
        self.frames: dict[int, CameraFrame] = {}
        self.frames_applied = 0  # frame indices below this are applied (or given up on)
        self.last_sample_seq = -1
        self.last_sample_t_s = -math.inf
        self.sender_restarts = 0
        self.last_acted_t_s = -math.inf
        self.samples_missed = 0
        self.max_coast_samples = round(scenario.car.cmd_timeout_s * scenario.sensor.rate_hz)
        self.telemetry_batch = TELEMETRY_BATCH[scenario.clock]
        self.telemetry: list[TelemetrySample] = []
        self.last_act = time.monotonic()
        bus.subscribe(keys.car_sensor(fleet, car_id), "sensor")
        bus.subscribe(keys.camera_frame(fleet), "camera")
        bus.declare_alive(keys.alive(fleet, "car", car_id))

    # ------------------------------------------------------------------- messages

    def handle(self, arrival: Arrival) -> None:
        """One arrival (a Zenoh callback thread, under the bus lock)."""
        if arrival.kind == "sensor":
            msg = self.bus.decode(arrival, SensorSamples)
            if msg is not None:
                self._on_samples(msg, arrival.arrived_ns)
        elif arrival.kind == "camera":
            frame = self.bus.decode(arrival, CameraFrame)
            if frame is not None:
                self._on_frame(frame)
        if self.pending is not None:
            self._try_pending()

    def _on_samples(self, msg: SensorSamples, arrived_ns: int) -> None:
        if msg.car_id != self.car_id:
            self.bus.health.drop("samples of another car")
            return
        if msg.seq <= self.last_sample_seq:
            if msg.sim_time_s <= self.last_sample_t_s:
                self.bus.health.drop("samples older than the last")
                return
            # Numbered from 0 again but later in time: the sender (a radio bridge) restarted.
            self.sender_restarts += 1
            log.warning("car %d: the sensor samples' sender restarted", self.car_id)
        self.last_sample_seq = msg.seq
        self.last_sample_t_s = msg.sim_time_s
        if not self.lockstep or msg.tick is None:
            self._act(msg, arrived_ns)
            return
        if self.pending is not None:
            # The world gave up waiting for this agent and moved on to the next tick.
            self.bus.health.drop("tick superseded while waiting for camera frames")
        self.pending = (msg, arrived_ns)
        self.waiting_since = None

    def _on_frame(self, frame: CameraFrame) -> None:
        if frame.frame_index < self.frames_applied:
            self.bus.health.drop("camera frame older than the last applied")
            return
        if not self.lockstep:
            self._apply_frame(frame)
            self.frames_applied = frame.frame_index + 1
            return
        if len(self.frames) >= PENDING_FRAMES:
            self.frames.pop(min(self.frames))
            self.bus.health.drop("camera frame without its tick")
        self.frames[frame.frame_index] = frame

    def _try_pending(self) -> None:
        """Act on the pending lockstep sample once its camera frames are in (or waited for)."""
        assert self.pending is not None
        msg, arrived_ns = self.pending
        wanted = msg.camera_frames
        if wanted is not None:
            if self.ticks_seen == 0:
                # Joining a running fleet: frames published before it subscribed never come.
                self.frames_applied = max(self.frames_applied, min(self.frames, default=wanted))
            if wanted > self.frames_applied and max(self.frames, default=-1) < wanted - 1:
                now = time.monotonic()
                if self.waiting_since is None:
                    self.waiting_since = now
                if now - self.waiting_since < FRAME_WAIT_S:
                    return
                self.deadline_misses += 1
                self.bus.health.deadline_misses += 1
            for index in sorted(i for i in self.frames if i < wanted):
                self._apply_frame(self.frames.pop(index))
            self.frames_applied = max(self.frames_applied, wanted)
        self.pending = None
        self.waiting_since = None
        self.ticks_seen += 1
        self._act(msg, arrived_ns)

    def on_idle(self) -> None:
        """The main thread's periodic look (under the bus lock): a frame wait that has run out,
        telemetry held too long."""
        if self.pending is not None:
            self._try_pending()
        if self.telemetry and time.monotonic() - self.last_act > IDLE_FLUSH_S:
            self._flush_telemetry()

    # -------------------------------------------------------------------- acting

    def _apply_frame(self, frame: CameraFrame) -> None:
        for pose in frame.poses:
            if pose.car_id == self.car_id:
                self.core.on_camera(
                    frame.capture_time_s, [pose.x_m], [pose.y_m], [pose.heading_rad]
                )
                return
        self.core.on_camera(frame.capture_time_s, [math.nan], [math.nan], [math.nan])

    def _coast_over_gap(self, msg: SensorSamples) -> None:
        """Samples missing before ``msg`` (lost on a radio link): the car drove on with its
        last command meanwhile, for at most the car's command timeout; then it stood still."""
        if not math.isfinite(self.last_acted_t_s):
            return
        period = msg.sample_period_s
        first_t_s = msg.sim_time_s - (len(msg.samples) - 1) * period
        missed = round((first_t_s - self.last_acted_t_s) / period) - 1
        if missed > 0:
            self.samples_missed += missed
            driven = min(missed, self.max_coast_samples)
            self.core.on_missed(first_t_s - period, [driven], (missed - driven) * period)

    def _act(self, msg: SensorSamples, arrived_ns: int) -> None:
        n = len(msg.samples)
        out: AgentOutput | None = None
        self._coast_over_gap(msg)
        self.last_acted_t_s = msg.sim_time_s
        for j, z in enumerate(msg.samples):
            t_s = msg.sim_time_s - (n - 1 - j) * msg.sample_period_s
            out = self.core.on_sample(t_s, np.array([float(z)]))
            self._record(t_s, z, out)
            if out.crossed[0]:
                self._publish_crossing(t_s, int(out.side[0]))
        assert out is not None  # a SensorSamples holds at least one sample
        self.cmd_out.put(
            Command(
                sim_time_s=msg.sim_time_s,
                seq=self.cmd_out.next_seq(),
                car_id=self.car_id,
                turn_rate_rad_s=float(out.turn_rate_cmd[0]),
                speed_mps=float(out.speed_cmd[0]),
                for_tick=msg.tick,
            )
        )
        elapsed_ns = time.perf_counter_ns() - arrived_ns
        self.latency.add(elapsed_ns)
        if not self.lockstep and elapsed_ns > msg.sample_period_s * 1e9:
            self.deadline_misses += 1
            self.bus.health.deadline_misses += 1
        self.last_act = time.monotonic()
        if len(self.telemetry) >= self.telemetry_batch:
            self._flush_telemetry()

    def _record(self, t_s: float, z_raw: int, out: AgentOutput) -> None:
        mode = "recovering" if self.core.states[0]["mode"] == RECOVERING else "tracking"
        self.telemetry.append(
            TelemetrySample(
                sim_time_s=t_s,
                z_raw=z_raw,
                z_filt=float(out.z_filt[0]),
                u_cusum=float(out.upper[0]),
                l_cusum=float(out.lower[0]),
                side=int(out.side[0]),
                crossed=bool(out.crossed[0]),
                mode=mode,
                turn_rate_cmd_rad_s=float(out.turn_rate_cmd[0]),
                speed_cmd_mps=float(out.speed_cmd[0]),
            )
        )

    def _flush_telemetry(self) -> None:
        state = self.core.states[0]
        health = self.bus.health
        samples, self.telemetry = self.telemetry, []
        self.telemetry_out.put(
            Telemetry(
                sim_time_s=samples[-1].sim_time_s,
                seq=self.telemetry_out.next_seq(),
                car_id=self.car_id,
                samples=samples,
                messages_received=health.received,
                messages_invalid=health.invalid,
                messages_dropped=health.dropped,
                deadline_misses=health.deadline_misses,
                samples_rejected=int(state["samples_rejected"]),
                crossings_detected=int(state["crossings"]),
                lost_events=int(state["lost_events"]),
                recoveries=int(state["recoveries"]),
            )
        )

    def _publish_crossing(self, t_s: float, side: int) -> None:
        state = self.core.states[0]
        x, y = float(state["camera_x_m"]), float(state["camera_y_m"])
        seen = math.isfinite(x) and math.isfinite(y)
        delay_s = self.params.delay_samples * self.params.sample_period_s
        self.crossing_out.put(
            CrossingEvent(
                sim_time_s=t_s,
                seq=self.crossing_out.next_seq(),
                car_id=self.car_id,
                side=side,
                crossing_time_s=max(0.0, t_s - delay_s),
                x_m=x if seen else None,
                y_m=y if seen else None,
            )
        )

    # ------------------------------------------------------------------ the process

    def serve(self) -> None:
        self.bus.dispatch_to(self.handle)
        while not stop_requested():
            time.sleep(IDLE_POLL_S)
            with self.bus.lock:
                self.on_idle()
        with self.bus.lock:
            if self.telemetry:
                self._flush_telemetry()

    def figures(self) -> dict:
        state = self.core.states[0]
        return {
            **self.latency.summary(),
            "agent_deadline_misses": self.deadline_misses,
            "sample_sender_restarts": self.sender_restarts,
            "samples_missed": self.samples_missed,
            "samples_rejected": int(state["samples_rejected"]),
            "crossings_detected": int(state["crossings"]),
            "lost_events": int(state["lost_events"]),
            "recoveries": int(state["recoveries"]),
        }


def run(args: argparse.Namespace) -> int:
    return run_part(args, "agent", _serve, config_from_args, car_id=args.car)


def _serve(args: argparse.Namespace, bus: FleetBus, report: PartReport) -> int:
    scenario = scenario_from_args(args)
    if args.car not in [c.id for c in scenario.cars]:
        ids = ", ".join(str(c.id) for c in scenario.cars)
        print(f"tidemark: {args.scenario}: cars: no car {args.car} (ids: {ids})", file=sys.stderr)
        return EXIT_USAGE
    agent = AgentProcess(scenario, bus, fleet_name(args, scenario), args.car)
    report.extra = agent.figures
    print(f"tidemark agent {args.car}: joined fleet", flush=True)
    agent.serve()
    return EXIT_OK
