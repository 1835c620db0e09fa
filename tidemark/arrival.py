"""One sample a subscriber got, as a part's handler receives it from the bus (`tidemark.bus`)."""

from typing import NamedTuple

from schemas import Message, keys


class Arrival(NamedTuple):
    """One sample from a subscriber, as the handler receives it."""

    kind: str
    """What the subscriber was declared for (the shell's own label, e.g. ``"sensor"``)."""
    key: str
    payload: bytes
    arrived_ns: int
    """`time.perf_counter_ns()` when the callback ran."""
    deleted: bool = False
    """A liveliness token went away (liveliness subscribers only)."""
    message: Message | None = None
    """The payload decoded and validated in the callback (subscribers given a message type)."""


def key_names_car(arrival: Arrival, car_id: int) -> bool:
    """Whether a per-car message's ``car_id`` is the car its key names (``.../car/<id>/...``)."""
    try:
        return keys.car_id_from_key(arrival.key) == car_id
    except ValueError:
        return False
