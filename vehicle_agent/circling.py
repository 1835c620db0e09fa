"""The circling check: a tracking car that winds round on the spot is lost, though it crosses.

The lost check (no crossing for `lost_after_s`) misses a car that keeps crossing without
getting anywhere: one that has overrun the teal strip at a bend and loops on the inner asphalt
or on eq. 1's arc, meeting the edge again at the same place each loop (docs/algorithm.md §9).
Following an edge, the car's heading turns with the edge's direction, so over a stretch of
path the mean curvature of the path is at most the edge's largest, 1/R; a bend is feasible
when R ≥ 2·v/ω (issue 14), i.e. at most half eq. 1's ω/v. Looping, the car turns at nearly
ω/v throughout. So: over the last `circling_window_turns` circles of eq. 1's arc of dead-reckoned
path (2.8 m at 0.30 m/s), a net turn of more than `circling_share` × ω/v per metre is
circling. Both are in units of the arc, so the check is the same at any speed.

The path is the car's own dead reckoning (vehicle_agent/dead_reckoning.py): its heading is
unwrapped, so the net turn over a stretch is the difference of two headings. The check keeps
`RING` of them, one every 1/`SPACING_PER_WINDOW` of the window.
"""

import math

from numba import njit

from vehicle_agent import dead_reckoning

RING = 24
"""Headings kept (the state's `circ_heading_rad`, `circ_distance_m`)."""
SPACING_PER_WINDOW = 16
"""Headings kept per window: the window is known to 1/16 of its length."""


@njit(cache=True)
def window_m(p):
    """The stretch of path the check looks back over [m]: `circling_window_turns` circles
    of eq. 1's arc at the nominal speed (the arc's radius v/ω scales with the speed
    setpoint, and so does the turn rate: the arc's path is the same at any speed)."""
    return p.circling_window_turns * 2.0 * math.pi * p.speed_mps / p.turn_rate_rad_s


@njit(cache=True)
def forget(c):
    """Start afresh (a recovery, an off-tape search, a resume)."""
    c.circ_n = 0


@njit(cache=True)
def note(p, c, rows):
    """Keep the dead-reckoned heading once the car has driven a spacing since the last kept."""
    now = dead_reckoning.pose_now(rows, c.k)
    spacing = window_m(p) / SPACING_PER_WINDOW
    if c.circ_n > 0:
        last = (c.circ_n - 1) % RING
        if now[dead_reckoning.DISTANCE] - c.circ_distance_m[last] < spacing:
            return
    i = c.circ_n % RING
    c.circ_heading_rad[i] = now[dead_reckoning.HEADING]
    c.circ_distance_m[i] = now[dead_reckoning.DISTANCE]
    c.circ_n += 1


@njit(cache=True)
def mean_curvature_share(p, c, rows, length):
    """The path's net turn per metre over the last `length` of it, as a share of eq. 1's
    ω/v; NaN until that much has been driven since the check last started."""
    now = dead_reckoning.pose_now(rows, c.k)
    for back in range(min(c.circ_n, RING)):
        i = (c.circ_n - 1 - back) % RING
        driven = now[dead_reckoning.DISTANCE] - c.circ_distance_m[i]
        if driven >= length:
            turned = abs(now[dead_reckoning.HEADING] - c.circ_heading_rad[i])
            return turned / driven * (p.speed_mps / p.turn_rate_rad_s)
    return math.nan


@njit(cache=True)
def is_circling(p, c, rows):
    """Circling: the path's mean curvature above `circling_share` of ω/v over the window, and
    over its last half too (a car that has looped and then taken the edge again is not
    circling any more, though the window still holds the loop)."""
    if p.circling_share <= 0.0:
        return False
    length = window_m(p)
    whole = mean_curvature_share(p, c, rows, length)
    recent = mean_curvature_share(p, c, rows, 0.5 * length)
    return whole > p.circling_share and recent > p.circling_share  # False while NaN
