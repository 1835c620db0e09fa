"""A fleet process's Zenoh session: publishers, bounded inboxes, one worker, presence, health.

Every part of the fleet (world, base station, agents, status) is a Zenoh client of the router
and uses the session the same way (DESIGN §4; the threading model in docs/processes.md,
"Threads and queues"):

- a subscriber's callback (Zenoh runs it on a Python thread of its own, one per subscriber)
  never waits for the process: it decodes and validates its sample (an invalid one is counted
  and logged once per kind of problem, and goes no further — DESIGN principle 6), appends it,
  as an `Arrival`, to the bounded queue of its key and returns. It takes no lock the process
  holds and never publishes, so nothing the process does can stop Zenoh from reading the
  socket. A full queue sheds its oldest arrival, counted in `Health.shed`;
- the queues of what a step needs (samples, commands, camera frames, e-stops, presence) are
  `essential`: emptied before the others, and bounded far beyond what a tick needs (a flood of
  valid messages on one such key sheds that key's oldest only);
- one worker thread hands the queued arrivals, essential first and otherwise in order of
  arrival, to the handler the process registers with `dispatch_to`, one at a time under the
  state lock (`lock`). Arrivals before `dispatch_to` wait in their queues. A handler that raises
  is logged and counted; the session goes on;
- the main thread keeps time (timeouts, the wall clock, stop requests) under the same lock;
- nobody publishes while holding `lock`: `Sender.put` from a thread that holds it adds the
  message to the outbox, which goes out, in order, when the thread leaves the lock; a put that
  blocks on a congested link holds up that thread alone, never a callback or the lock;
- publishers and subscribers are `Locality.REMOTE`: a process does not hear its own messages;
- publishers number their messages (`Sender.seq`) and are not express (docs/processes.md,
  "Cost").
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from typing import Any, TypeVar

import zenoh

from schemas import Message, SchemaError, codec
from tidemark.arrival import Arrival
from tidemark.health import Health
from tidemark.state_lock import StateLock

M = TypeVar("M", bound=Message)

SWITCH_INTERVAL_S = 0.0005
"""The GIL hand-over interval of fleet processes: Zenoh's callback threads get the interpreter
within half a millisecond of a message instead of the default 5 ms."""

QUEUE_BOUND = 64
"""Most arrivals waiting on one key of a non-essential kind (telemetry, peer states); beyond,
the oldest is shed. A car's telemetry batches of 32 s, its peer states of 2 s."""
ESSENTIAL_QUEUE_BOUND = 256
"""Most arrivals waiting on one key of an essential kind: a tick needs one sample (or command)
per car key and the camera frames of a step; 256 is 5 s of a car's samples at 50 Hz, a backlog
no stall of a live fleet reaches."""
KEYS_PER_KIND = 128
"""Distinct keys of one kind (a wildcard subscription) that get a queue each; arrivals on
further keys (no scenario has that many cars) share one more queue."""
WORKER_JOIN_S = 2.0
"""How long `close` waits for the worker to finish the arrival in hand [s wall]."""

log = logging.getLogger(__name__)


class Sender:
    """A publisher on one key that numbers its messages; its puts go out through the bus's
    outbox, in order, never under the state lock."""

    def __init__(self, bus: FleetBus, publisher: zenoh.Publisher, key: str):
        self.bus = bus
        self.publisher = publisher
        self.key = key
        self.seq = 0

    def next_seq(self) -> int:
        seq = self.seq
        self.seq += 1
        return seq

    def put(self, msg: Message) -> None:
        self.bus.send(self.publisher, codec.encode(msg))

    def put_fields(self, message_type: type[Message], fields: dict[str, Any]) -> None:
        """Send a message given as its fields, unvalidated (`codec.encode_fields`)."""
        self.bus.send(self.publisher, codec.encode_fields(message_type, fields))

    def matched(self) -> bool:
        """Whether some subscriber matches this key now."""
        return bool(self.publisher.matching_status.matching)


class _KeyQueue:
    """The arrivals waiting on one key (or a kind's overflow)."""

    __slots__ = ("kind", "essential", "bound", "items")

    def __init__(self, kind: str, essential: bool):
        self.kind = kind
        self.essential = essential
        self.bound = ESSENTIAL_QUEUE_BOUND if essential else QUEUE_BOUND
        self.items: deque[Arrival] = deque()


class FleetBus:
    """One process's session with the fleet's router."""

    def __init__(self, session: zenoh.Session):
        self.session = session
        self.health = Health()
        self.lock = StateLock(self._send_outbox)
        # Guards the queues, the outbox, the worker's flags and the callbacks' counters.
        self._cond = threading.Condition(self.health.lock)
        self._essential: dict[str, bool] = {}
        self._queues: dict[tuple[str, str], _KeyQueue] = {}
        self._keys_of: Counter = Counter()
        # One entry per arrival waiting: the queue to take the oldest of (essential, others).
        self._ready: tuple[deque[_KeyQueue], deque[_KeyQueue]] = (deque(), deque())
        self._outbox: deque[tuple[zenoh.Publisher, bytes]] = deque()
        self._sending = False
        self._closing = False
        self._worker_idle = False
        self._handler: Callable[[Arrival], None] | None = None
        self._worker: threading.Thread | None = None
        self._keep: list[Any] = []  # declared entities live as long as the bus
        self._logged: set[tuple[str, str]] = set()

    @classmethod
    def open(cls, config: zenoh.Config) -> FleetBus:
        """Open the session (blocks until the router answers, up to the config's timeout)."""
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        zenoh.try_init_log_from_env()
        return cls(zenoh.open(config))

    def close(self) -> None:
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        if self._worker is not None and self._worker is not threading.current_thread():
            self._worker.join(WORKER_JOIN_S)
        self._send_outbox()
        self._keep.clear()
        self.session.close()
        with self._cond:
            left = sum(len(ready) for ready in self._ready)
            self.health.unhandled += left
            for ready in self._ready:
                ready.clear()

    # ------------------------------------------------------------------ declarations

    def sender(self, key: str) -> Sender:
        publisher = self.session.declare_publisher(
            key,
            express=False,
            congestion_control=zenoh.CongestionControl.BLOCK,
            allowed_destination=zenoh.Locality.REMOTE,
        )
        self._keep.append(publisher)
        return Sender(self, publisher, key)

    def subscribe(
        self,
        key: str,
        kind: str,
        message_type: type[Message] | None = None,
        *,
        essential: bool = False,
        skip: set[str] | frozenset[str] = frozenset(),
    ) -> None:
        """Messages on `key` (wildcards allowed) reach the handler labelled `kind`, decoded and
        validated as `message_type` in the callback if one is given (`decode` then hands the
        message over). `essential`: what a step needs (module docstring). Keys in `skip` are
        another subscriber's: ignored here, uncounted."""
        self._declare_kind(kind, essential)

        def on_sample(sample: zenoh.Sample) -> None:
            arrived_ns = time.perf_counter_ns()
            key_expr = str(sample.key_expr)
            if key_expr in skip:
                return
            payload = sample.payload.to_bytes()
            message = None
            if message_type is not None:
                try:
                    message = codec.decode(payload, message_type, context=key_expr)
                except SchemaError as exc:
                    self._invalid_arrival(kind, str(exc))
                    return
            self._arrive(Arrival(kind, key_expr, payload, arrived_ns, message=message))

        self._keep.append(
            self.session.declare_subscriber(key, on_sample, allowed_origin=zenoh.Locality.REMOTE)
        )

    def subscribe_each(
        self,
        each: list[str],
        rest: str,
        kind: str,
        message_type: type[Message],
        *,
        essential: bool = False,
    ) -> None:
        """`subscribe` each key of `each` on its own (a subscriber has one callback thread and
        one channel: junk on one car's key must not delay another car's messages), and the
        wildcard `rest` for the keys not in `each` (a car the scenario does not have)."""
        for key in each:
            self.subscribe(key, kind, message_type, essential=essential)
        own = set(each)
        self.subscribe(rest, kind, message_type, essential=essential, skip=own)

    def watch_alive(self, key: str, kind: str) -> None:
        """Liveliness tokens under `key`, those alive now included, reach the handler labelled
        `kind`; `Arrival.deleted` tells a token that went away. Presence is essential."""
        self._declare_kind(kind, essential=True)

        def on_token(sample: zenoh.Sample) -> None:
            deleted = sample.kind == zenoh.SampleKind.DELETE
            self._arrive(Arrival(kind, str(sample.key_expr), b"", time.perf_counter_ns(), deleted))

        liveliness = self.session.liveliness()
        self._keep.append(liveliness.declare_subscriber(key, on_token, history=True))

    def _declare_kind(self, kind: str, essential: bool) -> None:
        with self._cond:
            self._essential[kind] = self._essential.get(kind, False) or essential

    def dispatch_to(self, handler: Callable[[Arrival], None]) -> None:
        """From now on every arrival goes to `handler` (in the worker, under `lock`), those
        queued before first."""
        with self._cond:
            self._handler = handler
            if self._worker is None:
                self._worker = threading.Thread(target=self._work, name="bus-worker", daemon=True)
                self._worker.start()
            self._cond.notify_all()

    def declare_alive(self, key: str) -> None:
        """This process's liveliness token (it goes away when the process does)."""
        self._keep.append(self.session.liveliness().declare_token(key))

    def queued(self) -> int:
        """Arrivals waiting for the worker now."""
        with self._cond:
            return sum(len(ready) for ready in self._ready)

    # ------------------------------------------------- callbacks, the worker, the outbox

    def _invalid_arrival(self, kind: str, problem: str) -> None:
        with self._cond:
            h = self.health
            h.arrived += 1
            h.arrived_by_kind[kind] += 1
            h.invalid += 1
            h.invalid_by_kind[kind] += 1
            h.rejected_now()
            first = self._first_of(kind, problem)
        if first:
            log.warning(
                "dropped an invalid %s message (further ones are counted): %s", kind, problem
            )

    def _queue_of(self, kind: str, key: str) -> _KeyQueue:
        """The queue of `key` (under `_cond`); created at its first arrival."""
        queue = self._queues.get((kind, key))
        if queue is None:
            if self._keys_of[kind] >= KEYS_PER_KIND:
                key = ""  # the kind's overflow queue
                queue = self._queues.get((kind, key))
            if queue is None:
                queue = _KeyQueue(kind, self._essential[kind])
                self._queues[(kind, key)] = queue
                self._keys_of[kind] += 1
        return queue

    def _arrive(self, arrival: Arrival) -> None:
        kind = arrival.kind
        with self._cond:
            h = self.health
            h.arrived += 1
            h.arrived_by_kind[kind] += 1
            queue = self._queue_of(kind, arrival.key)
            if len(queue.items) >= queue.bound:
                # The oldest goes; its entry in the ready order now stands for the next one.
                queue.items.popleft()
                h.shed += 1
                h.shed_by_kind[kind] += 1
                h.rejected_now()
            else:
                self._ready[0 if queue.essential else 1].append(queue)
            queue.items.append(arrival)
            if self._worker_idle:
                self._cond.notify()

    def _work(self) -> None:
        """The worker: every queued arrival to the handler, one at a time, under `lock`."""
        essential, others = self._ready
        while True:
            with self._cond:
                while not self._closing and (self._handler is None or not (essential or others)):
                    self._worker_idle = True
                    self._cond.wait()
                self._worker_idle = False
                if self._closing:
                    return
                arrival = (essential or others).popleft().items.popleft()
                self.health.received += 1
            with self.lock:
                self._call(arrival)

    def take_queued(self, kind: str) -> list[Arrival]:
        """Every arrival of `kind` still queued, oldest first per key, taken out of the queues
        (the handler's thread, to handle them now rather than after the essential keys)."""
        taken: list[Arrival] = []
        with self._cond:
            for (k, _), queue in self._queues.items():
                if k == kind:
                    taken.extend(queue.items)
                    queue.items.clear()
            if taken:
                for ready in self._ready:
                    kept = [q for q in ready if q.kind != kind]
                    ready.clear()
                    ready.extend(kept)
                self.health.received += len(taken)
        return taken

    def send(self, publisher: zenoh.Publisher, payload: bytes) -> None:
        """Publish `payload` once no lock is held: now, unless this thread holds the state lock
        (then when it leaves it) or another thread is sending (then by that one, in order)."""
        with self._cond:
            self._outbox.append((publisher, payload))
        if not self.lock.held_here():
            self._send_outbox()

    def _send_outbox(self) -> None:
        with self._cond:
            if self._sending or not self._outbox:
                return
            self._sending = True
        while True:
            with self._cond:
                if not self._outbox:
                    self._sending = False
                    return
                publisher, payload = self._outbox.popleft()
            try:
                publisher.put(payload)
            except zenoh.ZError as exc:  # a closed session at teardown: nothing to send to
                log.warning("a put failed: %s", exc)

    def _call(self, arrival: Arrival) -> None:
        try:
            self._handler(arrival)  # type: ignore[misc]
        except Exception:  # a bug in one message's handling must not end the session
            self.health.handler_errors += 1
            if self.health.handler_errors <= 3:
                log.exception("handling a %s message on %s failed", arrival.kind, arrival.key)

    # -------------------------------------------------------------------- handling

    def decode(self, arrival: Arrival, expected: type[M]) -> M | None:
        """The arrival's message, or None (counted as invalid, logged once per problem)."""
        if isinstance(arrival.message, expected):
            return arrival.message
        try:
            msg = codec.decode(arrival.payload, expected, context=arrival.key)
        except SchemaError as exc:
            with self._cond:
                self.health.received -= 1  # counted when handed over; it ends as invalid
                self.health.invalid += 1
                self.health.invalid_by_kind[arrival.kind] += 1
                first = self._first_of(arrival.kind, str(exc))
            if first:
                log.warning(
                    "dropped an invalid %s message (further ones are counted): %s",
                    arrival.kind,
                    exc,
                )
            return None
        return msg

    def _first_of(self, kind: str, problem: str) -> bool:
        """Whether this kind of message and field is a first (one log line each: a flood of bad
        payloads logs a few lines)."""
        field_name = problem.split(":", 2)[1].strip() if problem.count(":") >= 2 else problem
        if (kind, field_name) in self._logged:
            return False
        self._logged.add((kind, field_name))
        return True
