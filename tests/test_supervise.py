"""`deploy.launcher._supervise`, the launcher's wait for the world, on its own.

The race it must not lose is a timing one: the world exits after the launcher read it as
running and before it looks at the other children. A real process cannot be made to exit in
that gap on demand, so the world here is a process handle that answers "running" to its first
poll and "exited 0" after — the launcher's only use of it.
"""

from __future__ import annotations

from deploy.launcher import Child, Fleet, _supervise
from deploy.stop_request import StopRequest


class ExitsAfterFirstPoll:
    pid = 4242
    returncode: int | None = None

    def __init__(self) -> None:
        self.polls = 0

    def poll(self) -> int | None:
        self.polls += 1
        if self.polls > 1:
            self.returncode = 0
        return self.returncode


def test_a_world_that_exits_between_two_polls_finishes_the_run_not_degrades_it(tmp_path):
    fleet = Fleet(tmp_path)
    world = Child("world", "world", ["sim"], ExitsAfterFirstPoll())  # type: ignore[arg-type]
    fleet.children.append(world)
    faults: list[dict] = []
    outcome = _supervise(fleet, world, lambda _child: None, StopRequest(), faults=faults)
    assert outcome == "finished" and faults == []
