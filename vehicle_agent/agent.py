"""One car's on-board boundary follower, vectorized over cars (a single car is a batch of one).

Per sensor sample: pre-filter (eqs. 5–6) → CUSUM pair (eqs. 3–4) → side decision → steering
(eq. 1 or eq. 2) with recovery after a missed boundary. The core never reads a clock or
ground truth: time comes with the sample, position only from the overhead camera, and the
camera serves recovery alone.
"""

from dataclasses import dataclass

import numpy as np

from vehicle_agent import recovery
from vehicle_agent.cusum import UNKNOWN, Cusum, threshold_side
from vehicle_agent.dead_reckoning import DeadReckoning
from vehicle_agent.params import AgentParams
from vehicle_agent.prefilter import PreFilter
from vehicle_agent.steering import arc_turn_rate, crossing_turn, wrap_angle
from vehicle_agent.tangent import TangentEstimate

ADC_MAX = 1023.0


@dataclass(frozen=True)
class AgentOutput:
    """The commands and inner signals after one sample (arrays, one entry per car)."""

    turn_rate_cmd: np.ndarray
    """Commanded turn rate [rad/s, counter-clockwise positive]."""
    speed_cmd: np.ndarray
    """Commanded speed [m/s]."""
    z_filt: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    side: np.ndarray
    crossed: np.ndarray
    """Cars whose declared side flipped at this sample (a detected crossing)."""
    valid: np.ndarray
    """Cars whose sample was accepted."""


@dataclass
class AgentCounters:
    """Health and event counts per car."""

    samples_rejected: np.ndarray
    crossings: np.ndarray
    lost_events: np.ndarray
    recoveries: np.ndarray


class AgentCore:
    """Boundary following for `n_cars` cars that share one set of parameters."""

    def __init__(self, params: AgentParams, n_cars: int = 1):
        p = params
        self.params = p
        self.n_cars = n_cars
        self.prefilter = PreFilter(p.gain, n_cars)
        self.cusum = Cusum(p.threshold_b, p.drift_up, p.drift_low, p.flip_threshold, n_cars)
        self.path = DeadReckoning(n_cars)
        self.speed_mps = np.full(n_cars, p.speed_mps)
        self.mode = np.full(n_cars, recovery.TRACKING)
        self.t_s = np.full(n_cars, np.nan)
        self.last_crossing_t_s = np.full(n_cars, np.nan)
        self.tangent = TangentEstimate(
            n_cars, max_curvature_1_m=p.max_curvature_1_m, smoothing=p.curvature_smoothing
        )
        self.step_left_rad = np.zeros(n_cars)
        self.hold_turn_rate = np.zeros(n_cars)
        self.hold_until_m = np.full(n_cars, -np.inf)
        self.hold_from_m = np.zeros(n_cars)
        self.turn_rate_cmd = np.zeros(n_cars)
        # Recovery: the camera's pose of each car, the last known boundary point, search state.
        self.camera_xy = np.full((n_cars, 2), np.nan)
        self.camera_heading = np.full(n_cars, np.nan)
        self.boundary_fix_t_s = np.full(n_cars, np.nan)
        self.boundary_xy = np.full((n_cars, 2), np.nan)
        self.homing = np.zeros(n_cars, bool)
        self.search_turned_rad = np.zeros(n_cars)
        self.search_circles = np.zeros(n_cars)
        self.counters = AgentCounters(
            samples_rejected=np.zeros(n_cars, np.int64),
            crossings=np.zeros(n_cars, np.int64),
            lost_events=np.zeros(n_cars, np.int64),
            recoveries=np.zeros(n_cars, np.int64),
        )

    # ------------------------------------------------------------------ camera
    def on_camera(self, capture_t_s: float, x_m, y_m, heading_rad, seen=None):
        """A camera frame's poses of these cars (captured at `capture_t_s`)."""
        x_m, y_m, heading_rad = (np.asarray(v, float) for v in (x_m, y_m, heading_rad))
        seen = np.isfinite(x_m) & np.isfinite(y_m) & np.isfinite(heading_rad)
        self.camera_xy[seen, 0] = x_m[seen]
        self.camera_xy[seen, 1] = y_m[seen]
        self.camera_heading[seen] = heading_rad[seen]
        fix = seen & (capture_t_s >= self.boundary_fix_t_s)
        if fix.any():
            self.boundary_xy[fix] = self.camera_xy[fix]
            self.boundary_fix_t_s[fix] = np.nan

    # ------------------------------------------------------------------ sensor
    def on_sample(self, t_s: float, z_raw) -> AgentOutput:
        """One IR sample per car at time t_s; returns the commands to send."""
        p = self.params
        z = np.asarray(z_raw, dtype=float)
        valid = np.isfinite(z) & (z >= 0.0) & (z <= ADC_MAX)
        all_valid = bool(valid.all())
        update = None if all_valid else valid
        if not all_valid:
            self.counters.samples_rejected += ~valid
            z = np.where(valid, z, p.threshold_b)
        first = np.isnan(self.t_s)
        if first.any():
            self.last_crossing_t_s = np.where(first & valid, t_s, self.last_crossing_t_s)
        self.t_s = np.where(valid, t_s, self.t_s)

        z_filt = self.prefilter.step(z, update) if p.prefilter else z
        side_before = self.cusum.side
        if p.decision == "threshold":
            side = np.where(valid, threshold_side(z_filt, p.threshold_b), side_before)
            changed = side != side_before
            self.cusum.side = side
        else:
            changed = self.cusum.step(z_filt, update)
        crossed = self._handle_side_change(t_s, changed & (side_before != UNKNOWN))

        self._slow_loop(t_s, valid)
        turn = self._turn_command(valid)
        self.turn_rate_cmd = turn
        self.path.advance(turn, self.speed_mps, p.sample_period_s, update)
        return AgentOutput(
            turn_rate_cmd=turn.copy(),
            speed_cmd=self.speed_mps.copy(),
            z_filt=np.array(z_filt, dtype=float),
            upper=self.cusum.upper.copy(),
            lower=self.cusum.lower.copy(),
            side=self.cusum.side.copy(),
            crossed=crossed,
            valid=valid,
        )

    # ------------------------------------------------------------------ internals
    def _handle_side_change(self, t_s: float, crossed: np.ndarray) -> np.ndarray:
        """Record detected crossings, plan eq. 2's turn, end a recovery."""
        if not crossed.any():
            return crossed
        p = self.params
        side = self.cusum.side
        delay = p.delay_samples
        cx, cy, _, _ = self.path.back(delay)
        _, _, heading_now, s_now = self.path.now()
        self.counters.crossings += crossed
        recovered = crossed & (self.mode == recovery.RECOVERING)
        if recovered.any():
            self.counters.recoveries += recovered
            self.mode = np.where(recovered, recovery.TRACKING, self.mode)
            self.homing = self.homing & ~recovered
            self.tangent.forget(recovered)
        if p.controller == "improved":
            usable = self.tangent.on_crossing(crossed, cx, cy)
            edge = self.tangent.predicted(cx, cy)
            # A car that has just entered a side heads into it: 0 ≤ α ≤ max_entry.
            entry_angle = np.clip(
                side * wrap_angle(heading_now - np.where(usable, edge, 0.0)),
                0.0,
                p.max_entry_rad,
            )
            turn = np.clip(
                crossing_turn(side, entry_angle, p.theta_ref_rad), -p.max_step_rad, p.max_step_rad
            )
            hold = p.speed_mps * self.tangent.curvature_1_m
            chord = np.nan_to_num(self.tangent.last_chord_m, nan=0.0)
            until = s_now + p.hold_chords * chord + p.hold_margin_m
            self.step_left_rad = np.where(usable, turn, np.where(crossed, 0.0, self.step_left_rad))
            self.hold_turn_rate = np.where(usable, hold, self.hold_turn_rate)
            self.hold_until_m = np.where(
                usable, until, np.where(crossed, -np.inf, self.hold_until_m)
            )
            self.hold_from_m = np.where(usable, s_now, self.hold_from_m)
        self.last_crossing_t_s = np.where(crossed, t_s, self.last_crossing_t_s)
        self.boundary_fix_t_s = np.where(
            crossed, t_s - delay * p.sample_period_s, self.boundary_fix_t_s
        )
        return crossed

    def _slow_loop(self, t_s: float, valid: np.ndarray):
        """Lost check and start of recovery."""
        p = self.params
        lost = (
            valid
            & (self.mode == recovery.TRACKING)
            & recovery.is_lost(t_s, self.last_crossing_t_s, p.lost_after)
        )
        if lost.any():
            self.counters.lost_events += lost
            self.mode = np.where(lost, recovery.RECOVERING, self.mode)
            self.homing = np.where(lost, np.isfinite(self.boundary_xy[:, 0]), self.homing)
            self.search_turned_rad = np.where(lost, 0.0, self.search_turned_rad)
            self.search_circles = np.where(lost, 0.0, self.search_circles)
            self.step_left_rad = np.where(lost, 0.0, self.step_left_rad)
            self.hold_until_m = np.where(lost, -np.inf, self.hold_until_m)

    def _turn_command(self, valid: np.ndarray) -> np.ndarray:
        """What to steer, within the car's limits.

        After a crossing (improved law): eq. 2's turn, executed as fast as the car allows, then
        the boundary's estimated curvature until the next crossing is overdue; otherwise (and
        always with bang-bang) the arc of eq. 1 for the side the car is on.
        """
        p = self.params
        dt = p.sample_period_s
        side = self.cusum.side
        s_now = self.path.now()[3]
        holding = s_now < self.hold_until_m
        arc = arc_turn_rate(side, p.turn_rate_rad_s)
        # While holding: the boundary's curvature, trusted less as the next crossing grows
        # overdue, plus a gentle Kemp arc toward the edge.
        with np.errstate(invalid="ignore", divide="ignore"):
            overdue = (s_now - self.hold_from_m) / (self.hold_until_m - self.hold_from_m)
        trust = 1.0 - np.clip(np.nan_to_num(overdue), 0.0, 1.0)
        held = trust * self.hold_turn_rate + p.hold_bias_fraction * arc
        desired = np.where(holding, held, arc)
        stepping = self.step_left_rad != 0.0
        if stepping.any():
            base = np.where(holding, held, 0.0)
            extra = np.clip(self.step_left_rad / dt, -p.step_rate_rad_s, p.step_rate_rad_s)
            # Ease off early enough that the servo's return leaves no overshoot.
            rate_now = self.turn_rate_cmd - base
            braking = rate_now**2 / (2.0 * p.turn_slew_rad_s2)
            brake = (np.sign(rate_now) == np.sign(self.step_left_rad)) & (
                np.abs(self.step_left_rad) <= braking
            )
            desired = desired + np.where(stepping & ~brake, extra, 0.0)
        recovering = self.mode == recovery.RECOVERING
        if recovering.any():
            desired = np.where(recovering, self._recovery_turn(valid), desired)
        limit = p.max_turn_rate_rad_s
        desired = np.clip(desired, -limit, limit)
        slew = p.turn_slew_rad_s2 * dt
        turn = self.turn_rate_cmd + np.clip(desired - self.turn_rate_cmd, -slew, slew)
        turn = np.where(valid, turn, self.turn_rate_cmd)
        if stepping.any():
            base = np.where(holding, held, 0.0)
            done = np.where(stepping & valid & ~recovering, (turn - base) * dt, 0.0)
            left = self.step_left_rad - done
            over = np.sign(left) != np.sign(self.step_left_rad)
            self.step_left_rad = np.where(over | (np.abs(left) < 1e-6), 0.0, left)
        return turn

    def _recovery_turn(self, valid: np.ndarray) -> np.ndarray:
        p = self.params
        homing = self.homing & np.isfinite(self.camera_xy[:, 0])
        dist = np.hypot(
            self.boundary_xy[:, 0] - self.camera_xy[:, 0],
            self.boundary_xy[:, 1] - self.camera_xy[:, 1],
        )
        arrived = homing & (dist < p.recovery_arrive_m)
        self.homing = self.homing & ~arrived
        home_turn = recovery.homing_turn_rate(
            self.camera_xy[:, 0],
            self.camera_xy[:, 1],
            self.camera_heading,
            self.boundary_xy[:, 0],
            self.boundary_xy[:, 1],
            2.0 * p.turn_rate_rad_s,
        )
        search_turn = recovery.search_turn_rate(
            p.turn_rate_rad_s, self.search_circles, p.recovery_radius_growth
        )
        searching = ~self.homing & valid & (self.mode == recovery.RECOVERING)
        self.search_turned_rad = np.where(
            searching, self.search_turned_rad + search_turn * p.sample_period_s, 0.0
        )
        done_circle = self.search_turned_rad >= 2.0 * np.pi
        self.search_circles = np.where(done_circle, self.search_circles + 1, self.search_circles)
        self.search_turned_rad = np.where(done_circle, 0.0, self.search_turned_rad)
        return np.where(self.homing & homing, np.nan_to_num(home_turn), search_turn)
