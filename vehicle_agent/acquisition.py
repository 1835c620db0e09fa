"""Taking the edge from a start off the tape: search for it, and tell the strips apart.

A car set down on the asphalt reads grey, on the black side of B: the CUSUM pair (eqs. 3–4)
declares black, and eq. 1's arc would circle it on the spot until the lost check sends it on
the recovery spiral. Instead, once the asphalt test (`asphalt_level`) says grey before any
crossing, the car **searches**: straight on for `acquire_radius_m`, then round the point it
started from, counter-clockwise at that radius, the radius growing by `acquire_pitch_m` a
turn. A boundary whose nearest point lies within the radius, and that reaches beyond it, is
met within one turn, from inside or outside: the straight leg leaves any shape smaller than
the circle, and the circle crosses any that reaches beyond it. All of it is steered by dead
reckoning (`dead_reckoning`) in the car's path frame; the lost check waits meanwhile.

Teal is the first thing the car can be sure of, but not which side it met it from: from
outside (black strip, then teal) that was the edge; from inside (teal, then black strip) the
edge is the far side of the teal strip. So the first teal is no crossing; the car goes on as
on teal, and the next flip to black is taken for the edge (eq. 2's first crossing) while the
asphalt test, started afresh there, decides what lies beyond teal:

- **black strip** (or no decision within `level_max_samples`): it was the edge; tracking
  goes on from that crossing;
- **grey**: the car crossed teal from outside onto the inner asphalt, which reads black. It
  takes the flip back (its side is teal again, the crossing point forgotten), turns round by
  half a circle at the car's tightest turn and drives straight back, no black reading counting
  before a teal one, and the flip to black beyond the teal strip is tested again.
"""

import math

import numpy as np
from numba import njit

from vehicle_agent import asphalt_level, dead_reckoning, recovery, tangent
from vehicle_agent.cusum import BLACK, TEAL
from vehicle_agent.steering import wrap_angle

IDLE = 0
"""Not started: no crossing yet, the asphalt test running while the car reads black."""
SEARCH = 1
CROSS_TEAL = 2
"""On the first teal: the next flip to black is the edge, or the inner asphalt."""
TEST = 3
"""Just flipped to black after the first teal: black strip or grey asphalt beyond?"""
TURN_BACK = 4
"""Overran the teal strip onto the inner asphalt: turning round to cross it again."""
OVER = 5
"""Tracking (or recovering): acquisition never comes back for this start."""


@njit(cache=True)
def steers(c):
    """Whether acquisition sets the turn command now."""
    return c.acq_phase == SEARCH or c.acq_phase == TURN_BACK


@njit(cache=True)
def holds_lost_check(c):
    """Whether the lost check waits: searching, or on the way from the first teal."""
    return c.acq_phase == SEARCH or c.acq_phase == CROSS_TEAL or c.acq_phase == TURN_BACK


@njit(cache=True)
def _start_test(c):
    c.acq_phase = TEST
    c.level_walk = 0.0
    c.level_samples = 0


@njit(cache=True)
def counts_crossing(p, c):
    """At a change of the declared side (`c.side` is the new one): whether it is a crossing of
    the edge (eq. 2 acts on it) rather than the inner strip's border."""
    phase = c.acq_phase
    if phase == SEARCH or phase == TURN_BACK:
        if c.side == TEAL:
            c.acq_phase = CROSS_TEAL
            c.level_samples = 0
        return False
    if phase == CROSS_TEAL:
        if c.side == BLACK and c.level_samples < p.acquire_min_teal_samples:
            c.acq_phase = SEARCH  # a blip of noise on the asphalt: search on
            return False
        if c.side == BLACK:
            _start_test(c)
            return True
        return False
    if phase == TEST:
        c.acq_phase = OVER  # back on teal before a decision: the car is at the edge
    return True


@njit(cache=True)
def update(p, c, rows, z, z_filt):
    """After the sample ``z`` (raw) has been decided: run the asphalt test where it is due and
    move between the phases (module docstring)."""
    phase = c.acq_phase
    if phase == OVER:
        return
    if c.mode != recovery.TRACKING:
        c.acq_phase = OVER
        return
    if phase == IDLE:
        if c.side == TEAL or c.crossings > 0:
            c.acq_phase = OVER
        elif c.side == BLACK:
            if z_filt >= p.threshold_b:
                c.level_walk = 0.0  # teal nearby: the car stands at the edge
            c.level_walk = asphalt_level.walk_step(
                c.level_walk, z, p.level_black, p.level_grey, p.level_clip
            )
            level = asphalt_level.decide(c.level_walk, p.level_h)
            if level == asphalt_level.GREY:
                now = dead_reckoning.pose_now(rows, c.k)
                c.acq_phase = SEARCH
                c.acq_x_m = now[0]
                c.acq_y_m = now[1]
                c.acq_from_m = now[3]
            elif level == asphalt_level.STRIP:
                c.acq_phase = OVER
    elif phase == CROSS_TEAL:
        c.level_samples += z_filt >= _teal_confirm(p)
    elif phase == TURN_BACK:
        # Side teal, no black counting until teal has held for a few samples (a blip on the
        # asphalt would turn the car round again).
        c.level_samples = c.level_samples + 1 if z_filt >= _teal_confirm(p) else 0
        c.black_held = c.level_samples < p.acquire_min_teal_samples
        if not c.black_held:
            c.lower = 0.0
            c.acq_phase = CROSS_TEAL
        elif dead_reckoning.pose_now(rows, c.k)[3] > c.acq_back_m + p.acquire_back_m:
            c.black_held = False  # no teal where it should be: search on
            c.side = BLACK
            c.acq_phase = SEARCH
    elif phase == TEST:
        c.level_walk = asphalt_level.walk_step(
            c.level_walk, z, p.level_black, p.level_grey, p.level_clip
        )
        c.level_samples += 1
        level = asphalt_level.decide(c.level_walk, p.level_h)
        if level == asphalt_level.GREY:
            _take_back(c, dead_reckoning.pose_now(rows, c.k))
        elif level == asphalt_level.STRIP or c.level_samples >= p.level_max_samples:
            c.acq_phase = OVER


@njit(cache=True)
def _teal_confirm(p):
    """A filtered sample this high is teal, not a blip of noise on the asphalt: halfway
    between grey and teal [counts]."""
    return 0.5 * (p.level_grey + p.level_teal)


@njit(cache=True)
def _take_back(c, now):
    """The flip to black was the inner asphalt: teal again, and turn round."""
    c.side = TEAL
    c.upper = 0.0
    c.lower = 0.0
    c.black_held = True
    c.step_left_rad = 0.0
    c.hold_until_m = -np.inf
    tangent.forget(c)
    c.acq_heading_rad = now[2] - math.pi  # clockwise, teal's sense
    c.acq_back_m = now[3]
    c.acq_phase = TURN_BACK
    c.level_samples = 0


@njit(cache=True)
def search_radius_m(p, driven_m):
    """The search circle's radius after `driven_m` of search path: `acquire_radius_m`, growing
    by `acquire_pitch_m` a turn once the straight leg is done [m]."""
    radius = p.acquire_radius_m
    around_m = max(driven_m - radius, 0.0)
    return radius + p.acquire_pitch_m * around_m / (2.0 * math.pi * radius)


@njit(cache=True)
def search_turn_rate(p, c, x_m, y_m, heading_rad, driven_m):
    """Straight on for the search radius, then counter-clockwise round the start point: the
    circle's own rate v/R plus `acquire_gain_1_s` times the heading error to the circle's
    tangent, bent toward the circle by up to 60° for a radial error of 15 cm [rad/s]."""
    radius = search_radius_m(p, driven_m)
    if driven_m < p.acquire_radius_m:
        return 0.0
    dx = x_m - c.acq_x_m
    dy = y_m - c.acq_y_m
    bearing = math.atan2(dy, dx)
    off = min(max((math.hypot(dx, dy) - radius) / 0.15, -1.0), 1.0)
    wanted = bearing + 0.5 * math.pi + off * (math.pi / 3.0)
    return c.speed_mps / radius + p.acquire_gain_1_s * wrap_angle(wanted - heading_rad)


@njit(cache=True)
def turn_rate(p, c, rows):
    """The turn command while acquisition steers (before the car's limits) [rad/s]."""
    now = dead_reckoning.pose_now(rows, c.k)
    if c.acq_phase == TURN_BACK:
        return p.acquire_gain_1_s * (c.acq_heading_rad - now[2])
    return search_turn_rate(p, c, now[0], now[1], now[2], now[3] - c.acq_from_m)
