"""`LatencyLog`: durations a process measured of its own work, summarized for its part report."""

from __future__ import annotations

import numpy as np


class LatencyLog:
    """Durations [ns] (the first ``LIMIT`` of them), as ``latency_*`` figures in milliseconds."""

    LIMIT = 10_000_000

    def __init__(self) -> None:
        self.ns: list[int] = []

    def add(self, ns: int) -> None:
        if len(self.ns) < self.LIMIT:
            self.ns.append(ns)

    def summary(self, prefix: str = "latency") -> dict[str, float | int]:
        """``<prefix>_samples`` and, when there are any, ``<prefix>_p50_ms``, ``_p99_ms``,
        ``_max_ms``."""
        if not self.ns:
            return {f"{prefix}_samples": 0}
        ms = np.asarray(self.ns) / 1e6
        return {
            f"{prefix}_samples": len(ms),
            f"{prefix}_p50_ms": float(np.percentile(ms, 50)),
            f"{prefix}_p99_ms": float(np.percentile(ms, 99)),
            f"{prefix}_max_ms": float(ms.max()),
        }
