"""A fleet process's Zenoh session: publishers, subscribers feeding one inbox, presence, health.

Every part of the fleet (world, base station, agents, status) is a Zenoh client of the router
and uses the session the same way (DESIGN §4):

- every subscriber's callback hands its sample, as an `Arrival`, to the one handler the process
  registers with `dispatch_to`, under the bus's lock: the process's state changes in one thread
  at a time, and a message is handled in the thread it arrived on, with no hand-over to the main
  thread (each hand-over costs a wake-up; a lockstep tick is a chain of them). Arrivals before
  `dispatch_to` wait and are handled first. A handler that raises is logged and counted; the
  session goes on;
- the handler decodes with `FleetBus.decode`, which counts the valid and the invalid (a bad
  payload is dropped, counted, and logged once per kind of problem — DESIGN principle 6);
- the main thread only keeps time: timeouts, the wall clock, stop requests (`lock` guards what
  it reads);
- publishers number their messages (`Sender.seq`) and are not express: on the batching
  transport `put` hands the message to Zenoh's transmit thread (an express put wrote the
  socket itself and cost a lockstep tick of 3 cars about a fifth of its speed); on the
  low-latency transport of tidemark's configs every put writes the socket in the caller's
  thread, express or not (docs/processes.md, "Cost").
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple, TypeVar

import zenoh

from schemas import Message, SchemaError, codec, keys

M = TypeVar("M", bound=Message)

SWITCH_INTERVAL_S = 0.0005
"""The GIL hand-over interval of fleet processes: Zenoh's callback threads get the interpreter
within half a millisecond of a message instead of the default 5 ms."""

log = logging.getLogger(__name__)


class Arrival(NamedTuple):
    """One sample from a subscriber, as the main loop receives it."""

    kind: str
    """What the subscriber was declared for (the shell's own label, e.g. ``"sensor"``)."""
    key: str
    payload: bytes
    arrived_ns: int
    """`time.perf_counter_ns()` when the callback ran."""
    deleted: bool = False
    """A liveliness token went away (liveliness subscribers only)."""


@dataclass
class Health:
    """Message counts of one process (reported in telemetry and in its part report)."""

    received: int = 0
    """Messages decoded and accepted."""
    invalid: int = 0
    """Messages dropped because they failed to decode or validate."""
    dropped: int = 0
    """Valid messages dropped: stale, out of order, not for this process."""
    deadline_misses: int = 0
    """Steps whose answer (or input) did not come in time."""
    handler_errors: int = 0
    """Messages whose handling raised (a bug; logged)."""
    invalid_by_kind: Counter = field(default_factory=Counter)
    dropped_by_reason: Counter = field(default_factory=Counter)

    def drop(self, reason: str) -> None:
        self.dropped += 1
        self.dropped_by_reason[reason] += 1

    def as_dict(self) -> dict[str, Any]:
        return {
            "messages_received": self.received,
            "messages_invalid": self.invalid,
            "messages_dropped": self.dropped,
            "deadline_misses": self.deadline_misses,
            "handler_errors": self.handler_errors,
            "invalid_by_kind": dict(self.invalid_by_kind),
            "dropped_by_reason": dict(self.dropped_by_reason),
        }


def key_names_car(arrival: Arrival, car_id: int) -> bool:
    """Whether a per-car message's ``car_id`` is the car its key names (``.../car/<id>/...``)."""
    try:
        return keys.car_id_from_key(arrival.key) == car_id
    except ValueError:
        return False


class Sender:
    """A publisher on one key that numbers its messages."""

    def __init__(self, publisher: zenoh.Publisher, key: str):
        self.publisher = publisher
        self.key = key
        self.seq = 0

    def next_seq(self) -> int:
        seq = self.seq
        self.seq += 1
        return seq

    def put(self, msg: Message) -> None:
        self.publisher.put(codec.encode(msg))

    def put_fields(self, message_type: type[Message], fields: dict[str, Any]) -> None:
        """Send a message given as its fields, unvalidated (`codec.encode_fields`)."""
        self.publisher.put(codec.encode_fields(message_type, fields))

    def matched(self) -> bool:
        """Whether some subscriber matches this key now."""
        return bool(self.publisher.matching_status.matching)


class FleetBus:
    """One process's session with the fleet's router."""

    def __init__(self, session: zenoh.Session):
        self.session = session
        self.health = Health()
        self.lock = threading.RLock()
        self._handler: Callable[[Arrival], None] | None = None
        self._early: list[Arrival] = []
        self._keep: list[Any] = []  # declared entities live as long as the bus
        self._logged: set[tuple[str, str]] = set()

    @classmethod
    def open(cls, config: zenoh.Config) -> FleetBus:
        """Open the session (blocks until the router answers, up to the config's timeout)."""
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        zenoh.try_init_log_from_env()
        return cls(zenoh.open(config))

    def close(self) -> None:
        self._keep.clear()
        self.session.close()

    # ------------------------------------------------------------------ declarations

    def sender(self, key: str) -> Sender:
        publisher = self.session.declare_publisher(
            key, express=False, congestion_control=zenoh.CongestionControl.BLOCK
        )
        self._keep.append(publisher)
        return Sender(publisher, key)

    def subscribe(self, key: str, kind: str) -> None:
        """Messages on `key` (wildcards allowed) reach the handler labelled `kind`."""

        def on_sample(sample: zenoh.Sample) -> None:
            payload = sample.payload.to_bytes()
            self._arrive(Arrival(kind, str(sample.key_expr), payload, time.perf_counter_ns()))

        self._keep.append(self.session.declare_subscriber(key, on_sample))

    def watch_alive(self, key: str, kind: str) -> None:
        """Liveliness tokens under `key`, those alive now included, reach the handler labelled
        `kind`; `Arrival.deleted` tells a token that went away."""

        def on_token(sample: zenoh.Sample) -> None:
            deleted = sample.kind == zenoh.SampleKind.DELETE
            self._arrive(Arrival(kind, str(sample.key_expr), b"", time.perf_counter_ns(), deleted))

        liveliness = self.session.liveliness()
        self._keep.append(liveliness.declare_subscriber(key, on_token, history=True))

    def dispatch_to(self, handler: Callable[[Arrival], None]) -> None:
        """From now on every arrival goes to `handler` (under `lock`), the early ones first."""
        with self.lock:
            self._handler = handler
            early, self._early = self._early, []
            for arrival in early:
                self._call(arrival)

    def _arrive(self, arrival: Arrival) -> None:
        with self.lock:
            if self._handler is None:
                self._early.append(arrival)
            else:
                self._call(arrival)

    def _call(self, arrival: Arrival) -> None:
        try:
            self._handler(arrival)  # type: ignore[misc]
        except Exception:  # a bug in one message's handling must not end the session
            self.health.handler_errors += 1
            if self.health.handler_errors <= 3:
                log.exception("handling a %s message on %s failed", arrival.kind, arrival.key)

    def declare_alive(self, key: str) -> None:
        """This process's liveliness token (it goes away when the process does)."""
        self._keep.append(self.session.liveliness().declare_token(key))

    def alive_keys(self, key: str, timeout_s: float = 1.0) -> list[str]:
        """The liveliness tokens under `key` that the router knows of now."""
        found = []
        for reply in self.session.liveliness().get(key, timeout=timeout_s):
            if reply.ok is not None:
                found.append(str(reply.ok.key_expr))
        return sorted(found)

    # -------------------------------------------------------------------- handling

    def decode(self, arrival: Arrival, expected: type[M]) -> M | None:
        """The arrival's message, or None (counted as invalid, logged once per problem)."""
        try:
            msg = codec.decode(arrival.payload, expected, context=arrival.key)
        except SchemaError as exc:
            self.health.invalid += 1
            self.health.invalid_by_kind[arrival.kind] += 1
            self._log_once(arrival.kind, str(exc))
            return None
        self.health.received += 1
        return msg

    def _log_once(self, kind: str, problem: str) -> None:
        # One line per kind of message and field: a flood of bad payloads logs a few lines.
        field_name = problem.split(":", 2)[1].strip() if problem.count(":") >= 2 else problem
        if (kind, field_name) in self._logged:
            return
        self._logged.add((kind, field_name))
        log.warning("dropped an invalid %s message (further ones are counted): %s", kind, problem)
