"""Messages that run the fleet: the lockstep clock and the e-stop.

Keys (schemas.keys): ``tidemark/<fleet>/clock``, ``tidemark/<fleet>/estop``.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from schemas.base import Count, Message, NonNegative, Positive


class ClockTick(Message):
    """The world is at ``sim_time_s`` and will advance by ``dt_s`` once every live agent has
    answered this tick with its `Command` (lockstep clock; world → whoever follows the run, e.g.
    ``tidemark status``; an agent takes its tick from its `SensorSamples`)."""

    tick: Count = Field(description="tick index, from 0, +1 per world step [tick]")
    sim_time_s: NonNegative = Field(
        description="world's simulated time at this tick [s; world's sim clock]"
    )
    dt_s: Positive = Field(description="length of the step that follows [s; world's sim clock]")


class EStop(Message):
    """Emergency stop: while engaged, every car stops and ignores commands (anyone → everyone).

    Each receiver keeps, per ``source``, the highest ``seq`` it took (the sender's own monotonic
    counter; ``sim_time_s`` orders nothing) and refuses older ones; a source releases only its
    own stop (``engaged = false``): the fleet is stopped while any source holds one
    (tidemark/estop_latch.py).
    """

    source: Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]+$", max_length=64)] = Field(
        description="who sent it, e.g. 'operator', 'world', 'car-3' [name; [A-Za-z0-9_-]+]"
    )
    reason: Annotated[str, Field(max_length=256)] = Field(
        description="why, for people reading logs [text; ≤ 256 characters]"
    )
    engaged: bool = Field(description="true: stop everything; false: release the stop [-]")
