"""What a car does with a map of the boundary: the fleet's closed estimate, or a prior from an
earlier run (docs/estimation.md, `estimate.*` keys).

After each sample, with a map: a car set down off the tape heads for the map instead of
searching; a car just lost heads for its nearest point; a recovery's crossing far from it is
vetoed; a tracking car that believes black well inside it turns back; a tracking car bends with
its curvature ahead. Before each sample, until the map closes, a car that never had to search
drives at `unmapped_speed_factor` of the nominal speed. A prior is believed at most
`PRIOR_VETOES` times a car, and bends no car. Eqs. 1–6 are untouched: the map acts through the
same state the follower steers by (`vehicle_agent.fleet_boundary`, `vehicle_agent.acquisition`).
"""

import numpy as np

from scenario.agent_params import AgentParams
from vehicle_agent import acquisition, dead_reckoning, first_contact, recovery
from vehicle_agent.cusum import BLACK
from vehicle_agent.fleet_boundary import (
    INNER_M,
    MAP_HALF_M,
    MAP_LEAD_M,
    SUSPECT_M,
    FleetBoundary,
    far_from,
    home_on,
    reject_recovery_crossing,
    take_edge_from,
    turn_back_heading_rad,
)

PRIOR_VETOES = 3
"""Crossings a car's prior (an earlier run's estimate) may veto, and times it may turn the car
back, at most: past them the prior may no longer fit the boundary, and the sensor is believed."""


class MapUse:
    """The map's uses for the cars of one `AgentCore`, which shares its state records and
    dead-reckoned rows with it (`states`, `rows`, the parameters as `params` and their record
    `params_record`); `convoy_on`: the convoy law sets the speeds."""

    def __init__(
        self,
        params: AgentParams,
        params_record: np.ndarray,
        states: np.ndarray,
        rows: np.ndarray,
        convoy_on: bool,
    ):
        n_cars = len(states)
        self.params = params
        self._params = params_record
        self.states = states
        self._rows = rows
        self.convoy_on = convoy_on
        self.fleet_boundary: FleetBoundary | None = None
        """The fleet's boundary estimate, when cars home on it (`on_estimate`)."""
        self.prior_boundary: FleetBoundary | None = None
        """An estimate from an earlier run (`on_prior`), homed on until the fleet's closes."""
        self.homed_on_estimate = np.zeros(n_cars, dtype=np.int64)
        """Recoveries that headed for the fleet's estimate rather than the car's own points."""
        self.vetoed_by_estimate = np.zeros(n_cars, dtype=np.int64)
        """Crossings that would have ended a recovery far from the fleet's estimate."""
        self.estimates_unusable = 0
        """Fleet estimates dropped as unusable (fewer than two distinct samples)."""
        self._lost_seen = np.zeros(n_cars, dtype=np.int64)
        self._on_probation = np.zeros(n_cars, dtype=bool)
        self.home_lost = True
        """With an estimate: a car that loses the boundary heads for its nearest point."""
        self.home_set_down = False
        """With an estimate: a car set down off the tape heads for it instead of searching."""
        self.set_down_homed = np.zeros(n_cars, dtype=np.int64)
        """Cars set down off the tape that headed for the fleet's estimate."""
        self._set_down_checked_s = np.full(n_cars, -np.inf)
        self._on_estimate = np.zeros(n_cars, dtype=bool)
        """Recovering cars sent to the estimate (or the prior), re-aimed at each camera pose."""
        self._prior_vetoes = np.zeros(n_cars, dtype=np.int64)
        self._prior_turn_backs = np.zeros(n_cars, dtype=np.int64)
        """Crossings vetoed and cars turned back by the prior, each against `PRIOR_VETOES`."""
        self.inner_check = False
        """With an estimate: a tracking car that believes black well inside it turns back."""
        self.turned_back_by_estimate = np.zeros(n_cars, dtype=np.int64)
        self.curvature_ahead = False
        """With a closed estimate: a tracking car bends with the estimate's curvature where
        it is, instead of the curvature of its last chords."""
        self.unmapped_speed_factor = 1.0
        """Speed setpoint of a car the camera sees before the map closes, as a fraction of
        the nominal speed (`estimate.unmapped_speed_factor`)."""
        self._mapped = False
        self._searched = np.zeros(n_cars, bool)
        self._bent_at_s = np.full(n_cars, -np.inf)
        self._checked_at_s = np.full(n_cars, -np.inf)
        self._homed_at_s = np.full(n_cars, -np.inf)
        """Capture time of the camera pose each car last homed from."""

    @property
    def holds_any(self) -> bool:
        """Whether there is a map to use: the fleet's estimate or a prior."""
        return self.fleet_boundary is not None or self.prior_boundary is not None

    def restart(self, i: int) -> None:
        """Car i starts afresh (`AgentCore.restart`): the map stays, and so do its counters;
        what the map knew of the car's past is forgotten."""
        self._lost_seen[i] = self.states[i]["lost_events"]
        self._searched[i] = False
        self._on_probation[i] = False
        self._on_estimate[i] = False
        self._prior_vetoes[i] = self._prior_turn_backs[i] = 0
        for pose_t_s in (
            self._set_down_checked_s,
            self._homed_at_s,
            self._checked_at_s,
            self._bent_at_s,
        ):
            pose_t_s[i] = -np.inf

    def on_estimate(self, x_m, y_m, closed: bool) -> None:
        """The fleet's boundary estimate (samples along it, world frame): from now on a car
        that loses the boundary heads for the estimate's nearest point
        (`vehicle_agent.fleet_boundary`). Only a closed one is taken: an open estimate grows
        at its ends toward the crossings it is given, and a car that tracks false crossings
        away from the tape would pull it along and home on it, ever further out."""
        if not closed:
            return
        try:
            boundary = FleetBoundary(x_m, y_m, closed)
        except ValueError:
            self.estimates_unusable += 1  # the last usable estimate stays
            return
        if self.fleet_boundary is None:
            self._lost_seen[:] = self.states["lost_events"]  # only losses from now on
        self.fleet_boundary = boundary

    def on_prior(self, x_m, y_m) -> None:
        """A closed estimate from an earlier run of the same boundary (samples along it, the
        way the cars drive, world frame): until the fleet's own estimate closes, a car set down
        off the tape or lost heads for it, and it vetoes a recovery's crossing far from it and
        turns back a car reading black well inside it, at most `PRIOR_VETOES` times a car
        each; it bends no car. So a map that no longer fits costs a search, not a car held off
        the tape."""
        self.prior_boundary = FleetBoundary(x_m, y_m, closed=True)

    def in_frame(self, boundary: FleetBoundary, i: int) -> FleetBoundary:
        """`boundary` in car i's own frame: mirrored for a car that tracks clockwise
        (`vehicle_agent.sense`)."""
        if self.states["sense"][i] > 0.0:
            return boundary
        return boundary.mirrored()

    def by_frame(self, cars: np.ndarray, boundary: FleetBoundary):
        """`cars` split by the sense they track in, each group with `boundary` in its frame."""
        clockwise = self.states["sense"][cars] < 0.0
        for group in (cars[~clockwise], cars[clockwise]):
            if len(group):
                yield group, self.in_frame(boundary, int(group[0]))

    def homing_boundary(self) -> FleetBoundary:
        """What set-down and lost cars head for: the fleet's estimate, else the prior."""
        return self.fleet_boundary if self.fleet_boundary is not None else self.prior_boundary

    def holds_closed_map(self) -> bool:
        """Whether the cars hold a closed map of the boundary: that estimate or prior, closed."""
        boundary = self.homing_boundary()
        return boundary is not None and boundary.closed

    def after_sample(self) -> None:
        """After each sample, what the fleet's estimate (or the prior) is used for
        (`estimate.*` keys)."""
        # A car off the strip is the map's to bring back (vehicle_agent/acquisition.py).
        self.states["mapped"] = self.holds_closed_map()
        if self.home_set_down:
            self._home_the_set_down()
        self._home_the_newly_lost()
        boundary = self.fleet_boundary
        if boundary is None:
            self._veto_far_crossings(self.prior_boundary, self._prior_vetoes)
            if self.inner_check:
                self._turn_back_the_inner(self.prior_boundary, self._prior_turn_backs)
            return
        self._veto_far_crossings(boundary)
        if self.inner_check and boundary.closed:
            self._turn_back_the_inner(boundary)
        if self.curvature_ahead and boundary.closed:
            self._bend_with_estimate()

    def _home_the_set_down(self) -> None:
        """At each new camera pose of a car set down off the tape that has not met it yet
        (waiting out its first second, or searching with no boundary seen): farther than
        `SUSPECT_M` from the estimate, it heads for the estimate's nearest point instead of
        searching (`fleet_boundary.take_edge_from`)."""
        states, boundary = self.states, self.homing_boundary()
        phase = states["acq_phase"]
        starting = (phase == acquisition.IDLE) | (
            (phase == acquisition.SEARCH) & (states["seen_n"] == 0)
        )
        candidates = (
            starting
            & (states["mode"] == recovery.TRACKING)
            & (states["camera_t_s"] > self._set_down_checked_s)
        )
        for i in np.flatnonzero(candidates):
            self._set_down_checked_s[i] = states["camera_t_s"][i]
            if take_edge_from(states[i], self.in_frame(boundary, i), self.params.speed_mps):
                self.set_down_homed[i] += 1
                self._homed_at_s[i] = states["camera_t_s"][i]
                self._on_estimate[i] = True

    def _home_the_newly_lost(self) -> None:
        """Cars lost since the last sample head for the estimate (`home_lost`); a homing car
        aims anew at each camera pose."""
        states, boundary = self.states, self.homing_boundary()
        lost = states["lost_events"]
        if not np.array_equal(lost, self._lost_seen):
            for i in np.flatnonzero(lost != self._lost_seen):
                is_recovering = states[i]["mode"] == recovery.RECOVERING
                self._on_estimate[i] = False  # a new loss: its own points, unless sent below
                here = self.in_frame(boundary, i)
                if self.home_lost and is_recovering and home_on(states[i], here):
                    self.homed_on_estimate[i] += 1
                    self._homed_at_s[i] = -np.inf
                    self._on_estimate[i] = True
            self._lost_seen[:] = lost
        # Each new camera pose of a recovering car far from the estimate picks the nearest
        # point anew (the car may have drifted, or have been lost on a pose it left since).
        # A prior only while the car is on its way: where it has arrived, the search decides
        # (a map that no longer fits must not call the car back to it).
        trusted = self.fleet_boundary is not None
        recovering = states["mode"] == recovery.RECOVERING
        sent = self._on_estimate | self.home_lost  # with home_lost off, only set-down cars
        for i in np.flatnonzero(sent & recovering & (states["camera_t_s"] > self._homed_at_s)):
            self._homed_at_s[i] = states[i]["camera_t_s"]
            here = self.in_frame(boundary, i)
            far = trusted and far_from(states[i], here, SUSPECT_M)
            if states[i]["homing"] or far:
                home_on(states[i], here)

    def _veto_far_crossings(self, boundary: FleetBoundary, budget=None) -> None:
        """A car put on probation by a crossing far from the estimate recovers on; with a
        `budget` (uses so far, per car), `PRIOR_VETOES` times a car at most."""
        states = self.states
        probation = np.isfinite(states["probation_until_s"]) & ~self._on_probation
        if budget is not None:
            probation &= budget < PRIOR_VETOES
        for i in np.flatnonzero(probation):
            if far_from(states[i], self.in_frame(boundary, i), SUSPECT_M):
                reject_recovery_crossing(states[i])
                self.vetoed_by_estimate[i] += 1
                if budget is not None:
                    budget[i] += 1
        self._on_probation = np.isfinite(states["probation_until_s"])

    def _bend_with_estimate(self) -> None:
        """At each new camera pose of a tracking car near the estimate: the estimate's
        curvature just ahead of the car is what its hold follows (NaN otherwise)."""
        states, boundary = self.states, self.fleet_boundary
        tracking = states["mode"] == recovery.TRACKING
        states["map_curvature_1_m"][~tracking] = np.nan
        cars = np.flatnonzero(tracking & (states["camera_t_s"] > self._bent_at_s))
        if not len(cars):
            return
        self._bent_at_s[cars] = states["camera_t_s"][cars]
        for group, here in self.by_frame(cars, boundary):
            c = states[group]
            j, distance_m = here.nearest_of(c["camera_x_m"], c["camera_y_m"])
            curvature = here.curvature_at(j, MAP_LEAD_M, MAP_HALF_M)
            states["map_curvature_1_m"][group] = np.where(distance_m > SUSPECT_M, np.nan, curvature)

    def _turn_back_the_inner(self, boundary: FleetBoundary, budget=None) -> None:
        """At each new camera pose of a tracking car that believes black: if the pose lies
        more than `INNER_M` inside the estimate, the car is on the inner asphalt; it turns
        back toward the estimate as from an overrun (`first_contact.take_back`), once per
        crossing; with a `budget`, `PRIOR_VETOES` times a car at most."""
        states = self.states
        candidates = (
            (states["mode"] == recovery.TRACKING)
            & (states["side"] == BLACK)
            & (states["acq_phase"] == acquisition.OVER)
            & ~states["acq_turned"]
            & (states["camera_t_s"] > self._checked_at_s)
            & (True if budget is None else budget < PRIOR_VETOES)
        )
        cars = np.flatnonzero(candidates)
        if not len(cars):
            return
        self._checked_at_s[cars] = states["camera_t_s"][cars]
        for group, here in self.by_frame(cars, boundary):
            inside_m = here.inside_of(states["camera_x_m"][group], states["camera_y_m"][group])
            for i in group[inside_m > INNER_M]:
                c = states[i]
                now = dead_reckoning.pose_now(self._rows[i], int(c["k"])).copy()
                first_contact.take_back(self._params, c, now)
                c["acq_heading_rad"] = turn_back_heading_rad(c, here, float(now[2]))
                c["acq_turned"] = True
                self.turned_back_by_estimate[i] += 1
                if budget is not None:
                    budget[i] += 1

    def before_sample(self) -> None:
        """Before each sample, until the fleet holds a closed map of the boundary (its
        estimate, or a prior): a car that took the edge where it was set down (it never had to
        search for it, `_searched`), tracks it and has been seen by the camera drives at
        `unmapped_speed_factor` of the nominal speed. Once the map is closed every car so
        slowed is back at the nominal speed. Without the camera no map can come, and the car
        keeps its speed; a car that searched keeps the speeds its acquisition sets (slowed
        after the hand-over to the follower, such cars took the edge later: docs/estimation.md).
        Not with the convoy, whose law sets the speed."""
        if self.unmapped_speed_factor == 1.0 or self.convoy_on or self._mapped:
            return
        states = self.states
        nominal = self.params.speed_mps
        slow_mps = nominal * self.unmapped_speed_factor
        if self.holds_closed_map():
            self._mapped = True
            speeds = states["speed_mps"]
            speeds[speeds == slow_mps] = nominal
            return
        phase = states["acq_phase"]
        self._searched |= (phase != acquisition.IDLE) & (phase != acquisition.OVER)
        slow = (
            (phase == acquisition.OVER)
            & (states["mode"] == recovery.TRACKING)
            & np.isfinite(states["camera_t_s"])
            & ~self._searched
        )
        states["speed_mps"][slow] = slow_mps
