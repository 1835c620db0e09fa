"""The convoy speed law (eq. 7) of one car, from what the car knows of the others.

Eq. 7 as printed is garbled; tidemark implements the law it describes (docs/convoy.md). For
each consecutive pair of the convoy order, with D the pair's gap along the path the cars drive
(`vehicle_agent/trail.py`) and h the hysteresis:

    D > D_critical + h   the gap is open: the car ahead slows to speed_low and the car behind
                         speeds up to speed_high, until D < D_critical − h        (eq. 7)
    otherwise            both run at the nominal speed

and a guard keeps the car behind off the car ahead (and off any other car whose trail it is
on, such as a car back from a recovery out of its place in the order):

    D < slow_gap         the car behind slows to speed_low, until D > slow_gap + h
    D < stop_gap         it stops, until D > stop_gap + h

A car that is not on its car ahead's trail (it has passed it, or is off to the side) counts
its gap as open: in the order that car is almost a lap ahead.

A car whose reports stopped while it was tracking (its agent left: killed, crashed, an
outage) stands on the track where its firmware's watchdog stopped it. It is out of the order,
but not out of the way: the guard keeps off it as off a live car, at its last report moved on
at its speed for at most `coast_s` (`PeerBoard.stand`, once the report is stale). On one lane
the cars behind it stop behind it, until its agent is back.

The car ahead of a car is its nearest live predecessor in the order; the lead is the first
live car. A car is live while its latest report is fresh (at most `stale_after_s` old) and says
it is tracking. Eq. 7 runs at `rate_hz`, below boundary following's rate as in the paper; the
guard at every update, because at 1 Hz a car covers more than the margin it keeps.

Nothing here reads a clock: time comes with the calls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

LEAD = "lead"
FOLLOWER = "follower"


@dataclass(frozen=True)
class ConvoyParams:
    """The convoy law's parameters (the scenario's [convoy] table and the nominal speed)."""

    order: tuple[int, ...]
    """Car ids, front to back."""
    speed_nominal_mps: float
    speed_low_mps: float
    speed_high_mps: float
    d_critical_m: float
    """D_critical of eq. 7: the gap along the path the law keeps [m]."""
    hysteresis_m: float = 0.05
    """Half-width h of the band [D_critical − h, D_critical + h], and the width of the guard's
    bands [m]."""
    slow_gap_m: float = 0.22
    """Below it the car behind slows to speed_low [m]."""
    stop_gap_m: float = 0.17
    """Below it the car behind stops [m]."""
    min_gap_m: float = 0.12
    """The gap no pair should close to: the stop keeps its margin above it [m]."""
    rate_hz: float = 1.0
    """Rate of eq. 7 (the guard runs at every update) [Hz]."""
    stale_after_s: float = 1.0
    """A car whose latest report is older is absent [s]."""
    coast_s: float = 0.5
    """A car drives on for at most this after its latest report: then its commands are too
    stale for its firmware (the scenario's car.cmd_timeout_s) [s]."""
    max_future_s: float = 0.1
    """A report stamped further ahead of the receiver's clock is rejected [s]."""
    trail_spacing_m: float = 0.05
    """Least distance between a trail's points, and the odometer's [m]."""
    trail_length_m: float = field(default=math.nan)
    """Progress a trail keeps behind its newest report; NaN: 3·D_critical [m]."""
    trail_reach_m: float = 0.1
    """A car further than this from another's trail is not on it (not following it) [m]."""

    def __post_init__(self):
        order = tuple(int(i) for i in self.order)
        object.__setattr__(self, "order", order)
        if len(set(order)) != len(order) or not order:
            raise ValueError(f"order: expected distinct car ids, got {list(order)}")
        for name in (
            "speed_low_mps",
            "speed_nominal_mps",
            "speed_high_mps",
            "d_critical_m",
            "rate_hz",
            "stale_after_s",
            "coast_s",
            "trail_spacing_m",
            "trail_reach_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
        for name in ("hysteresis_m", "min_gap_m", "max_future_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
        if not self.speed_low_mps < self.speed_nominal_mps < self.speed_high_mps:
            raise ValueError(
                "expected speed_low_mps < speed_nominal_mps < speed_high_mps, got "
                f"{self.speed_low_mps:g}, {self.speed_nominal_mps:g}, {self.speed_high_mps:g}"
            )
        if not self.min_gap_m < self.stop_gap_m < self.slow_gap_m < self.d_critical_m:
            raise ValueError(
                "expected min_gap_m < stop_gap_m < slow_gap_m < d_critical_m, got "
                f"{self.min_gap_m:g}, {self.stop_gap_m:g}, {self.slow_gap_m:g}, "
                f"{self.d_critical_m:g}"
            )
        if math.isnan(self.trail_length_m):
            object.__setattr__(self, "trail_length_m", 3.0 * self.d_critical_m)
        if not (math.isfinite(self.trail_length_m) and self.trail_length_m > 0):
            raise ValueError(
                f"trail_length_m: expected a finite number > 0, got {self.trail_length_m!r}"
            )


@dataclass(frozen=True)
class PeerReport:
    """What a car knows of one car at one instant: a PeerState's content.

    The shells fill it from a PeerState message (alive: the sender's liveliness token is
    present and its mode is "tracking") or, in one process, from the car's own camera pose.
    """

    car_id: int
    t_s: float
    """When the position was measured [s; sim clock]."""
    x_m: float
    """[m; world frame]"""
    y_m: float
    """[m; world frame]"""
    progress_m: float
    """The car's own estimate of the path it has driven [m] (`trail.Odometer`)."""
    speed_mps: float = math.nan
    """Its speed setpoint [m/s]; carries the position forward to the receiver's time (NaN:
    not carried)."""
    alive: bool = True
    """Present and tracking the boundary."""


@dataclass(frozen=True)
class ConvoyOutput:
    """One update's result for one car."""

    speed_mps: float
    """Speed setpoint [m/s]."""
    role: str
    """"lead" (no live car ahead of it) or "follower"."""
    ahead_id: int | None
    """The car ahead (nearest live predecessor in the order), if any."""
    behind_id: int | None
    """The car behind (nearest live successor in the order), if any."""
    gap_ahead_m: float
    """D to the car ahead at eq. 7's last run [m] (NaN: none, or not known; inf: this car has
    passed it, or is not on its trail)."""
    gap_behind_m: float
    """D to the car behind at eq. 7's last run [m] (NaN: none, or not known; inf: it has passed
    this car, or is not on its trail)."""
    clearance_m: float
    """The gap the guard used: D to the nearest live car whose trail this car is on [m]."""
    law_ran: bool
    """Eq. 7 was evaluated at this update (it runs at `rate_hz`)."""


def gap_band_m(min_gap_m: float, d_critical_m: float, hysteresis_m: float) -> tuple[float, float]:
    """The band the law keeps each gap in, along the boundary [m]: from min_gap_m, which the
    guard keeps, to D_critical + 4h. Eq. 7 opens a gap at D_critical + h, but it looks once
    per period: a middle car that has just stopped catching up and a slow car behind it part
    at up to 0.1 m/s for a period before the next look (docs/convoy.md)."""
    return (min_gap_m, d_critical_m + 4.0 * hysteresis_m)


def hysteresis_above(active: bool, value: float, on_above: float, off_below: float) -> bool:
    """A state that turns on when value > on_above and off when value < off_below (off when
    the value is not known: NaN)."""
    if math.isnan(value):
        return False
    return value >= off_below if active else value > on_above


def hysteresis_below(active: bool, value: float, on_below: float, off_above: float) -> bool:
    """A state that turns on when value < on_below and off when value > off_above (off when
    the value is not known: NaN)."""
    if math.isnan(value):
        return False
    return value <= off_above if active else value < on_below


def convoy_speed(
    p: ConvoyParams, catching_up: bool, waiting: bool, backing_off: bool, stopped: bool
) -> float:
    """The speed setpoint from the law's states [m/s] (eq. 7 and the guard).

    Stopped, then backing off, win; a car whose gaps ahead and behind are both open keeps the
    nominal speed (its neighbours close both).
    """
    if stopped:
        return 0.0
    if backing_off:
        return p.speed_low_mps
    if catching_up and not waiting:
        return p.speed_high_mps
    if waiting and not catching_up:
        return p.speed_low_mps
    return p.speed_nominal_mps


class ConvoyLaw:
    """Eq. 7 with hysteresis, and the guard, for one car; state as named flags.

    `catching_up`: its gap ahead is open (speed_high); `waiting`: its gap behind is open
    (speed_low); `backing_off`: its gap ahead is below slow_gap (speed_low); `stopped`: below
    stop_gap (0).
    """

    def __init__(self, params: ConvoyParams):
        self.params = params
        self.catching_up = False
        self.waiting = False
        self.backing_off = False
        self.stopped = False

    def law_step(self, gap_ahead_m: float, gap_behind_m: float):
        """Eq. 7: open above D_critical + h, closed again below D_critical − h."""
        p = self.params
        on, off = p.d_critical_m + p.hysteresis_m, p.d_critical_m - p.hysteresis_m
        self.catching_up = hysteresis_above(self.catching_up, gap_ahead_m, on, off)
        self.waiting = hysteresis_above(self.waiting, gap_behind_m, on, off)

    def guard_step(self, gap_ahead_m: float):
        """Slow below slow_gap, stop below stop_gap; each released h above its threshold."""
        p = self.params
        h = p.hysteresis_m
        self.backing_off = hysteresis_below(
            self.backing_off, gap_ahead_m, p.slow_gap_m, p.slow_gap_m + h
        )
        self.stopped = hysteresis_below(self.stopped, gap_ahead_m, p.stop_gap_m, p.stop_gap_m + h)

    def forget_ahead(self):
        """A new car ahead (or none): its gap is judged afresh."""
        self.catching_up = False

    def forget_behind(self):
        """A new car behind (or none)."""
        self.waiting = False

    def forget_guard(self):
        """Nothing known of where this car is."""
        self.backing_off = self.stopped = False

    @property
    def speed_mps(self) -> float:
        return convoy_speed(
            self.params, self.catching_up, self.waiting, self.backing_off, self.stopped
        )
