"""A searching car's first contact with the tape (docs/acquisition.md): which side it met the teal
strip from, and the turns that bring it onto the edge the right way round.

Teal is the first thing the car can be sure of, but not which side it met it from. It drives
straight over the strip, and the time that takes gives the crossing angle, sin β = w/(n·v·T)
(`strip_angle_rad`); at the next flip to black it makes eq. 2's first turn from β (`turn_out`).
What it reads beyond the teal against what it read before it (`mean_before`, `darker_beyond`)
tells whether it came from outside onto the inner asphalt (`crossed_from_outside`): then it
turns back over the strip (`take_back`) or, met on the search's circle against the tracking
sense, turns round to meet the edge its way round (`reverse`). The phases it moves between
are vehicle_agent/acquisition_phases.py's; the search and its bookkeeping,
vehicle_agent/acquisition.py's.
"""

import math

import numpy as np
from numba import njit

from vehicle_agent import asphalt_level, dead_reckoning, sense, tangent
from vehicle_agent.acquisition_phases import REVERSE, TURN_BACK
from vehicle_agent.cusum import BLACK, TEAL
from vehicle_agent.steering import crossing_turn, wrap_angle

RING = 32
"""Raw samples each car keeps (`z_ring`)."""
BEFORE_SAMPLES = 8
"""Samples before the first teal that say what the car came from: the black strip lasts
about 8 at 0.3 m/s crossed head on."""


@njit(cache=True)
def mean_before(p, c, n):
    """Mean distance from halfway between black and grey of the `n` raw samples before the
    teal ones that end the ring (this sample is not in it yet), each clipped as in the
    asphalt test [counts]."""
    j = 1
    while j < RING - n - 1 and c.z_ring[(c.k - j) % RING] >= teal_confirm(p):
        j += 1
    total = 0.0
    for i in range(n):
        total = asphalt_level.walk_step(
            total, c.z_ring[(c.k - j - i) % RING], p.level_black, p.level_grey, p.level_clip
        )
    return total / n


@njit(cache=True)
def darker_beyond(p, c):
    """The level test: the samples beyond the teal read darker than those before it, by
    `level_margin` (black strip beyond: the car crossed from inside)."""
    return c.level_walk / max(c.level_samples, 1) <= c.acq_before - p.level_margin


@njit(cache=True)
def crossed_from_outside(p, c, rows):
    """The car crossed the teal strip from outside onto the inner asphalt. Met on the search's
    circle at the strip's angle β, it came against the tracking sense: below
    `REVERSE_BELOW_RAD` it takes the other sense (`sense.mirror`, with `either_sense`) or
    turns round counter-clockwise (`reverse`); then, or steeper, eq. 2's turn for the teal
    side, β + θ clockwise in its frame, brings it out the right way round. Met otherwise, it
    turns back as before (`take_back`)."""
    beta = strip_angle_rad(p, c.acq_teal_samples)
    now = dead_reckoning.pose_now(rows, c.k)
    if not c.acq_on_circle:
        take_back(p, c, now)
    elif beta < REVERSE_BELOW_RAD and not p.either_sense:
        reverse(p, c, now)
    else:
        if beta < REVERSE_BELOW_RAD:
            sense.mirror(c, rows)
        flip_heading_rad = c.acq_heading_rad
        take_back(p, c, now)
        c.acq_heading_rad = flip_heading_rad - beta - p.acquire_out_rad


@njit(cache=True)
def strip_angle_rad(p, samples):
    """The angle at which a car that drove straight over the teal strip in `samples` sample
    periods crossed it: sin β = w / (n·v·T), at most a right angle [rad]."""
    path_m = max(samples, 1) * p.speed_mps * p.sample_period_s
    return math.asin(min(p.tape_width_m / path_m, 1.0))


@njit(cache=True)
def turn_out(p, c, s_now_m):
    """Eq. 2's turn at the first crossing, out of teal onto black, with the entry angle read
    from the time the car took over the teal strip (there is no chord yet), and the approach
    angle of a car resuming from black (`resume_approach_black_rad`: a steep exit leaves it
    deeper than θ_ref would bring back soon) for θ_ref: −side·(β + θ_a), not capped (a car
    that meets the tape head on needs more than the usual cap); then the hold, straight on (no
    curvature known) with its gentle arc toward the edge."""
    beta = strip_angle_rad(p, c.acq_teal_samples)
    c.step_left_rad = crossing_turn(BLACK, beta, p.acquire_out_rad)
    c.hold_curvature_1_m = 0.0
    c.hold_from_m = s_now_m
    c.hold_until_m = s_now_m + p.acquire_hold_m


@njit(cache=True)
def teal_confirm(p):
    """A filtered sample this high is teal, not a blip of noise on the asphalt: halfway
    between grey and teal [counts]."""
    return 0.5 * (p.level_grey + p.level_teal)


@njit(cache=True)
def take_back(p, c, now):
    """The flip to black was the inner asphalt: teal again, and turn round - toward the edge
    estimate at `resume_approach_teal_rad` when the car has one, else back the way it came."""
    c.side = TEAL
    c.upper = 0.0
    c.lower = 0.0
    c.black_held = True
    c.step_left_rad = 0.0
    c.hold_until_m = -np.inf
    edge = tangent.predicted_direction(c, now[0], now[1])
    if np.isfinite(edge):
        c.acq_heading_rad = now[2] + wrap_angle(edge - p.resume_approach_teal_rad - now[2])
    else:
        c.acq_heading_rad = c.acq_heading_rad - math.pi  # clockwise, teal's sense
    tangent.forget(c)
    c.acq_back_m = now[3]
    c.acq_phase = TURN_BACK
    c.level_samples = 0


TEST_MIN_SAMPLES = 4
"""Samples beyond the teal the level test needs before its reading overrides the search's
geometry (`counts_crossing`)."""
REVERSE_BELOW_RAD = np.deg2rad(70.0)
"""Met steeper, the strip is crossed near a right angle whichever way round: eq. 2's turn for
the teal side (β + θ, clockwise) takes the car out the right way round."""
REVERSE_DONE_RAD = np.deg2rad(5.0)
"""The reversal's turn is done within this of its heading."""
REVERSE_APPROACH_RAD = np.deg2rad(30.0)
"""... and approaches the edge from outside at this angle to it [rad]..."""
REVERSE_APPROACH_RADIUS_M = 0.5
"""... on an arc this wide, curving toward it [m]."""
REVERSE_REACH_M = 0.8
"""After its turn, a reversing car meets the edge within this [m] (about 0.4 m when the strip
was met as the search's geometry says)."""


@njit(cache=True)
def reverse(p, c, now):
    """The first teal, met on the search's circle, was crossed from outside onto the inner
    asphalt. A car circling counter-clockwise round a point outside the boundary meets it going
    clockwise, against the tracking sense, at the strip's angle β: the edge's direction (the
    tracking sense) is the heading over the strip turned back by π − β. Turn round
    counter-clockwise - out over the strip, whose crossings do not count - to that direction
    plus `REVERSE_APPROACH_RAD`, then on an arc of `REVERSE_APPROACH_RADIUS_M` toward the
    edge (`update`)."""
    beta = strip_angle_rad(p, c.acq_teal_samples)
    edge = c.acq_heading_rad - math.pi + beta
    target = edge + REVERSE_APPROACH_RAD
    c.acq_heading_rad = now[2] + (target - now[2]) % (2.0 * math.pi)
    c.acq_turn_done = False
    c.acq_phase = REVERSE
    c.side = TEAL  # beyond the edge, on the teal side
    c.upper = 0.0
    c.lower = 0.0
    c.black_held = False
    c.step_left_rad = 0.0
    c.hold_until_m = -np.inf
    tangent.forget(c)
