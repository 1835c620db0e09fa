"""One sensor sample through a car's on-board algorithm, compiled, one car after another.

Per car: validate the sample → pre-filter (eqs. 5–6) → CUSUM pair (eqs. 3–4) → side and
crossing → eq. 2's turn at a crossing (or eq. 1's arc) → lost check and recovery → the car's
steering limits → dead reckoning of the command sent. Each car's numbers depend on its own
state only, so a batch of any size gives every car what it would get alone.
"""

import numpy as np
from numba import njit

from vehicle_agent import (
    acquisition,
    circling,
    dead_reckoning,
    edge_model,
    recovery,
    resume,
    seen_boundary,
    tangent,
)
from vehicle_agent.cusum import (
    BLACK,
    TEAL,
    UNKNOWN,
    cusum_lower_step,
    cusum_upper_step,
    decide_side,
    threshold_side,
)
from vehicle_agent.prefilter import prefilter_step
from vehicle_agent.state import BANG_BANG, HOLD_EDGE_MODEL, THRESHOLD
from vehicle_agent.steering import arc_turn_rate, crossing_turn, wrap_angle

ADC_MAX = 1023.0


@njit(cache=True)
def agent_step(p, states, rows, t_s, z_raw, out):
    """Process one sample per car (z_raw[i] for states[i]); fills out[i]."""
    for i in range(z_raw.shape[0]):
        c = states[i]
        o = out[i]
        z = z_raw[i]
        o.crossed = False
        o.valid = np.isfinite(z) and 0.0 <= z <= ADC_MAX
        if o.valid:
            _sample(p, c, rows[i], t_s, z, o)
        else:
            c.samples_rejected += 1
            if c.started:
                _slow_loop(p, c, rows[i], t_s)
        o.turn_rate_cmd = c.sense * c.turn_cmd_rad_s  # the mirrored frame's (sense.py)
        o.speed_cmd = 0.0 if c.resync else c.speed_mps  # standing for the look after a gap
        o.z_filt = c.z_hat if p.prefilter else (z if o.valid else np.nan)
        o.upper = c.upper
        o.lower = c.lower
        o.side = c.side


@njit(cache=True)
def _sample(p, c, rows, t_s, z, o):
    if not c.started:
        c.started = True
        c.last_cross_t_s = t_s
        c.next_control_t_s = t_s
        c.z_hat = z
    elif c.resync:
        if not resume.look(p, c, z):
            _stand(p, c, rows, t_s)
            return
        resume.after_gap(p, c, rows, t_s)
    elif p.prefilter:
        c.z_hat = prefilter_step(c.z_hat, z, p.gain)
    z_filt = c.z_hat if p.prefilter else z

    if np.isfinite(c.approach_until_m):
        resume.approaching(c, dead_reckoning.pose_now(rows, c.k)[3])
    waiting = c.black_held
    side_before = c.side
    if p.decision == THRESHOLD:
        c.side = threshold_side(z_filt, p.threshold_b)
        c.flip_margin = abs(z_filt - p.threshold_b)
        if waiting and c.side == BLACK:
            c.side = TEAL
        elif waiting:
            c.black_held = False
    else:
        upper = cusum_upper_step(c.upper, z_filt, p.threshold_b, p.drift_up)
        lower = cusum_lower_step(c.lower, z_filt, p.threshold_b, p.drift_low)
        if waiting:
            lower = 0.0  # no black before teal: this may be the asphalt inside the teal strip
            if upper > p.flip_threshold:
                c.black_held = False
                upper = 0.0
        c.side = decide_side(side_before, upper, lower, p.flip_threshold)
        if c.side != side_before:
            c.flip_margin = max(upper, -lower) - p.flip_threshold
            upper = 0.0
            lower = 0.0
        c.upper = upper
        c.lower = lower
    if c.side != side_before and side_before != UNKNOWN:
        o.crossed = True
        if acquisition.counts_crossing(p, c, rows):
            _on_crossing(p, c, rows, t_s)
    elif np.isfinite(c.probation_until_s) and t_s > c.probation_until_s:
        recovery.confirm(c)
    acquisition.update(p, c, rows, t_s, z, z_filt)

    _slow_loop(p, c, rows, t_s)
    if c.standing_samples > 0:
        # Taken while its firmware held it after a gap: it starts straight on this batch's
        # command (vehicle_agent/resume.py).
        c.standing_samples -= 1
        c.turn_cmd_rad_s = 0.0
        c.k = dead_reckoning.advance(rows, c.k, 0.0, 0.0, p.sample_period_s)
    elif c.speed_mps > 0.0:
        c.turn_cmd_rad_s = _turn_command(p, c, rows, t_s)
        c.k = dead_reckoning.advance(rows, c.k, c.turn_cmd_rad_s, c.speed_mps, p.sample_period_s)
        if _checks_circling(c):
            circling.note(p, c, rows)
        else:
            circling.forget(c)
    else:
        # Standing (the convoy's stop): no turn is asked of a car that does not move (its
        # servo would swing to full lock), and the path stays put.
        c.turn_cmd_rad_s = 0.0
        c.k = dead_reckoning.advance(rows, c.k, 0.0, 0.0, p.sample_period_s)


@njit(cache=True)
def _stand(p, c, rows, t_s):
    """A sample of the look after a gap: the car stands, its path stays put, and the lost
    check's clock pauses."""
    if c.standing_samples > 0:
        c.standing_samples -= 1
    c.still_s += p.sample_period_s
    _slow_loop(p, c, rows, t_s)
    c.turn_cmd_rad_s = 0.0
    c.k = dead_reckoning.advance(rows, c.k, 0.0, 0.0, p.sample_period_s)


@njit(cache=True)
def _slow_loop(p, c, rows, t_s):
    """The slow loop (the paper's 2 Hz): is the car lost? Runs on rejected samples too, so a
    car whose sensor has failed is declared lost rather than driving on blind. Time counts
    toward lost for the path it covers: standing still (speed setpoint 0) not at all, slower
    than the nominal speed in part (the convoy's speed_low, a car not yet on a map). A
    tracking car that circles on the spot is lost too, however often it crosses
    (vehicle_agent/circling.py)."""
    if c.speed_mps < p.speed_mps:
        # Driven slower than nominal, a period counts for the path it covers: the lost check
        # waits for as much path as at the nominal speed (all of it standing still).
        c.still_s += p.sample_period_s * (1.0 - max(c.speed_mps, 0.0) / p.speed_mps)
    if t_s >= c.next_control_t_s:
        c.next_control_t_s += p.control_period_s
        driving_t_s = t_s - c.still_s
        searching = acquisition.holds_lost_check(c)
        if (
            c.mode == recovery.TRACKING
            and not searching
            and recovery.is_lost(driving_t_s, c.last_cross_t_s, p.lost_after_s)
        ):
            recovery.start(c)
        elif _checks_circling(c) and circling.is_circling(p, c, rows):
            c.circling_events += 1
            c.lost_events += 1
            acquisition.search_again(p, c, rows, p.acquire_radius_m)
            circling.forget(c)


@njit(cache=True)
def _checks_circling(c):
    """The circling check runs on a car that tracks: not searching or recovering, not on a
    recovery's probation, not approaching the edge after a gap."""
    return (
        c.mode == recovery.TRACKING
        and not acquisition.holds_lost_check(c)
        and not np.isfinite(c.probation_until_s)
        and not np.isfinite(c.approach_until_m)
        and not c.resync
    )


@njit(cache=True)
def _on_crossing(p, c, rows, t_s):
    """Record a detected crossing, plan eq. 2's turn, end a recovery."""
    back = dead_reckoning.pose_back(rows, c.k, p.delay_samples)
    now = dead_reckoning.pose_now(rows, c.k)
    crossing_t_s = t_s - p.delay_samples * p.sample_period_s
    if np.isfinite(c.probation_until_s):
        # The side flipped back before the recovery was confirmed: a blip, search on.
        recovery.reject(c)
        return
    c.crossings += 1
    c.approach_until_m = np.nan
    if c.mode == recovery.RECOVERING:
        recovery.on_probation(c, t_s + p.recovery_confirm_s, crossing_t_s)
        tangent.forget(c)
    if p.controller != BANG_BANG:
        if tangent.add_crossing(p, c, back[0], back[1]):
            theta_ref = p.theta_ref_rad
            if np.isfinite(c.map_curvature_1_m):  # the fleet's estimate knows the bend
                ahead = np.hypot(back[0] - c.mid_x_m, back[1] - c.mid_y_m)
                edge = c.chord_rad + c.map_curvature_1_m * ahead
                theta_ref = p.theta_ref_map_rad
            else:
                edge = tangent.predicted_direction(c, back[0], back[1])
            # A car that has just entered a side heads into it: 0 ≤ α ≤ max_entry.
            alpha = c.side * wrap_angle(now[2] - edge)
            alpha = min(max(alpha, 0.0), p.max_entry_rad)
            turn = crossing_turn(c.side, alpha, theta_ref)
            c.step_left_rad = min(max(turn, -p.max_step_rad), p.max_step_rad)
            c.hold_curvature_1_m = c.curvature_1_m
            chord = c.last_chord_m if np.isfinite(c.last_chord_m) else 0.0
            c.hold_from_m = now[3]
            c.hold_until_m = now[3] + p.hold_chords * chord + p.hold_margin_m
            if p.hold == HOLD_EDGE_MODEL:
                # held until the next crossing, or until the model gives up
                edge_model.start(c, back[0], back[1], edge, c.curvature_1_m)
                c.hold_until_m = np.inf
        else:
            c.step_left_rad = 0.0
            c.hold_until_m = -np.inf
    c.last_cross_t_s = t_s
    c.still_s = 0.0
    if not np.isfinite(c.probation_until_s):
        c.fix_t_s = crossing_t_s


@njit(cache=True)
def _base_turn(p, c, rows):
    """The turn rate eq. 2's step is added to: eq. 1's arc, or the boundary's estimated
    curvature (trusted less as the next crossing grows overdue) plus a gentle arc toward the
    edge while the hold lasts [rad/s]."""
    scale = c.speed_mps / p.speed_mps
    s_now = dead_reckoning.pose_now(rows, c.k)[3]
    arc = arc_turn_rate(c.side, p.turn_rate_rad_s * scale)
    if s_now < c.hold_until_m and p.hold == HOLD_EDGE_MODEL:
        if c.step_left_rad != 0.0:
            return c.speed_mps * c.edge_curvature_1_m
        return edge_model.hold_turn(p, c, rows, c.speed_mps)
    if s_now < c.hold_until_m:
        overdue = (s_now - c.hold_from_m) / (c.hold_until_m - c.hold_from_m)
        trust = 1.0 - min(max(overdue, 0.0), 1.0)
        if np.isfinite(c.map_curvature_1_m):
            return c.speed_mps * c.map_curvature_1_m + p.hold_bias_fraction * arc
        return trust * (c.speed_mps * c.hold_curvature_1_m) + p.hold_bias_fraction * arc
    return arc


@njit(cache=True)
def _use_step(c, turn, base, dt):
    """What is left of eq. 2's step after a sample period at ``turn`` over ``base`` [rad]."""
    left = c.step_left_rad - (turn - base) * dt
    # A step is over once it is used up or overshot.
    if (left > 0.0) != (c.step_left_rad > 0.0) or abs(left) < 1e-6:
        left = 0.0
    c.step_left_rad = left


@njit(cache=True)
def _turn_command(p, c, rows, t_s):
    """What to steer, within the car's limits.

    After a crossing (improved law): eq. 2's turn, executed as fast as the car allows, then
    the boundary's estimated curvature, trusted less as the next crossing grows overdue, plus
    a gentle Kemp arc toward the edge; once overdue (and always with bang-bang), eq. 1's arc.

    Every turn rate and limit is set for the nominal speed and scales with the speed setpoint
    (eq. 7 changes it), so the car steers the same path at any speed: ω, the step's rate, and
    the car's own limits ω_max = 0.95·v·tan(δ_max)/L and ω̇_max = v·δ̇_max/L.
    """
    dt = p.sample_period_s
    scale = c.speed_mps / p.speed_mps
    base = _base_turn(p, c, rows)
    desired = base
    stepping = c.step_left_rad != 0.0
    if stepping:
        step_rate = p.step_rate_rad_s * scale
        extra = min(max(c.step_left_rad / dt, -step_rate), step_rate)
        # Ease off early enough that the servo's return leaves no overshoot.
        rate_now = c.turn_cmd_rad_s - base
        braking = rate_now * rate_now / (2.0 * (p.turn_slew_rad_s2 * scale))
        same_way = (rate_now > 0.0) == (c.step_left_rad > 0.0)
        if not (same_way and abs(c.step_left_rad) <= braking):
            desired = base + extra
    if np.isfinite(c.approach_until_m):
        desired = resume.approach_turn_rate(p, c, rows)
    if acquisition.steers(c):
        desired = acquisition.turn_rate(p, c, rows)
    if c.mode == recovery.RECOVERING:
        desired = recovery.turn_rate(p, c, t_s)
    limit = p.max_turn_rate_rad_s * scale
    desired = min(max(desired, -limit), limit)
    slew = p.turn_slew_rad_s2 * scale * dt
    turn = c.turn_cmd_rad_s + min(max(desired - c.turn_cmd_rad_s, -slew), slew)
    if stepping and c.mode == recovery.TRACKING:
        _use_step(c, turn, base, dt)
    return turn


@njit(cache=True)
def agent_coast(p, states, rows, t_s, n_driven, n_turned, stood_s, n_standing):
    """Samples that never arrived (lost on a radio link), the last of them due at t_s: car i
    drove on for n_driven[i] sample periods — the first n_turned[i] of them with its last
    command, the rest straight on at its speed (the firmware straightens the wheel of a car
    whose command is stale) — then stood still (its firmware's watchdog) for stood_s[i]
    seconds, and stands on for the next n_standing[i] samples (received before its next
    command reached it). Dead reckoning advances by the driven samples, and eq. 2's step counts
    what they turned; the times the lost check and a recovery's probation count from move on by
    the standing time, as a car standing still cannot cross the boundary. Nothing is measured or
    decided but the slow loop's lost check at t_s; a tracking car that drove straight on blind
    stands and reads the surface, then decides its side afresh (`resume.look`,
    `resume.after_gap`)."""
    for i in range(states.shape[0]):
        c = states[i]
        if not c.started or (n_driven[i] <= 0 and stood_s[i] <= 0.0):
            continue
        for j in range(n_driven[i]):
            turn = c.turn_cmd_rad_s if j < n_turned[i] else 0.0
            if c.step_left_rad != 0.0 and c.mode == recovery.TRACKING:
                _use_step(c, turn, _base_turn(p, c, rows[i]), p.sample_period_s)
            c.k = dead_reckoning.advance(rows[i], c.k, turn, c.speed_mps, p.sample_period_s)
        if n_turned[i] < n_driven[i]:
            c.turn_cmd_rad_s = 0.0  # the car's wheel is straight: the next command slews from 0
            # It drove blind: its side may have changed unseen (vehicle_agent/resume.py).
            if c.mode == recovery.TRACKING:
                resume.start_look(p, c, stood_s[i] > 0.0)
            else:
                c.resync = False  # a recovery decides where the car goes
        c.standing_samples = n_standing[i]
        if stood_s[i] > 0.0:
            c.last_cross_t_s += stood_s[i]
            c.next_control_t_s += stood_s[i]
            c.probation_until_s += stood_s[i]  # inf (no probation) stays inf
        _slow_loop(p, c, rows[i], t_s)


@njit(cache=True)
def camera_update(states, capture_t_s, x_m, y_m, heading_rad):
    """A camera frame's poses (NaN where the car was not seen), captured at capture_t_s."""
    for i in range(states.shape[0]):
        c = states[i]
        if not (np.isfinite(x_m[i]) and np.isfinite(y_m[i]) and np.isfinite(heading_rad[i])):
            continue
        y = c.sense * y_m[i]  # in the car's own frame (sense.py)
        c.camera_x_m = x_m[i]
        c.camera_y_m = y
        c.camera_heading_rad = c.sense * heading_rad[i]
        c.camera_t_s = capture_t_s
        if capture_t_s >= c.fix_t_s:
            c.boundary_x_m = x_m[i]
            c.boundary_y_m = y
            c.fix_t_s = np.nan
            seen_boundary.remember(c, x_m[i], y)
