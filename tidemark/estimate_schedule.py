"""When the fleet's boundary estimate is made, from which crossings, and when the cars take it,
all on the simulated clock, so that a lockstep fleet of processes and the in-process loop steer
by the same estimate at the same tick (docs/estimation.md, "Tied to the tick").

Estimate n (n = 1, 2, ...) is made at n · period from the crossings detected at or before
n · period less two ticks, added in order of detection time and then of the cars' order. Two
ticks is causality across processes: an agent sends a crossing right after its command, on the
same link, so it reaches the station before the truth of the tick after the next, which waits
for that command. Every car takes estimate n at the first tick at or after n · period +
`DELIVERY_S`; under the lockstep clock an agent waits for it there, as for a camera frame. An
estimate with no curve ("none yet": too few crossings) is published all the same, so that an
agent knows it has everything due.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

DELIVERY_S = 0.1
"""From an estimate's making to the tick the cars take it: the station fits at the first truth
at or after n · period (truth comes with the camera's captures, 33 ms apart) and the estimate
crosses the router once [s]."""
CUTOFF_TICKS = 2
"""An estimate rests on the crossings detected this many ticks before it is made or earlier."""
_EPS = 1e-9


@dataclass(frozen=True)
class EstimateSchedule:
    period_s: float
    """Time between estimates [s]."""
    tick_s: float
    """The lockstep tick: the sensor's sample period [s]."""

    def made_at_s(self, n: int) -> float:
        """When estimate n is made [s]."""
        return n * self.period_s

    def cutoff_s(self, n: int) -> float:
        """Estimate n rests on the crossings detected at or before this time [s]."""
        return n * self.period_s - CUTOFF_TICKS * self.tick_s

    def made_by(self, t_s: float) -> int:
        """The newest estimate made by t_s (0: none yet)."""
        return max(0, math.floor(t_s / self.period_s + _EPS))

    def due_by(self, t_s: float) -> int:
        """The newest estimate the cars hold at a tick at t_s (0: none yet)."""
        return max(0, math.floor((t_s - DELIVERY_S) / self.period_s + _EPS))

    def in_time(self, detected_t_s: float, n: int) -> bool:
        """Whether a crossing detected at detected_t_s counts for estimate n."""
        return detected_t_s <= self.cutoff_s(n) + _EPS
