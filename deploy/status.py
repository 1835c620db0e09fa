"""``tidemark status --fleet NAME``: the live parts of a fleet, as its router knows them.

The parts are the fleet's liveliness tokens (``tidemark/<fleet>/alive/**``): a part is listed
while its process lives and gone within milliseconds of its death (its TCP link closes), or
about a second after it freezes (the lease). For a second (``--listen``) the command also
counts what each part publishes, for its message rate and the latest sim time it stamped.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import dataclass

import zenoh

from schemas import SchemaError, codec, keys
from tidemark.zenoh_config import ZenohConfigError, config_from_args

WORLD_TOPICS = ("truth", "clock")
STATION_TOPICS = ("camera",)


@dataclass
class PartStatus:
    part: str
    """``car/<id>``, ``station``, ``world`` or ``bridge``."""
    alive: bool
    messages_per_s: float = 0.0
    last_sim_time_s: float | None = None


def sender_of(key: str, fleet: str, samples_from: str = "world") -> str | None:
    """Which part publishes on `key`: ``car/<id>`` for a car's own keys, `samples_from` for the
    samples (``world``, or ``bridge`` when real cars are on the radio), ``world`` for the truth
    and clock, ``station`` for camera frames."""
    tail = key.removeprefix(f"{keys.ROOT}/{fleet}/").split("/")
    if tail[0] == "car" and len(tail) == 3:
        return samples_from if tail[2] == keys.SENSOR else f"car/{tail[1]}"
    if tail[0] in WORLD_TOPICS:
        return "world"
    if tail[0] in STATION_TOPICS:
        return "station"
    return None


def _sim_time(payload: bytes) -> float | None:
    """The simulated time a message carries, read through the codec (None for one that is
    invalid or carries none: status only reads what it can)."""
    try:
        message = codec.decode(payload)
    except SchemaError:
        return None
    value = getattr(message, "sim_time_s", None)
    return float(value) if isinstance(value, int | float) else None


def fleet_status(session: zenoh.Session, fleet: str, listen_s: float) -> list[PartStatus]:
    prefix = f"{keys.ROOT}/{fleet}/alive/"
    alive = set()
    for reply in session.liveliness().get(keys.all_alive(fleet), timeout=2.0):
        if reply.ok is not None:
            alive.add(str(reply.ok.key_expr).removeprefix(prefix))
    samples_from = "bridge" if "bridge" in alive else "world"
    counts: Counter[str] = Counter()
    last_t: dict[str, float] = {}
    first_arrival: list[float] = []

    def on_sample(sample: zenoh.Sample) -> None:
        part = sender_of(str(sample.key_expr), fleet, samples_from)
        if part is None:
            return
        if not first_arrival:
            first_arrival.append(time.monotonic())
        counts[part] += 1
        t = _sim_time(sample.payload.to_bytes())
        if t is not None:
            last_t[part] = max(t, last_t.get(part, t))

    window_s = 0.0
    if listen_s > 0:
        subscriber = session.declare_subscriber(keys.fleet_all(fleet), on_sample)
        started = time.monotonic()
        time.sleep(listen_s)
        subscriber.undeclare()
        # From the first message: the subscription takes a moment to reach the publishers.
        window_s = time.monotonic() - (first_arrival[0] if first_arrival else started)
    parts = sorted(alive | set(counts), key=_part_order)
    return [
        PartStatus(p, p in alive, counts[p] / window_s if window_s > 0 else 0.0, last_t.get(p))
        for p in parts
    ]


def _part_order(part: str) -> tuple[int, int, str]:
    if part.startswith("car/"):
        tail = part.removeprefix("car/")
        return (1, int(tail) if tail.isdigit() else 0, part)
    return (0, 0, part)


def format_table(fleet: str, parts: list[PartStatus]) -> str:
    lines = [f"fleet {fleet}: {sum(p.alive for p in parts)} live parts"]
    lines.append(f"  {'part':<12} {'alive':<6} {'msgs/s':>8} {'sim time [s]':>13}")
    for p in parts:
        t = "-" if p.last_sim_time_s is None else f"{p.last_sim_time_s:.2f}"
        alive = "yes" if p.alive else "no"
        lines.append(f"  {p.part:<12} {alive:<6} {p.messages_per_s:>8.1f} {t:>13}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    try:
        keys.check_fleet(args.fleet, "--fleet")
        config = config_from_args(args)
    except (ZenohConfigError, ValueError) as exc:
        print(f"tidemark: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    try:
        with zenoh.open(config) as session:
            parts = fleet_status(session, args.fleet, args.listen_s)
    except zenoh.ZError as exc:
        print(f"tidemark: cannot reach the fleet's router: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps([p.__dict__ for p in parts]))
    else:
        print(format_table(args.fleet, parts))
    return 0
