"""What a car has heard of the other cars of a convoy: each car's latest report and its trail.

A car's own `ConvoyMember` keeps a board of its own. Where every car hears every report — the
cars of one process, `AgentCore.update_convoy` — one board serves them all: each member would
have taken and dropped the same reports, so the trails are kept once instead of once a car,
and the cars near a point are found from a grid instead of by looking at every car.

Nothing here reads a clock: time comes with the calls.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import replace

from vehicle_agent.trail import Trail

REJECT_REASONS = ("unknown_car", "invalid", "future", "too_old", "out_of_order")
"""Why a peer report is dropped: a car not in the order; a value that is not finite; a time
stamp ahead of the receiver's clock (by more than `max_future_s`) or older than
`stale_after_s`; not newer than the last report of the same car."""


class PeerBoard:
    """The latest accepted report of each car in `car_ids` and the trail of its reports.

    `receive` takes or drops a report (dropped ones are counted by reason and sender without
    touching the board); `near(x, y)` yields every car whose latest position may lie within
    `near_m` of the point (a superset: the caller measures).
    """

    def __init__(self, params, car_ids: Iterable[int], near_m: float):
        self.params = params
        self.trails = {
            int(i): Trail(params.trail_spacing_m, params.trail_length_m) for i in car_ids
        }
        self.peers: dict = {}
        """The latest accepted report of each car."""
        self.near_m = near_m
        self._rejected: dict[int | None, dict[str, int]] = {}
        """Dropped reports by sender (None: a car not on the board) and reason."""
        self._grid: dict[tuple[float, float], list[int]] | None = None
        self._stood_at_s = math.nan

    def receive(self, report, t_s: float) -> bool:
        """Take one report at time t_s; False (and counted) if dropped."""
        reason = self._problem(report, t_s)
        if reason is not None:
            sender = report.car_id if report.car_id in self.trails else None
            counts = self._rejected.setdefault(sender, dict.fromkeys(REJECT_REASONS, 0))
            counts[reason] += 1
            return False
        self.peers[report.car_id] = report
        trail = self.trails[report.car_id]
        if report.alive:
            trail.add(report.x_m, report.y_m, report.progress_m)
        else:
            trail.clear()  # its path while searching says nothing of the boundary
        self._grid = None
        return True

    def stand_the_stale(self, t_s: float, stale_after_s: float, coast_s: float) -> None:
        """At t_s, every car last heard tracking whose report is older than stale_after_s
        stands (`stand`); once a time, however many cars share the board."""
        if t_s == self._stood_at_s:
            return
        self._stood_at_s = t_s
        for car_id, report in self.peers.items():  # stand replaces values, not keys
            if report.alive and report.speed_mps != 0.0 and t_s - report.t_s > stale_after_s:
                self.stand(car_id, coast_s)

    def stand(self, car_id: int, coast_s: float) -> None:
        """The car's reports stopped while it tracked: it stands where its firmware stopped
        it, its latest report carried on at its speed for coast_s along its trail's last
        piece. Its report moves there, standing (speed 0, same time: still stale for the law),
        and its trail ends there."""
        report = self.peers[car_id]
        trail = self.trails[car_id]
        xs, ys = trail.x_m, trail.y_m
        x, y, progress_m = report.x_m, report.y_m, report.progress_m
        length = math.hypot(xs[-1] - xs[-2], ys[-1] - ys[-2]) if len(xs) >= 2 else 0.0
        if length > 0.0 and math.isfinite(report.speed_mps):
            ahead_m = report.speed_mps * coast_s  # no direction or speed known: where it was
            x += ahead_m * (xs[-1] - xs[-2]) / length
            y += ahead_m * (ys[-1] - ys[-2]) / length
            progress_m += ahead_m
            trail.add(x, y, progress_m)
        self.peers[car_id] = replace(report, x_m=x, y_m=y, progress_m=progress_m, speed_mps=0.0)
        self._grid = None

    def rejected_by(self, car_id: int) -> dict[str, int]:
        """Reports the car `car_id` would have counted as dropped: all but its own."""
        counts = dict.fromkeys(REJECT_REASONS, 0)
        for sender, by_reason in self._rejected.items():
            if sender != car_id:
                for reason, n in by_reason.items():
                    counts[reason] += n
        return counts

    def near(self, x_m: float, y_m: float) -> Iterator[int]:
        """Cars whose latest position may lie within `near_m` of (x_m, y_m): those in the
        grid cells (of side near_m) next to the point's."""
        if self._grid is None:
            self._grid = {}
            for car_id, report in self.peers.items():
                cell = (report.x_m // self.near_m, report.y_m // self.near_m)
                self._grid.setdefault(cell, []).append(car_id)
        cx, cy = x_m // self.near_m, y_m // self.near_m
        grid = self._grid
        for dx in (-1.0, 0.0, 1.0):
            for dy in (-1.0, 0.0, 1.0):
                yield from grid.get((cx + dx, cy + dy), ())

    def _problem(self, report, t_s: float) -> str | None:
        if report.car_id not in self.trails:
            return "unknown_car"
        if not finite(report) or math.isinf(report.speed_mps):
            return "invalid"
        p = self.params
        if report.t_s > t_s + p.max_future_s:
            return "future"
        if report.t_s < t_s - p.stale_after_s:
            return "too_old"
        last = self.peers.get(report.car_id)
        if last is not None and report.t_s <= last.t_s:
            return "out_of_order"
        return None


def finite(report) -> bool:
    """The report's time, position and progress are all finite."""
    isfinite = math.isfinite
    return (
        isfinite(report.t_s)
        and isfinite(report.x_m)
        and isfinite(report.y_m)
        and isfinite(report.progress_m)
    )
