"""What receivers believe of senders (`tidemark.trust`), as pure rules; the processes that use
them are tested in tests/test_receiver.py and tests/test_flood.py."""

from __future__ import annotations

from tidemark.trust import AHEAD_S, SampleClock, report_refusal


def test_a_report_within_the_bounds_of_the_receivers_clock_is_believed():
    assert report_refusal("peer state", 10.0 + AHEAD_S, 10.0, AHEAD_S, AHEAD_S) is None
    assert report_refusal("peer state", 10.0 - AHEAD_S, 10.0, AHEAD_S, AHEAD_S) is None


def test_a_report_stamped_beyond_the_receivers_clock_is_refused():
    refused = report_refusal("telemetry", 10.0 + AHEAD_S + 0.01, 10.0, AHEAD_S, AHEAD_S)
    assert refused == "telemetry ahead of the receiver's clock"


def test_a_report_far_behind_the_receivers_clock_is_refused():
    refused = report_refusal("peer state", 1.0, 10.0, AHEAD_S, AHEAD_S)
    assert refused == "peer state behind the receiver's clock"


def test_a_lie_just_inside_the_bound_does_not_make_the_next_real_report_look_old():
    # Held against the receiver's clock, not the car's last report: after a lie stamped at
    # 10.9 s, the real report of 10.02 s is still believed.
    assert report_refusal("peer state", 10.9, 10.0, AHEAD_S, AHEAD_S) is None
    assert report_refusal("peer state", 10.02, 10.0, AHEAD_S, AHEAD_S) is None


def test_before_the_receiver_has_a_clock_nothing_is_refused():
    assert report_refusal("peer state", 1e9, None, AHEAD_S, AHEAD_S) is None


def test_the_sample_clock_takes_the_first_sample_and_refuses_what_runs_ahead_of_it():
    clock = SampleClock(wall_paced=False)
    assert clock.refusal(1e9, 2**53 - 1, 0.02, 0.0) is None  # nothing to hold it against yet
    clock.accept(1.0, 50, 0.0)
    assert clock.refusal(1.02, 51, 0.02, 0.0) is None
    assert clock.refusal(1.0 + AHEAD_S + 0.02, 52, 0.02, 0.0) is not None
    assert clock.refusal(1.02, 2**53 - 1, 0.02, 0.0) is not None
