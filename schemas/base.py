"""The building blocks of every message: the model configuration, bounded field types, `Message`.

Every model is frozen, forbids unknown fields, rejects NaN and ±inf, and validates strictly: an
integer field takes no float, bool or string, a string field no bytes (an integer is accepted
where a float is expected). Sequences are tuples, so a message is immutable all the way down; on
the wire (and in the constructor) they are arrays/lists.

Integers stay within what every client can hold: ids in a signed 32-bit int, counters and
sequence numbers within 2**53 − 1 (exact in a JSON/JavaScript number).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

MAX_CAR_ID = 2**31 - 1
"""Largest car id [id]: fits a signed 32-bit integer."""
MAX_COUNT = 2**53 - 1
"""Largest counter, sequence number or tick index [count]: exact as a double."""
ADC_MAX = 1023
"""Largest reading of the 10-bit ADC [ADC counts]."""


def _title(name: str, _info: object) -> str:
    return name  # JSON Schema titles are the field names a client writes, not "Sim Time S"


MODEL_CONFIG = ConfigDict(
    extra="forbid",
    frozen=True,
    allow_inf_nan=False,
    strict=True,
    field_title_generator=_title,
)

CarId = Annotated[int, Field(ge=1, le=MAX_CAR_ID)]
Count = Annotated[int, Field(ge=0, le=MAX_COUNT)]
AdcSample = Annotated[int, Field(ge=0, le=ADC_MAX)]
NonNegative = Annotated[float, Field(ge=0.0)]
Positive = Annotated[float, Field(gt=0.0)]
Side = Annotated[int, Field(ge=-1, le=1)]
"""The side of the boundary a car believes it is on: +1 teal (inside), −1 black (outside), 0 not
decided yet (vehicle_agent.cusum's TEAL/BLACK/UNKNOWN)."""
Role = Literal["lead", "follower"]
Mode = Literal["tracking", "lost", "recovering"]


class Record(BaseModel):
    """A frozen, strictly validated part of a message (a message, or an item in one)."""

    model_config = MODEL_CONFIG


class Message(Record):
    """A top-level message: what one `put` on one key carries.

    Every message says when its sender made it and which of the sender's messages on that key it
    is, so a receiver orders, de-duplicates and stamps by the message, never by arrival.
    """

    sim_time_s: NonNegative = Field(
        description="sender's simulated time when it made this message [s; sender's sim clock]"
    )
    seq: Count = Field(
        description="sender's sequence number on this key, +1 per message, from 0 [count]"
    )
