"""A part's message counts: what arrived, what was handed on, and what was dropped and why."""

import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Health:
    """Message counts of one process (reported in telemetry and in its part report).

    Every sample a subscriber's callback gets is counted once in `arrived` and ends as exactly
    one of `received` (handed to the handler), `invalid`, `shed` or `unhandled` (still queued
    when the session closed); `dropped` and `clamped` count what the handler then did with
    received ones.
    """

    arrived: int = 0
    """Samples the subscribers' callbacks got."""
    received: int = 0
    """Messages valid and handed to the handler."""
    invalid: int = 0
    """Messages dropped because they failed to decode or validate."""
    shed: int = 0
    """Valid messages dropped unhandled because their key's queue was full (oldest first)."""
    unhandled: int = 0
    """Valid messages still queued when the session closed."""
    dropped: int = 0
    """Valid messages dropped: stale, out of order, from the future, not for this process."""
    clamped: int = 0
    """Valid messages taken with a value clamped into its limits (e.g. a command's speed)."""
    deadline_misses: int = 0
    """Steps whose answer (or input) did not come in time."""
    handler_errors: int = 0
    """Messages whose handling raised (a bug; logged)."""
    first_rejected_unix_s: float | None = None
    last_rejected_unix_s: float | None = None
    """When the callbacks counted the first and the last invalid or shed message [s, Unix]."""
    arrived_by_kind: Counter = field(default_factory=Counter)
    invalid_by_kind: Counter = field(default_factory=Counter)
    shed_by_kind: Counter = field(default_factory=Counter)
    dropped_by_reason: Counter = field(default_factory=Counter)
    clamped_by_reason: Counter = field(default_factory=Counter)
    lock: Any = field(default_factory=threading.Lock, repr=False, compare=False)
    """Guards the counts the callbacks keep (arrived, invalid, shed) against `as_dict`."""

    def rejected_now(self) -> None:
        """A callback counted an invalid or shed message (under `lock`)."""
        now = time.time()
        if self.first_rejected_unix_s is None:
            self.first_rejected_unix_s = now
        self.last_rejected_unix_s = now

    def drop(self, reason: str) -> None:
        self.dropped += 1
        self.dropped_by_reason[reason] += 1

    def clamp(self, reasons: list[str]) -> None:
        """One message taken with the values `reasons` name clamped (none: nothing counted)."""
        if reasons:
            self.clamped += 1
            self.clamped_by_reason.update(reasons)

    def as_dict(self) -> dict[str, Any]:
        with self.lock:
            return {
                "messages_arrived": self.arrived,
                "messages_received": self.received,
                "messages_invalid": self.invalid,
                "messages_shed": self.shed,
                "messages_unhandled": self.unhandled,
                "messages_dropped": self.dropped,
                "messages_clamped": self.clamped,
                "deadline_misses": self.deadline_misses,
                "handler_errors": self.handler_errors,
                "first_rejected_unix_s": self.first_rejected_unix_s,
                "last_rejected_unix_s": self.last_rejected_unix_s,
                "arrived_by_kind": dict(self.arrived_by_kind),
                "invalid_by_kind": dict(self.invalid_by_kind),
                "shed_by_kind": dict(self.shed_by_kind),
                "dropped_by_reason": dict(self.dropped_by_reason),
                "clamped_by_reason": dict(self.clamped_by_reason),
            }
