"""Which sensor messages an agent takes (vehicle_agent/sample_order.py), and the gap before one
that its car drove through by its firmware's rules (vehicle_agent/sample_gap.py)."""

import math

import pytest

from vehicle_agent.sample_gap import SampleGap, gap_before
from vehicle_agent.sample_order import SampleOrder

PERIOD_S = 0.02


def lockstep_order() -> SampleOrder:
    return SampleOrder(wall_paced=False)


def test_messages_in_order_are_taken_and_become_the_latest():
    order = lockstep_order()
    assert math.isinf(order.last_t_s)
    for seq in range(3):
        assert order.refusal((seq + 1) * PERIOD_S, seq, PERIOD_S, 0.0) is None
    assert (order.last_seq, order.last_t_s) == (2, pytest.approx(3 * PERIOD_S))
    assert order.sender_restarts == 0


def test_a_message_numbered_and_stamped_at_or_before_the_last_is_stale():
    order = lockstep_order()
    assert order.refusal(0.10, 5, PERIOD_S, 0.0) is None
    assert order.refusal(0.10, 5, PERIOD_S, 0.0) == "samples older than the last"
    assert order.refusal(0.08, 4, PERIOD_S, 0.0) == "samples older than the last"
    assert (order.last_seq, order.last_t_s) == (5, 0.10)


def test_numbering_from_zero_again_but_later_in_time_is_a_restarted_sender():
    order = lockstep_order()
    assert order.refusal(0.10, 5, PERIOD_S, 0.0) is None
    assert order.refusal(0.12, 0, PERIOD_S, 0.0) is None
    assert order.sender_restarts == 1
    assert (order.last_seq, order.last_t_s) == (0, 0.12)


def test_a_message_beyond_the_senders_clock_is_refused_and_never_the_latest():
    order = lockstep_order()
    assert order.refusal(0.10, 5, PERIOD_S, 0.0) is None
    assert order.refusal(100.0, 6, PERIOD_S, 0.0) == "samples ahead of the receiver's clock"
    assert (order.last_seq, order.last_t_s) == (5, 0.10)
    assert order.refusal(0.12, 6, PERIOD_S, 0.0) is None


def test_no_gap_between_consecutive_samples():
    assert gap_before(0.12, 1, PERIOD_S, 0.10, 15, 5) is None


def test_a_short_gap_is_driven_through_turning():
    gap = gap_before(0.10 + 4 * PERIOD_S, 2, PERIOD_S, 0.10, 15, 5)
    assert gap == SampleGap(missed=3, driven=3, turned=3, stood_s=0.0, standing=0)


def test_past_the_turn_timeout_straight_on_and_past_the_command_timeout_standing():
    # 19 periods missed: 5 turning, then 10 more straight (15 in all), then 4 standing
    gap = gap_before(0.10 + 20 * PERIOD_S, 3, PERIOD_S, 0.10, 15, 5)
    assert gap is not None
    assert (gap.missed, gap.driven, gap.turned, gap.standing) == (19, 15, 5, 3)
    assert gap.stood_s == pytest.approx(4 * PERIOD_S)
