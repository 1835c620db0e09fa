"""Which parts the world counts in its fleet, from their liveliness tokens, and the joins and
leaves it books (``presence_events`` in metrics.json, events in the recording).

Under the lockstep clock a car whose token comes during the run is a member from the next whole
second (`tidemark.membership.Admission`), its event then. A token that goes while the world
itself stood (its process or the machine stopped) was cut off from the world, not gone: the part
stays counted in, and is booked as gone, from when its token went, only if it has not come back
`CUT_OFF_S` later.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from sim_world.run_log import Presence
from tidemark.arrival import Arrival
from tidemark.membership import Admission
from tidemark.stall_watch import StallWatch

log = logging.getLogger(__name__)

CUT_OFF_S = 3.0
"""A part whose token went with the world's own stall and has not come back this long after
[s wall] is booked as gone, from when its token went."""


class WorldPresence:
    """The fleet's parts as the world sees them; `on_event(part, event, tick, t_s)` hears each
    event it books."""

    def __init__(
        self,
        fleet: str,
        dt_s: float,
        lockstep: bool,
        stall_watch: StallWatch,
        last_step_s: Callable[[], float],
        on_event: Callable[[str, str, int, float], None] | None = None,
    ):
        self.fleet = fleet
        self.lockstep = lockstep
        self.tokens = Presence()
        self.admission = Admission(dt_s)
        """Lockstep: the cars whose answers a tick waits for (tidemark/membership.py)."""
        self.cut_off: dict[str, tuple[float, float]] = {}
        """Parts whose token went with a stall of the world's own: (sim time, wall time)."""
        self.events: list[dict] = []
        self.on_event = on_event
        self._stall_watch = stall_watch
        self._last_step_s = last_step_s

    def members(self) -> set[int]:
        """The cars the world counts as in the fleet: admitted ones under lockstep."""
        return self.admission.members if self.lockstep else self.tokens.cars

    def on_token(self, arrival: Arrival, tick: int) -> None:
        """A part's liveliness token came or went (the world at `tick`; −1 before the run)."""
        part = self.tokens.update(arrival, self.fleet)
        if part is None:
            return
        car = part.removeprefix("car/")
        running = tick >= 0
        if running and self._cut_off_or_back(part, arrival.deleted, tick):
            return
        if car.isdigit():
            if arrival.deleted:
                self.admission.left(int(car))
            else:
                self.admission.arrived(int(car), running)
                if self.lockstep and running:
                    return
        if running:
            self.event(part, "left" if arrival.deleted else "joined", tick)

    def admit(self, tick: int, t_s: float) -> None:
        """Lockstep: the cars that become members at `tick` join then."""
        for car in self.admission.admit(tick):
            self.event(f"car/{car}", "joined", tick, t_s)

    def _cut_off_or_back(self, part: str, deleted: bool, tick: int) -> bool:
        """A token that went with the world's own stall ("out of reach": the part is still
        counted in, under lockstep too), or one that came back after it ("back in reach");
        False for any other."""
        if deleted and self._stall_watch.was_away():
            self.cut_off[part] = (self._last_step_s(), time.monotonic())
            self.event(part, "out of reach", tick)
            return True
        if not deleted and part in self.cut_off:
            del self.cut_off[part]
            self.event(part, "back in reach", tick)
            return True
        return False

    def settle_cut_off(self, tick: int) -> None:
        """Book a part cut off by the world's stall that has not come back within
        `CUT_OFF_S` as gone, from when its token went."""
        if not self.cut_off:
            return
        now = time.monotonic()
        for part, (t_s, wall_s) in list(self.cut_off.items()):
            if now - wall_s > CUT_OFF_S:
                del self.cut_off[part]
                car = part.removeprefix("car/")
                if car.isdigit():
                    self.admission.left(int(car))
                self.event(part, "left", tick, t_s)

    def event(self, part: str, event: str, tick: int, t_s: float | None = None) -> None:
        """A part joined or left mid-run (at the last step logged unless `t_s`)."""
        if t_s is None:
            t_s = self._last_step_s()
        self.events.append({"sim_time_s": float(t_s), "tick": tick, "part": part, "event": event})
        log.warning("%s %s at t = %.2f s", part, event, t_s)
        if self.on_event is not None:
            self.on_event(part, event, tick, float(t_s))
