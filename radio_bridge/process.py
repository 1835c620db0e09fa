"""``tidemark bridge SCENARIO.toml --port DEV``: real cars on the fleet's keys (DESIGN §1).

A thin shell over `radio_bridge.uplink.Uplink` and `radio_bridge.downlink.Downlink`, in place
of ``tidemark sim``: the agents and the station cannot tell which one runs.

- **Up.** Bytes from the radio base station's serial port go through a `FrameReader`; each
  car's SENSOR frames go out on ``car/<id>/sensor`` as `SensorSamples` (realtime: no tick, no
  camera frame count), timed by the car's sample counter × the scenario's sample period;
  STATUS frames are kept for the health report.
- **Down.** The agents' ``car/<id>/cmd`` go down as COMMAND frames, at once and then repeated
  at 30 Hz while fresh (one stamped well after the car's last samples is refused, values beyond the
  scenario's limits are clamped: `tidemark.trust`); a car whose agent has been quiet for
  0.5 s gets stops, then nothing.
  ``estop`` goes down as ESTOP frames to every car, ``camera/frame`` poses as POSE frames
  (``--no-poses`` turns them off).
- **Lost cars.** A car silent for ``--silent-after`` seconds is logged and counted as lost; its
  samples stop, so its agent falls quiet and the car is stopped (docs/radio.md).
- **The port.** Opened, and reopened whenever it goes away, with backoff (`SerialLink`); the
  bridge keeps serving Zenoh meanwhile and says so in its log.
- **Health.** Every few seconds one line ``tidemark bridge: health {json}`` on stdout: frames
  good and rejected by kind, resyncs, per car link quality and last seen; the part report
  (``--report``) holds the full figures at the end, with ``latency_*`` (bytes read → samples
  published) and ``agent_round_trip_*`` (samples published → the agent's command for them
  received) in milliseconds.

With ``--end-after S`` the bridge ends S seconds after the first sample it published (``tidemark
run --world radio`` passes the scenario's duration); without it, when stopped.

The main thread waits on the port and a wake-up pipe, reads, publishes and writes the repeats;
the bus's worker thread hands a command, e-stop or pose to the `Downlink` and writes what is due
at once, from its own thread (a hand-over to the main thread costs a wake-up, and more on a busy
machine), then wakes the main loop to reschedule. The port and the `Downlink` are used under
the bus lock only.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import select
import sys
import time

from radio_bridge.downlink import AGENT_TIMEOUT_S, Downlink
from radio_bridge.emulator import check_radio_car_ids
from radio_bridge.protocol import encode_frame
from radio_bridge.serial_link import SerialLink
from radio_bridge.stream import FrameReader
from radio_bridge.uplink import SensorBatch, Uplink
from scenario.part_args import fleet_name, scenario_from_args
from schemas import CameraFrame, Command, EStop, SensorSamples, keys
from tidemark.arrival import Arrival, key_names_car
from tidemark.bus import FleetBus
from tidemark.estop_latch import EStopLatch
from tidemark.latency import LatencyLog
from tidemark.parts import EXIT_FAILED, EXIT_OK, EXIT_USAGE, PartReport, run_part
from tidemark.stop_signals import stop_requested
from tidemark.trust import command_ahead, command_limits
from tidemark.zenoh_config import config_from_args

log = logging.getLogger(__name__)

POLL_S = 0.05
"""Longest wait of the main loop for the port or a wake-up [s wall]."""
HEALTH_PERIOD_S = 5.0
"""Interval of the health line on stdout [s wall]."""


class BridgeProcess:
    """The bridge's state: the port, the frame reader, the up- and downlink, the publishers."""

    def __init__(
        self,
        scenario,
        bus: FleetBus,
        fleet: str,
        link: SerialLink,
        *,
        poses: bool = True,
        silent_after_s: float,
        agent_timeout_s: float = AGENT_TIMEOUT_S,
    ) -> None:
        self.bus = bus
        self.link = link
        self.car_ids = check_radio_car_ids(c.id for c in scenario.cars)
        self.sample_period_s = 1.0 / scenario.sensor.rate_hz
        self.reader = FrameReader()
        self.uplink = Uplink(self.car_ids, self.sample_period_s, silent_after_s)
        self.downlink = Downlink(self.car_ids, agent_timeout_s=agent_timeout_s)
        self.latency = LatencyLog()
        self.round_trip = LatencyLog()
        self._published_ns: dict[int, tuple[float, int]] = {}  # car → (sample time, put time)
        self._sent_t_s: dict[int, float] = {}  # car → time of the last samples sent
        self.limits = command_limits(scenario)
        self.estop_latch = EStopLatch()
        self.samples_published = 0
        self.batches_published = 0
        self.frames_not_sent = 0  # downlink frames due while the port was closed
        self.first_sample_s: float | None = None
        self._logged_rejection = False
        self._started = time.monotonic()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)

        self.sensor_out = {c: bus.sender(keys.car_sensor(fleet, c)) for c in self.car_ids}
        bus.subscribe(keys.all_cars(fleet, keys.CMD), "cmd", Command, essential=True)
        bus.subscribe(keys.estop(fleet), "estop", EStop, essential=True)
        if poses:
            bus.subscribe(keys.camera_frame(fleet), "camera", CameraFrame)
        bus.declare_alive(keys.alive(fleet, "bridge"))

    def now_s(self) -> float:
        """Seconds since the bridge started [s wall, monotonic]."""
        return time.monotonic() - self._started

    # --------------------------------------------------------------------- arrivals

    def handle(self, arrival: Arrival) -> None:
        """One arrival (the bus's worker thread, under the bus lock)."""
        now_s = self.now_s()
        if arrival.kind == "cmd":
            cmd = self.bus.decode(arrival, Command)
            if cmd is None:
                return
            if not key_names_car(arrival, cmd.car_id):
                self.bus.health.drop("car id differs from the key's")
                return
            if command_ahead(cmd.sim_time_s, self._sent_t_s.get(cmd.car_id)):
                self.bus.health.drop("command ahead of the samples sent")
                return
            turn, speed, clamped = self.limits.clamp(cmd.turn_rate_rad_s, cmd.speed_mps)
            self.bus.health.clamp(clamped)
            refused = self.downlink.on_command(
                cmd.car_id, cmd.seq, turn, speed, cmd.sim_time_s, now_s
            )
            if refused:
                self.bus.health.drop(f"command {refused}")
            published = self._published_ns.get(cmd.car_id)
            if published is not None and published[0] == cmd.sim_time_s:
                self.round_trip.add(arrival.arrived_ns - published[1])
        elif arrival.kind == "estop":
            stop = self.bus.decode(arrival, EStop)
            if stop is None:
                return
            if not self.estop_latch.take(stop, self.bus.health):
                return
            self.downlink.on_estop(self.estop_latch.engaged, now_s)
            log.warning(
                "e-stop %s by %s: %s",
                "engaged" if stop.engaged else "released",
                stop.source,
                stop.reason,
            )
        elif arrival.kind == "camera":
            frame = self.bus.decode(arrival, CameraFrame)
            if frame is None:
                return
            for pose in frame.poses:
                refused = self.downlink.on_pose(
                    pose.car_id, pose.x_m, pose.y_m, pose.heading_rad, now_s
                )
                if refused:
                    self.bus.health.drop(f"pose {refused}")
        # Down at once, from this thread: no hand-over to the main thread on the way.
        self._send_due(now_s)
        self._wake()  # the main loop reschedules the repeats

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"w")
        except BlockingIOError:  # already woken: the pipe is full
            pass

    # ------------------------------------------------------------------ main loop

    def serve(self, end_after_s: float | None) -> bool:
        """Serve until stopped (False) or ``end_after_s`` after the first sample (True)."""
        self.bus.dispatch_to(self.handle)
        next_health_s = HEALTH_PERIOD_S
        try:
            while not stop_requested():
                now_s = self.now_s()
                with self.bus.lock:
                    self.link.ensure_open(now_s)
                self._wait(now_s)
                with self.bus.lock:
                    data = self.link.read(self.now_s())
                if data:
                    self._on_bytes(data, time.perf_counter_ns())
                now_s = self.now_s()
                self._send_due(now_s)
                self.uplink.check_silent(now_s)
                self._log_events()
                if now_s >= next_health_s:
                    next_health_s = now_s + HEALTH_PERIOD_S
                    print(f"tidemark bridge: health {json.dumps(self.health_line())}", flush=True)
                if (
                    end_after_s is not None
                    and self.first_sample_s is not None
                    and now_s - self.first_sample_s >= end_after_s
                ):
                    return True
            return False
        finally:
            with self.bus.lock:
                self.link.close()
            os.close(self._wake_r)
            os.close(self._wake_w)

    def _wait(self, now_s: float) -> None:
        """Until bytes arrive, the worker wakes the loop, or a frame (or a reopen) falls due."""
        with self.bus.lock:
            due_s = self.downlink.next_due_s()
            port = self.link.fileno()
        wait_s = min(POLL_S, max(0.0, due_s - now_s))
        fds = [self._wake_r]
        if port is None:
            wait_s = min(wait_s, max(0.0, self.link.next_attempt_s() - now_s))
        else:
            fds.append(port)
        try:
            ready, _, _ = select.select(fds, [], [], wait_s)
        except (OSError, ValueError):  # the worker's failed write closed the port meanwhile
            return
        if self._wake_r in ready:
            try:
                os.read(self._wake_r, 4096)
            except BlockingIOError:
                pass

    def _on_bytes(self, data: bytes, read_ns: int) -> None:
        now_s = self.now_s()
        for frame in self.reader.feed(data):
            batch = self.uplink.on_frame(frame, now_s)
            if batch is not None:
                self._publish(batch)
                self.latency.add(time.perf_counter_ns() - read_ns)
        if self.reader.last_error is not None and not self._logged_rejection:
            self._logged_rejection = True
            log.warning(
                "rejected a chunk from the radio (further ones are counted): %s",
                self.reader.last_error,
            )

    def _publish(self, batch: SensorBatch) -> None:
        sender = self.sensor_out[batch.car_id]
        with self.bus.lock:  # before the put: the command answering it may come at once
            self._sent_t_s[batch.car_id] = batch.last_sample_t_s
        sender.put(
            SensorSamples(
                sim_time_s=batch.last_sample_t_s,
                seq=sender.next_seq(),
                car_id=batch.car_id,
                sample_period_s=batch.sample_period_s,
                samples=batch.samples_adc,
            )
        )
        with self.bus.lock:
            self._published_ns[batch.car_id] = (batch.last_sample_t_s, time.perf_counter_ns())
        self.batches_published += 1
        self.samples_published += len(batch.samples_adc)
        if self.first_sample_s is None:
            self.first_sample_s = self.now_s()
            print("tidemark bridge: first samples published", flush=True)

    def _send_due(self, now_s: float) -> None:
        """Write every frame due (main thread or the worker: the port is used under the lock)."""
        with self.bus.lock:
            frames = self.downlink.due(now_s)
            if not frames:
                return
            if not self.link.is_open:
                self.frames_not_sent += len(frames)
                return
            self.link.write(b"".join(encode_frame(f) for f in frames), now_s)

    def _log_events(self) -> None:
        for event in self.uplink.take_events():
            if event.kind == "lost":
                log.warning(
                    "car %d: uplink silent for %.2f s: lost (its samples stop)",
                    event.car_id,
                    event.silent_s,
                )
            else:
                log.warning("car %d: uplink back after %.2f s", event.car_id, event.silent_s)
        with self.bus.lock:
            events = self.downlink.take_events()
        for event in events:
            if event.kind == "quiet":
                log.warning("car %d: agent quiet: sending stops", event.car_id)
            else:
                log.warning("car %d: agent back: relaying its commands", event.car_id)

    # --------------------------------------------------------------------- health

    def health(self) -> dict:
        """Everything the bridge counts (the part report's ``bridge`` section)."""
        now_s = self.now_s()
        with self.bus.lock:
            downlink = self.downlink.health()
        return {
            "port": {"device": self.link.port, "baud": self.link.baud, **self.link.counts()},
            "frames": self.reader.counts(),
            "frames_rejected": self.reader.rejected,
            "uplink": self.uplink.health(now_s),
            "downlink": {**downlink, "frames_not_sent_port_closed": self.frames_not_sent},
            "batches_published": self.batches_published,
            "samples_published": self.samples_published,
        }

    def health_line(self) -> dict:
        """The periodic health line: the counters an operator watches."""
        counts = self.reader.counts()
        cars = {}
        for car_id, car in self.uplink.health(self.now_s())["cars"].items():
            seen = car["last_seen_s_ago"]
            cars[car_id] = {
                "lost": car["lost"],
                "last_seen_s_ago": None if seen is None else round(seen, 3),
                "loss": round(car.get("frame_loss_fraction", 0.0), 4),
            }
        return {
            "port_open": self.link.is_open,
            "frames_good": counts["frames_good"],
            "bad_crc": counts["bad_crc"],
            "bad_cobs": counts["bad_cobs"],
            "malformed": counts["malformed"],
            "oversize": counts["oversize"],
            "resyncs": counts["resyncs"],
            "cars": cars,
        }

    def figures(self) -> dict:
        return {
            "cars": self.car_ids,
            "bridge": self.health(),
            **self.latency.summary(),
            **self.round_trip.summary("agent_round_trip"),
        }


def run(args: argparse.Namespace) -> int:
    return run_part(args, "bridge", _serve, config_from_args)


def _serve(args: argparse.Namespace, bus: FleetBus, report: PartReport) -> int:
    scenario = scenario_from_args(args)
    try:
        link = SerialLink(args.port, args.baud)
        bridge = BridgeProcess(
            scenario,
            bus,
            fleet_name(args, scenario),
            link,
            poses=args.poses,
            silent_after_s=args.silent_after,
            agent_timeout_s=args.agent_timeout,
        )
    except ValueError as exc:
        print(f"tidemark: {args.scenario}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    report.extra = bridge.figures
    print(
        f"tidemark bridge: {len(bridge.car_ids)} cars on {args.port} at {args.baud} baud",
        flush=True,
    )
    finished = bridge.serve(args.end_after)
    print(f"tidemark bridge: health {json.dumps(bridge.health_line())}", flush=True)
    return EXIT_OK if finished or args.end_after is None else EXIT_FAILED
