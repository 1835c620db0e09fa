"""Numbers on the command line, checked the way a scenario checks its values.

Each option that takes a number names its type here: finite, inside its range, or argparse
reports ``--OPTION: expected …, got …`` and the command exits 2 (`deploy.cli`). The scenario's
own options (``--seed``, ``--duration``, ``--cars``) are checked by the scenario, which names them
the same way.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import NamedTuple


def _number(
    kind: type, what: str, low: float, high: float = math.inf, low_open: bool = False
) -> Callable[[str], float | int]:
    def parse(text: str) -> float | int:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        below = value <= low if low_open else value < low
        if not math.isfinite(value) or below or value > high:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    parse.__name__ = what  # argparse names the type in its own messages
    return parse


seconds = _number(float, "a finite number of seconds > 0", 0.0, low_open=True)
"""A wait, a timeout or a duration [s]: finite and positive."""
seconds_or_none = _number(float, "a finite number of seconds >= 0", 0.0)
"""A wait that may be left out: finite, 0 or more (0: do not wait at all)."""
scale = _number(float, "a finite factor > 0", 0.0, low_open=True)
"""A multiplier of a scenario quantity: finite and positive."""
tcp_port = _number(int, "a TCP port 1..65535", 1, 65535)
"""A port to listen on or connect to; 0 ("any port") is not one: say nothing to get a free one."""
baud_rate = _number(int, "a baud rate 50..4000000", 50, 4_000_000)
"""A serial line's speed [bit/s]: the range POSIX termios and USB radios offer."""
car_id = _number(int, "a car id >= 1", 1)
"""A scenario car's id."""
whole_seconds = _number(int, "a whole number of seconds >= 1", 1)
"""A moment a car joins a running lockstep fleet at (tidemark/membership.py) [s]."""


class Outage(NamedTuple):
    """``--agent-outage CAR:FROM[-UNTIL]``: car's agent ends at FROM; another joins at UNTIL."""

    car_id: int
    exit_at_s: float
    join_at_s: int | None


def agent_outage(text: str) -> Outage:
    """CAR:FROM or CAR:FROM-UNTIL, FROM seconds > 0, UNTIL a whole second >= FROM + 1 [s]."""
    what = "CAR:FROM or CAR:FROM-UNTIL (a car id, seconds > 0, a whole second >= FROM + 1)"
    try:
        car, _, span = text.partition(":")
        start, _, end = span.partition("-")
        outage = Outage(car_id(car), seconds(start), whole_seconds(end) if end else None)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if outage.join_at_s is not None and outage.join_at_s < outage.exit_at_s + 1.0:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return outage


agent_outage.__name__ = "CAR:FROM[-UNTIL]"
