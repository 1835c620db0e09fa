"""Messages that run the fleet: the lockstep clock, agents' answers to it, and the e-stop.

Keys (schemas.keys): ``tidemark/<fleet>/clock``, ``tidemark/<fleet>/camera/tick_done``,
``tidemark/<fleet>/estop``.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from schemas.base import Count, Message, NonNegative, Positive


class ClockTick(Message):
    """The world is at ``sim_time_s`` and will advance by ``dt_s`` once every live agent has
    answered this tick with its `Command` (``for_tick``) (lockstep clock; world → everyone).

    ``camera_frames`` is how many camera frames the base station had published for delivery by
    this tick (indices below it): an agent applies them all before this tick's sensor samples,
    which makes a separate-process run deterministic whatever order its messages arrive in.
    """

    tick: Count = Field(description="tick index, from 0, +1 per world step [tick]")
    sim_time_s: NonNegative = Field(
        description="world's simulated time at this tick [s; world's sim clock]"
    )
    dt_s: Positive = Field(description="length of the step that follows [s; world's sim clock]")
    camera_frames: Count | None = Field(
        default=None,
        description="camera frames published for delivery by this tick (frame indices below "
        "this); null when no base station answers the clock [frames]",
    )


class TickDone(Message):
    """The base station has published every camera frame due by the next tick (lockstep clock;
    base station → world). The cars answer a tick with their `Command` instead."""

    tick: Count = Field(description="tick answered, the `TruthPoses` tick it responds to [tick]")
    camera_frames: Count = Field(
        description="camera frames published so far: the next frame's index [frames]"
    )


class EStop(Message):
    """Emergency stop: while engaged, every car stops and ignores commands (anyone → everyone).

    Receivers keep the latest by ``sim_time_s``/``seq``; releasing takes ``engaged = false``.
    """

    source: Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]+$", max_length=64)] = Field(
        description="who sent it, e.g. 'operator', 'world', 'car-3' [name; [A-Za-z0-9_-]+]"
    )
    reason: Annotated[str, Field(max_length=256)] = Field(
        description="why, for people reading logs [text; ≤ 256 characters]"
    )
    engaged: bool = Field(description="true: stop everything; false: release the stop [-]")
