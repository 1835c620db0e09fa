"""Samples that never reached an agent (lost on a radio link), and how its car drove through
them by its firmware's rules (docs/radio.md): on with its last command for at most the car's
turn timeout, then straight on up to its command timeout; then it stood still."""

from __future__ import annotations

from typing import NamedTuple


class SampleGap(NamedTuple):
    """The samples missed before a message, as `AgentCore.on_missed` takes them."""

    missed: int
    """Sample periods with no sample [count ≥ 1]."""
    driven: int
    """... of them driven, on dead reckoning [count]."""
    turned: int
    """... the first of those with the last command's turn [count]."""
    stood_s: float
    """Then stood still this long [s]."""
    standing: int
    """... and stands on for this many of the message's own samples [count]."""


def gap_before(
    first_t_s: float,
    n_samples: int,
    period_s: float,
    last_acted_t_s: float,
    max_coast_samples: int,
    max_turn_samples: int,
) -> SampleGap | None:
    """The gap between the last sample acted on (at `last_acted_t_s` [s]) and a message of
    `n_samples` samples `period_s` apart, the first at `first_t_s` [s]: the car drove on for
    at most `max_coast_samples` periods (its command timeout), the first `max_turn_samples`
    of them turning; None when no sample is missing."""
    missed = round((first_t_s - last_acted_t_s) / period_s) - 1
    if missed <= 0:
        return None
    driven = min(missed, max_coast_samples)
    turned = min(driven, max_turn_samples)
    stood_s = (missed - driven) * period_s
    standing = n_samples if stood_s > 0 else 0
    return SampleGap(missed, driven, turned, stood_s, standing)
