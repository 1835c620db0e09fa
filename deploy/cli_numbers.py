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
