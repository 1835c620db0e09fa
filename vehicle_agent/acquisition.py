"""Taking the edge from a start off the tape, and two rules that keep a tracking car from
being lost on the inner asphalt (docs/acquisition.md).

A car set down on the asphalt reads grey, on the black side of B: the CUSUM pair (eqs. 3–4)
declares black, and eq. 1's arc would circle it on the spot until the lost check sends it on
the recovery spiral. Instead, once it has read black for a second with no teal that holds and
the asphalt test (`asphalt_level`) says grey, the car **searches**: out from where it was set
down, along the heading it was set down with, for `acquire_radius_m`, then counter-clockwise
round that point on Archimedes' spiral, the radius growing by `acquire_pitch_m` a turn, steered
by dead reckoning in its path frame, at `acquire_speed_mps` when that is above its setpoint
(back to the setpoint at the first teal); the lost check waits meanwhile.

Teal is the first thing the car can be sure of, but not which side it met it from: from
outside (black strip, then teal) that was the edge; from inside (teal, then black strip) the
edge is the far side of the teal strip. So the first teal is no crossing: the car drives
straight over it (the samples it takes give the crossing angle, sin β = w/(n·v·T)), and the
next flip to black is taken for the edge (eq. 2's first crossing, its turn from β, then a
straight hold). Which it was is decided there (vehicle_agent/first_contact.py), by comparing
what the car read before the teal with what it reads beyond it, over as many samples as the
strip took (`TEST`):

- **darker beyond** (black strip after grey): it was the edge; tracking goes on;
- **not darker beyond** (grey after the black strip): the car crossed teal from outside onto
  the inner asphalt, which reads black. It takes the flip back (side teal, the crossing point
  forgotten), turns round clockwise (half a circle, or toward its edge estimate at
  `resume_approach_teal_rad`), no black counting before teal has held (`TURN_BACK`), and the
  flip to black beyond the strip is tested again. A car that finds no teal within
  `acquire_back_m` was wrong, and searches round where it is.

**The search's sense.** Round a point outside the boundary, a car circling counter-clockwise
meets the edge going clockwise, against the tracking sense; round a point inside, going with
it. So a first teal met on the search's circle (past its straight leg) and crossed from
outside is met at the strip's angle β going clockwise. The car takes that sense
(`agent.either_sense`, vehicle_agent/sense.py): in its mirrored frame it entered teal at β
going its way and overran onto the inner asphalt, and eq. 2's turn for the teal side brings
it back over the strip. With one sense (a convoy) it turns round counter-clockwise instead
(`REVERSE`), out over the strip (those crossings do not count), to the edge's direction plus
`REVERSE_APPROACH_RAD`, and meets the edge from outside on a gentle arc toward it, its way
round; the teal there, once it holds, is the first crossing. Steeper than
`REVERSE_BELOW_RAD` the sense does not matter: eq. 2's turn for the teal side (β + θ,
clockwise) takes the car out the right way round either way. On the circle, teal again before
the level test has decided is taken for the second case too, unless the samples beyond say
black strip.

While tracking, a car on the black side with no crossing for `turn_back_after_s` (longer than
the geometry allows) is taken for one on the inner asphalt and turned back in the same way,
once per crossing; if it finds no teal, the lost check decides as before. A tracking car on
the black side that reads grey asphalt over `grey_dwell_arcs` radii of eq. 1's arc since its
last flip to black is off the tape, inside or outside it (`off_the_strip`): it is lost, and
searches round where it is, unless its fleet holds a closed map of the boundary. Every search
that starts near the tape (off the strip, a turn back or a reversal that met no teal) starts on
the tighter first circle `acquire_again_radius_m`; a start's search and the circling check's
keep `acquire_radius_m`. Eqs. 1–6 are untouched: this module only chooses, off the edge,
which side the car is on and where it steers.
"""

import math

import numpy as np
from numba import njit

from vehicle_agent import (
    asphalt_level,
    dead_reckoning,
    recovery,
    search_path,
    seen_boundary,
    tangent,
)
from vehicle_agent.acquisition_phases import (
    CROSS_TEAL,
    IDLE,
    OVER,
    REVERSE,
    SEARCH,
    TEST,
    TURN_BACK,
)
from vehicle_agent.cusum import BLACK, TEAL
from vehicle_agent.first_contact import (
    BEFORE_SAMPLES,
    REVERSE_APPROACH_RADIUS_M,
    REVERSE_DONE_RAD,
    REVERSE_REACH_M,
    RING,
    TEST_MIN_SAMPLES,
    crossed_from_outside,
    darker_beyond,
    mean_before,
    take_back,
    teal_confirm,
    turn_out,
)

IDLE_SAMPLES = 50
"""Samples (1 s) read black without a crossing before a car takes itself for set down on the
asphalt: a car set down at the edge crosses it sooner, and readings right at the edge (half
teal, half black) would pass for grey."""


@njit(cache=True)
def steers(c):
    """Whether acquisition sets the turn command now."""
    phase = c.acq_phase
    return phase == SEARCH or phase == CROSS_TEAL or phase == TURN_BACK or phase == REVERSE


@njit(cache=True)
def holds_lost_check(c):
    """Whether the lost check waits: searching, or on the way from the first teal."""
    return steers(c)


@njit(cache=True)
def _start_search(p, c, centre, radius_m):
    """Search round the pose `centre` (x, y, heading, distance): out along its heading for
    `radius_m`, then round it on the spiral from that radius. A car that has seen the boundary
    (camera fixes at its crossings) knows the edge is near: its search gives up after the
    first turn (`give_up`)."""
    c.acq_phase = SEARCH
    tangent.forget(c)  # crossings before it were blips of noise
    c.acq_x_m = centre[0]
    c.acq_y_m = centre[1]
    c.acq_leg_rad = centre[2]
    c.acq_from_m = centre[3]
    c.acq_radius_m = radius_m
    c.acq_give_up_m = np.inf
    if c.seen_n > 0:
        first_turn_m = 2.0 * math.pi * (radius_m + 0.5 * p.acquire_pitch_m)
        c.acq_give_up_m = centre[3] + radius_m + first_turn_m


@njit(cache=True)
def _search_speed_off(p, c):
    """Back to at most the nominal speed as the search ends (the convoy law sets the car's
    setpoint again at its next update)."""
    c.speed_mps = min(c.speed_mps, p.speed_mps)


@njit(cache=True)
def search_again(p, c, rows, radius_m):
    """A tracking car that has lost the edge without knowing which side it is on (the
    circling check, vehicle_agent/circling.py; off the strip): search round where it is, from
    the first radius `radius_m`, as from a start off the tape, and take the edge by the first
    teal and the asphalt test."""
    recovery.drop_steering(c)
    _start_search(p, c, dead_reckoning.pose_now(rows, c.k), radius_m)


@njit(cache=True)
def give_up(c):
    """A search near a seen boundary that found no edge in its first turn: lost, and home to
    the nearest boundary point seen (not along the direction there: after circling, the
    loop's crossing points tell none)."""
    c.acq_phase = OVER
    c.acq_give_up_m = np.inf
    recovery.start(c)
    c.home_direction_rad = np.nan


@njit(cache=True)
def overdue(p, c, t_s):
    """No crossing for `turn_back_after_s`: longer than a car on the black side takes to come
    back over a straight edge, even on eq. 1's arc from the steepest exit eq. 2 takes back
    (2·α_max/ω). Time stood still (the convoy's stop) does not count, as for the lost check."""
    return c.speed_mps > 0.0 and (t_s - c.still_s - c.last_cross_t_s) > p.turn_back_after_s


@njit(cache=True)
def _start_test(c, phase):
    c.acq_phase = phase
    c.level_walk = 0.0
    c.level_samples = 0
    c.acq_heading_rad = np.nan  # the heading at the flip, taken at the next sample


@njit(cache=True)
def counts_crossing(p, c, rows):
    """At a change of the declared side (`c.side` is the new one): whether it is a crossing of
    the edge (eq. 2 acts on it) rather than the inner strip's border."""
    phase = c.acq_phase
    if phase == REVERSE:
        return False  # the edge counts once its teal holds (`update`)
    if phase == SEARCH or phase == TURN_BACK:
        if c.side == TEAL:
            _search_speed_off(p, c)
            now = dead_reckoning.pose_now(rows, c.k)
            c.acq_on_circle = phase == SEARCH and now[3] - c.acq_from_m >= c.acq_radius_m
            c.acq_phase = CROSS_TEAL
            c.level_samples = 0
            c.acq_teal_samples = 0
            # What the car drove over just before teal.
            c.acq_before = mean_before(p, c, BEFORE_SAMPLES)
        return False
    if phase == CROSS_TEAL:
        if c.side == BLACK and c.level_samples < p.acquire_min_teal_samples:
            c.acq_phase = SEARCH  # a blip of noise on the asphalt: search on
            return False
        if c.side == BLACK:
            _start_test(c, TEST)
            return True
        return False
    if phase == TEST and c.acq_on_circle:
        # Teal again before the test has decided. On the search's circle the car meets the
        # edge from inside going its way, or from outside going against it, and the turn after
        # the strip brings it back over the strip only in the second case, unless the samples
        # beyond so far say black strip.
        if c.level_samples < TEST_MIN_SAMPLES or not darker_beyond(p, c):
            crossed_from_outside(p, c, rows)
            return False
    if phase == TEST:
        c.acq_phase = OVER  # back on teal before a decision: the car is at the edge
    c.acq_turned = False
    return True


@njit(cache=True)
def update(p, c, rows, t_s, z, z_filt):
    """After the sample ``z`` (raw) has been decided: run the asphalt test where it is due and
    move between the phases (module docstring)."""
    c.z_ring[c.k % RING] = z
    phase = c.acq_phase
    if phase != OVER:
        c.grey_walk_m = 0.0
    if phase == OVER:
        if off_the_strip(p, c, z):
            c.off_strip_events += 1
            c.lost_events += 1
            search_again(p, c, rows, p.acquire_again_radius_m)
            return
        # Only once the car has an edge estimate: before it, eq. 1's arc brings it back.
        tracking = c.side == BLACK and c.mode == recovery.TRACKING and np.isfinite(c.chord_rad)
        if tracking and overdue(p, c, t_s) and not c.acq_turned:
            # No crossing for longer than the geometry allows on the black side: most likely
            # the inner asphalt. Turn back as from an overrun.
            now = dead_reckoning.pose_now(rows, c.k)
            c.acq_heading_rad = now[2]
            c.acq_turned = True  # once: if it finds no teal, the lost check decides
            take_back(p, c, now)
        return
    if c.mode != recovery.TRACKING:
        c.acq_phase = OVER
        return
    if phase == SEARCH and dead_reckoning.pose_now(rows, c.k)[3] > c.acq_give_up_m:
        _search_speed_off(p, c)
        give_up(c)
        return
    if phase == SEARCH and c.speed_mps > 0.0:
        c.speed_mps = max(c.speed_mps, p.acquire_speed_mps)
    if phase == IDLE:
        if c.side == TEAL:
            # Teal that holds: the car stands at the edge (a blip on the asphalt does not).
            c.acq_teal_samples = c.acq_teal_samples + 1 if z_filt >= teal_confirm(p) else 0
            if c.acq_teal_samples >= p.acquire_min_teal_samples:
                c.acq_phase = OVER
        elif c.side == BLACK:
            c.acq_teal_samples = 0
            # A sample that reads teal says the car stands at the edge: it weighs against the
            # asphalt as much as any sample can.
            z_level = z if z < teal_confirm(p) else -np.inf
            c.level_walk = asphalt_level.walk_step(
                c.level_walk, z_level, p.level_black, p.level_grey, p.level_clip
            )
            c.level_samples += 1
            level = asphalt_level.decide(c.level_walk, p.level_h)
            if level == asphalt_level.GREY and c.level_samples >= IDLE_SAMPLES:
                # Round where it was set down (its path frame's origin), out along the heading
                # it was set down with.
                now = dead_reckoning.pose_now(rows, c.k).copy()
                now[0] = now[1] = now[2] = 0.0
                # On the asphalt: the flips before were noise, and it has seen no boundary
                # (its search is not cut short as one near a seen boundary is).
                seen_boundary.forget(c)
                _start_search(p, c, now, p.acquire_radius_m)
            elif level == asphalt_level.STRIP:
                c.level_walk = 0.0  # the black strip (or teal): tracking will begin soon
    elif phase == CROSS_TEAL:
        c.level_samples += z_filt >= teal_confirm(p)
        c.acq_teal_samples += 1
    elif phase == TURN_BACK:
        now = dead_reckoning.pose_now(rows, c.k)
        # Side teal, no black counting until teal has held for a few samples (a blip on the
        # asphalt would turn the car round again).
        c.level_samples = c.level_samples + 1 if z_filt >= teal_confirm(p) else 0
        c.black_held = c.level_samples < p.acquire_min_teal_samples
        if not c.black_held:
            c.lower = 0.0
            c.acq_phase = CROSS_TEAL
            c.acq_on_circle = False
            c.acq_teal_samples = c.level_samples
            c.acq_before = mean_before(p, c, BEFORE_SAMPLES)  # the inner asphalt, it says
        elif now[3] > c.acq_back_m + p.acquire_back_m:
            c.black_held = False  # no teal where it should be: on the black side after all
            c.side = BLACK
            if np.isfinite(c.acq_x_m):
                # The tape is near: search round here, not round where the car was set down.
                _start_search(p, c, now, p.acquire_again_radius_m)
            else:
                c.acq_phase = OVER
    elif phase == REVERSE:
        now = dead_reckoning.pose_now(rows, c.k)
        if not c.acq_turn_done and abs(c.acq_heading_rad - now[2]) < REVERSE_DONE_RAD:
            c.acq_turn_done = True
            c.acq_teal_samples = 0
            c.acq_back_m = now[3]
            c.side = BLACK  # outside the strip now, on the black strip or the outer asphalt
            c.upper = 0.0
            c.lower = 0.0
        elif c.acq_turn_done:
            if c.side == TEAL:
                c.acq_teal_samples += z_filt >= teal_confirm(p)
            else:
                c.acq_teal_samples = 0
            if c.acq_teal_samples >= p.acquire_min_teal_samples:
                # Teal that holds: the edge, met the right way round. Its crossing counts at
                # the next sample, as eqs. 3-4 flip to teal again.
                c.acq_phase = OVER
                c.side = BLACK
                c.upper = p.flip_threshold
                c.lower = 0.0
            elif now[3] > c.acq_back_m + REVERSE_REACH_M:
                # No edge where it should be: search round here.
                _start_search(p, c, now, p.acquire_again_radius_m)
    elif phase == TEST:
        now = dead_reckoning.pose_now(rows, c.k)
        if c.level_samples == 0:
            c.acq_heading_rad = now[2]
            turn_out(p, c, now[3])
        if z >= teal_confirm(p):
            return  # still teal under the sensor
        c.level_walk = asphalt_level.walk_step(
            c.level_walk, z, p.level_black, p.level_grey, p.level_clip
        )
        c.level_samples += 1
        # What lies beyond teal is what the car meets for about as long as the strip took.
        window = min(max(c.acq_teal_samples, BEFORE_SAMPLES), p.level_max_samples)
        if c.level_samples >= window:
            # Grey beyond and black strip before (from outside), or the other way round.
            if darker_beyond(p, c):
                c.acq_phase = OVER
            else:
                crossed_from_outside(p, c, rows)


@njit(cache=True)
def off_the_strip(p, c, z):
    """Whether a tracking car on the black side has read grey asphalt, by the asphalt test's
    walk weighed by path, over `grey_dwell_arcs` radii of eq. 1's arc since its last flip to
    black. Not for a car whose fleet holds a closed map of the boundary, which the map's
    homing and inner check bring back (vehicle_agent/map_use.py)."""
    if (
        c.side != BLACK
        or c.mode != recovery.TRACKING
        or c.mapped  # the map's homing and inner check bring it back
        or np.isfinite(c.probation_until_s)  # a recovery's first crossing, on trial
        or np.isfinite(c.approach_until_m)  # heading for the edge after a gap
        or c.resync
    ):
        c.grey_walk_m = 0.0
        return False
    half_gap = 0.5 * (p.level_grey - p.level_black)
    term = asphalt_level.walk_step(0.0, z, p.level_black, p.level_grey, p.level_clip)
    c.grey_walk_m += term * c.speed_mps * p.sample_period_s / half_gap
    return c.grey_walk_m >= p.grey_dwell_arcs * p.speed_mps / p.turn_rate_rad_s


@njit(cache=True)
def turn_rate(p, c, rows):
    """The turn command while acquisition steers (before the car's limits) [rad/s]."""
    now = dead_reckoning.pose_now(rows, c.k)
    if c.acq_phase == REVERSE and c.acq_turn_done:
        return c.speed_mps / REVERSE_APPROACH_RADIUS_M
    if c.acq_phase == TURN_BACK or c.acq_phase == REVERSE:
        return p.acquire_gain_1_s * (c.acq_heading_rad - now[2])
    if c.acq_phase == CROSS_TEAL:
        return 0.0  # straight over the strip: the time it takes tells the angle
    return search_path.turn_rate(p, c, now[0], now[1], now[2], now[3] - c.acq_from_m)
