"""Tracking again after a gap in the samples in which the car drove blind (a radio outage).

A car whose command went stale drove straight on (its firmware straightens the wheel) and then
stood: up to 12 cm at 0.3 m/s, mostly across the edge it was heading for, often over the strip
beyond onto asphalt. Grey asphalt reads below B, so on the inside it reads as black. What the
car decided before the gap is then stale: its side (eqs. 3–4), the pre-filter (eqs. 5–6), the
rest of eq. 2's turn and the hold after it. Taken as they are, the first black reading on the
inner asphalt is a "crossing" far from the edge, and eq. 1's arc for black takes the car further
in, round and round.

So on the first sample after such a gap the car decides afresh (`after_gap`):

- its side is where its dead-reckoned position lies against the edge it estimated from its last
  crossings (`tangent`): left of it teal, right of it black;
- it heads for that edge by dead reckoning, at `resume_approach_black_rad` to it from the black
  side (shallow enough to turn within the teal strip beyond) or `resume_approach_teal_rad`
  from the teal side, for as far as the edge lies on that heading and `resume_margin_m` more
  (at most half a circle of eq. 1's arc); the next detected crossing ends the approach, and
  eq. 2 goes on from there; past the deadline the estimate was wrong, and eq. 1's arc searches;
- a car that puts itself on the teal side must read teal before a black reading counts (it may
  stand on the inner asphalt); one that reads no teal by the deadline is on the black side;
- the lost check's clock starts again, giving the approach its full `lost_after_s`.

The samples of the first batch after the gap were taken while the car stood (its command had
timed out; the next reaches it after them): dead reckoning holds still over them
(`AgentCore.on_missed`'s ``n_standing``). A run without gaps never comes here.
"""

import math

import numpy as np
from numba import njit

from vehicle_agent import dead_reckoning, tangent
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


@njit(cache=True)
def after_gap(p, c, rows, t_s, z):
    """The first sample ``z`` after a blind gap: restart the pre-filter, both sums, eq. 2's
    turn and the hold, take the side from the dead-reckoned position and head for the edge
    (module docstring)."""
    c.z_hat = z
    c.upper = 0.0
    c.lower = 0.0
    c.step_left_rad = 0.0
    c.hold_until_m = -np.inf
    now = dead_reckoning.pose_now(rows, c.k)
    offset = edge_offset_m(c, now[0], now[1])
    if not np.isfinite(offset):
        return  # no edge estimate: the side stays as it was
    c.side = TEAL if offset > 0.0 else BLACK
    c.last_cross_t_s = t_s  # the lost check gives the approach its full time
    c.black_held = c.side == TEAL
    angle = p.resume_approach_teal_rad if c.side == TEAL else p.resume_approach_black_rad
    half_circle_m = math.pi * p.speed_mps / p.turn_rate_rad_s
    reach_m = abs(offset) / math.sin(angle) + p.resume_margin_m
    c.approach_until_m = now[3] + min(reach_m, half_circle_m)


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
def approach_heading_rad(p, c, x_m, y_m, side):
    """The heading that crosses the edge estimate at `resume_approach_rad` toward the other
    side, from (x_m, y_m): the edge's direction abreast of the car, turned by −side·θ_a
    [rad, path frame]."""
    direction = tangent.predicted_direction(c, c.point_x_m, c.point_y_m)
    along = math.cos(direction) * (x_m - c.point_x_m) + math.sin(direction) * (y_m - c.point_y_m)
    angle = p.resume_approach_teal_rad if side == TEAL else p.resume_approach_black_rad
    return direction + c.curvature_1_m * along - side * angle


@njit(cache=True)
def approach_turn_rate(p, c, rows):
    """Turn rate that holds the approach heading: ω = clip(k·(ψ_a − ψ), ±ω_max) [rad/s]."""
    now = dead_reckoning.pose_now(rows, c.k)
    target = approach_heading_rad(p, c, now[0], now[1], c.side)
    limit = p.max_turn_rate_rad_s * c.speed_mps / p.speed_mps
    rate = p.resume_gain_1_s * wrap_angle(target - now[2])
    return min(max(rate, -limit), limit)
