"""Which sensor messages an agent takes, in order (docs/processes.md).

Samples are taken in order of their ``seq``; one numbered at or below the last is dropped as
stale unless it is also later in time: then its sender started numbering again (a radio bridge
restarted) and it is taken. One stamped beyond the agent's estimate of its sender's clock, or
numbered further ahead than its time allows, is dropped and never becomes the latest
(`tidemark.trust.SampleClock`).
"""

from __future__ import annotations

import math

from tidemark.trust import SampleClock


class SampleOrder:
    """The latest sensor message an agent took, and its estimate of the sender's clock;
    `wall_paced` under the realtime clock."""

    def __init__(self, wall_paced: bool):
        self.clock = SampleClock(wall_paced=wall_paced)
        self.last_seq = -1
        self.last_t_s = -math.inf
        """Time of the last sample taken [s]; -inf before the first."""
        self.sender_restarts = 0
        """Messages taken although numbered at or below the last: their sender restarted."""

    def refusal(self, t_s: float, seq: int, period_s: float, arrived_s: float) -> str | None:
        """Why the message of samples ending at `t_s` [s], numbered `seq`, arrived at
        `arrived_s` [s wall], is not taken (a drop reason); None: it is taken, and is the
        latest from now."""
        refused = self.clock.refusal(t_s, seq, period_s, arrived_s)
        if refused is not None:
            return refused
        if seq <= self.last_seq:
            if t_s <= self.last_t_s:
                return "samples older than the last"
            self.sender_restarts += 1
        self.last_seq = seq
        self.last_t_s = t_s
        self.clock.accept(t_s, seq, arrived_s)
        return None
