"""One car's on-board boundary follower, for one car or a batch (a single car is a batch of one).

Per sensor sample: pre-filter (eqs. 5–6) → CUSUM pair (eqs. 3–4) → side decision → steering
(eq. 1 or eq. 2) with recovery after a missed boundary (vehicle_agent/step.py). The core never
reads a clock or ground truth: time comes with the sample, position only from the overhead
camera, and the camera serves recovery and the convoy.

With a convoy (`ConvoyParams`), each car's speed setpoint comes from its convoy law (eq. 7,
vehicle_agent/convoy.py) instead of the nominal speed: `update_convoy(t_s, peers)` takes the
others' reports and sets it; `peer_states()` gives what each car publishes of itself.
"""

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from scenario.agent_params import AgentParams
from vehicle_agent import acquisition, dead_reckoning, recovery, sense
from vehicle_agent.convoy import ConvoyOutput, ConvoyParams, PeerReport
from vehicle_agent.convoy_member import ConvoyMember
from vehicle_agent.crossing_point import CrossingPoint, crossing_point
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
from vehicle_agent.peer_board import PeerBoard
from vehicle_agent.state import HISTORY, SAMPLE_OUTPUT, initial_state, params_record
from vehicle_agent.step import agent_coast, agent_step, camera_update
from vehicle_agent.trail import Odometer


@dataclass(frozen=True)
class AgentOutput:
    """The commands and inner signals after one sample (arrays, one entry per car)."""

    turn_rate_cmd: np.ndarray
    """Commanded turn rate [rad/s, counter-clockwise positive]."""
    speed_cmd: np.ndarray
    """Commanded speed [m/s]."""
    z_filt: np.ndarray
    """Pre-filtered sample [counts] (the raw sample when the pre-filter is off)."""
    upper: np.ndarray
    """U after the sample [counts]."""
    lower: np.ndarray
    """L after the sample [counts]."""
    side: np.ndarray
    """Declared side: +1 teal, −1 black, 0 not yet known."""
    crossed: np.ndarray
    """Cars whose declared side flipped at this sample (a detected crossing)."""
    valid: np.ndarray
    """Cars whose sample was accepted."""


class OneCarOutput(NamedTuple):
    """`AgentOutput` of a one-car core, as Python numbers (same fields and units)."""

    turn_rate_cmd: float
    speed_cmd: float
    z_filt: float
    upper: float
    lower: float
    side: int
    crossed: bool
    valid: bool


assert OneCarOutput._fields == SAMPLE_OUTPUT.names  # the row's fields, in the row's order


class AgentCounters:
    """Health and event counts per car (views of the state)."""

    def __init__(self, states: np.ndarray):
        self._states = states

    @property
    def samples_rejected(self) -> np.ndarray:
        return self._states["samples_rejected"]

    @property
    def crossings(self) -> np.ndarray:
        return self._states["crossings"]

    @property
    def lost_events(self) -> np.ndarray:
        return self._states["lost_events"]

    @property
    def recoveries(self) -> np.ndarray:
        return self._states["recoveries"]

    @property
    def circling_events(self) -> np.ndarray:
        """Lost events the circling check declared (vehicle_agent/circling.py)."""
        return self._states["circling_events"]

    @property
    def off_strip_events(self) -> np.ndarray:
        """Lost events declared for grey asphalt read while tracking (`grey_dwell_arcs`)."""
        return self._states["off_strip_events"]


PRIOR_VETOES = 3
"""Crossings a car's prior (an earlier run's estimate) may veto, and times it may turn the car
back, at most: past them the prior may no longer fit the boundary, and the sensor is believed."""
COUNTERS = (
    "samples_rejected",
    "crossings",
    "lost_events",
    "circling_events",
    "off_strip_events",
    "recoveries",
)
"""The state's counters: they run for the whole run, across a restart."""


class AgentCore:
    """Boundary following for `n_cars` cars that share one set of parameters, and optionally
    each car's convoy law (`car_ids` name the cars in the convoy's order; default 1..n)."""

    def __init__(
        self,
        params: AgentParams,
        n_cars: int = 1,
        convoy: ConvoyParams | None = None,
        car_ids: Sequence[int] | None = None,
    ):
        if convoy is not None and params.either_sense:
            params = replace(params, either_sense=False)  # a convoy goes round one way
        self.params = params
        self.n_cars = n_cars
        self.car_ids = tuple(range(1, n_cars + 1) if car_ids is None else map(int, car_ids))
        if len(self.car_ids) != n_cars:
            raise ValueError(f"expected {n_cars} car ids, got {len(self.car_ids)}")
        self._params = params_record(params)[0]
        self.states = initial_state(params, n_cars)
        self._rows = dead_reckoning.new_rows(n_cars, HISTORY)
        self._out = np.zeros(n_cars, dtype=SAMPLE_OUTPUT)
        self._z_one = np.zeros(1)
        self.counters = AgentCounters(self.states)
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
        self.unmapped_speed_factor = 1.0
        """Speed setpoint of a car the camera sees before the map closes, as a fraction of
        the nominal speed (`estimate.unmapped_speed_factor`)."""
        self._mapped = False
        self._searched = np.zeros(n_cars, bool)
        """With a closed estimate: a tracking car bends with the estimate's curvature where
        it is, instead of the curvature of its last chords."""
        self._bent_at_s = np.full(n_cars, -np.inf)
        self._checked_at_s = np.full(n_cars, -np.inf)
        self._homed_at_s = np.full(n_cars, -np.inf)
        """Capture time of the camera pose each car last homed from."""
        self.convoy = convoy
        self.members: list[ConvoyMember] = []
        if convoy is not None:
            if convoy.speed_nominal_mps != params.speed_mps:
                raise ValueError(
                    f"convoy's nominal speed {convoy.speed_nominal_mps:g} m/s is not the "
                    f"agent's {params.speed_mps:g} m/s"
                )
            near_m = convoy.slow_gap_m + convoy.hysteresis_m
            self.peer_board = PeerBoard(convoy, convoy.order, near_m)
            """What these cars have heard of the convoy: every car hears every report, so the
            members share one board."""
            self.members = [ConvoyMember(i, convoy, self.peer_board) for i in self.car_ids]
            self._odometers = [Odometer(convoy.trail_spacing_m) for _ in self.car_ids]
            self._progress_m = np.zeros(n_cars)
            self._published_t_s = np.full(n_cars, -np.inf)

    def restart(self, i: int) -> None:
        """Car i's agent starts afresh, as its process does when the car has been picked up,
        set down elsewhere and started again: a new state and dead-reckoned path. The fleet's
        estimate stays (a restarted process has the next one within a period), and so do the
        counters so far, so that a run's totals add up."""
        kept = {name: self.states[i][name] for name in COUNTERS}
        self.states[i] = initial_state(self.params, 1)[0]
        for name, value in kept.items():
            self.states[i][name] = value
        self._rows[i] = 0.0
        self._lost_seen[i] = self.states[i]["lost_events"]
        self._searched[i] = False
        self._on_probation[i] = False
        self._on_estimate[i] = False
        self._prior_vetoes[i] = self._prior_turn_backs[i] = 0
        if self.convoy is not None:  # a restarted process counts its progress from 0
            self._odometers[i] = Odometer(self.convoy.trail_spacing_m)
            self._progress_m[i] = 0.0
        for pose_t_s in (
            self._set_down_checked_s,
            self._homed_at_s,
            self._checked_at_s,
            self._bent_at_s,
        ):
            pose_t_s[i] = -np.inf

    def mirror(self, i: int) -> None:
        """Car i takes the other sense round the boundary (`vehicle_agent.sense`): what it
        publishes in the world frame stays as it was."""
        sense.mirror(self.states[i], self._rows[i])

    def on_camera(self, capture_t_s: float, x_m, y_m, heading_rad):
        """A camera frame's poses of these cars (NaN where not seen), captured at capture_t_s."""
        poses = [np.ascontiguousarray(v, dtype=np.float64) for v in (x_m, y_m, heading_rad)]
        if any(v.shape != (self.n_cars,) for v in poses):
            shapes = [v.shape for v in poses]
            raise ValueError(f"camera poses must have shape ({self.n_cars},), got {shapes}")
        camera_update(self.states, float(capture_t_s), *poses)
        if self.convoy is not None:
            x, y = poses[0], poses[1]
            for i, odometer in enumerate(self._odometers):
                if np.isfinite(x[i]) and np.isfinite(y[i]):
                    self._progress_m[i] = odometer.update(float(x[i]), float(y[i]))

    def own_report(self, i: int) -> PeerReport:
        """Car i's PeerState content: its last camera position and its progress (NaN before
        its first camera pose); alive while it is tracking."""
        return self.own_reports(slice(i, i + 1))[0]

    def own_reports(self, cars: slice = slice(None)) -> list[PeerReport]:
        """The `own_report` of each car in `cars` (default: all), read from the state's
        columns at once."""
        c = self.states[cars]
        alive = (c["mode"] == recovery.TRACKING).tolist()
        return [
            PeerReport(car_id, t, x, y, progress, speed, live)
            for car_id, t, x, y, progress, speed, live in zip(
                self.car_ids[cars],
                c["camera_t_s"].tolist(),
                c["camera_x_m"].tolist(),
                (c["sense"] * c["camera_y_m"]).tolist(),  # the world's frame (sense.py)
                self._progress_m[cars].tolist(),
                c["speed_mps"].tolist(),
                alive,
                strict=True,
            )
        ]

    def peer_states(self) -> list[PeerReport]:
        """The reports these cars publish: each car whose camera pose is new since the last
        call (a car not seen has nothing new to say)."""
        reports = []
        for i, report in enumerate(self.own_reports()):
            if math.isfinite(report.t_s) and report.t_s > self._published_t_s[i]:
                self._published_t_s[i] = report.t_s
                reports.append(report)
        return reports

    def update_convoy(self, t_s: float, peers: Iterable[PeerReport] = ()) -> list[ConvoyOutput]:
        """Each car's convoy law at time t_s with the reports received since the last call
        (a car's own report among them is ignored); sets each car's speed setpoint."""
        if self.convoy is None:
            raise RuntimeError("update_convoy() without a convoy: AgentCore(..., convoy=...)")
        t_s = float(t_s)
        for report in peers:
            self.peer_board.receive(report, t_s)
        outputs = []
        for i, (member, own) in enumerate(zip(self.members, self.own_reports(), strict=True)):
            out = member.update(t_s, own)
            self.states["speed_mps"][i] = out.speed_mps
            outputs.append(out)
        return outputs

    def on_missed(self, t_s: float, n_driven, stood_s=0.0, n_turned=None, n_standing=0) -> None:
        """Samples that never arrived, the last of them due at t_s: each car drove on for
        ``n_driven`` sample periods [count ≥ 0] (dead reckoning advances) — the first
        ``n_turned`` of them (default: all) with its last command, the rest straight on (its
        firmware straightened the wheel of a stale command) — then stood still for ``stood_s``
        [s ≥ 0] (its command had timed out; the lost check's clock pauses meanwhile), and
        stands on for the next ``n_standing`` samples [count ≥ 0]: those that come before its
        next command can reach it (the rest of its batch)."""
        n = np.ascontiguousarray(n_driven, dtype=np.int64).reshape(-1)
        if n.size != self.n_cars:
            raise ValueError(f"expected {self.n_cars} counts of missed samples, got {n.size}")
        turned = n if n_turned is None else np.ascontiguousarray(n_turned, dtype=np.int64)
        turned = np.broadcast_to(turned.reshape(-1), n.shape)
        stood = np.broadcast_to(np.asarray(stood_s, dtype=np.float64), (self.n_cars,))
        if not np.all(np.isfinite(stood)):
            raise ValueError(f"stood_s must be finite, got {stood_s!r}")
        agent_coast(
            self._params,
            self.states,
            self._rows,
            float(t_s),
            np.maximum(n, 0),
            np.ascontiguousarray(np.clip(turned, 0, np.maximum(n, 0))),
            np.ascontiguousarray(np.maximum(stood, 0.0)),
            np.ascontiguousarray(np.broadcast_to(np.maximum(n_standing, 0), n.shape)),
        )
        if self.fleet_boundary is not None or self.prior_boundary is not None:
            self._use_the_estimate()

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

    def _in_frame(self, boundary: FleetBoundary, i: int) -> FleetBoundary:
        """`boundary` in car i's own frame: mirrored for a car that tracks clockwise
        (`vehicle_agent.sense`)."""
        if self.states["sense"][i] > 0.0:
            return boundary
        return boundary.mirrored()

    def _by_frame(self, cars: np.ndarray, boundary: FleetBoundary):
        """`cars` split by the sense they track in, each group with `boundary` in its frame."""
        clockwise = self.states["sense"][cars] < 0.0
        for group in (cars[~clockwise], cars[clockwise]):
            if len(group):
                yield group, self._in_frame(boundary, int(group[0]))

    def _homing_boundary(self) -> FleetBoundary:
        """What set-down and lost cars head for: the fleet's estimate, else the prior."""
        return self.fleet_boundary if self.fleet_boundary is not None else self.prior_boundary

    def _holds_closed_map(self) -> bool:
        """Whether the cars hold a closed map of the boundary: that estimate or prior, closed."""
        boundary = self._homing_boundary()
        return boundary is not None and boundary.closed

    def _use_the_estimate(self) -> None:
        """After each sample, what the fleet's estimate (or the prior) is used for
        (`estimate.*` keys)."""
        # A car off the strip is the map's to bring back (vehicle_agent/acquisition.py).
        self.states["mapped"] = self._holds_closed_map()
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
        states, boundary = self.states, self._homing_boundary()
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
            if take_edge_from(states[i], self._in_frame(boundary, i), self.params.speed_mps):
                self.set_down_homed[i] += 1
                self._homed_at_s[i] = states["camera_t_s"][i]
                self._on_estimate[i] = True

    def _home_the_newly_lost(self) -> None:
        """Cars lost since the last sample head for the estimate (`home_lost`); a homing car
        aims anew at each camera pose."""
        states, boundary = self.states, self._homing_boundary()
        lost = states["lost_events"]
        if not np.array_equal(lost, self._lost_seen):
            for i in np.flatnonzero(lost != self._lost_seen):
                is_recovering = states[i]["mode"] == recovery.RECOVERING
                self._on_estimate[i] = False  # a new loss: its own points, unless sent below
                here = self._in_frame(boundary, i)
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
            here = self._in_frame(boundary, i)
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
            if far_from(states[i], self._in_frame(boundary, i), SUSPECT_M):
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
        for group, here in self._by_frame(cars, boundary):
            c = states[group]
            j, distance_m = here.nearest_of(c["camera_x_m"], c["camera_y_m"])
            curvature = here.curvature_at(j, MAP_LEAD_M, MAP_HALF_M)
            states["map_curvature_1_m"][group] = np.where(distance_m > SUSPECT_M, np.nan, curvature)

    def _turn_back_the_inner(self, boundary: FleetBoundary, budget=None) -> None:
        """At each new camera pose of a tracking car that believes black: if the pose lies
        more than `INNER_M` inside the estimate, the car is on the inner asphalt; it turns
        back toward the estimate as from an overrun (`acquisition.take_back`), once per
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
        for group, here in self._by_frame(cars, boundary):
            inside_m = here.inside_of(states["camera_x_m"][group], states["camera_y_m"][group])
            for i in group[inside_m > INNER_M]:
                c = states[i]
                now = dead_reckoning.pose_now(self._rows[i], int(c["k"])).copy()
                acquisition.take_back(self._params, c, now)
                c["acq_heading_rad"] = turn_back_heading_rad(c, here, float(now[2]))
                c["acq_turned"] = True
                self.turned_back_by_estimate[i] += 1
                if budget is not None:
                    budget[i] += 1

    def crossing_point(self, i: int, detected_t_s: float) -> CrossingPoint:
        """Where car i crossed, for a crossing detected at the sample just taken at
        detected_t_s (`vehicle_agent.crossing_point`); no position for the fleet's estimate
        unless the car was tracking, past any probation and any taking of the edge from the
        asphalt (`vehicle_agent.acquisition`): a searching car's crossings are mostly the
        asphalt's noise, and an estimate grown from them leads a lost car on along its own
        path, and a car bending with it off the edge (docs/estimation.md)."""
        point = crossing_point(self.params, self.states[i], self._rows[i], detected_t_s)
        c = self.states[i]
        settled = c["acq_phase"] == acquisition.OVER and not np.isfinite(c["probation_until_s"])
        if c["mode"] == recovery.TRACKING and settled:
            return point
        return replace(point, x_m=math.nan, y_m=math.nan, sigma_m=math.nan)

    def on_one_sample(self, t_s: float, z_raw: float) -> OneCarOutput:
        """`on_sample` for a core of one car, as Python numbers (the agent process's path:
        one call instead of eight array copies)."""
        if self.n_cars != 1:
            raise ValueError(f"on_one_sample is for one car, this core has {self.n_cars}")
        self._z_one[0] = z_raw
        self._set_unmapped_speed()
        agent_step(self._params, self.states, self._rows, float(t_s), self._z_one, self._out)
        if self.fleet_boundary is not None or self.prior_boundary is not None:
            self._use_the_estimate()
        return OneCarOutput(*self._out[0].item())

    def _set_unmapped_speed(self) -> None:
        """Before each sample, until the fleet holds a closed map of the boundary (its
        estimate, or a prior): a car that took the edge where it was set down (it never had to
        search for it, `_searched`), tracks it and has been seen by the camera drives at
        `unmapped_speed_factor` of the nominal speed. Once the map is closed every car so
        slowed is back at the nominal speed. Without the camera no map can come, and the car
        keeps its speed; a car that searched keeps the speeds its acquisition sets (slowed
        after the hand-over to the follower, such cars took the edge later: docs/estimation.md).
        Not with the convoy, whose law sets the speed."""
        if self.unmapped_speed_factor == 1.0 or self.convoy is not None or self._mapped:
            return
        states = self.states
        nominal = self.params.speed_mps
        slow_mps = nominal * self.unmapped_speed_factor
        if self._holds_closed_map():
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

    def on_sample(self, t_s: float, z_raw) -> AgentOutput:
        """One IR sample per car at time t_s; returns the commands to send."""
        z = np.ascontiguousarray(z_raw, dtype=np.float64)
        if z.size != self.n_cars:
            raise ValueError(f"expected {self.n_cars} samples, got {z.size}")
        z = z.reshape(self.n_cars)
        self._set_unmapped_speed()
        agent_step(self._params, self.states, self._rows, float(t_s), z, self._out)
        if self.fleet_boundary is not None or self.prior_boundary is not None:
            self._use_the_estimate()
        o = self._out
        return AgentOutput(
            turn_rate_cmd=o["turn_rate_cmd"].copy(),
            speed_cmd=o["speed_cmd"].copy(),
            z_filt=o["z_filt"].copy(),
            upper=o["upper"].copy(),
            lower=o["lower"].copy(),
            side=o["side"].copy(),
            crossed=o["crossed"].copy(),
            valid=o["valid"].copy(),
        )
