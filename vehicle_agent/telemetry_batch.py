"""An agent's telemetry rows on their way out: batched, spread over the ticks across cars, and
never sent as a burst of many batches at once (docs/processes.md, "Threads and queues")."""

from __future__ import annotations

import math
import time

from schemas.car import MAX_SAMPLES


class TelemetryBatch:
    """The fields of the TelemetrySamples not yet sent, and when the next batch is due.

    A batch is due at `batch` rows; the first is shorter by a share that depends on the car
    (`1 + car_id % batch` rows), so the cars' batches reach the world spread over the ticks
    instead of all at the same one. A full batch waits while the last went less than `gap_s`
    ago (an agent answering a backlog of samples sends one longer batch, not many at once),
    until it holds half a message's most samples.
    """

    def __init__(self, car_id: int, batch: int, gap_s: float):
        self.batch = batch
        self.gap_s = gap_s
        self.rows: list[dict] = []
        self._due = 1 + car_id % batch
        self._put_at = -math.inf  # [s monotonic]

    def add(self, row: dict) -> None:
        self.rows.append(row)

    def due(self) -> bool:
        n = len(self.rows)
        return n >= self._due and (
            n >= MAX_SAMPLES // 2 or time.monotonic() - self._put_at >= self.gap_s
        )

    def take(self) -> list[list[dict]]:
        """Every row held, in messages of at most `MAX_SAMPLES`; the next batch due in full."""
        rows, self.rows = self.rows, []
        self._due = self.batch
        self._put_at = time.monotonic()
        return [rows[first : first + MAX_SAMPLES] for first in range(0, len(rows), MAX_SAMPLES)]
