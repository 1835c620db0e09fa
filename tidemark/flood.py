"""A hostile neighbour on the bus: floods of invalid payloads, and of valid ones that lie, on
a fleet's keys.

Used by the flood tests (tests/test_flood.py) and benchmark (benchmarks/bus_flood.py) to show
that a fleet process keeps reading, counts every payload it rejects, and keeps tracking.

Every payload `junk_payloads` makes fails `schemas.codec.decode` for the key's message type:
random bytes of random length, or the envelope of a valid message with one thing wrong (the
schema version, a field missing, a field of the wrong type, a NaN, another message type).
Every payload `lying_payloads` makes decodes, and no receiver may believe it
(`tidemark.trust`): stamped `AHEAD_OF_ANY_CLOCK_S` later than the message it is made from,
numbered near 2⁵³, or naming another car than its key's — with values no car should obey
(a speed of 20 m/s) where the type has them.
The flooder publishes with congestion control BLOCK, as the fleet's parts do: nothing is lost
on the way, so each subscriber of a key sees every payload sent on it.
"""

from __future__ import annotations

import random
import threading
import time
from collections.abc import Sequence

import msgpack
import zenoh

from schemas import SCHEMA_VERSION, ClockTick, Message, encode, keys


def junk_payloads(valid: Message, n: int, seed: int) -> list[bytes]:
    """`n` payloads that a receiver of `valid`'s type must reject (module docstring)."""
    rng = random.Random(seed)
    envelope = msgpack.unpackb(encode(valid))
    body = envelope["d"]
    other = encode(ClockTick(sim_time_s=1.0, seq=0, tick=1, dt_s=0.02))
    out = []
    for i in range(n):
        variant = i % 6
        if variant == 0:
            version = rng.randrange(SCHEMA_VERSION + 1, SCHEMA_VERSION + 1000)  # never this one
            out.append(msgpack.packb({**envelope, "v": version}))
        elif variant == 1:
            gone = rng.choice(("seq", "sim_time_s"))  # every message needs both
            out.append(
                msgpack.packb({**envelope, "d": {k: v for k, v in body.items() if k != gone}})
            )
        elif variant == 2:
            out.append(msgpack.packb({**envelope, "d": {**body, "seq": "seven"}}))
        elif variant == 3:
            out.append(msgpack.packb({**envelope, "d": {**body, "sim_time_s": float("nan")}}))
        elif variant == 4:
            out.append(other)
        else:
            out.append(rng.randbytes(rng.randrange(0, 200)))
    return out


AHEAD_OF_ANY_CLOCK_S = 1.0e6
"""How far ahead of the message it is made from a lying payload is stamped [s]."""
HIGHEST_SEQ = 2**53 - 1
"""The largest sequence number every receiver's number type holds exactly."""


def lying_payloads(valid: Message, n: int, seed: int, other_car: int) -> list[bytes]:
    """`n` valid messages of `valid`'s type that no receiver may believe (module docstring),
    cycling through: stamped far ahead, numbered near 2⁵³, of car `other_car` on `valid`'s
    car's key."""
    rng = random.Random(seed)
    lies = {}
    if "speed_mps" in type(valid).model_fields:
        lies["speed_mps"] = 20.0
    out = []
    for i in range(n):
        variant = i % 3
        if variant == 0:
            ahead_s = AHEAD_OF_ANY_CLOCK_S * (1.0 + rng.random())
            lie = {"sim_time_s": valid.sim_time_s + ahead_s, **lies}
        elif variant == 1:
            lie = {"seq": HIGHEST_SEQ - rng.randrange(1000), **lies}
        else:
            lie = {"car_id": other_car}
        out.append(encode(valid.model_copy(update=lie)))
    return out


class Flooder:
    """A client session of its own that floods keys and follows the fleet's sim time (the
    world's clock ticks in lockstep, its true poses in both clocks, the station's camera
    frames for a session that may hear only those)."""

    def __init__(self, config: zenoh.Config, fleet: str):
        self.session = zenoh.open(config)
        self.fleet = fleet
        self._lock = threading.Lock()
        self.sim_time_s = -1.0
        self._followed = [
            self.session.declare_subscriber(key, self._on_time)
            for key in (keys.clock(fleet), keys.truth_poses(fleet), keys.camera_frame(fleet))
        ]

    def _on_time(self, sample: zenoh.Sample) -> None:
        try:
            t_s = float(msgpack.unpackb(sample.payload.to_bytes())["d"]["sim_time_s"])
        except Exception:  # not the world's: nothing to follow
            return
        with self._lock:
            self.sim_time_s = max(self.sim_time_s, t_s)

    def now_s(self) -> float:
        """The latest sim time the world announced (−1 before its first tick)."""
        with self._lock:
            return self.sim_time_s

    def wait_for_sim_time(self, t_s: float, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while self.now_s() < t_s:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True

    def flood(
        self,
        payloads: dict[str, Sequence[bytes]],
        wait_s: float = 20.0,
        until_sim_s: float | None = None,
        timeout_s: float = 120.0,
    ) -> tuple[float, dict[str, int]]:
        """Every key's payloads, interleaved key by key, as fast as the bus takes them, once
        each key has a subscriber (up to `wait_s`), and over again until the fleet's sim time
        reaches `until_sim_s` (at most `timeout_s` wall seconds); the wall seconds the puts
        took and the puts per key."""
        publishers = {
            key: self.session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.BLOCK
            )
            for key in payloads
        }
        deadline = time.monotonic() + wait_s
        while not all(p.matching_status.matching for p in publishers.values()):
            if time.monotonic() > deadline:
                raise TimeoutError("no subscriber for some flooded key")
            time.sleep(0.02)
        n = max(len(p) for p in payloads.values())
        sent = dict.fromkeys(payloads, 0)
        start = time.perf_counter()
        while True:
            for i in range(n):
                for key, items in payloads.items():
                    if i < len(items):
                        publishers[key].put(items[i])
                        sent[key] += 1
            if until_sim_s is None or self.now_s() >= until_sim_s:
                break
            if time.perf_counter() - start > timeout_s:
                raise TimeoutError(f"the fleet did not reach {until_sim_s} s while flooded")
        took_s = time.perf_counter() - start
        for publisher in publishers.values():
            publisher.undeclare()
        return took_s, sent

    def close(self) -> None:
        for subscriber in self._followed:
            subscriber.undeclare()
        self.session.close()
