"""Tracking again after a gap in the samples in which the car drove blind (a radio outage).

A car whose command went stale drove straight on (its firmware straightens the wheel) and then
stood: up to 12 cm at 0.3 m/s, mostly across the edge it was heading for, often over the strip
beyond onto asphalt. Grey asphalt reads below B, so on the inside it reads as black. What the
car decided before the gap is then stale: its side (eqs. 3–4), the pre-filter (eqs. 5–6), the
rest of eq. 2's turn and the hold after it. Taken as they are, the first black reading on the
inner asphalt is a "crossing" far from the edge, and eq. 1's arc for black takes the car further
in, round and round.

So after such a gap the car first stands and reads the surface under it for
`resume_look_samples` samples (`look`), then decides afresh (`after_gap`):

- the reading says which of three surfaces it stands on, with the asphalt test's clipped sums
  (vehicle_agent/asphalt_level.py): teal, black, or grey asphalt. On a strip that is its side,
  and the car is within a strip's width of the edge. Dead reckoning alone cannot say it: over
  0.5 s blind it drifts a few centimetres, most often inward, and a car standing on the black
  strip beside the edge took itself for teal (on the virtual clock, 42 of the 58 cars that
  stood on black after a 1.7 s outage 8 s into the run);
- on grey, its side is where its dead-reckoned position lies against the edge it estimated
  from its last crossings (`tangent`): left of it teal, right of it black, a strip's width off
  at least;
- it heads for that edge by dead reckoning, at `resume_approach_black_rad` to it from the black
  side (shallow enough to turn within the teal strip beyond) or `resume_approach_teal_rad`
  from the teal side, for as far as the edge lies on that heading and `resume_margin_m` more
  (at most half a circle of eq. 1's arc); the next detected crossing ends the approach, and
  eq. 2 goes on from there; past the deadline the estimate was wrong, and eq. 1's arc searches;
- a car on the grey asphalt of the teal side must read teal before a black reading counts;
  one that reads no teal by the deadline is on the black side;
- the lost check's clock starts again, giving the approach its full `lost_after_s`.

The look costs 0.4 s standing with the defaults, after an outage long enough that the car's
command timed out (0.5 s) and it stood anyway; after a shorter gap the car never stopped, and
it decides at once, by dead reckoning alone. The samples of the first batch after the gap
were taken while the car stood (its command had timed out; the next reaches it after them):
they are part of the look, and dead reckoning holds still over them. A run without gaps never
comes here.
"""

import math

import numpy as np
from numba import njit

from vehicle_agent import asphalt_level, dead_reckoning, tangent
from vehicle_agent.cusum import BLACK, TEAL
from vehicle_agent.steering import wrap_angle


@njit(cache=True)
def edge_offset_m(c, x_m, y_m):
    """Signed distance of (x_m, y_m) from the edge the car estimated from its last crossings,
    positive on the left (teal) [m, path frame]; NaN with no edge estimate.

    The edge runs through the last crossing point in the estimated direction there and bends
    by the estimated curvature: the circle of radius 1/κ (a line for κ = 0).
    """
    direction = tangent.predicted_direction(c, c.point_x_m, c.point_y_m)
    if not np.isfinite(direction):
        return np.nan
    dx = x_m - c.point_x_m
    dy = y_m - c.point_y_m
    left = math.cos(direction) * dy - math.sin(direction) * dx
    kappa = c.curvature_1_m
    if abs(kappa) < 1e-6:
        return left
    radius = 1.0 / kappa  # signed: the centre lies to the left for κ > 0
    along = math.cos(direction) * dx + math.sin(direction) * dy
    return radius - math.copysign(math.hypot(along, left - radius), kappa)


TEAL_STRIP = 1
BLACK_STRIP = -1
GREY_ASPHALT = 0


@njit(cache=True)
def start_look(p, c, stood):
    """The car drove blind: one that then stood (its command timed out) will stand on and
    read the surface before it decides; one still driving decides at the next sample, by dead
    reckoning alone (its first samples are not taken standing)."""
    c.resync = True
    c.look_left = p.resume_look_samples if stood else 1
    c.look_n = 0
    c.look_sum = 0.0
    c.look_black_walk = 0.0
    c.look_teal_walk = 0.0


@njit(cache=True)
def look(p, c, z):
    """One sample read standing; True once the look is over."""
    c.look_n += 1
    c.look_sum += z
    c.look_black_walk = asphalt_level.walk_step(
        c.look_black_walk, z, p.level_black, p.level_grey, p.level_clip
    )
    c.look_teal_walk = asphalt_level.walk_step(
        c.look_teal_walk, z, p.level_grey, p.level_teal, p.level_clip
    )
    c.look_left -= 1
    return c.look_left <= 0


@njit(cache=True)
def surface_read(c):
    """What the look read: `TEAL_STRIP`, `BLACK_STRIP` or `GREY_ASPHALT` (each sum's sign:
    above halfway between grey and teal is teal, below halfway between black and grey black)."""
    if c.look_teal_walk > 0.0:
        return TEAL_STRIP
    if c.look_black_walk < 0.0:
        return BLACK_STRIP
    return GREY_ASPHALT


@njit(cache=True)
def offset_on(p, surface, offset_m):
    """The dead-reckoned offset from the edge estimate, moved onto the surface the car read:
    within the teal strip [0, w], within the black one [−w, 0), on grey a strip's width off at
    least, on the side dead reckoning puts it [m]."""
    w = p.tape_width_m
    if surface == TEAL_STRIP:
        return min(max(offset_m, 0.0), w)
    if surface == BLACK_STRIP:
        return min(max(offset_m, -w), -1e-3)
    return max(offset_m, w) if offset_m > 0.0 else min(offset_m, -w)


@njit(cache=True)
def after_gap(p, c, rows, t_s):
    """The look after a blind gap is over: restart the pre-filter (at the look's mean), both
    sums, eq. 2's turn and the hold, take the side from the surface read and the dead-reckoned
    position, and head for the edge (module docstring)."""
    c.resync = False
    c.z_hat = c.look_sum / max(c.look_n, 1)
    c.upper = 0.0
    c.lower = 0.0
    c.step_left_rad = 0.0
    c.hold_until_m = -np.inf
    c.still_s = 0.0
    c.last_cross_t_s = t_s  # the lost check gives the approach its full time
    surface = surface_read(c) if c.look_n >= p.resume_look_samples else GREY_ASPHALT
    now = dead_reckoning.pose_now(rows, c.k)
    offset = edge_offset_m(c, now[0], now[1])
    if not np.isfinite(offset):
        # no edge estimate: on a strip the side is known, on grey it stays as it was
        if surface != GREY_ASPHALT:
            c.side = TEAL if surface == TEAL_STRIP else BLACK
        return
    offset = offset_on(p, surface, offset)
    c.side = TEAL if offset > 0.0 else BLACK
    c.black_held = c.side == TEAL and surface == GREY_ASPHALT
    c.approach_rad = approach_angle_rad(p, c.side, surface)
    angle = c.approach_rad
    half_circle_m = math.pi * p.speed_mps / p.turn_rate_rad_s
    reach_m = abs(offset) / math.sin(angle) + p.resume_margin_m
    c.approach_until_m = now[3] + min(reach_m, half_circle_m)


@njit(cache=True)
def approach_angle_rad(p, side, surface):
    """The angle to head for the edge at: from grey on the teal side `resume_approach_teal_rad`
    (beyond black is asphalt, which reads black too), else `resume_approach_black_rad`
    (shallow enough to turn within the strip beyond) [rad]."""
    if side == TEAL and surface == GREY_ASPHALT:
        return p.resume_approach_teal_rad
    return p.resume_approach_black_rad


@njit(cache=True)
def approaching(c, s_now_m):
    """Whether the car is still heading for the edge after a gap. Past the deadline it is not,
    and a car that has read no teal meanwhile is on the black side after all (declared so
    without a crossing)."""
    if not np.isfinite(c.approach_until_m):
        return False
    if s_now_m <= c.approach_until_m:
        return True
    c.approach_until_m = np.nan
    if c.black_held:
        c.black_held = False
        c.side = BLACK
        c.upper = 0.0
        c.lower = 0.0
    return False


@njit(cache=True)
def approach_heading_rad(c, x_m, y_m, side):
    """The heading that crosses the edge estimate at ``c.approach_rad`` toward the other
    side, from (x_m, y_m): the edge's direction abreast of the car, turned by −side·θ_a
    [rad, path frame]."""
    direction = tangent.predicted_direction(c, c.point_x_m, c.point_y_m)
    along = math.cos(direction) * (x_m - c.point_x_m) + math.sin(direction) * (y_m - c.point_y_m)
    return direction + c.curvature_1_m * along - side * c.approach_rad


@njit(cache=True)
def approach_turn_rate(p, c, rows):
    """Turn rate that holds the approach heading: ω = clip(k·(ψ_a − ψ), ±ω_max) [rad/s]."""
    now = dead_reckoning.pose_now(rows, c.k)
    target = approach_heading_rad(c, now[0], now[1], c.side)
    limit = p.max_turn_rate_rad_s * c.speed_mps / p.speed_mps
    rate = p.resume_gain_1_s * wrap_angle(target - now[2])
    return min(max(rate, -limit), limit)
