"""Lockstep membership: who the world waits for, and whose reports a car takes, tick by tick.

A part learns that a car's agent joined or left from its liveliness token, at a wall-clock
moment. Under the lockstep clock the run must not depend on that moment (docs/processes.md,
"Joining and leaving"):

- **leaving** takes effect when the token goes: the world is waiting for that car's answer
  at that tick (it waits for every live car), so the tick is fixed by the agent's last answer;
- **joining** takes effect at the first whole second of simulated time after the token
  comes (`JOIN_EVERY_S`). A joining agent declares its token half a second before a whole
  second (`ANNOUNCE_S`) and stays silent until it: the token has 0.5 s of simulated time —
  tens of ticks, however fast they run — to reach the world and the other agents, and every
  part admits the car at the same tick.

Before the run's first tick every token counts at once (the world starts with whoever is
there).
"""

from __future__ import annotations

JOIN_EVERY_S = 1.0
"""A car that joins a running lockstep fleet counts from the next whole multiple of this [s]."""
ANNOUNCE_S = 0.5
"""A joining agent declares itself this long before the second it joins at [s]."""
EXIT_INJECTED = 3
"""Exit code of an agent ended by its own `--exit-at-s` (a drop-out on purpose)."""


def ticks_per_join(dt_s: float) -> int:
    """Ticks between two moments a car can join at."""
    return max(1, round(JOIN_EVERY_S / dt_s))


class Admission:
    """The cars a lockstep part counts as members, tick by tick."""

    def __init__(self, dt_s: float):
        self.every = ticks_per_join(dt_s)
        self.members: set[int] = set()
        self.joining: set[int] = set()
        """Tokens that came during the run, not yet admitted."""

    def arrived(self, car_id: int, running: bool) -> None:
        """A car's token came; `running`: the part has started ticking."""
        if running:
            if car_id not in self.members:
                self.joining.add(car_id)
        else:
            self.members.add(car_id)

    def left(self, car_id: int) -> None:
        """A car's token went: it counts no more, now."""
        self.members.discard(car_id)
        self.joining.discard(car_id)

    def admit(self, tick: int) -> list[int]:
        """At the start of `tick`: the cars that become members now (sorted)."""
        if tick % self.every or not self.joining:
            return []
        admitted = sorted(self.joining)
        self.members.update(admitted)
        self.joining.clear()
        return admitted


class Appearance:
    """When an agent is in the fleet: from the start, or from `join_at_s` of simulated time
    (its token declared `ANNOUNCE_S` before, silent until then); until the end, or until it
    ends its process at `exit_at_s` (a drop-out, made reproducible: `tidemark run
    --agent-outage`)."""

    def __init__(self, dt_s: float, join_at_s: float | None = None, exit_at_s: float | None = None):
        if join_at_s is not None and join_at_s % JOIN_EVERY_S:
            raise ValueError(f"a car joins at a whole second, not at {join_at_s} s")
        self.join_at_s = join_at_s
        self.exit_at_s = exit_at_s
        self._half_step_s = dt_s / 2

    def announces(self, t_s: float) -> bool:
        """Whether the token is due by the sample at `t_s`."""
        return self.join_at_s is None or t_s > self.join_at_s - ANNOUNCE_S - self._half_step_s

    def acts(self, t_s: float) -> bool:
        """Whether the agent answers the sample at `t_s`."""
        return self.join_at_s is None or t_s > self.join_at_s - self._half_step_s

    def exits(self, t_s: float) -> bool:
        """Whether the agent ends at the sample at `t_s`, before answering it."""
        return self.exit_at_s is not None and t_s > self.exit_at_s - self._half_step_s
