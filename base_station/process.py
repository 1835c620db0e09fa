"""``tidemark station``: the overhead camera as a fleet process (DESIGN §1).

A thin shell over `base_station.camera.Camera`. Its pose source is ``truth/poses``: the
simulator's ground truth, or an external tracker's poses of real (or emulated) cars — any
process publishing `TruthPoses` there, stamped on the cars' sample clock (docs/radio.md; the
car emulator is one). At each message the camera captures (at 30 Hz, with noise and missed
tags; set them to 0 for a tracker that is already the measurement) and the frames whose latency
has passed go out on ``camera/frame`` with every seen car's pose. A car missing from a message
counts as not seen; a message with a car the scenario does not have is dropped. Messages come in
order of ``seq``; one numbered at or below the last is stale unless it is also later in time
(its sender restarted).

The station also holds the fleet's boundary estimate (`base_station.boundary_estimate`, docs/
estimation.md): every car's ``crossing`` with a position goes to the estimator, and each
`estimate.period_s` of the truth's sim time the estimate goes out on ``boundary/estimate``,
made from the crossings `tidemark.estimate_schedule` names for it ("none yet" while they are
too few).

Each frame goes out as soon as it is captured, stamped (``sim_time_s``) with the time it is
delivered — capture plus the camera's latency: the agents hold a frame until their sim time
reaches it, as the in-process loop does, and under the lockstep clock each tick tells them how
many frames are due by then (the world keeps the camera's schedule). The simulated world sends
its truth only at the steps where the camera captures.
"""

from __future__ import annotations

import argparse
import logging
import math
import time

from base_station import build, nearest_segment
from base_station.boundary_estimate import Crossing
from base_station.camera import CameraCapture
from scenario.part_args import fleet_name, scenario_from_args
from schemas import BoundaryEstimate, CameraFrame, CrossingEvent, TruthPoses, keys
from tidemark.bus import FleetBus
from tidemark.parts import EXIT_OK, PartReport, run_part
from tidemark.stop_signals import stop_requested
from tidemark.zenoh_config import config_from_args

log = logging.getLogger(__name__)
POLL_S = 0.1


class StationProcess:
    def __init__(self, scenario, bus: FleetBus, fleet: str):
        self.bus = bus
        car_ids = [c.id for c in scenario.cars]
        self.car_ids = car_ids
        self.camera = build.build_camera_model(scenario, car_ids)
        self.frame_out = bus.sender(keys.camera_frame(fleet))
        self.frames_published = 0
        self.last_truth_seq = -1
        self.last_truth_t_s = -math.inf
        bus.subscribe(keys.truth_poses(fleet), "truth", TruthPoses, essential=True)
        self.feed = build.build_estimate_feed(scenario)
        if self.feed is not None:
            nearest_segment.warm_up()
        self.crossings_used = 0
        self.estimates_published = 0
        if self.feed is not None:
            self.estimate_out = bus.sender(keys.boundary_estimate(fleet))
            bus.subscribe_each(
                [keys.car_crossing(fleet, c) for c in car_ids],
                keys.all_cars(fleet, keys.CROSSING),
                "crossing",
                CrossingEvent,
            )
        bus.declare_alive(keys.alive(fleet, "station"))

    def on_truth(self, truth: TruthPoses) -> None:
        if truth.seq <= self.last_truth_seq and truth.sim_time_s <= self.last_truth_t_s:
            self.bus.health.drop("truth older than the last")
            return
        by_car = {c.car_id: c for c in truth.cars}
        if not set(by_car) <= set(self.car_ids):
            self.bus.health.drop("truth of other cars than the scenario's")
            return
        self.last_truth_seq = truth.seq
        self.last_truth_t_s = truth.sim_time_s
        if self.feed is not None:
            self._estimate_if_due(truth.sim_time_s)
        poses = [by_car.get(c) for c in self.car_ids]
        captured = self.camera.capture(
            truth.sim_time_s,
            [math.nan if p is None else p.x_m for p in poses],
            [math.nan if p is None else p.y_m for p in poses],
            [math.nan if p is None else p.heading_rad for p in poses],
        )
        if captured is None:
            return
        for frame in self.camera.due(math.inf):  # out now; the agents hold it until it is due
            self._publish(frame, self.camera.delivery_time(frame))

    def _publish(self, frame: CameraCapture, sim_time_s: float) -> None:
        """Out as fields (`Sender.put_fields`): the agents validate every frame they get."""
        x_m, y_m = frame.x_m.tolist(), frame.y_m.tolist()
        heading_rad, seen = frame.heading_rad.tolist(), frame.seen.tolist()
        poses = [
            {"car_id": c, "x_m": x_m[i], "y_m": y_m[i], "heading_rad": heading_rad[i]}
            for i, c in enumerate(frame.car_ids.tolist())
            if seen[i] and math.isfinite(x_m[i])
        ]
        self.frame_out.put_fields(
            CameraFrame,
            {
                "sim_time_s": float(sim_time_s),
                "seq": self.frame_out.next_seq(),
                "frame_index": int(frame.frame_index),
                "capture_time_s": float(frame.capture_t_s),
                "poses": poses,
            },
        )
        self.frames_published = frame.frame_index + 1

    def on_crossing(self, crossing: CrossingEvent) -> None:
        """A car's crossing, to the estimator if it has a position (cars of the scenario only)."""
        if crossing.car_id not in self.car_ids:
            self.bus.health.drop("crossing of a car the scenario does not have")
            return
        if crossing.x_m is None or crossing.y_m is None:
            return
        self.feed.add(
            crossing.sim_time_s,
            Crossing(
                crossing.crossing_time_s,
                crossing.x_m,
                crossing.y_m,
                crossing.car_id,
                crossing.side,
                crossing.sigma_m or 0.0,  # the estimator's floor stands in for a missing one
            ),
        )
        self.crossings_used += 1

    def _estimate_if_due(self, t_s: float) -> None:
        n = self.feed.schedule.made_by(t_s)
        if n <= self.feed.made:
            return
        # Every crossing sent before this truth has arrived (`tidemark.estimate_schedule`); the
        # bus hands over the essential keys first, so some may still wait in its queue.
        for arrival in self.bus.take_queued("crossing"):
            self._on_crossing_arrival(arrival)
        self._publish_estimate(n)

    def _publish_estimate(self, n: int) -> None:
        """Estimate n, or "none yet" (no samples) while the crossings are too few."""
        estimate = self.feed.make(n)
        empty: list = []
        self.estimate_out.put(
            BoundaryEstimate(
                sim_time_s=self.feed.schedule.made_at_s(n),
                seq=self.estimate_out.next_seq(),
                index=n,
                closed=estimate is not None and estimate.closed,
                x_m=empty if estimate is None else estimate.x_m.tolist(),
                y_m=empty if estimate is None else estimate.y_m.tolist(),
                band_m=empty if estimate is None else estimate.band_m.tolist(),
                covered=empty if estimate is None else estimate.covered.tolist(),
                crossings_used=0 if estimate is None else estimate.points_used,
                side_offset_m=0.0 if estimate is None else estimate.side_offset_m,
            )
        )
        self.estimates_published += 1

    def _on_crossing_arrival(self, arrival) -> None:
        crossing = self.bus.decode(arrival, CrossingEvent)
        if crossing is not None:
            self.on_crossing(crossing)

    def handle(self, arrival) -> None:
        """One arrival (the bus's worker thread, under the bus lock)."""
        if arrival.kind == "crossing":
            self._on_crossing_arrival(arrival)
            return
        truth = self.bus.decode(arrival, TruthPoses)
        if truth is not None:
            self.on_truth(truth)

    def serve(self) -> None:
        self.bus.dispatch_to(self.handle)
        while not stop_requested():
            time.sleep(POLL_S)


def run(args: argparse.Namespace) -> int:
    return run_part(args, "station", _serve, config_from_args)


def _serve(args: argparse.Namespace, bus: FleetBus, report: PartReport) -> int:
    scenario = scenario_from_args(args)
    station = StationProcess(scenario, bus, fleet_name(args, scenario))
    report.extra = lambda: {
        "frames_published": station.frames_published,
        "crossings_estimated_from": station.crossings_used,
        "estimates_published": station.estimates_published,
    }
    print("tidemark station: publishing camera frames", flush=True)
    station.serve()
    return EXIT_OK
