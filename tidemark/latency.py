"""`LatencyLog`: durations a process measured of its own work, summarized for its part report.

The durations are counted in logarithmic bins 1 % wide rather than kept: a part that runs for
hours keeps the same few kilobytes (two durations a step in a list grew an agent by about
0.2 MB a minute). A percentile is read back within half a bin, 0.5 %, of the nearest-rank
percentile of the durations themselves; the count and the maximum are exact.
"""

from __future__ import annotations

import math

import numpy as np

SMALLEST_NS = 1_000
"""Durations up to this [ns] share the first bin (1 µs)."""
BIN_RATIO = 1.01
"""Each bin's upper edge over its lower one."""
BINS = 1 + math.ceil(math.log(1e11 / SMALLEST_NS) / math.log(BIN_RATIO))
"""Up to 100 s; longer ones share the last bin (their maximum is still exact)."""
_LOG_RATIO = math.log(BIN_RATIO)


class LatencyLog:
    """Durations [ns], as ``latency_*`` figures in milliseconds, in bounded memory."""

    def __init__(self) -> None:
        self.counts = np.zeros(BINS, dtype=np.int64)
        self.samples = 0
        self.smallest_ns = math.inf
        self.largest_ns = 0

    def add(self, ns: int) -> None:
        index = 0 if ns <= SMALLEST_NS else 1 + int(math.log(ns / SMALLEST_NS) / _LOG_RATIO)
        self.counts[min(index, BINS - 1)] += 1
        self.samples += 1
        self.smallest_ns = min(self.smallest_ns, ns)
        self.largest_ns = max(self.largest_ns, ns)

    def percentile_ns(self, q: float) -> float:
        """The `q`-th percentile (0–100, nearest rank) within 0.5 %: its bin's geometric
        middle, kept within the smallest and largest duration."""
        rank = max(1, math.ceil(q / 100 * self.samples))
        index = int(np.searchsorted(np.cumsum(self.counts), rank))
        middle = SMALLEST_NS * BIN_RATIO ** (index - 0.5) if index else SMALLEST_NS
        return min(max(middle, self.smallest_ns), self.largest_ns)

    def summary(self, prefix: str = "latency") -> dict[str, float | int]:
        """``<prefix>_samples`` and, when there are any, ``<prefix>_p50_ms``, ``_p99_ms``,
        ``_max_ms``."""
        if not self.samples:
            return {f"{prefix}_samples": 0}
        return {
            f"{prefix}_samples": self.samples,
            f"{prefix}_p50_ms": self.percentile_ns(50) / 1e6,
            f"{prefix}_p99_ms": self.percentile_ns(99) / 1e6,
            f"{prefix}_max_ms": self.largest_ns / 1e6,
        }
