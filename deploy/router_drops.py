"""Counting the puts the router's rate caps drop (docs/processes.md, "Under the realtime clock
the router holds a flood back").

Zenoh's downsampling interceptor drops a session's put beyond its rule's rate and counts it
nowhere the Python API can read: the wheel is built without Zenoh's `stats` feature (its
admin space's `router/metrics` holds the build version alone). It does log each drop, at trace
level under one target, `DROP_TARGET`, as "Message dropped by the downsampling interceptor:
Push(<key>) from:<session>", on standard output (where Zenoh's log goes). So a router with
caps turns that target's trace on (`log_filter`), reads its own standard output through a pipe
(`OutputTap`), counts the drops per key (`DropCounter`), and passes every byte on to where it
went before.
"""

from __future__ import annotations

import os
import re
import sys
import threading
from collections import Counter

DROP_TARGET = "zenoh::net::routing::interceptor::downsampling"
DROP_LINE = re.compile(rb"dropped by the downsampling interceptor: \w+\(([^)\s]*)\)")
READ_BYTES = 1 << 16
TAP_CLOSE_S = 2.0
"""Longest wait for the tap's thread to pass on what is left in the pipe [s]."""


def log_filter(existing: str | None) -> str:
    """``RUST_LOG`` for a router with caps: the user's own filter, if any, plus trace on the
    drops' target alone."""
    ours = f"{DROP_TARGET}=trace"
    return f"{existing},{ours}" if existing else ours


class DropCounter:
    """Drops per key in a log read in chunks (a line may be split between two)."""

    def __init__(self):
        self.by_key: Counter[str] = Counter()
        self._tail = b""

    def feed(self, chunk: bytes) -> None:
        data = self._tail + chunk
        cut = data.rfind(b"\n") + 1
        self._tail = data[cut:]
        for match in DROP_LINE.finditer(data, 0, cut):
            self.by_key[match.group(1).decode(errors="replace")] += 1

    def finish(self) -> None:
        """The log has ended: count a last line without its newline."""
        self.feed(b"\n")

    @property
    def total(self) -> int:
        return sum(self.by_key.values())


class OutputTap:
    """This process's standard output (fd 1) through a pipe: a thread writes every byte on to
    where fd 1 went before and feeds it to `counter`. `close` puts fd 1 back."""

    FD = 1

    def __init__(self, counter: DropCounter):
        self.counter = counter
        self._saved = os.dup(self.FD)
        read_end, write_end = os.pipe()
        os.dup2(write_end, self.FD)
        os.close(write_end)
        self._read_end = read_end
        self._thread = threading.Thread(target=self._pump, name="output-tap", daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        while chunk := os.read(self._read_end, READ_BYTES):
            view = memoryview(chunk)
            while view:
                view = view[os.write(self._saved, view) :]
            self.counter.feed(chunk)

    def close(self) -> None:
        """Put fd 1 back (which closes the pipe's writing end) and let the thread finish."""
        sys.stdout.flush()
        os.dup2(self._saved, self.FD)
        self._thread.join(TAP_CLOSE_S)
        if not self._thread.is_alive():
            os.close(self._read_end)
            self.counter.finish()
        os.close(self._saved)
