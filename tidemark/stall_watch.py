"""A process's own stalls, seen by a thread that does nothing but sleep.

A thread that sleeps `PERIOD_S` at a time and wakes much later than that was stopped with the
whole process (SIGSTOP, a debugger, a suspended VM) or starved by the machine; a busy thread
of the same process, which hands the interpreter over every half millisecond
(`tidemark.bus.SWITCH_INTERVAL_S`), does not delay it. The world uses it to tell its own
outage from its parts': liveliness tokens that go while it stands, or just after, went with
its own link to the router (docs/processes.md, "A world that stands"). A realtime agent
watches for stalls as long as its car's turn timeout: while it stands its car drives blind
on its firmware's rules, and the run's report says so ("An agent that stands").
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable

PERIOD_S = 0.05
"""How long the watching thread sleeps at a time [s wall] (the default)."""
STALL_S = 0.5
"""A wake this much later than the last is a stall of the process's own [s wall] (the
default)."""
LISTED = 100
"""Stalls listed at most (all are counted)."""
AFTER_S = 1.0
"""How long after a stall ended a token that goes is still taken for the stall's [s wall]."""

log = logging.getLogger(__name__)


class StallWatch:
    """Watches, from a thread of its own between `start` and `stop`, for stalls of the whole
    process: a wake more than `stall_s` after the last, sleeping `period_s` at a time.
    `stalls` lists the first `LISTED` (the sim time `now_s` gave when each was seen, and how
    long it lasted on the wall clock), `count` counts them all; a stall seen while `now_s`
    gives None is not noted. Each is logged as `warning` says, given how long it stood and the
    sim time."""

    def __init__(
        self,
        now_s: Callable[[], float | None],
        stall_s: float = STALL_S,
        period_s: float = PERIOD_S,
        warning: str = "the process stood %.2f s at t = %.2f s",
    ):
        self._now_s = now_s
        self.stall_s = stall_s
        self.period_s = period_s
        self._warning = warning
        self.count = 0
        self._woke = time.monotonic()
        self._ended = -math.inf
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.stalls: list[dict] = []

    def start(self) -> None:
        self._woke = time.monotonic()
        self._thread = threading.Thread(target=self._watch, name="stall-watch", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self._thread = None

    def was_away(self) -> bool:
        """Whether the process stands now (the watch is overdue) or stood a moment ago;
        always False while the watch is not running."""
        if self._thread is None:
            return False
        now = time.monotonic()
        return now - self._woke > self.stall_s or now - self._ended < AFTER_S

    def _watch(self) -> None:
        while not self._stop.wait(self.period_s):
            now = time.monotonic()
            stood_s = now - self._woke
            self._woke = now
            if stood_s > self.stall_s:
                self._ended = now
                t_s = self._now_s()
                if t_s is None:  # not on duty yet
                    continue
                self.count += 1
                if len(self.stalls) < LISTED:
                    self.stalls.append({"sim_time_s": round(t_s, 6), "wall_s": round(stood_s, 3)})
                log.warning(self._warning, stood_s, t_s)
