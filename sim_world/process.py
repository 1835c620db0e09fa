"""``tidemark sim``: the simulated testbed as a fleet process (DESIGN §1, §3).

A thin shell over `sim_world.world.World`: each world step it publishes the cars' true poses
(``truth/poses``, for the base station's camera), the clock tick and every car's sensor sample,
takes the agents' commands, and advances. Under the **lockstep** clock tick k proceeds once every
member agent has answered it (its `Command` with ``for_tick = k``; a car whose agent joins during
the run is a member from the next whole second, `tidemark.membership`); a missing answer is a
deadline miss and the tick proceeds after ``--tick-timeout``. Each tick's samples say how many
camera frames are due by then: the world keeps the camera's schedule (when a frame is captured and
delivered depends on time alone, `base_station.camera.CameraSchedule`), so an agent applies
exactly the frames it would in one process, whatever order messages arrive in. The true poses go
to the station only at the steps where the camera captures.

Under the **realtime** clock the world steps on the wall clock, with whatever commands have
arrived; a car whose command for the previous sample has not come by the next step is a deadline
miss.

A command stamped well after the last samples the world sent is refused (it cannot answer
them), and one above the car's limits is clamped to them and counted (`tidemark.trust`).

Agents' telemetry fills the agent columns of ``trajectory.csv``; the process records the run in
``run.rrd`` as it goes (`sim_world.fleet_recording`, unless ``--no-record``), with the
station's boundary estimates, and at the end writes ``trajectory.csv``, ``metrics.json`` (the
last estimate measured against the true edge) and ``boundary_estimate.csv`` (that estimate)
and its part report into ``--out``.
"""

from __future__ import annotations

import argparse
import logging
import os
import threading
import time
import uuid
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from base_station.boundary_estimate import CurveEstimate
from base_station.build import build_camera
from base_station.camera import CameraSchedule
from base_station.estimate_file import ESTIMATE_NAME, write_estimate_csv
from scenario.model import Scenario, convoy_order
from scenario.part_args import fleet_name, scenario_from_args
from schemas import (
    BoundaryEstimate,
    CameraFrame,
    ClockTick,
    Command,
    EStop,
    SensorSamples,
    Telemetry,
    TruthPoses,
    keys,
)
from sim_world.build import build_world, n_steps
from sim_world.estimate_error import estimate_error
from sim_world.metrics import without_agent
from sim_world.run_log import RunLog
from sim_world.truth import truth_poses
from sim_world.world_presence import WorldPresence
from tidemark.arrival import Arrival
from tidemark.bus import FleetBus
from tidemark.estop_latch import EStopLatch
from tidemark.parts import EXIT_FAILED, EXIT_OK, PartReport, run_part
from tidemark.stall_watch import STALL_S, StallWatch
from tidemark.stop_signals import stop_requested
from tidemark.trust import (
    COMMAND_AHEAD_S,
    TELEMETRY_BEHIND_S,
    command_ahead,
    command_limits,
    report_refusal,
)
from tidemark.zenoh_config import config_from_args

if TYPE_CHECKING:
    from sim_world.fleet_recording import FleetRecording

log = logging.getLogger(__name__)

TELEMETRY_GRACE_S = 2.0
"""How long the last telemetry may trail the last tick [s wall]."""
POLL_S = 0.1
ANSWER_POLL_S = 0.0005  # realtime: how often a late world looks for the commands it waits for
SILENT_STEPS = 2  # realtime: a car that missed this many deadlines in a row is not waited for
SLIP_AFTER_S = STALL_S
"""A realtime world this far behind the wall clock [s] slips its clock by as much instead of
driving the missed steps at once on stale commands."""


class SimProcess:
    """The world, its publishers and the bookkeeping of one run."""

    def __init__(
        self,
        scenario: Scenario,
        bus: FleetBus,
        fleet: str,
        tick_timeout_s: float,
        out_dir: Path | None = None,
    ):
        """With `out_dir` the run's trajectory is kept in a file there as it goes (its
        resident memory flat however long the run: `TrajectoryLog`)."""
        self.scenario = scenario
        self.bus = bus
        self.fleet = fleet
        self.lockstep = scenario.clock == "lockstep"
        self.tick_timeout_s = tick_timeout_s
        self.world = build_world(scenario)
        self.car_ids = [int(c) for c in self.world.cars.car_ids]
        self.index_of = {car_id: i for i, car_id in enumerate(self.car_ids)}
        n = len(self.car_ids)
        self.n_steps = n_steps(scenario)
        self.dt_s = self.world.dt_s
        # A step whose telemetry never came reads nan, side included.
        self.run_log = RunLog(scenario, self.world, missing_side=np.nan, spill_dir=out_dir)
        self.log = self.run_log.log
        self.turn_cmd = np.zeros(n)
        self.speed_cmd = np.zeros(n)
        self.cmd_t_s = np.full(n, -np.inf)  # sample time the latest command answers
        self.fresh = np.zeros(n, bool)
        self.answered: set[int] = set()  # lockstep: cars that answered the current tick
        self.tick = -1
        self.sent_t_s: float | None = None  # the time of the last samples sent
        self.limits = command_limits(scenario)
        camera = build_camera(scenario)
        self.camera_schedule = CameraSchedule(camera.rate_hz, camera.latency_s)
        self.estop = False
        self.estop_latch = EStopLatch()
        self.ticking = False
        self.tick_started = 0.0
        self.samples_sent_at = 0.0
        self.finished = threading.Event()
        self.misses_by_car = np.zeros(n, dtype=int)
        self.silent_steps = np.zeros(n, dtype=int)  # realtime: deadlines missed in a row
        self.ticks_by_car = np.zeros(n, dtype=int)
        self.overruns = 0
        self.slipped_s = 0.0  # realtime: wall time the world's clock fell behind and let go
        self.stall_watch = StallWatch(
            lambda: self.tick * self.dt_s,
            warning="the world stood %.1f s at t = %.2f s (its process stopped, or the machine); "
            "parts whose tokens go now were cut off from it, not gone",
        )
        self.presence = WorldPresence(
            fleet,
            self.dt_s,
            self.lockstep,
            self.stall_watch,
            self._last_step_s,
            on_event=self._record_presence,
        )
        self.recording: FleetRecording | None = None

        self.sensor_out = {c: bus.sender(keys.car_sensor(fleet, c)) for c in self.car_ids}
        self.truth_out = bus.sender(keys.truth_poses(fleet))
        self.clock_out = bus.sender(keys.clock(fleet))
        bus.subscribe_each(
            [keys.car_cmd(fleet, c) for c in self.car_ids],
            keys.all_cars(fleet, keys.CMD),
            "cmd",
            Command,
            essential=True,
        )
        bus.subscribe_each(
            [keys.car_telemetry(fleet, c) for c in self.car_ids],
            keys.all_cars(fleet, keys.TELEMETRY),
            "telemetry",
            Telemetry,
        )
        bus.subscribe(keys.estop(fleet), "estop", EStop, essential=True)
        self.estimate: BoundaryEstimate | None = None
        """The station's last boundary estimate: recorded, and measured at the end."""
        bus.subscribe(keys.boundary_estimate(fleet), "estimate", BoundaryEstimate)
        bus.watch_alive(keys.all_alive(fleet), "alive")
        bus.declare_alive(keys.alive(fleet, "world"))
        bus.dispatch_to(self.handle)

    # ------------------------------------------------------------------- messages

    def handle(self, arrival: Arrival) -> None:
        """One arrival (the bus's worker thread, under the bus lock)."""
        self._handle(arrival)
        if self.lockstep and self.ticking and self._tick_answered():
            self._next_tick()

    def _handle(self, arrival: Arrival) -> None:
        if arrival.kind == "alive":
            self.presence.on_token(arrival, self.tick)
        elif arrival.kind == "cmd":
            self._on_command(arrival)
        elif arrival.kind == "telemetry":
            self._on_telemetry(arrival)
        elif arrival.kind == "estimate":
            self._on_estimate(arrival)
        elif arrival.kind == "camera":
            frame = self.bus.decode(arrival, CameraFrame)
            if frame is not None and self.recording is not None:
                self.recording.on_frame(frame)
        elif arrival.kind == "estop":
            stop = self.bus.decode(arrival, EStop)
            if stop is None:
                return
            if not self.estop_latch.take(stop, self.bus.health):
                return
            self.estop = self.estop_latch.engaged
            log.warning(
                "e-stop %s by %s: %s (the fleet is %s)",
                "engaged" if stop.engaged else "released",
                stop.source,
                stop.reason,
                "stopped" if self.estop else "released",
            )

    def _last_step_s(self) -> float:
        """The sim time of the last step logged (0 before the first)."""
        return float(self.log.t[self.log.n_steps - 1]) if self.log.n_steps else 0.0

    def _record_presence(self, part: str, event: str, tick: int, t_s: float) -> None:
        """A presence event, drawn in the recording on the car's entity."""
        car = part.removeprefix("car/")
        if self.recording is not None and car.isdigit() and int(car) in self.index_of:
            recorder = self.recording.recorder
            recorder.add_event(tick, t_s, int(car), event)
            if event == "left":
                recorder.mark_obstacle(tick, t_s, int(car))
            elif event == "joined":
                recorder.clear_obstacle(tick, t_s, int(car))

    def _car_index(self, arrival: Arrival, car_id: int) -> int | None:
        return self.run_log.car_index(arrival, car_id, self.bus.health)

    def _on_command(self, arrival: Arrival) -> None:
        cmd = self.bus.decode(arrival, Command)
        if cmd is None:
            return
        i = self._car_index(arrival, cmd.car_id)
        if i is None:
            return
        if command_ahead(cmd.sim_time_s, self.sent_t_s):
            self.bus.health.drop("command ahead of the world's clock")
            return
        if self.lockstep:
            if cmd.car_id not in self.presence.admission.members:
                self.bus.health.drop("command of a car not admitted yet")
                return
            if cmd.for_tick != self.tick:
                self.bus.health.drop("late or early for its tick")
                return
            self.answered.add(cmd.car_id)
        elif cmd.sim_time_s < self.cmd_t_s[i]:
            self.bus.health.drop("older than the last command")
            return
        turn, speed, clamped = self.limits.clamp(cmd.turn_rate_rad_s, cmd.speed_mps)
        self.bus.health.clamp(clamped)
        self.turn_cmd[i] = turn
        self.speed_cmd[i] = speed
        self.cmd_t_s[i] = cmd.sim_time_s
        self.fresh[i] = True

    def _on_telemetry(self, arrival: Arrival) -> None:
        tm = self.bus.decode(arrival, Telemetry)
        if tm is None:
            return
        i = self._car_index(arrival, tm.car_id)
        if i is None:
            return
        refused = report_refusal(
            "telemetry", tm.sim_time_s, self.sent_t_s, COMMAND_AHEAD_S, TELEMETRY_BEHIND_S
        )
        if refused is not None:
            self.bus.health.drop(refused)
            return
        self.run_log.on_telemetry(tm, i, self.bus.health)
        if self.recording is not None:
            self.recording.on_telemetry(tm)

    def _on_estimate(self, arrival: Arrival) -> None:
        estimate = self.bus.decode(arrival, BoundaryEstimate)
        if estimate is None or not estimate.has_curve:  # "none yet"
            return
        if self.estimate is not None and estimate.sim_time_s < self.estimate.sim_time_s:
            self.bus.health.drop("boundary estimate older than the last")
            return
        self.estimate = estimate
        if self.recording is not None:
            tick = int(round(estimate.sim_time_s / self.dt_s))
            self.recording.recorder.add_estimate(
                tick,
                estimate.sim_time_s,
                estimate.x_m,
                estimate.y_m,
                estimate.band_m,
                estimate.closed,
            )

    def final_estimate(self) -> CurveEstimate | None:
        """The station's last estimate, as the estimator's own record."""
        e = self.estimate
        if e is None:
            return None
        return CurveEstimate(
            t_s=e.sim_time_s,
            x_m=np.array(e.x_m),
            y_m=np.array(e.y_m),
            band_m=np.array(e.band_m),
            covered=np.array(e.covered, dtype=bool),
            closed=e.closed,
            points_used=e.crossings_used,
            side_offset_m=e.side_offset_m,
        )

    def record(self, path: Path, recording_id: str, viewer_port: int | None = None) -> None:
        """Record the run into `path` (run.rrd) from now on, served live on 127.0.0.1 at
        `viewer_port` if given."""
        from sim_world.fleet_recording import FleetRecording  # lazy: a run without one skips Rerun

        self.recording = FleetRecording(
            path,
            self.log,
            self.world.surface,
            self.dt_s,
            recording_id=recording_id,
            convoy_order=convoy_order(self.scenario),
            name=self.scenario.name,
            viewer_port=viewer_port,
            tape_motion=self.world.motion,
            tape_until_s=self.scenario.duration_s,
        )
        self.bus.subscribe(
            keys.camera_frame(self.fleet), "camera", CameraFrame
        )  # for the recording only
        url = self.recording.recorder.viewer_url
        if url is not None:
            print(f"tidemark sim: the recording is live at {url}", flush=True)

    def _record_ready(self) -> None:
        if self.recording is not None:
            self.recording.hand_over()

    # ---------------------------------------------------------------------- steps

    def publish_step(self, k: int, t_s: float, z_raw: np.ndarray) -> None:
        """Step k's samples, then (off the agents' critical path) the truth and the clock."""
        self.tick = k
        self.sent_t_s = float(t_s)
        self.answered.clear()
        if self.lockstep:
            self.presence.admit(k, float(t_s))
        self.camera_schedule.deliver_until(t_s)
        captured = self.camera_schedule.capture_at(t_s) is not None
        due = self.camera_schedule.delivered_through + 1
        frames = due if self.lockstep and self.presence.tokens.station else None
        tick = k if self.lockstep else None
        for i, c in enumerate(self.car_ids):
            sender = self.sensor_out[c]
            sender.put_fields(
                SensorSamples,
                {
                    "sim_time_s": float(t_s),
                    "seq": sender.next_seq(),
                    "car_id": c,
                    "sample_period_s": self.dt_s,
                    "samples": [int(z_raw[i])],
                    "tick": tick,
                    "camera_frames": frames,
                },
            )
        self.samples_sent_at = time.monotonic()
        if captured:
            self._publish_truth(t_s)
        if self.lockstep and self.clock_out.matched():
            clock = ClockTick(sim_time_s=t_s, seq=self.clock_out.next_seq(), tick=k, dt_s=self.dt_s)
            self.clock_out.put(clock)
        self.run_log.add_step(t_s, self.world.state, z_raw)

    def _publish_truth(self, t_s: float) -> None:
        s = self.world.state
        self.truth_out.put_fields(
            TruthPoses, truth_poses(t_s, self.truth_out.next_seq(), self.car_ids, s)
        )

    def advance(self) -> np.ndarray:
        """Step the world with the commands held; returns the next samples."""
        speed = np.zeros_like(self.speed_cmd) if self.estop else self.speed_cmd
        obs = self.world.step(self.turn_cmd, speed, self.fresh.copy())
        self.fresh[:] = False
        return obs

    def _live_cars(self) -> list[int]:
        members = self.presence.members()
        return [c for c in self.car_ids if c in members]

    def wait_for_parts(self, timeout_s: float) -> None:
        """Before the first tick: every scenario car's agent and the station, alive and
        subscribed, or `timeout_s` wall seconds (the run starts with whoever is there)."""
        deadline = time.monotonic() + timeout_s

        def ready() -> bool:
            with self.bus.lock:
                cars = all(c in self.presence.tokens.cars for c in self.car_ids)
                station = self.presence.tokens.station
            subscribed = all(sender.matched() for sender in self.sensor_out.values())
            return cars and station and subscribed and self.truth_out.matched()

        while not ready() and time.monotonic() < deadline:
            if stop_requested():
                raise KeyboardInterrupt
            time.sleep(0.02)
        with self.bus.lock:
            missing = [f"car {c}" for c in self.car_ids if c not in self.presence.tokens.cars]
            if not self.presence.tokens.station:
                missing.append("the station")
            if missing:
                log.warning("starting without %s", ", ".join(missing))

    # ------------------------------------------------------------------ lockstep

    def _tick_answered(self) -> bool:
        return self.answered.issuperset(self.presence.members().intersection(self.index_of))

    def _next_tick(self) -> None:
        """Close the current tick (answered or timed out) and publish the next one."""
        for c in self._live_cars():
            self.ticks_by_car[self.index_of[c]] += 1
        obs = self.advance()
        if self.tick + 1 >= self.n_steps:
            self.ticking = False
            self.finished.set()
            return
        self.publish_step(self.tick + 1, obs.t_s, obs.z_raw)
        self.tick_started = time.monotonic()

    def run_lockstep(self) -> bool:
        """Ticks advance in the bus's worker as answers complete them; this thread ends a tick
        whose answers are late (deadline misses) and watches for a stop request."""
        with self.bus.lock:
            obs = self.world.reset()
            self.ticking = True
            self.publish_step(0, obs.t_s, obs.z_raw)
            self.tick_started = time.monotonic()
        while not self.finished.wait(POLL_S):
            with self.bus.lock:
                self.presence.settle_cut_off(self.tick)
                self._record_ready()
            if stop_requested():
                with self.bus.lock:
                    self.ticking = False
                return False
            with self.bus.lock:
                if self.ticking and time.monotonic() - self.tick_started > self.tick_timeout_s:
                    for c in self._live_cars():
                        if c not in self.answered:
                            self._miss(c)
                    self._next_tick()
        return True

    # ------------------------------------------------------------------ realtime

    def run_realtime(self) -> bool:
        """The world steps on the wall clock with the commands that have arrived."""
        with self.bus.lock:
            obs = self.world.reset()
            self.publish_step(0, obs.t_s, obs.z_raw)
        start = time.monotonic()
        for k in range(1, self.n_steps + 1):
            due = start + k * self.dt_s
            while (left := due - time.monotonic()) > 0:
                if stop_requested():
                    return False
                time.sleep(min(left, POLL_S))
            behind_s = time.monotonic() - due
            if behind_s > SLIP_AFTER_S:
                # Slip: steps the world could not take on time are not driven blind now, and
                # the cars get their whole period from now to answer the samples sent before.
                start += behind_s
                self.slipped_s += behind_s
                self.samples_sent_at = time.monotonic()
            self.wait_for_answers(obs.t_s)
            with self.bus.lock:
                if time.monotonic() - due > self.dt_s:
                    self.overruns += 1
                for c in self._live_cars():
                    i = self.index_of[c]
                    self.ticks_by_car[i] += 1
                    if self.cmd_t_s[i] < obs.t_s:
                        self.silent_steps[i] += 1
                        self._miss(c)
                    else:
                        self.silent_steps[i] = 0
                if k == self.n_steps:
                    break
                obs = self.advance()
                self.publish_step(k, obs.t_s, obs.z_raw)
            with self.bus.lock:  # the samples went out on leaving the lock, before this
                self.presence.settle_cut_off(self.tick)
                self._record_ready()
        return True

    def wait_for_answers(self, t_s: float) -> None:
        """A late world (its step published late, or catching up) gives each car its whole
        sample period after the sample went out before it counts the car's command missing.
        A car silent for `SILENT_STEPS` deadlines in a row is not waited for: one that has
        stopped answering must not hold the world back a little more at every step."""
        answer_by = self.samples_sent_at + self.dt_s
        while time.monotonic() < answer_by:
            with self.bus.lock:
                live = [self.index_of[c] for c in self._live_cars()]
                silent = self.silent_steps >= SILENT_STEPS
                if all(self.cmd_t_s[i] >= t_s or silent[i] for i in live):
                    return
            time.sleep(ANSWER_POLL_S)

    def _miss(self, car_id: int) -> None:
        self.misses_by_car[self.index_of[car_id]] += 1
        self.bus.health.deadline_misses += 1

    def wait_for_telemetry(self, grace_s: float) -> None:
        deadline = time.monotonic() + grace_s
        while time.monotonic() < deadline:
            with self.bus.lock:
                if np.all(self.run_log.telemetry_rows >= self.ticks_by_car):
                    return
            time.sleep(0.01)

    # -------------------------------------------------------------------- outputs

    def metrics(self) -> dict:
        counts = {
            c: {
                "deadline_misses": int(self.misses_by_car[i]),
                "ticks_answered_due": int(self.ticks_by_car[i]),
            }
            for c, i in self.index_of.items()
        }
        ticks = int(self.ticks_by_car.sum())
        health = {
            "deadline_misses": int(self.misses_by_car.sum()),
            "deadline_miss_rate": float(self.misses_by_car.sum() / ticks) if ticks else 0.0,
            "world_overruns": self.overruns,
            "world_stalls": self.stall_watch.stalls,
            "world_clock_slipped_s": round(self.slipped_s, 3),
            "messages_invalid": self.bus.health.invalid,
            "messages_dropped": self.bus.health.dropped,
        }
        steps = self.log.t[: self.log.n_steps]
        absent = without_agent(steps, self.car_ids, self.presence.events)
        metrics = self.run_log.metrics(counts, health, absent)
        if self.scenario.estimate.enabled:
            metrics["boundary_estimate"] = estimate_error(
                self.final_estimate(), self.world.surface, self.world.motion
            )
        return metrics


def run(args: argparse.Namespace) -> int:
    return run_part(args, "world", _serve, config_from_args)


def _serve(args: argparse.Namespace, bus: FleetBus, report: PartReport) -> int:
    scenario = scenario_from_args(args)
    fleet = fleet_name(args, scenario)
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    sim = SimProcess(scenario, bus, fleet, args.tick_timeout, out_dir)
    report.extra = lambda: {"cars": sim.car_ids, "ticks": sim.tick + 1}
    if not args.no_record:
        sim.record(out_dir / "run.rrd", args.recording_id or str(uuid.uuid4()), args.viewer_port)
    sim.wait_for_parts(args.startup_timeout)
    print(
        f"tidemark sim: {len(sim.car_ids)} cars, {scenario.clock}, {sim.n_steps} steps "
        f"(pid {os.getpid()})",
        flush=True,
    )
    started = time.monotonic()
    sim.stall_watch.start()
    try:
        finished = sim.run_lockstep() if sim.lockstep else sim.run_realtime()
    finally:
        sim.stall_watch.stop()
    wall_s = time.monotonic() - started
    sim.wait_for_telemetry(TELEMETRY_GRACE_S if finished else 0.2)
    with bus.lock:
        if sim.recording is not None:
            sim.recording.close()
        metrics = sim.metrics()
    metrics["fleet"]["presence_events"] = sim.presence.events
    metrics["fleet"]["wall_time_s"] = wall_s
    metrics["fleet"]["real_time_factor"] = (sim.log.n_steps * sim.dt_s) / wall_s if wall_s else 0
    sim.run_log.write(out_dir, metrics)
    estimate = sim.final_estimate()
    if estimate is not None:
        write_estimate_csv(out_dir / ESTIMATE_NAME, estimate)
    print(f"tidemark sim: {'finished' if finished else 'stopped'} after {wall_s:.2f} s", flush=True)
    return EXIT_OK if finished else EXIT_FAILED
