"""Floods on a convoy run's keys (issue 15): real processes, a real router.

10,000 payloads on each of car 1's subscribed keys — its samples, its commands, its telemetry
and its peer states, which every agent reads — in about a second of a lockstep convoy3 run:
invalid ones (`tidemark.flood.junk_payloads`; on the station's keys — car 1's crossings, the
true poses — and the fleet's shared ones — camera frames, e-stop, boundary estimate — too),
or valid ones that lie (`tidemark.flood.lying_payloads`: stamped far ahead, numbered near
2⁵³, in another car's name; before receivers held reports to their clocks, such peer states
evicted the real ones and stopped the convoy for good); both on every key of cars 2 and 3 as
well. Afterwards every part has lived to the end and left on its own
(no SIGKILL), every payload is counted by every part that reads its key — as invalid, shed or
refused, none believed — and the cars are on the tape and driving along it from 2 s after the
flood's end.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from test_fleet import host_stall, say_run_again

from benchmarks.bus_flood import (
    ALL_READERS,
    CAR_TOPICS,
    CONVOY3,
    FLEET,
    READERS,
    REALTIME_S,
    counted,
    flood_run,
    readers_of,
)
from benchmarks.common import StealMeter
from deploy.rate_limits import realtime_limits_hz
from deploy.suite_figures import OFF_EDGE_M
from scenario.model import load_scenario
from sim_world.build import build_surface
from tidemark.trust import TELEMETRY_BEHIND_S

PER_KEY = 10_000
FLOOD_AT_S = TELEMETRY_BEHIND_S + 1.0
"""After the receivers' widest bound behind their clock: the replayed lies (stamped at 0.1 s
and 1 s) are then refused as behind it."""
DURATION_S = 16.0
SETTLE_S = 2.0


@pytest.mark.process
def test_a_flood_on_every_key_a_part_reads_is_counted_and_the_convoy_tracks_on(tmp_path):
    run = flood_run(
        tmp_path,
        per_key=PER_KEY,
        flood_at_s=FLOOD_AT_S,
        duration_s=DURATION_S,
        topics=tuple(ALL_READERS),
    )
    assert_ended_cleanly(run)
    assert "--rate-limit" not in _router_command(run)  # lockstep: faster than the wall clock
    assert len(run["sent"]) == len(ALL_READERS)
    parts = run["metrics"]["processes"]
    for topic, readers in ALL_READERS.items():
        for part, kind in readers.items():
            health = parts[part]
            got = health["invalid_by_kind"].get(kind, 0) + health["shed_by_kind"].get(kind, 0)
            assert got == PER_KEY, (topic, part, health)
    assert_tracking_after(run, tmp_path)


@pytest.mark.process
def test_a_flood_on_every_key_of_the_other_cars_is_counted_and_the_convoy_tracks_on(tmp_path):
    """Cars 2 and 3 as car 1 above: car 2 follows car 1 and leads car 3, car 3 leads no one,
    so each agent reads a peer key in another role."""
    run = flood_run(
        tmp_path,
        per_key=PER_KEY,
        flood_at_s=FLOOD_AT_S,
        duration_s=DURATION_S,
        topics=CAR_TOPICS,
        flooded_cars=(2, 3),
    )
    assert_ended_cleanly(run)
    assert len(run["sent"]) == 2 * len(CAR_TOPICS)
    assert set(run["sent"].values()) == {PER_KEY}
    expected: Counter[tuple[str, str]] = Counter()
    for car in (2, 3):
        for topic in CAR_TOPICS:
            for part, kind in readers_of(topic, car).items():
                expected[(part, kind)] += PER_KEY
    parts = run["metrics"]["processes"]
    for (part, kind), n in expected.items():
        health = parts[part]
        got = health["invalid_by_kind"].get(kind, 0) + health["shed_by_kind"].get(kind, 0)
        assert got == n, (part, kind, got, n)
    assert_tracking_after(run, tmp_path)


@pytest.mark.process
@pytest.mark.parametrize("cars", [(1,), (2, 3)], ids=["car 1", "cars 2 and 3"])
def test_a_flood_of_lies_on_every_key_of_a_car_is_refused_and_the_convoy_tracks_on(tmp_path, cars):
    run = flood_run(
        tmp_path,
        per_key=PER_KEY,
        flood_at_s=FLOOD_AT_S,
        duration_s=DURATION_S,
        lies=True,
        flooded_cars=cars,
    )
    assert_ended_cleanly(run)
    assert len(run["sent"]) == len(READERS) * len(cars)
    parts = run["metrics"]["processes"]
    expected: Counter[str] = Counter()
    for car in cars:
        for topic in READERS:
            for part in readers_of(topic, car):
                expected[part] += PER_KEY
    for part, n in expected.items():
        health = parts[part]
        assert health["messages_invalid"] == 0, (part, health)
        # Each lie refused or shed; a real message may be shed behind them (non-essential
        # queues keep their newest), hence the slack.
        refused = health["messages_dropped"] + health["messages_shed"]
        assert n <= refused <= n + n // 100, (part, health)
    assert parts["world"]["messages_clamped"] == 0  # no 20 m/s command got as far as that
    assert_tracking_after(run, tmp_path)


@pytest.mark.process
@pytest.mark.realtime
def test_a_realtime_flood_on_a_cars_keys_is_held_at_the_router_and_the_convoy_tracks_on(tmp_path):
    """On the wall clock a flood reaches the parts as fast as it is sent unless the router holds
    it: `tidemark run` caps each session's puts on each car key (deploy/rate_limits.py). Before
    the cap, 40,000 payloads in 0.4 s left every car 20-60 cm off the edge to the run's end."""
    realtime_flood_that_tracks(
        tmp_path,
        _held_at_the_router,
        per_key=PER_KEY,
        flood_at_s=8.0,
        duration_s=REALTIME_S,
        clock="realtime",
    )


def _held_at_the_router(run: dict) -> None:
    assert_ended_cleanly(run)
    assert "--rate-limit" in _router_command(run)
    limits = realtime_limits_hz(load_scenario(CONVOY3, []), FLEET)
    for part, n in counted(run).items():
        # What got past the router: a cap's worth, per key read, over the time the flood took
        # to arrive (the flooder's puts wait in its queue and the router's, so longer than
        # the put loop: the part's first to last refusal, plus the link's jitter).
        health = run["metrics"]["processes"][part]
        window_s = health["last_rejected_unix_s"] - health["first_rejected_unix_s"]
        window_s = max(window_s, run["flood_wall_s"]) + 0.02
        let_through = sum(1 + limits[key] * window_s for key in run["sent"] if _reads(part, key))
        assert n <= let_through, (part, n, let_through, window_s)
    # Car 1's agent reads its samples and the peer states, both capped: before, all 20,000.
    assert counted(run)["agent-1"] < PER_KEY / 4
    # Every payload counted: by each part that reads its key, or by the router that held it
    # back (a real message the cap held back, after a stall, counts there too: the slack).
    capped = run["metrics"]["routers"]["router"]["capped_by_key"]
    assert run["metrics"]["fleet"]["messages_capped"] >= sum(capped.values()) > 0
    for key in run["sent"]:
        topic = key.rsplit("/", 1)[-1]
        for part, kind in ALL_READERS[topic].items():
            health = run["metrics"]["processes"][part]
            got = health["invalid_by_kind"].get(kind, 0) + health["shed_by_kind"].get(kind, 0)
            total = got + capped.get(key, 0)
            assert PER_KEY <= total <= PER_KEY + PER_KEY // 100, (key, part, got, capped)


@pytest.mark.process
@pytest.mark.realtime
def test_a_realtime_flood_of_lies_is_refused_or_held_at_the_router_and_the_convoy_tracks_on(
    tmp_path,
):
    """The lies of the lockstep test on the wall clock: each is refused or shed by every part
    that reads its key, or held back by the router's cap (and counted there), and the convoy
    tracks on from 2 s after the flood (before the cap: 6 % deadline misses, one lost event a
    car)."""
    realtime_flood_that_tracks(
        tmp_path,
        _lies_refused_or_held,
        per_key=PER_KEY,
        flood_at_s=8.0,
        duration_s=REALTIME_S,
        clock="realtime",
        lies=True,
    )


def _lies_refused_or_held(run: dict) -> None:
    assert_ended_cleanly(run)
    capped = run["metrics"]["routers"]["router"]["capped_by_key"]
    parts = run["metrics"]["processes"]
    expected: dict[str, int] = {}
    for key in run["sent"]:
        for part in READERS[key.rsplit("/", 1)[-1]]:
            expected[part] = expected.get(part, 0) + PER_KEY - capped.get(key, 0)
    for part, n in expected.items():
        health = parts[part]
        assert health["messages_invalid"] == 0, (part, health)
        refused = health["messages_dropped"] + health["messages_shed"]
        assert n <= refused <= n + 2 * PER_KEY // 100, (part, n, health)
    assert parts["world"]["messages_clamped"] == 0


REALTIME_TRIES = 2


def realtime_flood_that_tracks(tmp_path: Path, check, **flood) -> None:
    """A realtime flood run, `check(run)` of what its parts counted, then the convoy on the edge
    after it. Run once more only when a measured host stall explains a car off the edge
    (`host_stall`, the rule of tests/test_fleet.py's realtime run): a stall of the virtual
    machine's host makes the cars miss their deadlines, and says nothing of the router's cap."""
    for attempt in range(1, REALTIME_TRIES + 1):
        out = tmp_path / f"try-{attempt}"
        out.mkdir()
        steal = StealMeter()
        run = flood_run(out, **flood)
        stolen = steal.percent()
        check(run)
        try:
            assert_tracking_after(run, out, duration_s=REALTIME_S)
            return
        except AssertionError:
            cars = run["metrics"]["cars"]
            misses = {c: car.get("deadline_misses") or 0 for c, car in cars.items()}
            stall = host_stall(stolen, misses)
            if stall is None or attempt == REALTIME_TRIES:
                raise
            say_run_again(f"realtime flood run {attempt} is run once more: {stall}")


def _router_command(run: dict) -> list[str]:
    (router,) = [p for p in run["manifest"]["processes"] if p["role"] == "router"]
    return router["command"]


def _reads(part: str, key: str) -> bool:
    return part in ALL_READERS[key.rsplit("/", 1)[-1]]


def assert_ended_cleanly(run: dict) -> None:
    assert run["exit_code"] == 0, run["output"][-3000:]

    manifest = run["manifest"]
    assert manifest["outcome"] == "finished"
    for child in manifest["processes"]:
        assert child["exit_code"] == 0 and not child["killed_after_grace"], child

    parts = run["metrics"]["processes"]
    assert set(run["sent"].values()) == {PER_KEY}
    for name, health in parts.items():
        ends = (
            health["messages_received"]
            + health["messages_invalid"]
            + health["messages_shed"]
            + health["messages_unhandled"]
        )
        assert health["messages_arrived"] == ends, (name, health)
        assert health["handler_errors"] == 0, (name, health)


def assert_tracking_after(run: dict, out: Path, duration_s: float = DURATION_S) -> None:
    # From SETTLE_S after the flood's end every car holds the edge (never more than OFF_EDGE_M
    # from it) and moves along it.
    scenario = load_scenario(CONVOY3, seed=3, duration_s=duration_s)
    surface = build_surface(scenario)
    table = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    after = table["t"] >= run["flood_ended_s"] + SETTLE_S
    assert np.count_nonzero(after) > 0
    for car in (1, 2, 3):
        rows = table[after & (table["car"] == car)]
        signed, arc = surface.locate(np.stack([rows["x"], rows["y"]], axis=-1))
        fleet = run["metrics"]["fleet"]
        why = (car, np.abs(signed).max(), run["metrics"]["cars"][str(car)], fleet["world_stalls"])
        assert np.all(np.abs(signed) < OFF_EDGE_M), why
        length = surface.curve.length_m
        moved_m = np.sum((np.diff(arc) + 0.5 * length) % length - 0.5 * length)
        window_s = rows["t"][-1] - rows["t"][0]
        assert moved_m > 0.5 * scenario.convoy.speed_low * window_s, (car, moved_m)
    assert all(c["lost_events"] == 0 for c in run["metrics"]["cars"].values())
