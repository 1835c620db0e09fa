"""One car's side of the convoy (vehicle_agent/convoy.py's law, eq. 7): what it has heard of
the others, which car is ahead of it and how far along the path, the guard that keeps it off
that car and off a car standing on its trail, and its role (lead or follower)."""

from __future__ import annotations

import math
from collections.abc import Iterable

from vehicle_agent.convoy import (
    FOLLOWER,
    LEAD,
    ConvoyLaw,
    ConvoyOutput,
    ConvoyParams,
    PeerReport,
)
from vehicle_agent.peer_board import PeerBoard, finite
from vehicle_agent.trail import Trail


class ConvoyMember:
    """One car in the convoy: what it knows of the others, and eq. 7 on top.

    Call `update(t_s, own, peers)` whenever positions arrive (each camera frame): `own` is what
    this car would publish as its PeerState, `peers` the reports received since the last call.
    Bad reports are dropped and counted in `rejected` without touching the state.
    """

    def __init__(self, car_id: int, params: ConvoyParams, board: PeerBoard | None = None):
        if car_id not in params.order:
            raise ValueError(f"car {car_id} is not in the convoy order {list(params.order)}")
        self.car_id = car_id
        self.params = params
        self.law = ConvoyLaw(params)
        self._index = params.order.index(car_id)
        near_m = params.slow_gap_m + params.hysteresis_m
        self.board = board or PeerBoard(params, (i for i in params.order if i != car_id), near_m)
        """What it has heard of the others: its own, or one shared by cars that all hear the
        same reports (it then ignores its own entry)."""
        self.own_trail = Trail(params.trail_spacing_m, params.trail_length_m)
        self.own: PeerReport | None = None
        self.stops = 0
        """Times the guard stopped the car."""
        self.next_law_t_s = -math.inf
        self.ahead_id: int | None = None
        self.behind_id: int | None = None
        self.gap_ahead_m = math.nan
        """D to the car ahead at eq. 7's last run [m]."""
        self.gap_behind_m = math.nan
        """D to the car behind at eq. 7's last run [m]."""

    @property
    def peers(self) -> dict[int, PeerReport]:
        """The latest accepted report of each car heard (its own, on a shared board)."""
        return self.board.peers

    @property
    def rejected(self) -> dict[str, int]:
        """Reports of other cars dropped, by reason."""
        return self.board.rejected_by(self.car_id)

    def receive(self, report: PeerReport, t_s: float) -> bool:
        """Take one report of another car at time t_s; False (and counted) if rejected. The
        car's own id is ignored (not counted)."""
        if report.car_id == self.car_id:
            return False
        return self.board.receive(report, t_s)

    def update(
        self, t_s: float, own: PeerReport | None, peers: Iterable[PeerReport] = ()
    ) -> ConvoyOutput:
        """New reports in, speed setpoint out (eq. 7 at `rate_hz`, the guard every call).

        `own` is this car's own report: its camera pose and progress (None, not finite or
        stale: not known, and the car keeps the nominal speed; not alive: no eq. 7, only the
        guard).
        """
        for report in peers:
            self.receive(report, t_s)
        self._take_own(own)
        p = self.params
        self.board.stand_the_stale(t_s, p.stale_after_s, p.coast_s)  # agents that left
        ahead = self._nearest_live(reversed(p.order[: self._index]), t_s)
        behind = self._nearest_live(p.order[self._index + 1 :], t_s)
        if ahead != self.ahead_id:
            self.law.forget_ahead()
            self.ahead_id = ahead
        if behind != self.behind_id:
            self.law.forget_behind()
            self.behind_id = behind

        me = self.own
        clearance = math.nan
        law_ran = False
        if me is not None and t_s - me.t_s <= p.stale_after_s:
            clearance = self._clearance(t_s, me)
            was_stopped = self.law.stopped
            self.law.guard_step(clearance)
            self.stops += self.law.stopped and not was_stopped
        else:
            self.law.forget_guard()
        if me is not None and self._is_live(me, t_s):
            law_ran = t_s >= self.next_law_t_s
            if law_ran:
                self.gap_ahead_m = self.gap_behind_m = math.nan
                if ahead is not None:
                    front = self.peers[ahead]
                    self.gap_ahead_m = self._gap(
                        t_s, front, self.board.trails[ahead], me, self.own_trail
                    )
                if behind is not None:
                    back = self.peers[behind]
                    self.gap_behind_m = self._gap(
                        t_s, me, self.own_trail, back, self.board.trails[behind]
                    )
                self.law.law_step(self.gap_ahead_m, self.gap_behind_m)
                self._schedule(t_s)
        else:
            self.law.forget_ahead()
            self.law.forget_behind()
            self.gap_ahead_m = self.gap_behind_m = math.nan
        return ConvoyOutput(
            speed_mps=self.law.speed_mps,
            role=LEAD if ahead is None else FOLLOWER,
            ahead_id=ahead,
            behind_id=behind,
            gap_ahead_m=self.gap_ahead_m,
            gap_behind_m=self.gap_behind_m,
            clearance_m=clearance,
            law_ran=law_ran,
        )

    def _gap(
        self, t_s: float, front: PeerReport, front_trail: Trail, back: PeerReport, back_trail: Trail
    ) -> float:
        """D at t_s from the car `back` to the car `front` along front's trail; inf when back
        has passed front (front is on back's trail): in the order, front is then almost a lap
        ahead."""
        reach = self.params.trail_reach_m
        if math.isfinite(back_trail.gap_from(front.x_m, front.y_m, reach)):
            return math.inf
        gap = front_trail.gap_from(back.x_m, back.y_m, reach)
        coast_s = self.params.coast_s
        return gap + _moved(front, t_s, coast_s) - _moved(back, t_s, coast_s)

    def _clearance(self, t_s: float, me: PeerReport) -> float:
        """D to the nearest car this car is following: any car last heard tracking - live, or
        standing where its agent left it - whose trail this car is on, and which is not on
        this car's trail (so two cars never wait for each other); only cars closer than
        slow_gap + h in a straight line are looked at (NaN: none) [m]."""
        p = self.params
        near_m = p.slow_gap_m + p.hysteresis_m
        board = self.board
        clearance = math.nan
        for car_id in board.near(me.x_m, me.y_m):
            report = board.peers[car_id]
            if car_id == self.car_id or not report.alive:
                continue
            if math.hypot(report.x_m - me.x_m, report.y_m - me.y_m) >= near_m:
                continue
            gap = self._gap(t_s, report, board.trails[car_id], me, self.own_trail)
            if math.isfinite(gap) and (math.isnan(clearance) or gap < clearance):
                clearance = gap
        return clearance

    def _take_own(self, own: PeerReport | None):
        if own is None or own.car_id != self.car_id:
            return
        if not finite(own):
            return
        if self.own is not None and own.t_s <= self.own.t_s:
            return
        self.own = own
        if own.alive:
            self.own_trail.add(own.x_m, own.y_m, own.progress_m)
        else:
            self.own_trail.clear()

    def _is_live(self, report: PeerReport, t_s: float) -> bool:
        return report.alive and t_s - report.t_s <= self.params.stale_after_s

    def _nearest_live(self, ids: Iterable[int], t_s: float) -> int | None:
        peers = self.board.peers
        for car_id in ids:
            report = peers.get(car_id)
            if report is not None and self._is_live(report, t_s):
                return car_id
        return None

    def _schedule(self, t_s: float):
        period = 1.0 / self.params.rate_hz
        after = self.next_law_t_s + period
        self.next_law_t_s = after if after > t_s else t_s + period

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


def _moved(report: PeerReport, t_s: float, coast_s: float) -> float:
    """How far the car has gone since its report, at its speed setpoint for at most coast_s
    (then its firmware stops it) [m] (0 if unknown)."""
    if not math.isfinite(report.speed_mps):
        return 0.0
    return report.speed_mps * min(max(0.0, t_s - report.t_s), coast_s)
