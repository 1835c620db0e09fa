"""``tidemark emulate-cars SCENARIO.toml --port DEV --out DIR``: the cars at the far end of
the radio, emulated (docs/radio.md, "The car emulator").

A thin shell over `radio_bridge.emulator.CarEmulator`: the scenario's world (physics and IR
sensors, `sim_world`, unchanged) behind each car's firmware model, speaking the radio protocol
on a serial port, on the wall clock. A whole run then goes agents ↔ Zenoh ↔ ``tidemark bridge``
↔ serial ↔ this process, with no ``tidemark sim``.

On Zenoh the emulator is the overhead tracker: it publishes the cars' true poses on
``truth/poses`` at every world step, stamped on the cars' sample clock, and the base station
turns them into camera frames. It also collects the agents' telemetry, as the world does, and at
the end writes ``trajectory.csv`` and ``metrics.json`` into ``--out`` (ground truth is known
here), so a run over the radio compares with a simulated one. ``metrics.json["emulator"]`` adds
the wall-clock start (``wall_start_unix_s``: sample time 0), every firmware state change
(running → watchdog, ...: the step's time ``t_s``, the wall clock when it was seen, the age of
the last command then) and the firmware's counters.

It waits for the bridge, the station and every car's agent to be alive (``--startup-timeout``)
and for the port to open, sends every car's first sample, starts the clock once every car is
commanded (the start line, `CarEmulator`), and runs the scenario's duration. A port that goes
away is reopened with backoff; the cars meanwhile hear nothing and their watchdogs stop them.
"""

from __future__ import annotations

import argparse
import logging
import select
import sys
import time
from pathlib import Path

import numpy as np

from radio_bridge.emulator import CarEmulator, EmulatedStep
from radio_bridge.serial_link import SerialLink
from scenario.part_args import fleet_name, scenario_from_args
from schemas import Telemetry, TruthPoses, keys
from sim_world.build import build_world
from sim_world.run_log import Presence, RunLog
from sim_world.truth import truth_poses
from tidemark.arrival import Arrival
from tidemark.bus import FleetBus
from tidemark.parts import EXIT_FAILED, EXIT_OK, EXIT_USAGE, PartReport, run_part
from tidemark.stop_signals import stop_requested
from tidemark.zenoh_config import config_from_args

log = logging.getLogger(__name__)

POLL_S = 0.05
MAX_BEHIND_S = 1.0 / 30.0
"""The emulated cars run at most one radio slot late; beyond that their clock waits for this
process (a busy machine), rather than run a burst of steps on a stale command [s]."""
TELEMETRY_GRACE_S = 2.0
"""Longest wait at the end for the agents' last telemetry [s wall]."""


class EmulatorProcess:
    """The emulated cars, their port, the tracker's publisher and the run's record."""

    def __init__(self, scenario, bus: FleetBus, fleet: str, link: SerialLink):
        self.bus = bus
        self.fleet = fleet
        self.link = link
        self.world = build_world(scenario)
        warm_up(self.world)
        self.cars = CarEmulator(self.world, max_behind_s=MAX_BEHIND_S)
        self.record = RunLog(scenario, self.world)
        self.presence = Presence()
        self.changes: list[dict] = []
        self.overruns = 0
        self.max_late_s = 0.0
        self.wall_start_unix_s: float | None = None
        self.started_unix_s = 0.0  # the wall clock when the loop's clock was 0
        self.truth_out = bus.sender(keys.truth_poses(fleet))
        bus.subscribe(keys.all_cars(fleet, keys.TELEMETRY), "telemetry", Telemetry)
        bus.watch_alive(keys.all_alive(fleet), "alive")
        # Behind the radio the emulator is the (emulated) world.
        bus.declare_alive(keys.alive(fleet, "world"))
        bus.dispatch_to(self.handle)

    def handle(self, arrival: Arrival) -> None:
        """One arrival (the bus's worker thread, under the bus lock)."""
        if arrival.kind == "alive":
            self.presence.update(arrival, self.fleet)
        elif arrival.kind == "telemetry":
            tm = self.bus.decode(arrival, Telemetry)
            if tm is None:
                return
            i = self.record.car_index(arrival, tm.car_id, self.bus.health)
            if i is not None:
                self.record.on_telemetry(tm, i, self.bus.health)

    def wait_for_fleet(self, timeout_s: float) -> None:
        """Until the bridge, the station and every car's agent are alive and the port is open,
        or ``timeout_s`` wall seconds (then the run starts with whoever is there)."""
        deadline = time.monotonic() + timeout_s

        def ready() -> bool:
            with self.bus.lock:
                p = self.presence
                parts = p.bridge and p.station and all(c in p.cars for c in self.record.car_ids)
            return parts and self.link.ensure_open(time.monotonic())

        while not ready() and time.monotonic() < deadline:
            if stop_requested():
                raise KeyboardInterrupt
            time.sleep(0.02)
        with self.bus.lock:
            p = self.presence
            missing = [f"car {c}'s agent" for c in self.record.car_ids if c not in p.cars]
            missing += [
                name
                for name, up in (("the bridge", p.bridge), ("the station", p.station))
                if not up
            ]
        if not self.link.is_open:
            missing.append(f"the port {self.link.port}")
        if missing:
            log.warning("starting without %s", ", ".join(missing))

    def run(self) -> bool:
        """The scenario's duration on the wall clock; False if stopped before the end."""
        started = time.monotonic()
        started_unix_s = self.started_unix_s = time.time()
        with self.bus.lock:
            self._record(self.cars.reset())
        while not self.record.full:
            if stop_requested():
                return False
            # The port keeps time on the monotonic clock itself (its backoff spans the wait
            # for the fleet); the cars on the run's, from `started`.
            now_s = time.monotonic() - started
            self.link.ensure_open(time.monotonic())
            wait_s = min(POLL_S, max(0.0, self.cars.next_event_s() - now_s))
            port = self.link.fileno()
            if port is None:
                time.sleep(wait_s)
            else:
                select.select([port], [], [], wait_s)
            data = self.link.read(time.monotonic())
            now_s = time.monotonic() - started
            if data:
                self.cars.receive(data, now_s)
            uplink, steps = self.cars.advance(now_s)
            self.link.write(uplink, time.monotonic())
            if self.wall_start_unix_s is None and self.cars.origin_s is not None:
                self.wall_start_unix_s = started_unix_s + self.cars.origin_s
                how = "after the start timeout" if self.cars.started_by_timeout else "commanded"
                print(f"tidemark emulate-cars: the cars are {how}: the clock starts", flush=True)
            with self.bus.lock:
                for step in steps:
                    if self.record.full:
                        break
                    late_s = now_s - self.cars.origin_s - step.observation.t_s
                    self.max_late_s = max(self.max_late_s, late_s)
                    if late_s > self.world.dt_s:
                        self.overruns += 1
                    self._record(step)
            self._log_changes()
        return True

    def _record(self, step: EmulatedStep) -> None:
        s, t_s = step.state, step.observation.t_s
        self.record.add_step(t_s, s, step.observation.z_raw)
        self.truth_out.put_fields(
            TruthPoses, truth_poses(t_s, self.truth_out.next_seq(), self.cars.car_ids, s)
        )

    def _log_changes(self) -> None:
        for change in self.cars.take_changes():
            age = change.command_age_s
            since = "" if age is None else f", last command {age:.3f} s before"
            print(
                f"tidemark emulate-cars: car {change.car_id} at {change.t_s:.3f} s: "
                f"{change.before.name.lower()} -> {change.after.name.lower()}{since}",
                flush=True,
            )
            self.changes.append(
                {
                    "car_id": change.car_id,
                    "t_s": change.t_s,
                    "before": change.before.name.lower(),
                    "after": change.after.name.lower(),
                    "command_age_s": change.command_age_s,
                    "seen_unix_s": self.started_unix_s + change.seen_s,
                }
            )

    def wait_for_telemetry(self, grace_s: float) -> None:
        """Until the agents' telemetry covers every sample sent, or ``grace_s`` (samples lost
        on the way never get theirs)."""
        deadline = time.monotonic() + grace_s
        sent = np.minimum(self.cars.samples_sent, self.record.log.n_steps)
        while time.monotonic() < deadline:
            with self.bus.lock:
                if np.all(self.record.telemetry_rows >= sent):
                    return
            time.sleep(0.02)

    def metrics(self) -> dict:
        stops = {c: 0 for c in self.cars.car_ids}
        for change in self.changes:
            if change["after"] == "watchdog":
                stops[change["car_id"]] += 1
        counts = {c: {"watchdog_stops": n} for c, n in stops.items()}
        health = {
            "world_overruns": self.overruns,
            "world_max_late_s": self.max_late_s,
            "messages_invalid": self.bus.health.invalid,
            "messages_dropped": self.bus.health.dropped,
        }
        metrics = self.record.metrics(counts, health)
        metrics["emulator"] = {
            "wall_start_unix_s": self.wall_start_unix_s,
            "port": {"device": self.link.port, "baud": self.link.baud, **self.link.counts()},
            "firmware_changes": self.changes,
            **self.cars.figures(),
        }
        return metrics


def warm_up(world) -> None:
    """Load the world's compiled kernels now (numba loads cached code at a function's first
    call, tens of milliseconds), not at the run's first steps. `reset` starts afresh."""
    world.reset()
    zeros = np.zeros(world.n_cars)
    world.step(zeros, zeros)


def run(args: argparse.Namespace) -> int:
    return run_part(args, "emulator", _serve, config_from_args)


def _serve(args: argparse.Namespace, bus: FleetBus, report: PartReport) -> int:
    scenario = scenario_from_args(args)
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    link = SerialLink(args.port, args.baud, name="cars' radio")
    try:
        emulator = EmulatorProcess(scenario, bus, fleet_name(args, scenario), link)
    except ValueError as exc:
        print(f"tidemark: {args.scenario}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    report.extra = lambda: {"cars": emulator.cars.car_ids, "steps": emulator.record.log.n_steps}
    try:
        emulator.wait_for_fleet(args.startup_timeout)
        print(
            f"tidemark emulate-cars: {len(emulator.cars.car_ids)} cars on {args.port}, "
            f"{emulator.record.log.t.size} steps",
            flush=True,
        )
        finished = emulator.run()
    finally:
        link.close()
    emulator.wait_for_telemetry(TELEMETRY_GRACE_S if finished else 0.2)
    with bus.lock:
        metrics = emulator.metrics()
    emulator.record.write(out_dir, metrics)
    print(f"tidemark emulate-cars: {'finished' if finished else 'stopped'}", flush=True)
    return EXIT_OK if finished else EXIT_FAILED
