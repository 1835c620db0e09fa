"""A part's latency figures (tidemark/latency.py): bounded memory, percentiles within half a
1 % bin of the durations' own nearest-rank percentiles, exact count and maximum."""

from __future__ import annotations

import numpy as np
import pytest

from tidemark.latency import LatencyLog


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_percentiles_are_within_half_a_bin_of_the_durations_own(seed):
    rng = np.random.default_rng(seed)
    ns = np.concatenate(
        [rng.lognormal(np.log(6e5), 0.8, 20_000), rng.uniform(2e7, 9e8, 300), [12.0, 3e11]]
    ).astype(np.int64)
    log = LatencyLog()
    for value in ns:
        log.add(int(value))
    summary = log.summary()
    assert summary["latency_samples"] == len(ns)
    assert summary["latency_max_ms"] == ns.max() / 1e6
    for q in (50, 99):
        exact = np.percentile(ns, q, method="inverted_cdf") / 1e6
        assert summary[f"latency_p{q}_ms"] == pytest.approx(exact, rel=0.005), q


def test_memory_does_not_grow_with_the_durations_counted():
    log = LatencyLog()
    size = log.counts.nbytes
    for value in range(1, 200_000):
        log.add(value * 997)
    assert log.counts.nbytes == size < 20_000 and log.counts.sum() == log.samples == 199_999


def test_one_duration_and_none():
    assert LatencyLog().summary("round_trip") == {"round_trip_samples": 0}
    log = LatencyLog()
    log.add(2_500_000)
    assert log.summary()["latency_p50_ms"] == log.summary()["latency_p99_ms"] == 2.5
