"""When the fleet's estimate is made and taken (tidemark/estimate_schedule.py), the feed that
holds crossings for it (base_station/estimate_feed.py), and the bus call the station drains
its crossings with before it fits (`FleetBus.take_queued`, on a real router)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from zenoh_procs import endpoint, free_loopback_port

from base_station.boundary_estimate import BoundaryEstimator, Crossing, EstimatorSettings
from base_station.estimate_feed import EstimateFeed
from schemas import CrossingEvent, TruthPoses
from tidemark.bus import FleetBus
from tidemark.estimate_schedule import CUTOFF_TICKS, DELIVERY_S, EstimateSchedule
from tidemark.zenoh_config import client_config

SCHEDULE = EstimateSchedule(period_s=1.0, tick_s=0.02)


def test_estimate_n_is_made_at_n_periods_and_taken_a_delivery_time_later():
    assert SCHEDULE.made_by(0.98) == 0 and SCHEDULE.made_by(1.0) == 1
    assert SCHEDULE.made_by(2.9999999999) == 3  # a tick's time summed in floating point
    assert SCHEDULE.due_by(1.0 + DELIVERY_S - 0.02) == 0
    assert SCHEDULE.due_by(1.0 + DELIVERY_S) == 1
    assert SCHEDULE.cutoff_s(2) == pytest.approx(2.0 - CUTOFF_TICKS * 0.02)
    assert SCHEDULE.in_time(1.96, 2) and not SCHEDULE.in_time(1.98, 2)


def circle_crossings(n: int, seed: int) -> list[tuple[float, Crossing]]:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        a = 2.0 * math.pi * k / n
        r = 0.5 + rng.normal(0.0, 0.002)
        t = 0.05 * k
        out.append((t, Crossing(t, r * math.cos(a), r * math.sin(a), 1 + k % 2, 1, 0.003)))
    return out


def estimator() -> BoundaryEstimator:
    return BoundaryEstimator(EstimatorSettings())


def test_the_feed_makes_the_same_estimate_whatever_order_the_crossings_came_in():
    crossings = circle_crossings(140, seed=3)
    ordered = EstimateFeed(estimator(), SCHEDULE, [1, 2])
    shuffled = EstimateFeed(estimator(), SCHEDULE, [1, 2])
    for t, c in crossings:
        ordered.add(t, c)
    for i in np.random.default_rng(0).permutation(len(crossings)):
        shuffled.add(*crossings[i])
    for n in range(1, 8):
        a, b = ordered.make(n), shuffled.make(n)
        assert (a is None) == (b is None), n
        if a is not None:
            np.testing.assert_array_equal(a.x_m, b.x_m)
            np.testing.assert_array_equal(a.y_m, b.y_m)
    assert a is not None  # compared at least once


def test_a_crossing_detected_after_the_cutoff_waits_for_the_next_estimate():
    feed = EstimateFeed(estimator(), SCHEDULE, [1, 2])
    for t, c in circle_crossings(60, seed=1):
        feed.add(t, c)  # detected 0 .. 2.95 s
    feed.make(1)
    assert len(feed.estimator._points) == sum(1 for k in range(60) if 0.05 * k <= 0.96 + 1e-9)
    feed.make(2)
    assert len(feed.estimator._points) == sum(1 for k in range(60) if 0.05 * k <= 1.96 + 1e-9)


@pytest.mark.process
@pytest.mark.timeout(60)
def test_the_bus_hands_over_the_queued_arrivals_of_one_kind_and_keeps_the_rest(processes):
    port = free_loopback_port()
    processes.router(port)
    here = FleetBus.open(client_config(connect=endpoint(port)))
    there = FleetBus.open(client_config(connect=endpoint(port)))
    try:
        here.subscribe("test/crossing/*", "crossing", CrossingEvent)
        here.subscribe("test/truth", "truth", TruthPoses, essential=True)
        senders = {c: there.sender(f"test/crossing/{c}") for c in (1, 2)}
        truth = there.sender("test/truth")
        deadline = time.monotonic() + 10.0
        while not all(s.matched() for s in [*senders.values(), truth]):
            assert time.monotonic() < deadline, "the subscribers were never matched"
            time.sleep(0.01)
        for k, car in enumerate((1, 2, 1)):
            senders[car].put(
                CrossingEvent(sim_time_s=k, seq=k, car_id=car, side=1, crossing_time_s=k)
            )
        truth.put(TruthPoses(sim_time_s=3.0, seq=0, cars=[]))
        while here.queued() < 4:  # no handler yet: everything waits in the queues
            assert time.monotonic() < deadline, f"only {here.queued()} of 4 arrived"
            time.sleep(0.01)
        taken = here.take_queued("crossing")
        assert sorted(a.key for a in taken) == ["test/crossing/1"] * 2 + ["test/crossing/2"]
        assert here.queued() == 1
        handled = []
        here.dispatch_to(lambda arrival: handled.append(arrival.kind))
        while not handled:
            assert time.monotonic() < deadline, "the truth never reached the handler"
            time.sleep(0.01)
        assert handled == ["truth"] and here.queued() == 0
    finally:
        here.close()
        there.close()
