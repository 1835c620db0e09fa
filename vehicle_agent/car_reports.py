"""What one car's agent process publishes: its command for each sensor message, its telemetry
in batches, the crossings it detects, and, in a convoy, its PeerState (docs/wire.md)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from schemas import Command, CrossingEvent, PeerState, Telemetry, keys
from schemas.car import TELEMETRY_GAP_S
from vehicle_agent.telemetry_batch import TelemetryBatch

if TYPE_CHECKING:
    import numpy as np

    from schemas import SensorSamples
    from tidemark.bus import FleetBus
    from vehicle_agent.agent import AgentCore, OneCarOutput
    from vehicle_agent.crossing_point import CrossingPoint

TELEMETRY_BATCH = {"lockstep": 25, "realtime": 5}
"""Samples per telemetry message (0.5 s and 0.1 s of samples at 50 Hz)."""


class CarReports:
    """The publishers of car `car_id`'s agent; telemetry rows wait here for their batch."""

    def __init__(self, bus: FleetBus, fleet: str, car_id: int, clock: str, convoy: bool):
        self.car_id = car_id
        self.health = bus.health
        self.cmd_out = bus.sender(keys.car_cmd(fleet, car_id))
        self.telemetry_out = bus.sender(keys.car_telemetry(fleet, car_id))
        self.crossing_out = bus.sender(keys.car_crossing(fleet, car_id))
        self.peer_out = bus.sender(keys.car_peer(fleet, car_id)) if convoy else None
        lockstep = clock == "lockstep"
        self.telemetry = TelemetryBatch(
            car_id, TELEMETRY_BATCH[clock], 0.0 if lockstep else TELEMETRY_GAP_S
        )

    def command(self, msg: SensorSamples, turn_rate_rad_s: float, speed_mps: float) -> None:
        """The answer to `msg` (under lockstep, to its tick)."""
        self.cmd_out.put_fields(
            Command,
            {
                "sim_time_s": msg.sim_time_s,
                "seq": self.cmd_out.next_seq(),
                "car_id": self.car_id,
                "turn_rate_rad_s": turn_rate_rad_s,
                "speed_mps": speed_mps,
                "for_tick": msg.tick,
            },
        )

    def record(self, t_s: float, z_raw: int, out: OneCarOutput, recovering: bool) -> None:
        """One sample's row of telemetry (the fields of a TelemetrySample, validated once per
        batch when it goes out)."""
        self.telemetry.add(
            {
                "sim_time_s": t_s,
                "z_raw": z_raw,
                "z_filt": out.z_filt,
                "u_cusum": out.upper,
                "l_cusum": out.lower,
                "side": out.side,
                "crossed": out.crossed,
                "mode": "recovering" if recovering else "tracking",
                "turn_rate_cmd_rad_s": out.turn_rate_cmd,
                "speed_cmd_mps": out.speed_cmd,
            }
        )

    def flush_if_due(self, state: np.void) -> None:
        if self.telemetry.due():
            self.flush(state)

    def flush(self, state: np.void) -> None:
        """Every row held, in batches, with the car's counters from its core's `state`."""
        for samples in self.telemetry.take():
            self.telemetry_out.put(
                Telemetry(
                    sim_time_s=samples[-1]["sim_time_s"],
                    seq=self.telemetry_out.next_seq(),
                    car_id=self.car_id,
                    samples=samples,
                    messages_received=self.health.received,
                    messages_invalid=self.health.invalid,
                    messages_dropped=self.health.dropped,
                    deadline_misses=self.health.deadline_misses,
                    samples_rejected=int(state["samples_rejected"]),
                    crossings_detected=int(state["crossings"]),
                    lost_events=int(state["lost_events"]),
                    recoveries=int(state["recoveries"]),
                )
            )

    def crossing(self, t_s: float, point: CrossingPoint) -> None:
        seen = math.isfinite(point.x_m)
        self.crossing_out.put(
            CrossingEvent(
                sim_time_s=t_s,
                seq=self.crossing_out.next_seq(),
                car_id=self.car_id,
                side=point.side,
                crossing_time_s=point.t_s,
                x_m=point.x_m if seen else None,
                y_m=point.y_m if seen else None,
                sigma_m=point.sigma_m if seen else None,
                margin=max(0.0, point.margin),
            )
        )

    def peer_state(self, t_s: float, core: AgentCore, role: str) -> None:
        """This car's report (new or not: in lockstep the others wait for one each tick)."""
        assert self.peer_out is not None, "a car outside a convoy sends no PeerState"
        core.peer_states()  # marks the report as published, as in one process
        own = core.own_report(0)
        seen = math.isfinite(own.t_s) and math.isfinite(own.x_m) and math.isfinite(own.y_m)
        state = core.states[0]
        heading = float(state["sense"] * state["camera_heading_rad"])  # world frame (sense.py)
        self.peer_out.put(
            PeerState(
                sim_time_s=t_s,
                seq=self.peer_out.next_seq(),
                car_id=self.car_id,
                measured_at_s=own.t_s if seen else None,
                x_m=own.x_m if seen else None,
                y_m=own.y_m if seen else None,
                heading_rad=(heading if math.isfinite(heading) else 0.0) if seen else None,
                speed_mps=max(0.0, own.speed_mps),
                progress_m=own.progress_m if math.isfinite(own.progress_m) else 0.0,
                role=role,
                mode="tracking" if own.alive else "recovering",
            )
        )
