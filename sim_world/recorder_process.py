"""``tidemark record SCENARIO.toml --out DIR``: the recording of a fleet nobody simulates.

In a run over the radio (``tidemark run --world radio``) no world process knows the run, so this
part writes ``run.rrd``: a thin shell over `sim_world.message_recording.MessageRecording`, fed
from the fleet's keys — ``truth/poses`` (the emulator's truth, or a real tracker's poses),
every car's telemetry, ``camera/frame``, ``boundary/estimate`` and the parts' liveliness. It
subscribes before it opens the file, so once ``run.rrd`` exists nothing published is missed;
the launcher starts the bridge only then. It records until SIGTERM or SIGINT, then writes the
rest and the file's footer and exits 0. With ``--viewer-port`` the recording is also served
live on 127.0.0.1.
"""

from __future__ import annotations

import argparse
import logging
import time
import uuid
from pathlib import Path

from scenario.model import convoy_order
from scenario.part_args import fleet_name, scenario_from_args
from schemas import BoundaryEstimate, CameraFrame, Telemetry, TruthPoses, keys
from sim_world.build import build_motion, build_surface
from sim_world.message_recording import MessageRecording
from sim_world.run_log import Presence
from tidemark.arrival import Arrival, key_names_car
from tidemark.bus import FleetBus
from tidemark.parts import EXIT_OK, PartReport, run_part
from tidemark.stop_signals import stop_requested
from tidemark.zenoh_config import config_from_args

log = logging.getLogger(__name__)

POLL_S = 0.1
RECORDING_NAME = "run.rrd"


class RecorderProcess:
    """The fleet's messages into a `MessageRecording`."""

    def __init__(self, recording: MessageRecording, bus: FleetBus, fleet: str):
        self.recording = recording
        self.bus = bus
        self.fleet = fleet
        self.presence = Presence()
        self.started = False
        """Whether the run has begun (the first poses or telemetry came): presence changes are
        recorded as events from then on."""

    def handle(self, arrival: Arrival) -> None:
        """One arrival (the bus's worker thread, under the bus lock)."""
        rec = self.recording
        if arrival.kind == "alive":
            part = self.presence.update(arrival, self.fleet)
            car = (part or "").removeprefix("car/")
            if self.started and car.isdigit():
                rec.on_presence(int(car), "left" if arrival.deleted else "joined")
        elif arrival.kind == "poses":
            poses = self.bus.decode(arrival, TruthPoses)
            if poses is not None and not rec.on_poses(poses):
                self.bus.health.drop("poses out of order or of cars not in the scenario")
            self.started = self.started or poses is not None
        elif arrival.kind == "telemetry":
            tm = self.bus.decode(arrival, Telemetry)
            if tm is None:
                return
            if not key_names_car(arrival, tm.car_id):
                self.bus.health.drop("car id differs from the key's")
            elif not rec.on_telemetry(tm):
                self.bus.health.drop("unknown car")
            else:
                self.started = True
        elif arrival.kind == "camera":
            frame = self.bus.decode(arrival, CameraFrame)
            if frame is not None:
                rec.on_frame(frame)
        elif arrival.kind == "estimate":
            estimate = self.bus.decode(arrival, BoundaryEstimate)
            if estimate is not None and estimate.has_curve:  # not "none yet"
                rec.on_estimate(estimate)

    def serve(self) -> None:
        """Until a stop signal; rows reach the file at least every flush period meanwhile."""
        self.bus.dispatch_to(self.handle)
        while not stop_requested():
            time.sleep(POLL_S)
            with self.bus.lock:
                self.recording.flush_if_due()


def run(args: argparse.Namespace) -> int:
    return run_part(args, "recorder", _serve, config_from_args)


def _serve(args: argparse.Namespace, bus: FleetBus, report: PartReport) -> int:
    scenario = scenario_from_args(args)
    fleet = fleet_name(args, scenario)
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    bus.subscribe(keys.truth_poses(fleet), "poses", TruthPoses)
    bus.subscribe(keys.all_cars(fleet, keys.TELEMETRY), "telemetry", Telemetry)
    bus.subscribe(keys.camera_frame(fleet), "camera", CameraFrame)
    bus.subscribe(keys.boundary_estimate(fleet), "estimate", BoundaryEstimate)
    bus.watch_alive(keys.all_alive(fleet), "alive")
    car_ids = [c.id for c in scenario.cars]
    surface = build_surface(scenario)
    recording = MessageRecording(
        out_dir / RECORDING_NAME,
        car_ids,
        surface,
        1.0 / scenario.sensor.rate_hz,
        recording_id=args.recording_id or str(uuid.uuid4()),
        convoy_order=convoy_order(scenario),
        name=scenario.name,
        viewer_port=args.viewer_port,
        tape_motion=build_motion(scenario, surface.curve),
        tape_until_s=scenario.duration_s,
    )
    report.extra = lambda: {"recorded": dict(recording.counts)}
    url = recording.recorder.viewer_url
    live = f"; live at {url}" if url else ""
    print(
        f"tidemark record: recording {len(car_ids)} cars into {recording.recorder.path}{live}",
        flush=True,
    )
    try:
        RecorderProcess(recording, bus, fleet).serve()
    finally:
        with bus.lock:
            recording.close()
    print(f"tidemark record: closed, {recording.counts}", flush=True)
    return EXIT_OK
