"""The router's cap on how often each session may put on a car's key, in a realtime run.

A flood on a car's keys, even of payloads that are all refused, reaches the part's Python callbacks
and makes its answers late (issue 15: 40,000 junk payloads in 0.43 s on car 1's keys put every
car of a realtime convoy 20–60 cm off the edge for the rest of the run). The router can drop them
before any part sees them, using Zenoh's `downsampling` interceptor on the ingress flow. The
interceptor keeps one state per rule and per session (Zenoh's transport face). So each key gets
a rule of its own, capped at a multiple of the rate its publisher keeps. A flooding session is
then held to that rate on each key, and every other session's puts pass as before.

The interceptor has no burst allowance: a put within 1/cap of the last one let through is
dropped, the first of a burst kept. Each telemetry batch holds rows of the run's record that no
other does, and an agent that caught up after a stall used to put its batches back to back
(a 0.3 s stall cost 15 rows under a 2.5 kHz cap). An agent now puts them at least
`TELEMETRY_GAP_S` apart (20 ms; a batch due sooner waits and grows), so telemetry is capped at
`TELEMETRY_MARGIN` times that rate, 500 Hz: two of a car's puts are cut only if the link brings
them ten times closer than they were sent. Uncapped, a flood of junk telemetry took the world's
interpreter from its steps (13-17 deadline misses a car from 10,000 payloads, cars 20-80 cm
off the edge after). The keys whose every message counts (samples, commands, crossings, camera
frames, the true poses) come in bursts too when a part catches up. A realtime world behind the
wall clock publishes each step once the last step's commands are in, about one a millisecond
here. So those keys are capped at `EVERY_ONE_FACTOR` × their rate, 2.5 kHz for 50 Hz
samples. Peer states, where a newer one replaces an older, are capped at `NEWEST_FACTOR` ×.

What a cap can still cut: a burst closer than 0.4 ms on a 50 Hz key. That is an agent's
commands answering a backlog of samples back to back after a stall (late answers already: the
first passes), or a radio bridge publishing two of a car's frames from one serial read. The
router logs the first drop of each rule at info level (Zenoh: "have been dropped"), the rest
at trace.

Realtime runs only: a lockstep run goes as fast as its ticks do, many times the wall rate.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import zenoh

from schemas import keys
from schemas.car import TELEMETRY_GAP_S

if TYPE_CHECKING:
    from scenario.model import Scenario

EVERY_ONE_FACTOR = 50.0
"""Cap over the nominal rate of a key whose every message counts: two puts 0.4 ms apart on a
50 Hz key pass, closer ones do not (a catch-up chain's step takes 1 ms or more)."""
TELEMETRY_MARGIN = 10.0
"""Cap over the most telemetry puts a second an agent makes (one each `TELEMETRY_GAP_S`)."""
NEWEST_FACTOR = 4.0
"""Cap over the nominal rate of a key where only the newest message matters: 5 ms apart on a
50 Hz key, 8.3 ms on the 30 Hz peer states."""


def realtime_limits_hz(scenario: Scenario, fleet: str) -> dict[str, float]:
    """Per key, the most puts a second one session may make on it (the scenario's cars)."""
    sample_hz, frame_hz = scenario.sensor.rate_hz, scenario.camera.rate_hz
    every, newest = EVERY_ONE_FACTOR, NEWEST_FACTOR
    per_car = {
        keys.SENSOR: every * sample_hz,
        keys.CMD: every * sample_hz,  # one a sample
        keys.CROSSING: every * sample_hz,  # at most one a sample
        keys.PEER: newest * frame_hz,  # one a camera frame
        keys.TELEMETRY: TELEMETRY_MARGIN / TELEMETRY_GAP_S,
    }
    limits = {
        keys.CAR_TEMPLATE.format(fleet=fleet, car_id=car.id, topic=topic): hz
        for car in scenario.cars
        for topic, hz in per_car.items()
    }
    limits[keys.camera_frame(fleet)] = every * frame_hz
    limits[keys.truth_poses(fleet)] = every * sample_hz
    return limits


def downsampling_section(limits_hz: Mapping[str, float]) -> list[dict]:
    """Zenoh's ``downsampling`` config for `limits_hz`: puts on ingress, a rule per key."""
    return [
        {
            "id": "tidemark-rate-limits",
            "flows": ["ingress"],
            "messages": ["put"],
            "rules": [{"key_expr": key, "freq": hz} for key, hz in limits_hz.items()],
        }
    ]


def limit_arguments(limits_hz: Mapping[str, float]) -> list[str]:
    """`limits_hz` as ``tidemark router`` options: ``--rate-limit KEY=HZ`` each."""
    out: list[str] = []
    for key, hz in limits_hz.items():
        out += ["--rate-limit", f"{key}={hz:g}"]
    return out


def parse_limit(text: str) -> tuple[str, float]:
    """``KEY=HZ`` → (key, hz); ValueError naming what was expected."""
    key, equals, value = text.rpartition("=")
    if not equals or not key:
        raise ValueError(f"--rate-limit {text!r}: expected KEY=HZ, e.g. tidemark/f/car/1/peer=120")
    try:
        hz = float(value)
    except ValueError:
        raise ValueError(
            f"--rate-limit {text!r}: {value!r} is not a number of puts a second"
        ) from None
    if not hz > 0:
        raise ValueError(f"--rate-limit {text!r}: expected a rate > 0 [Hz]")
    try:
        zenoh.KeyExpr(key)
    except zenoh.ZError:
        raise ValueError(f"--rate-limit {text!r}: {key!r} is not a key expression") from None
    return key, hz
