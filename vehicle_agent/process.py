"""``tidemark agent --car ID``: one car's brain as its own OS process (DESIGN §1).

A thin shell over `vehicle_agent.agent.AgentCore` for one car. It reads only what the car would
have: its own sensor samples (``car/<id>/sensor``) and the overhead camera's frames
(``camera/frame``); it never sees ground truth. For every sensor message it publishes its
command (``car/<id>/cmd``) and, when the declared side flips, a crossing event
(``car/<id>/crossing``); its telemetry (``car/<id>/telemetry``) goes out every few samples as
one batch, and whenever it has been idle for a moment.

It obeys the fleet's e-stop (``estop``, held per source: `tidemark.estop_latch`): while engaged
it answers every sample with a stop and does not run its core, whose state holds as the car
stands; released, it goes on from where it stood, the lost check's clock paused for the time.

With the convoy law on (eq. 7, vehicle_agent/convoy.py) it also publishes its PeerState
(``car/<id>/peer``) whenever it has applied camera frames, and hears the other cars' and their
liveliness tokens.

Under the lockstep clock each sensor message names its tick and how many camera frames are due
by then; the agent acts once it holds those frames (or after a bounded wait, a deadline miss) —
and, with the convoy on, the PeerStates of that tick from every other live car of the convoy,
as the in-process loop hands every car's report to every car — and its command answers the
tick. Under the realtime clock it acts on each sample as it
arrives, after applying the frames whose delivery time (their ``sim_time_s``) has come.

Samples are taken in order of their ``seq``, a sender that restarted its numbering allowed
(`vehicle_agent.sample_order`). Samples that never came (a gap in the times: frames lost on the
radio) are driven through on dead reckoning with the last command, for at most the car's
command timeout (``car.cmd_timeout_s``); after that the car stood still, and the lost check's
clock pauses for that time (`vehicle_agent.sample_gap`: a bridge restarted after seconds finds
its cars where they stopped, not lost).

``--join-at-s S`` starts the agent standing aside, silent, until S of simulated time (its token
half a second before); ``--exit-at-s S`` ends its process at S without a word, as a crash would
(`tidemark.membership`: under lockstep both happen at the same tick every run).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
import time

from scenario.agent_build import build_agent, build_estimate_schedule
from scenario.model import convoy_order
from scenario.part_args import fleet_name, scenario_from_args
from schemas import (
    BoundaryEstimate,
    CameraFrame,
    EStop,
    PeerState,
    SensorSamples,
    keys,
)
from tidemark.arrival import Arrival
from tidemark.bus import FleetBus
from tidemark.estimate_schedule import EstimateSchedule
from tidemark.estop_latch import EStopLatch
from tidemark.latency import LatencyLog
from tidemark.membership import EXIT_INJECTED, Admission, Appearance
from tidemark.parts import EXIT_OK, EXIT_USAGE, PartReport, run_part
from tidemark.stall_watch import StallWatch
from tidemark.stop_signals import stop_requested
from tidemark.trust import AHEAD_S, report_refusal
from tidemark.zenoh_config import config_from_args
from vehicle_agent import estimate_kernels
from vehicle_agent.agent import AgentCore, OneCarOutput
from vehicle_agent.build import build_convoy, use_estimate
from vehicle_agent.car_reports import CarReports
from vehicle_agent.convoy import PeerReport
from vehicle_agent.recovery import RECOVERING
from vehicle_agent.sample_gap import gap_before
from vehicle_agent.sample_order import SampleOrder
from vehicle_agent.tick_inbox import TickInbox

log = logging.getLogger(__name__)

IDLE_POLL_S = 0.01
FRAME_WAIT_S = 0.5
"""Lockstep: longest wait for a tick's camera frames before acting without them [s wall]."""
PEER_WAIT_S = 0.5
"""Lockstep: longest wait for the other cars' PeerStates of a tick [s wall]."""
IDLE_FLUSH_S = 0.05
"""Telemetry still held after this long without a sample goes out [s wall]."""


def warm_up(params) -> None:
    """Call every compiled function of the core once, on a throwaway core: numba loads cached
    code at a function's first call (tens of milliseconds), which must not delay the first
    command of a realtime run."""
    core = AgentCore(params, 1)
    core.on_one_sample(0.0, 500.0)
    core.on_camera(0.0, [0.0], [0.0], [0.0])
    core.on_missed(params.sample_period_s, [2], 0.0, [1])
    core.on_one_sample(2 * params.sample_period_s, 500.0)
    estimate_kernels.warm_up()


class BoundedWait:
    """A wait that ends `limit_s` of wall time after its first look at the latest."""

    def __init__(self, limit_s: float):
        self.limit_s = limit_s
        self.since: float | None = None

    def over(self) -> bool:
        """Whether the wait has run out (the first call starts it)."""
        now = time.monotonic()
        if self.since is None:
            self.since = now
        return now - self.since >= self.limit_s

    def reset(self) -> None:
        self.since = None


class AgentProcess:
    """One car's agent and its traffic."""

    def __init__(
        self,
        scenario,
        bus: FleetBus,
        fleet: str,
        car_id: int,
        appearance: Appearance | None = None,
    ):
        self.bus = bus
        self.fleet = fleet
        self.car_id = car_id
        self.lockstep = scenario.clock == "lockstep"
        self.params = build_agent(scenario)
        self.convoy = build_convoy(scenario)
        self.core = AgentCore(self.params, 1, self.convoy, [car_id])
        warm_up(self.params)
        self.reports = CarReports(bus, fleet, car_id, scenario.clock, self.convoy is not None)
        self.latency = LatencyLog()
        self.deadline_misses = 0
        self.pending: tuple[SensorSamples, int] | None = None  # lockstep: waiting for frames
        self.frame_wait = BoundedWait(FRAME_WAIT_S)
        self.ticks_seen = 0
        self.inbox = TickInbox()
        self.samples = SampleOrder(wall_paced=not self.lockstep)
        self.last_acted_t_s = -math.inf
        self.samples_missed = 0
        self.max_coast_samples = round(scenario.car.cmd_timeout_s * scenario.sensor.rate_hz)
        self.max_turn_samples = round(scenario.car.turn_timeout_s * scenario.sensor.rate_hz)
        self.stall_watch = StallWatch(
            self._acting_since_t_s,
            stall_s=scenario.car.turn_timeout_s,
            period_s=1.0 / scenario.sensor.rate_hz,
            warning=f"car {car_id}: its agent stood %.2f s at t = %.2f s (its process stopped, "
            "or the machine): its car drove on its firmware's rules meanwhile",
        )
        self.last_act = time.monotonic()
        self.frames_done = False  # lockstep: the pending sample's frames are applied
        self.applied_now = False  # ... and there were some (a convoy tick)
        self.role = "follower"
        self.car_order = [c.id for c in scenario.cars]
        self.convoy_cars = [c for c in convoy_order(scenario) if c != car_id]
        dt_s = 1.0 / scenario.sensor.rate_hz
        self.appearance = appearance or Appearance(dt_s)
        self.members = Admission(dt_s)
        """The other cars whose PeerStates a lockstep tick waits for (tidemark/membership.py)."""
        self.announced = False
        self.due_aside: int | None = None
        """Lockstep, joining at a set second: the frames due at the last tick it stood aside."""
        self.peer_news: dict[int, PeerState] = {}  # realtime: the latest of each car
        self.exchange_t_s: float | None = None
        self.exchange_since = 0.0
        self.estop_latch = EStopLatch()
        self.held_through_t_s: float | None = None  # e-stop: the last sample held
        self.last_out: OneCarOutput | None = None
        bus.subscribe(keys.car_sensor(fleet, car_id), "sensor", SensorSamples, essential=True)
        bus.subscribe(keys.estop(fleet), "estop", EStop, essential=True)
        bus.subscribe(keys.camera_frame(fleet), "camera", CameraFrame, essential=True)
        if self.convoy is not None:
            bus.subscribe_each(
                [keys.car_peer(fleet, c) for c in self.convoy_cars],
                keys.all_cars(fleet, keys.PEER),
                "peer",
                PeerState,
            )
            bus.watch_alive(keys.all_alive_cars(fleet), "alive")
        use_estimate(self.core, scenario)
        self.estimate_schedule: EstimateSchedule | None = None
        """Lockstep, with the cars using the fleet's estimate: which one each tick takes."""
        self.estimate_wait = BoundedWait(FRAME_WAIT_S)
        if scenario.estimate.agents_use:
            bus.subscribe(keys.boundary_estimate(fleet), "estimate", BoundaryEstimate)
            if self.lockstep:
                self.estimate_schedule = build_estimate_schedule(scenario)
        if self.appearance.join_at_s is None:
            self._announce()

    def _announce(self) -> None:
        self.bus.declare_alive(keys.alive(self.fleet, "car", self.car_id))
        self.announced = True

    # ------------------------------------------------------------------- messages

    def handle(self, arrival: Arrival) -> None:
        """One arrival (the bus's worker thread, under the bus lock)."""
        if arrival.kind == "sensor":
            msg = self.bus.decode(arrival, SensorSamples)
            if msg is not None:
                self._on_samples(msg, arrival.arrived_ns)
        elif arrival.kind == "camera":
            frame = self.bus.decode(arrival, CameraFrame)
            if frame is not None:
                self._on_frame(frame)
        elif arrival.kind == "estimate":
            estimate = self.bus.decode(arrival, BoundaryEstimate)
            if estimate is not None:
                self._on_estimate(estimate)
        elif arrival.kind == "peer":
            peer = self.bus.decode(arrival, PeerState)
            if peer is not None:
                self._on_peer(arrival.key, peer)
        elif arrival.kind == "estop":
            stop = self.bus.decode(arrival, EStop)
            if stop is not None:
                self._on_estop(stop)
        elif arrival.kind == "alive":
            tail = arrival.key.rsplit("/", 1)[-1]
            if tail.isdigit():
                if arrival.deleted:
                    self.members.left(int(tail))
                else:
                    self.members.arrived(int(tail), self.lockstep and self.ticks_seen > 0)
        if self.pending is not None:
            self._try_pending()

    def _on_samples(self, msg: SensorSamples, arrived_ns: int) -> None:
        if msg.car_id != self.car_id:
            self.bus.health.drop("samples of another car")
            return
        if self.appearance.exits(msg.sim_time_s):
            log.warning("car %d: ending at t = %.2f s (--exit-at-s)", self.car_id, msg.sim_time_s)
            logging.shutdown()
            os._exit(EXIT_INJECTED)
        restarts = self.samples.sender_restarts
        refused = self.samples.refusal(
            msg.sim_time_s, msg.seq, msg.sample_period_s, arrived_ns * 1e-9
        )
        if refused is not None:
            self.bus.health.drop(refused)
            return
        if self.samples.sender_restarts > restarts:
            log.warning("car %d: the sensor samples' sender restarted", self.car_id)
        if not self.appearance.acts(msg.sim_time_s):
            self._stand_aside(msg)
            return
        if not self.lockstep or msg.tick is None:
            if self._apply_frames_due(msg.sim_time_s) and self.convoy is not None:
                self.reports.peer_state(msg.sim_time_s, self.core, self.role)
                heard, self.peer_news = self.peer_news, {}
                self._update_convoy(msg.sim_time_s, heard)
            self._act(msg, arrived_ns)
            return
        if self.pending is not None:
            # The world gave up waiting for this agent and moved on to the next tick.
            self.bus.health.drop("tick superseded while waiting for camera frames")
        self.members.admit(msg.tick)
        self.pending = (msg, arrived_ns)
        self.frame_wait.reset()
        self.frames_done = self.applied_now = False

    def _stand_aside(self, msg: SensorSamples) -> None:
        """Before its join time: declare the token when due, keep only the camera frames
        it may still apply, answer nothing."""
        if not self.announced and self.appearance.announces(msg.sim_time_s):
            self._announce()
            log.info("car %d: joining at t = %.1f s", self.car_id, self.appearance.join_at_s)
        self.due_aside = msg.camera_frames
        self.inbox.stand_aside(msg.sim_time_s, msg.camera_frames)

    def _on_estop(self, stop: EStop) -> None:
        if not self.estop_latch.take(stop, self.bus.health):
            return
        log.warning(
            "car %d: e-stop %s by %s (%s)",
            self.car_id,
            "engaged" if stop.engaged else "released",
            stop.source,
            "holding" if self.estop_latch.engaged else "going on",
        )

    def _on_frame(self, frame: CameraFrame) -> None:
        self._drop_if(self.inbox.hold_frame(frame))

    def _on_estimate(self, estimate: BoundaryEstimate) -> None:
        """Realtime: taken now. Lockstep: held for the tick it is due at."""
        if self.estimate_schedule is None:
            if estimate.has_curve:
                self.core.on_estimate(estimate.x_m, estimate.y_m, estimate.closed)
            return
        self._drop_if(self.inbox.hold_estimate(estimate))

    def _drop_if(self, reason: str | None) -> None:
        if reason is not None:
            self.bus.health.drop(reason)

    def _take_tick_estimate(self, t_s: float) -> bool:
        """Lockstep: take the newest estimate due at the tick at t_s, as the in-process loop
        does (`tidemark.estimate_schedule`); False while still waiting for it."""
        if self.estimate_schedule is None:
            return True
        due = self.estimate_schedule.due_by(t_s)
        inbox = self.inbox
        if due <= inbox.estimate_taken:
            return True
        joined_by_hand = self.ticks_seen == 0 and self.appearance.join_at_s is None
        if joined_by_hand and not inbox.has_estimate(due):
            inbox.skip_estimates_to(due)
            return True
        if not inbox.has_estimate(due) and not self.estimate_wait.over():
            return False
        estimate = inbox.take_estimate(due)
        if estimate is None:
            self._miss()
        elif estimate.has_curve:
            self.core.on_estimate(estimate.x_m, estimate.y_m, estimate.closed)
        self.estimate_wait.reset()
        return True

    def _try_pending(self) -> None:
        """Act on the pending lockstep sample once its camera frames (and, on a convoy tick,
        the other cars' PeerStates) are in or waited for."""
        assert self.pending is not None
        msg, arrived_ns = self.pending
        if not self.frames_done and not self._apply_tick_frames(msg.camera_frames):
            return
        if not self._take_tick_estimate(msg.sim_time_s):
            return
        if self.convoy is not None and self.applied_now:
            t_s = msg.sim_time_s
            if self.exchange_t_s != t_s:
                self.exchange_t_s, self.exchange_since = t_s, time.monotonic()
                self.reports.peer_state(t_s, self.core, self.role)
            heard = self.inbox.peers_heard(t_s)
            members = self.members.members
            missing = [c for c in self.convoy_cars if c in members and c not in heard]
            if missing:
                if time.monotonic() - self.exchange_since < PEER_WAIT_S:
                    return
                self._miss()
            heard, stale = self.inbox.take_peers(t_s)
            self._update_convoy(
                t_s, {c: p for c, p in heard.items() if c not in self.members.joining}
            )
            for _ in range(stale):
                self.bus.health.drop("peer state of a tick gone by")
        self.pending = None
        self.frame_wait.reset()
        self.ticks_seen += 1
        self._act(msg, arrived_ns)

    def _apply_tick_frames(self, wanted: int | None) -> bool:
        """Apply the frames below index `wanted`; False while still waiting for them."""
        if wanted is not None:
            if self.ticks_seen == 0:
                self.inbox.start_at(wanted, scheduled=self.appearance.join_at_s is not None)
            if self.inbox.frames_missing(wanted):
                if not self.frame_wait.over():
                    return False
                self._miss()
            # A convoy tick when a frame fell due now: for a car joining at a set second, as
            # for the others, whose reports it then waits for.
            before = self.inbox.frames_applied if self.due_aside is None else self.due_aside
            for frame in self.inbox.take_frames(wanted):
                self._apply_frame(frame)
            self.applied_now = wanted > before
            self.due_aside = None
        self.frames_done = True
        return True

    def _miss(self) -> None:
        self.deadline_misses += 1
        self.bus.health.deadline_misses += 1

    # ---------------------------------------------------------------------- convoy

    def _on_peer(self, key: str, peer: PeerState) -> None:
        if peer.car_id == self.car_id:
            # Not its own (its subscriptions hear other sessions only): someone in its name.
            self.bus.health.drop("peer state in this car's name")
            return
        if keys.car_id_from_key(key) != peer.car_id or peer.car_id not in self.convoy_cars:
            self.bus.health.drop("peer state of a car not in the convoy")
            return
        last_t_s = self.samples.last_t_s
        clock_s = last_t_s if math.isfinite(last_t_s) else None
        refused = report_refusal("peer state", peer.sim_time_s, clock_s, AHEAD_S, AHEAD_S)
        if refused is not None:
            self.bus.health.drop(refused)
            return
        if self.lockstep:
            self._drop_if(self.inbox.hold_peer(peer))
        else:
            self.peer_news[peer.car_id] = peer

    def _update_convoy(self, t_s: float, heard: dict[int, PeerState]) -> None:
        reports = [
            PeerReport(
                car_id=p.car_id,
                t_s=p.measured_at_s,
                x_m=p.x_m,
                y_m=p.y_m,
                progress_m=p.progress_m,
                speed_mps=p.speed_mps,
                alive=p.mode == "tracking",
            )
            for p in sorted(heard.values(), key=lambda p: self.car_order.index(p.car_id))
            if p.measured_at_s is not None
        ]
        [out] = self.core.update_convoy(t_s, reports)
        self.role = out.role if out.role in ("lead", "follower") else "follower"

    def on_idle(self) -> None:
        """The main thread's periodic look (under the bus lock): a frame wait that has run out,
        telemetry held too long."""
        if self.pending is not None:
            self._try_pending()
        if self.reports.telemetry.rows and time.monotonic() - self.last_act > IDLE_FLUSH_S:
            self.reports.flush(self.core.states[0])

    # -------------------------------------------------------------------- acting

    def _apply_frames_due(self, t_s: float) -> bool:
        """Realtime: apply the held frames delivered by t_s, oldest first; whether any were."""
        due = self.inbox.take_delivered(t_s)
        for frame in due:
            self._apply_frame(frame)
        return bool(due)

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
        last command meanwhile for at most the car's turn timeout, then straight on up to its
        command timeout; then it stood still (the firmware's rules, docs/radio.md)."""
        if not math.isfinite(self.last_acted_t_s):
            return
        period = msg.sample_period_s
        n = len(msg.samples)
        first_t_s = msg.sim_time_s - (n - 1) * period
        gap = gap_before(
            first_t_s, n, period, self.last_acted_t_s, self.max_coast_samples, self.max_turn_samples
        )
        if gap is not None:
            self.samples_missed += gap.missed
            self.core.on_missed(
                first_t_s - period, [gap.driven], gap.stood_s, [gap.turned], gap.standing
            )

    def _hold(self, msg: SensorSamples, arrived_ns: int) -> None:
        """E-stop: the core is not run (its state holds, as the car stands); the answer is a
        stop, the telemetry repeats the held state."""
        self.held_through_t_s = msg.sim_time_s
        self.reports.command(msg, 0.0, 0.0)
        n = len(msg.samples)
        if self.last_out is not None:
            held = self.last_out._replace(turn_rate_cmd=0.0, speed_cmd=0.0, crossed=False)
            for j, z in enumerate(msg.samples):
                self._record_sample(msg.sim_time_s - (n - 1 - j) * msg.sample_period_s, z, held)
        self.latency.add(time.perf_counter_ns() - arrived_ns)
        self.last_act = time.monotonic()
        self.reports.flush_if_due(self.core.states[0])

    def _resume(self) -> None:
        """After an e-stop: the car stood still through the held samples (the lost check's
        clock pauses for that time, as for a command that timed out)."""
        through_s, self.held_through_t_s = self.held_through_t_s, None
        assert through_s is not None
        if math.isfinite(self.last_acted_t_s) and through_s > self.last_acted_t_s:
            self.core.on_missed(through_s, [0], through_s - self.last_acted_t_s, [0])
            self.last_acted_t_s = through_s

    def _act(self, msg: SensorSamples, arrived_ns: int) -> None:
        if self.estop_latch.engaged:
            self._hold(msg, arrived_ns)
            return
        if self.held_through_t_s is not None:
            self._resume()
        n = len(msg.samples)
        out: OneCarOutput | None = None
        self._coast_over_gap(msg)
        self.last_acted_t_s = msg.sim_time_s
        crossings = []
        for j, z in enumerate(msg.samples):
            t_s = msg.sim_time_s - (n - 1 - j) * msg.sample_period_s
            out = self.core.on_one_sample(t_s, z)
            self._record_sample(t_s, z, out)
            if out.crossed:  # where, now: the path's history moves on with the next sample
                crossings.append((t_s, self.core.crossing_point(0, t_s)))
        assert out is not None  # a SensorSamples holds at least one sample
        self.last_out = out
        self.reports.command(msg, out.turn_rate_cmd, out.speed_cmd)
        elapsed_ns = time.perf_counter_ns() - arrived_ns
        self.latency.add(elapsed_ns)
        for t_s, point in crossings:  # after the command: the world waits for that
            self.reports.crossing(t_s, point)
        if not self.lockstep and elapsed_ns > msg.sample_period_s * 1e9:
            self.deadline_misses += 1
            self.bus.health.deadline_misses += 1
        self.last_act = time.monotonic()
        self.reports.flush_if_due(self.core.states[0])

    def _record_sample(self, t_s: float, z_raw: int, out: OneCarOutput) -> None:
        self.reports.record(t_s, z_raw, out, self.core.states[0]["mode"] == RECOVERING)

    # ------------------------------------------------------------------ the process

    def serve(self) -> None:
        self.bus.dispatch_to(self.handle)
        if not self.lockstep:  # under lockstep the world waits for the car's answers
            self.stall_watch.start()
        try:
            while not stop_requested():
                time.sleep(IDLE_POLL_S)
                with self.bus.lock:
                    self.on_idle()
        finally:
            self.stall_watch.stop()
        with self.bus.lock:
            if self.reports.telemetry.rows:
                self.reports.flush(self.core.states[0])

    def _acting_since_t_s(self) -> float | None:
        """The time of the last sample acted on; None before the first (a stall then, while
        the car still stands, is not one of its car's)."""
        return self.last_acted_t_s if math.isfinite(self.last_acted_t_s) else None

    def figures(self) -> dict:
        state = self.core.states[0]
        return {
            **self.latency.summary(),
            "agent_deadline_misses": self.deadline_misses,
            "homed_on_estimate": int(self.core.map_use.homed_on_estimate[0]),
            "set_down_homed": int(self.core.map_use.set_down_homed[0]),
            "estimates_unusable": self.core.map_use.estimates_unusable,
            "turned_back_by_estimate": int(self.core.map_use.turned_back_by_estimate[0]),
            "sample_sender_restarts": self.samples.sender_restarts,
            "samples_missed": self.samples_missed,
            "stalls": self.stall_watch.stalls,
            "stall_count": self.stall_watch.count,
            "samples_rejected": int(state["samples_rejected"]),
            "crossings_detected": int(state["crossings"]),
            "lost_events": int(state["lost_events"]),
            "circling_events": int(state["circling_events"]),
            "off_strip_events": int(state["off_strip_events"]),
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
    appearance = Appearance(
        1.0 / scenario.sensor.rate_hz,
        getattr(args, "join_at_s", None),
        getattr(args, "exit_at_s", None),
    )
    agent = AgentProcess(scenario, bus, fleet_name(args, scenario), args.car, appearance)
    report.extra = agent.figures
    print(f"tidemark agent {args.car}: joined fleet (pid {os.getpid()})", flush=True)
    agent.serve()
    return EXIT_OK
