"""The convoy speed law (eq. 7, docs/convoy.md): the law of one car on made-up reports, the
distance along the path on every boundary shape, and whole runs of the convoy3 scenario with
the law off and on."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from deploy.inprocess import InProcessRun, run_in_process
from scenario import boundary as shapes
from scenario.agent_build import build_agent
from scenario.agent_params import AgentParams
from scenario.model import load_scenario
from tidemark.scenario_error import ScenarioError
from vehicle_agent.agent import AgentCore
from vehicle_agent.build import build_convoy, gap_band
from vehicle_agent.convoy import (
    FOLLOWER,
    LEAD,
    ConvoyLaw,
    ConvoyParams,
    PeerReport,
    hysteresis_above,
    hysteresis_below,
)
from vehicle_agent.convoy_member import ConvoyMember
from vehicle_agent.peer_board import REJECT_REASONS, PeerBoard
from vehicle_agent.trail import Odometer, Trail

CONVOY3 = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "convoy3.toml"
PARAMS = ConvoyParams(
    order=(1, 2, 3),
    speed_nominal_mps=0.30,
    speed_low_mps=0.25,
    speed_high_mps=0.36,
    d_critical_m=0.35,
)
FRAME_S = 1.0 / 30.0


# ------------------------------------------------------------------------ one car's law


class Road:
    """Cars on a straight road along +x (progress = x), each at its own constant speed."""

    def __init__(self, start_m: dict[int, float], speed_mps: float | dict[int, float] = 0.3):
        self.start_m = start_m
        self.speed = speed_mps if isinstance(speed_mps, dict) else dict.fromkeys(start_m, speed_mps)

    def x(self, car_id: int, t_s: float) -> float:
        return self.start_m[car_id] + self.speed[car_id] * t_s

    def report(self, car_id: int, t_s: float, alive: bool = True) -> PeerReport:
        x = self.x(car_id, t_s)
        return PeerReport(car_id, t_s, x, 0.0, x, self.speed[car_id], alive)


def drive(members, road: Road, until_s: float, silent=(), dead=(), extra=None, from_s=0.0):
    """Every member updated at each camera frame from from_s to until_s with every other car's
    report; cars in `silent` send nothing, cars in `dead` report themselves not tracking.
    Returns each member's outputs, in time order."""
    outputs = {m.car_id: [] for m in members}
    for k in range(round(from_s / FRAME_S), round(until_s / FRAME_S) + 1):
        t = k * FRAME_S
        reports = [road.report(i, t, alive=i not in dead) for i in road.start_m if i not in silent]
        for m in members:
            own = road.report(m.car_id, t, alive=m.car_id not in dead)
            peers = [r for r in reports if r.car_id != m.car_id]
            if extra is not None:
                peers = extra(t, m.car_id, peers)
            outputs[m.car_id].append(m.update(t, own, peers))
    return outputs


def members(params=PARAMS, ids=None):
    return [ConvoyMember(i, params) for i in (ids or params.order)]


def test_an_open_gap_speeds_up_the_car_behind_and_slows_the_car_ahead():
    lead, follower = members(replace(PARAMS, order=(1, 2)))
    out = drive([lead, follower], Road({1: 0.45, 2: 0.0}), 4.0)
    last_lead, last_follower = out[1][-1], out[2][-1]
    assert last_follower.gap_ahead_m == pytest.approx(0.45, abs=0.01)
    assert last_lead.gap_behind_m == pytest.approx(0.45, abs=0.01)
    assert (last_lead.role, last_follower.role) == (LEAD, FOLLOWER)
    assert last_follower.speed_mps == PARAMS.speed_high_mps
    assert last_lead.speed_mps == PARAMS.speed_low_mps


def test_a_gap_in_the_band_keeps_both_at_the_nominal_speed():
    out = drive(members(replace(PARAMS, order=(1, 2))), Road({1: 0.33, 2: 0.0}), 4.0)
    assert [o.speed_mps for o in out[1][-60:]] == [PARAMS.speed_nominal_mps] * 60
    assert [o.speed_mps for o in out[2][-60:]] == [PARAMS.speed_nominal_mps] * 60


def test_a_gap_below_slow_gap_slows_the_car_behind_below_stop_gap_stops_it():
    params = replace(PARAMS, order=(1, 2))
    lead, follower = members(params)
    out = drive([lead, follower], Road({1: 0.20, 2: 0.0}), 4.0)
    assert out[2][-1].clearance_m == pytest.approx(0.20, abs=0.01)
    assert out[2][-1].speed_mps == params.speed_low_mps
    assert out[1][-1].speed_mps == params.speed_nominal_mps  # the car ahead carries on
    assert follower.stops == 0

    lead, follower = members(params)
    out = drive([lead, follower], Road({1: 0.15, 2: 0.0}), 4.0)
    assert out[2][-1].speed_mps == 0.0
    assert follower.stops == 1  # stopped once, and stayed stopped
    assert out[1][-1].speed_mps == params.speed_nominal_mps


def test_the_stop_releases_only_a_hysteresis_width_above_stop_gap():
    law = ConvoyLaw(PARAMS)
    h, stop = PARAMS.hysteresis_m, PARAMS.stop_gap_m
    states = []
    for gap in [0.3, stop - 0.001, stop + 0.01, stop + h - 0.001, stop + h + 0.001]:
        law.guard_step(gap)
        states.append(law.stopped)
    assert states == [False, True, True, True, False]


def test_hysteresis_no_chatter_across_the_threshold():
    # A gap that wanders ±4 mm around D_critical + h switches eq. 7 on once and never off.
    law = ConvoyLaw(PARAMS)
    on = PARAMS.d_critical_m + PARAMS.hysteresis_m
    gaps = on + 0.004 * np.sin(np.arange(200) * 0.7)
    speeds = []
    for gap in gaps:
        law.law_step(gap, math.nan)
        speeds.append(law.speed_mps)
    changes = np.count_nonzero(np.diff(speeds))
    assert changes == 1 and speeds[-1] == PARAMS.speed_high_mps
    # ... and off only below D_critical − h
    for gap, expected in [(0.31, True), (0.301, True), (0.299, False), (0.39, False)]:
        law.law_step(gap, math.nan)
        assert law.catching_up is expected, gap
    # the same for the guard's slow band around slow_gap
    slow = PARAMS.slow_gap_m
    law = ConvoyLaw(PARAMS)
    states = []
    for gap in slow - 0.001 + 0.004 * np.sin(np.arange(200) * 0.7):
        law.guard_step(gap)
        states.append(law.backing_off)
    assert np.count_nonzero(np.diff(states)) == 0 and states[0]


def test_the_class_follows_the_pure_functions():
    law = ConvoyLaw(PARAMS)
    rng = np.random.default_rng(3)
    c = d = b = s = False
    on, off = PARAMS.d_critical_m + PARAMS.hysteresis_m, PARAMS.d_critical_m - PARAMS.hysteresis_m
    h = PARAMS.hysteresis_m
    for ahead, behind in rng.uniform(0.1, 0.6, (500, 2)):
        law.law_step(ahead, behind)
        law.guard_step(ahead)
        c = hysteresis_above(c, ahead, on, off)
        d = hysteresis_above(d, behind, on, off)
        b = hysteresis_below(b, ahead, PARAMS.slow_gap_m, PARAMS.slow_gap_m + h)
        s = hysteresis_below(s, ahead, PARAMS.stop_gap_m, PARAMS.stop_gap_m + h)
        assert (law.catching_up, law.waiting, law.backing_off, law.stopped) == (c, d, b, s)


def test_no_peer_means_lead_at_the_nominal_speed():
    (alone,) = members(ids=[2])
    out = drive([alone], Road({2: 0.0}), 3.0)[2][-1]
    assert (out.role, out.ahead_id, out.behind_id) == (LEAD, None, None)
    assert out.speed_mps == PARAMS.speed_nominal_mps
    assert math.isnan(out.gap_ahead_m) and math.isnan(out.gap_behind_m)


def test_roles_follow_the_order_not_the_ids():
    params = replace(PARAMS, order=(3, 1, 2))
    out = drive(members(params), Road({3: 0.70, 1: 0.35, 2: 0.0}), 3.0)
    assert out[3][-1].role == LEAD and out[3][-1].behind_id == 1
    assert (out[1][-1].role, out[1][-1].ahead_id, out[1][-1].behind_id) == (FOLLOWER, 3, 2)
    assert (out[2][-1].role, out[2][-1].ahead_id) == (FOLLOWER, 1)


def test_a_stale_peer_is_absent():
    params = replace(PARAMS, order=(1, 2))
    lead, follower = members(params)
    road = Road({1: 0.45, 2: 0.0})
    drive([lead, follower], road, 3.0)
    assert follower.update(3.0, road.report(2, 3.0)).speed_mps == params.speed_high_mps
    # car 1 goes quiet: after stale_after_s car 2 leads on its own
    t = 3.0 + params.stale_after_s - 0.1
    assert follower.update(t, road.report(2, t)).ahead_id == 1
    t = 3.0 + params.stale_after_s + 0.1
    out = follower.update(t, road.report(2, t))
    assert (out.role, out.ahead_id, out.speed_mps) == (LEAD, None, params.speed_nominal_mps)


def test_the_next_car_leads_when_the_lead_drops_out_and_hands_back_when_it_returns():
    road = Road({1: 0.70, 2: 0.35, 3: 0.0})
    cars = members()
    drive(cars, road, 3.0)
    # car 1 is recovering (its reports say it is not tracking)
    out = drive(cars, road, 5.0, dead={1}, from_s=3.1)
    assert [out[i][-1].role for i in (1, 2, 3)] == [LEAD, LEAD, FOLLOWER]
    assert out[3][-1].ahead_id == 2 and out[2][-1].ahead_id is None
    assert out[1][-1].speed_mps == PARAMS.speed_nominal_mps  # no eq. 7 while not tracking
    out = drive(cars, road, 7.0, from_s=5.1)
    assert [out[i][-1].role for i in (1, 2, 3)] == [LEAD, FOLLOWER, FOLLOWER]
    assert out[2][-1].ahead_id == 1


def test_a_car_behind_a_missing_car_closes_up_on_the_one_before_it():
    road = Road({1: 0.70, 2: 0.35, 3: 0.0})
    cars = members()
    out = drive(cars, road, 4.0, silent={2})
    assert out[3][-1].ahead_id == 1 and out[1][-1].behind_id == 3
    assert out[3][-1].gap_ahead_m == pytest.approx(0.70, abs=0.02)
    assert out[3][-1].speed_mps == PARAMS.speed_high_mps
    assert out[1][-1].speed_mps == PARAMS.speed_low_mps


def test_the_car_behind_a_car_whose_agent_left_stops_behind_where_it_stands():
    """Car 2's reports stop at 3 s (its agent left); its firmware drives on for coast_s, then
    stops. Car 3, driving at its setpoint, stops behind it - not through it - and drives on
    when car 2's agent is back and car 2 moves off."""
    road = Road({1: 0.70, 2: 0.35, 3: 0.0})
    cars = {m.car_id: m for m in members()}
    drive(list(cars.values()), road, 3.0)
    left_s = 3.0
    stands_m = road.x(2, left_s) + road.speed[2] * PARAMS.coast_s
    x3, speed3, back_s = road.x(3, left_s), road.speed[3], 12.0
    x2, closest_m, outputs = stands_m, math.inf, []
    for k in range(round(left_s / FRAME_S) + 1, round(20.0 / FRAME_S)):
        t = k * FRAME_S
        x3 += speed3 * FRAME_S
        peers = [road.report(1, t)]
        if t >= back_s:  # a new agent for car 2: it reports again, and drives off
            x2 += 0.30 * FRAME_S
            peers.append(PeerReport(2, t, x2, 0.0, x2, 0.30, True))
        out = cars[3].update(t, PeerReport(3, t, x3, 0.0, x3, speed3, True), peers)
        speed3 = out.speed_mps
        closest_m = min(closest_m, x2 - x3)
        outputs.append((t, out))
    stopped = [t for t, out in outputs if out.speed_mps == 0.0]
    assert stopped and min(stopped) < back_s, "car 3 never stopped behind car 2"
    assert closest_m >= PARAMS.min_gap_m, closest_m
    assert all(out.speed_mps == 0.0 for t, out in outputs if min(stopped) <= t < back_s)
    assert outputs[-1][1].speed_mps > 0.0  # car 2 moved off: car 3 drives on


def test_a_car_last_heard_searching_is_not_kept_off_when_it_goes_quiet():
    """Only a car last heard tracking stands on the track: a searching car is off it (the
    guard does not watch searching cars, docs/convoy.md)."""
    road = Road({1: 0.70, 2: 0.25, 3: 0.0})
    cars = members()
    drive(cars, road, 1.0, dead={2})
    out = drive(cars, road, 4.0, silent={2}, from_s=1.1)
    assert all(o.speed_mps > 0.0 and math.isnan(o.clearance_m) for o in out[3])


def test_eq7_runs_at_rate_hz_the_guard_at_every_update():
    params = replace(PARAMS, order=(1, 2), rate_hz=2.0)
    out = drive(members(params), Road({1: 0.25, 2: 0.0}), 5.0)[2]
    ran = [o for o in out if o.law_ran]
    assert len(ran) == 11  # t = 0, 0.5, ..., 5.0
    assert all(o.clearance_m == pytest.approx(0.25, abs=0.01) for o in out[30:])  # every frame
    law_times = np.array([k for k, o in enumerate(out) if o.law_ran]) * FRAME_S
    assert np.allclose(np.diff(law_times), 0.5, atol=FRAME_S)


def test_bad_reports_are_counted_and_change_nothing():
    params = replace(PARAMS, order=(1, 2))
    road = Road({1: 0.45, 2: 0.0}, {1: 0.25, 2: 0.33})

    def with_bad(t, car_id, peers):
        bad = [
            PeerReport(1, t + 0.5, 9.0, 9.0, 9.0),  # from the future
            PeerReport(1, t - 5.0, 9.0, 9.0, 9.0),  # from the far past
            PeerReport(7, t, 0.1, 0.0, 0.1),  # a car not in the convoy
            PeerReport(1, t, math.nan, 0.0, 0.1),  # not finite
            PeerReport(1, t, 0.1, 0.0, math.inf),
        ]
        return [*bad, *peers, *peers]  # ... and every good report twice (out of order)

    clean = drive(members(params), road, 6.0)
    noisy_members = members(params)
    noisy = drive(noisy_members, road, 6.0, extra=with_bad)
    assert repr(noisy) == repr(clean)  # (repr: NaN gaps compare equal)
    speeds = {o.speed_mps for o in clean[2]}
    assert len(speeds) >= 2  # the outputs compared really moved
    counts = noisy_members[1].rejected
    frames = len(clean[2])
    assert counts == {
        "unknown_car": frames,
        "invalid": 2 * frames,
        "future": frames,
        "too_old": frames,
        "out_of_order": frames,
    }
    assert set(counts) == set(REJECT_REASONS)
    assert noisy_members[1].rejected_total == 6 * frames


def test_a_car_that_has_passed_its_car_ahead_does_not_wait_for_it():
    # Car 2 is physically in front of car 1 (car 1 came back from a recovery behind it).
    params = replace(PARAMS, order=(1, 2))
    first, second = members(params)
    out = drive([first, second], Road({1: 0.0, 2: 0.10}), 4.0)
    assert out[2][-1].gap_ahead_m == math.inf  # car 1 is on car 2's own trail: behind it
    assert out[2][-1].speed_mps == params.speed_high_mps  # goes on round to catch it up
    assert math.isnan(out[2][-1].clearance_m)  # nothing in front of car 2
    assert out[1][-1].clearance_m == pytest.approx(0.10, abs=0.01)
    assert out[1][-1].speed_mps == 0.0  # car 1 keeps off car 2
    assert second.stops == 0


def _circle_fleet_reports(seed: int, n_cars: int, seconds: float):
    """Reports of `n_cars` cars on a circle of radius 1 m, each frame, with speeds drawn anew
    each second (so cars bunch up and pass one another), spells of silence and of not
    tracking, and bad reports among them."""
    rng = np.random.default_rng(seed)
    arc_m = rng.uniform(0.0, 2.0 * math.pi, n_cars)
    speed = rng.uniform(0.1, 0.45, n_cars)
    silent = np.zeros(n_cars, bool)
    dead = np.zeros(n_cars, bool)
    for k in range(round(seconds / FRAME_S)):
        t = k * FRAME_S
        if k % 30 == 0:
            speed = rng.uniform(0.1, 0.45, n_cars)
            silent = rng.random(n_cars) < 0.1
            dead = rng.random(n_cars) < 0.1
        arc_m += speed * FRAME_S
        reports = [
            PeerReport(
                i + 1, t, math.cos(arc_m[i]), math.sin(arc_m[i]), arc_m[i], speed[i], not dead[i]
            )
            for i in range(n_cars)
        ]
        heard = [r for r in reports if not silent[r.car_id - 1]]
        if k % 7 == 0:
            heard += [
                PeerReport(1, t + 0.5, 0.0, 0.0, 0.0),  # from the future
                PeerReport(n_cars + 5, t, 0.0, 0.0, 0.0),  # not in the convoy
                PeerReport(2, t, math.nan, 0.0, 0.0),  # not finite
                *heard[:2],  # twice: out of order
            ]
        yield t, reports, heard


def test_cars_sharing_one_board_act_as_cars_with_boards_of_their_own():
    n_cars = 9
    params = replace(PARAMS, order=tuple(range(1, n_cars + 1)))
    own_boards = members(params)
    board = PeerBoard(params, params.order, params.slow_gap_m + params.hysteresis_m)
    shared = [ConvoyMember(i, params, board) for i in params.order]
    stops = guarded = 0
    for t, reports, heard in _circle_fleet_reports(3, n_cars, 40.0):
        for report in heard:
            board.receive(report, t)
        for m, s, own in zip(own_boards, shared, reports, strict=True):
            alone, together = m.update(t, own, heard), s.update(t, own)
            assert repr(alone) == repr(together), (t, m.car_id)
            guarded += math.isfinite(alone.clearance_m)
    for m, s in zip(own_boards, shared, strict=True):
        assert m.rejected == s.rejected and m.stops == s.stops
        stops += m.stops
    assert guarded > 100 and stops > 0  # the guard's near cars were really looked at
    assert min(m.rejected_total for m in own_boards) > 0


def test_the_board_finds_every_car_near_a_point():
    near_m = 0.27
    params = replace(PARAMS, order=tuple(range(1, 201)))
    board = PeerBoard(params, params.order, near_m)
    rng = np.random.default_rng(5)
    xy = rng.uniform(-2.0, 2.0, (200, 2))
    xy[:20] = np.round(xy[:20] / near_m) * near_m  # on the grid's lines
    for i, (x, y) in enumerate(xy):
        assert board.receive(PeerReport(i + 1, 0.0, x, y, 0.0), 0.0)
    for qx, qy in [*rng.uniform(-2.2, 2.2, (300, 2)), *xy[:20]]:
        within = {i + 1 for i, (x, y) in enumerate(xy) if math.hypot(x - qx, y - qy) < near_m}
        found = set(board.near(qx, qy))
        assert within <= found, (qx, qy)
        assert len(found) < 60  # a few cells, not the whole board
    board.receive(PeerReport(1, 0.1, 9.0, 9.0, 0.0), 0.1)  # a car moves: the grid follows
    assert 1 in set(board.near(9.1, 9.1)) and 1 not in set(board.near(*xy[0]))


def test_parameters_are_checked():
    with pytest.raises(ValueError, match="speed_low_mps < speed_nominal_mps"):
        replace(PARAMS, speed_low_mps=0.31)
    with pytest.raises(ValueError, match="min_gap_m < stop_gap_m < slow_gap_m < d_critical_m"):
        replace(PARAMS, stop_gap_m=0.25)
    with pytest.raises(ValueError, match="rate_hz"):
        replace(PARAMS, rate_hz=0.0)
    with pytest.raises(ValueError, match="order"):
        replace(PARAMS, order=(1, 1))
    with pytest.raises(ValueError, match="not in the convoy order"):
        ConvoyMember(9, PARAMS)


# ------------------------------------------------------------- D along the path, any shape


def _driven(curve, start_m, gap_m, phase, rng, seconds=30.0, speed_mps=0.3):
    """Camera positions of a car `gap_m` behind one that starts at `start_m`, both weaving
    ±1 cm about the edge (a crossing every 6 cm) with 3 mm of camera noise, at 30 Hz."""
    s = start_m - gap_m + speed_mps * np.arange(round(seconds / FRAME_S)) * FRAME_S
    xy, heading = curve.point_at(s)
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
    weave = 0.01 * np.sin(2 * np.pi * s / 0.12 + phase)
    return xy + weave[:, None] * normal + rng.normal(0.0, 0.003, xy.shape)


SHAPES = {
    "ellipse": shapes.ellipse(0.8, 0.55),
    "stadium": shapes.stadium(0.6, 0.4),
    "rounded square": shapes.rounded_polygon(
        [[-0.8, -0.5], [0.8, -0.5], [0.8, 0.5], [-0.8, 0.5]], 0.25
    ),
    "small circle": shapes.ellipse(0.3, 0.3),
}


@pytest.mark.parametrize("name", SHAPES)
@pytest.mark.parametrize("gap_m", [0.2, 0.35, 0.5])
def test_d_along_the_path_reads_the_arc_gap_on_every_shape(name, gap_m):
    curve = SHAPES[name]
    rng = np.random.default_rng(11)
    ahead = _driven(curve, 1.0, 0.0, 0.0, rng)
    behind = _driven(curve, 1.0, gap_m, 1.3, rng)
    odometer = Odometer(PARAMS.trail_spacing_m)
    trail = Trail(PARAMS.trail_spacing_m, PARAMS.trail_length_m)
    ratio, chord = [], []
    for k, (a, b) in enumerate(zip(ahead, behind, strict=True)):
        trail.add(a[0], a[1], odometer.update(a[0], a[1]))
        if k * FRAME_S > 5.0:  # the trail reaches back past the car behind
            ratio.append(trail.gap_from(b[0], b[1], PARAMS.trail_reach_m) / gap_m)
            chord.append(np.hypot(*(a - b)) / gap_m)
    ratio = np.array(ratio)
    # a few per cent long (the weave), the same on every shape; noise at both ends spreads it
    assert 1.0 <= np.median(ratio) <= 1.05
    assert np.percentile(ratio, 1) > 0.95 and np.percentile(ratio, 99) < 1.13
    if name in ("rounded square", "small circle") and gap_m >= 0.35:
        assert np.percentile(chord, 1) < 0.92  # the straight line reads short in the bends


def test_trail_cases():
    trail = Trail(0.05, 1.0)
    assert math.isnan(trail.gap_from(0.0, 0.0, 0.1))
    trail.add(0.0, 0.0, 0.0)
    assert math.isnan(trail.gap_from(-0.1, 0.0, 0.1))  # one point: direction unknown
    # a quarter circle of radius 0.3 m, counter-clockwise from (0.3, 0)
    angles = np.linspace(0.0, np.pi / 2, 60)
    trail.clear()
    for a in angles:
        trail.add(0.3 * np.cos(a), 0.3 * np.sin(a), 0.3 * a)
    arc_to_tip = 0.3 * (np.pi / 2 - np.pi / 6)
    x, y = 0.3 * np.cos(np.pi / 6), 0.3 * np.sin(np.pi / 6)
    assert trail.gap_from(x, y, 0.1) == pytest.approx(arc_to_tip, rel=0.01)
    assert trail.gap_from(0.0, 0.35, 0.1) == math.inf  # past the newest report
    assert trail.gap_from(0.1, 0.1, 0.1) == math.inf  # off to the side
    behind = trail.gap_from(0.3, -0.2, 0.1)  # behind the oldest point: at least the trail
    assert behind == pytest.approx(0.3 * np.pi / 2 + 0.2, rel=0.01)
    # the oldest points go once more than length_m of progress lies behind the newest
    long = Trail(0.05, 0.5)
    for s in np.arange(0.0, 3.0, 0.01):
        long.add(s, 0.0, s)
    assert 0.5 <= long.progress_m[-1] - long.progress_m[0] <= 0.5 + 0.05 + 1e-9
    assert all(np.diff(long.x_m[:-1]) >= 0.05 - 1e-9)


def test_odometer_reads_the_path_and_stands_still():
    rng = np.random.default_rng(5)
    odometer = Odometer(0.05)
    angles = np.arange(0.0, 2 * np.pi, 0.01 / 0.3)
    for a in angles:
        x, y = 0.3 * np.cos(a) + rng.normal(0, 0.003), 0.3 * np.sin(a) + rng.normal(0, 0.003)
        progress = odometer.update(x, y)
    assert progress == pytest.approx(0.3 * angles[-1], rel=0.02)
    before = progress
    for _ in range(900):  # 30 s standing, 3 mm of camera noise
        progress = odometer.update(0.3 + rng.normal(0, 0.003), rng.normal(0, 0.003))
    assert abs(progress - before) < 0.06
    assert odometer.update(math.nan, 0.0) == progress


# ------------------------------------------------------------------------------ the agent


def test_the_agent_takes_the_convoy_setpoint_and_checks_its_use():
    params = AgentParams()
    core = AgentCore(params, 2, convoy=replace(PARAMS, order=(5, 6)), car_ids=[5, 6])
    core.on_camera(0.0, [0.35, 0.0], [0.0, 0.0], [0.0, 0.0])
    outputs = core.update_convoy(0.02, core.peer_states())
    assert [o.role for o in outputs] == [LEAD, FOLLOWER]
    assert core.peer_states() == []  # nothing new since
    core.states["speed_mps"][1] = 0.36
    assert core.on_sample(0.02, [500.0, 500.0]).speed_cmd.tolist() == [0.30, 0.36]
    with pytest.raises(RuntimeError, match="without a convoy"):
        AgentCore(params, 1).update_convoy(0.0)
    with pytest.raises(ValueError, match="nominal speed"):
        AgentCore(params, 2, convoy=replace(PARAMS, order=(1, 2), speed_nominal_mps=0.28))


def test_a_standing_car_is_not_lost_and_does_not_move_its_path():
    params = AgentParams()
    core = AgentCore(params, 2)
    core.states["speed_mps"][1] = 0.0
    z = np.array([300.0, 300.0])  # black, no crossing ever
    for k in range(round(10.0 / params.sample_period_s)):
        out = core.on_sample(k * params.sample_period_s, z)
    assert core.counters.lost_events.tolist() == [1, 0]
    assert out.speed_cmd[1] == 0.0 and out.turn_rate_cmd[1] == 0.0
    assert np.all(core._rows[1][:, 3] == 0.0)  # no distance driven


def test_turn_limits_scale_with_the_speed_setpoint():
    params = AgentParams()
    core = AgentCore(params, 1)
    core.states["speed_mps"][0] = 0.36
    rng = np.random.default_rng(2)
    turns = []
    for k in range(2000):
        side = 800.0 if (k // 12) % 2 else 250.0  # crossings every 12 samples
        turns.append(core.on_sample(k * 0.02, [side + rng.normal(0, 50)]).turn_rate_cmd[0])
    limit = params.max_turn_rate_rad_s * 0.36 / params.speed_mps
    assert max(abs(t) for t in turns) == pytest.approx(limit, rel=1e-9)


# --------------------------------------------------------------------------- scenarios


@pytest.mark.parametrize(
    ("text", "key", "expected"),
    [
        ("[agent]\nspeed = 0.25", "convoy.speed_low", "speed_low < agent.speed (0.25)"),
        ("[agent]\nspeed = 0.4", "convoy.speed_high", "speed_high > agent.speed (0.4)"),
        ("[convoy]\nstop_gap_m = 0.1", "convoy.stop_gap_m", "stop_gap_m > min_gap_m"),
        ("[convoy]\nslow_gap_m = 0.16", "convoy.slow_gap_m", "slow_gap_m > stop_gap_m"),
        ("[convoy]\nslow_gap_m = 0.31", "convoy.slow_gap_m", "d_critical_m - hysteresis_m"),
        ("[convoy]\nhysteresis_m = 0", "convoy.hysteresis_m", "> 0"),
    ],
)
def test_scenario_errors_name_the_file_and_key(tmp_path, text, key, expected):
    path = tmp_path / "bad.toml"
    path.write_text(f"{text}\n[[cars]]\nid = 1\n[[cars]]\nid = 2\n", encoding="utf-8")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    assert caught.value.key == key
    assert str(caught.value).startswith(f"{path}: {key}: ")
    assert expected in str(caught.value)


def test_one_car_or_the_law_off_builds_no_convoy(tmp_path):
    path = tmp_path / "fast.toml"
    path.write_text("[agent]\nspeed = 0.48\n", encoding="utf-8")
    assert build_convoy(load_scenario(path)) is None  # one car: no speeds to check either
    assert build_convoy(load_scenario(CONVOY3, ["convoy.enabled=false"])) is None
    convoy = build_convoy(load_scenario(CONVOY3))
    assert (
        convoy.order == (3, 2, 1)
        and convoy.speed_nominal_mps == build_agent(load_scenario(CONVOY3)).speed_mps
    )


# ------------------------------------------------------------------------- whole runs


def _run(overrides=(), duration_s=600.0) -> tuple[InProcessRun, dict]:
    run = InProcessRun(load_scenario(CONVOY3, list(overrides), duration_s=duration_s))
    run.run()
    return run, run.metrics()


def test_without_the_law_the_gaps_drift_apart():
    run, metrics = _run(["convoy.enabled=false"], duration_s=120.0)
    d_critical = run.scenario.convoy.d_critical_m
    gaps = metrics["fleet"]["gaps"]
    assert set(gaps) == {"3_2", "2_1"}
    assert any(g["min_m"] < 0.5 * d_critical or g["max_m"] > 2 * d_critical for g in gaps.values())


@pytest.mark.slow
@pytest.mark.parametrize("order", [[3, 2, 1], [1, 2, 3]], ids=["fast-lead", "slow-lead"])
def test_with_the_law_every_gap_stays_in_the_band_for_ten_minutes(order):
    run, metrics = _run([f"convoy.order={order}"])
    scenario = run.scenario
    low, high = gap_band(scenario)
    fleet = metrics["fleet"]
    assert fleet["sim_time_s"] >= 599.9
    assert [metrics["cars"][str(i)]["lost_events"] for i in order] == [0, 0, 0]
    assert fleet["gap_band_m"] == [low, high]
    for pair, g in fleet["gaps"].items():
        assert low <= g["min_m"] and g["max_m"] <= high, (pair, g)
        assert g["in_band_fraction"] == 1.0
    # no two cars closer than the min gap, from the true positions
    assert fleet["min_gap_m"] >= scenario.convoy.min_gap_m
    # the law did work: the gaps held although the speed errors differ by 20 %
    assert all(
        abs(g["mean_m"] - scenario.convoy.d_critical_m) < 0.15 for g in fleet["gaps"].values()
    )


def test_metrics_json_has_the_gap_statistics(tmp_path):
    run_in_process(load_scenario(CONVOY3, duration_s=20.0), tmp_path)
    fleet = json.loads((tmp_path / "metrics.json").read_text())["fleet"]
    assert set(fleet["gaps"]) == {"3_2", "2_1"}
    for g in fleet["gaps"].values():
        assert set(g) == {"mean_m", "std_m", "min_m", "max_m", "in_band_fraction"}
    assert fleet["min_gap_m"] > 0 and len(fleet["gap_band_m"]) == 2
    cars = json.loads((tmp_path / "metrics.json").read_text())["cars"]
    assert all({"convoy_stops", "peer_reports_rejected"} <= set(c) for c in cars.values())
