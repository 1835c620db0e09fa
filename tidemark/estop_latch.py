"""The e-stop as each receiver holds it: one latch per source, ordered by the source's counter.

An `EStop` carries its ``source`` (who sent it) and ``seq``, the sender's own monotonic counter
(`tidemark estop` stamps the host's monotonic clock in microseconds, so two invocations on one
host are ordered; the message's ``sim_time_s`` is not a clock the sender shares with anyone and
orders nothing). A receiver keeps, per source, the highest ``seq`` it took: a message at or
below it is stale (delayed, replayed) and refused. Across sources the receiver goes by arrival,
and a source can release only its own stop: the fleet is stopped while any source holds one.
So a stale release — ``seq`` 0 from the operator, or a release from another source — never
cancels a later engage.
"""

from __future__ import annotations


class EStopLatch:
    """The e-stop state of one receiver."""

    def __init__(self) -> None:
        self.last_seq: dict[str, int] = {}
        self.held_by: set[str] = set()
        self.changes = 0
        """Engages and releases taken that changed the state."""

    @property
    def engaged(self) -> bool:
        return bool(self.held_by)

    def on_stop(self, source: str, seq: int, engaged: bool) -> str | None:
        """Take an e-stop message; why it was refused, or None if taken."""
        last = self.last_seq.get(source)
        if last is not None and seq <= last:
            return "e-stop not newer than the last from its source"
        self.last_seq[source] = seq
        was = self.engaged
        if engaged:
            self.held_by.add(source)
        else:
            self.held_by.discard(source)
        if self.engaged != was:
            self.changes += 1
        return None

    def take(self, stop, health) -> bool:
        """Take an `EStop` message, counting a refused one as dropped in `health` (the bus's
        `Health`); whether it was taken."""
        refused = self.on_stop(stop.source, stop.seq, stop.engaged)
        if refused is not None:
            health.drop(refused)
        return refused is None
