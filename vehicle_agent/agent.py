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
from vehicle_agent.map_use import MapUse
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
        self.map_use = MapUse(params, self._params, self.states, self._rows, convoy is not None)
        """What the cars do with a map of the boundary (the fleet's estimate, a prior)."""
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
        self.map_use.restart(i)
        if self.convoy is not None:  # a restarted process counts its progress from 0
            self._odometers[i] = Odometer(self.convoy.trail_spacing_m)
            self._progress_m[i] = 0.0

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
        if self.map_use.holds_any:
            self.map_use.after_sample()

    def on_estimate(self, x_m, y_m, closed: bool) -> None:
        """The fleet's boundary estimate (samples along it, world frame), taken when closed
        (`MapUse.on_estimate`)."""
        self.map_use.on_estimate(x_m, y_m, closed)

    def on_prior(self, x_m, y_m) -> None:
        """A closed estimate from an earlier run of the same boundary (`MapUse.on_prior`)."""
        self.map_use.on_prior(x_m, y_m)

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
        self.map_use.before_sample()
        agent_step(self._params, self.states, self._rows, float(t_s), self._z_one, self._out)
        if self.map_use.holds_any:
            self.map_use.after_sample()
        return OneCarOutput(*self._out[0].item())

    def on_sample(self, t_s: float, z_raw) -> AgentOutput:
        """One IR sample per car at time t_s; returns the commands to send."""
        z = np.ascontiguousarray(z_raw, dtype=np.float64)
        if z.size != self.n_cars:
            raise ValueError(f"expected {self.n_cars} samples, got {z.size}")
        z = z.reshape(self.n_cars)
        self.map_use.before_sample()
        agent_step(self._params, self.states, self._rows, float(t_s), z, self._out)
        if self.map_use.holds_any:
            self.map_use.after_sample()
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
