"""A process's own stalls, seen by a thread that does nothing but sleep.

A thread that sleeps `PERIOD_S` at a time and wakes much later than that was stopped with the
whole process (SIGSTOP, a debugger, a suspended VM) or starved by the machine; a busy thread
of the same process, which hands the interpreter over every half millisecond
(`tidemark.bus.SWITCH_INTERVAL_S`), does not delay it. The world uses it to tell its own
outage from its parts': liveliness tokens that go while it stands, or just after, went with
its own link to the router (docs/processes.md, "A world that stands").
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable

PERIOD_S = 0.05
"""How long the watching thread sleeps at a time [s wall]."""
STALL_S = 0.5
"""A wake this much later than the last is a stall of the process's own [s wall]."""
AFTER_S = 1.0
"""How long after a stall ended a token that goes is still taken for the stall's [s wall]."""

log = logging.getLogger(__name__)


class StallWatch:
    """Watches, from a thread of its own between `start` and `stop`, for stalls of the whole
    process; `stalls` lists them (the sim time `now_s` gave when each was seen, and how long
    it lasted on the wall clock)."""

    def __init__(self, now_s: Callable[[], float]):
        self._now_s = now_s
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
        return now - self._woke > STALL_S or now - self._ended < AFTER_S

    def _watch(self) -> None:
        while not self._stop.wait(PERIOD_S):
            now = time.monotonic()
            stood_s = now - self._woke
            self._woke = now
            if stood_s > STALL_S:
                self._ended = now
                t_s = self._now_s()
                self.stalls.append({"sim_time_s": round(t_s, 6), "wall_s": round(stood_s, 3)})
                log.warning(
                    "the world stood %.1f s at t = %.2f s (its process stopped, or the "
                    "machine); parts whose tokens go now were cut off from it, not gone",
                    stood_s,
                    t_s,
                )
