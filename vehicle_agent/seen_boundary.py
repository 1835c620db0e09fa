"""The boundary a car has seen: the overhead camera's poses of it at its last crossings.

Each crossing's boundary point (the camera's pose of the car at the crossing, as recovery
uses it) is kept in a ring of `SEEN` points, world frame, in the order they were seen.
Consecutive crossings lie a few centimetres apart along the edge, so the points before and
after one give the boundary's direction there. After a lost event the car heads for the
nearest of them, and meets the edge there tangentially (`recovery.turn_rate`).
"""

import math

import numpy as np
from numba import njit

SEEN = 16
MIN_SPACING_M = 0.01
"""A point closer than this to the last one adds nothing [m]."""


@njit(cache=True)
def remember(c, x_m, y_m):
    """Add a boundary point [m, world frame]."""
    if c.seen_n > 0:
        last = (c.seen_n - 1) % SEEN
        if math.hypot(x_m - c.seen_x_m[last], y_m - c.seen_y_m[last]) < MIN_SPACING_M:
            return
    j = c.seen_n % SEEN
    c.seen_x_m[j] = x_m
    c.seen_y_m[j] = y_m
    c.seen_n += 1


@njit(cache=True)
def forget(c):
    """Forget every point, and a fix still to come (the crossings were noise, not the edge)."""
    c.seen_n = 0
    c.fix_t_s = np.nan


@njit(cache=True)
def nearest(c, x_m, y_m):
    """Age of the seen point nearest (x_m, y_m): 0 the newest; −1 if none."""
    best = -1
    best_m = np.inf
    for age in range(min(c.seen_n, SEEN)):
        j = (c.seen_n - 1 - age) % SEEN
        d = math.hypot(x_m - c.seen_x_m[j], y_m - c.seen_y_m[j])
        if d < best_m:
            best_m = d
            best = age
    return best


@njit(cache=True)
def point(c, age):
    j = (c.seen_n - 1 - age) % SEEN
    return c.seen_x_m[j], c.seen_y_m[j]


@njit(cache=True)
def direction_rad(c, age):
    """The boundary's direction at the seen point of `age`, the way the car went: from the
    point seen before it to the one seen after it (or to it, for the newest); NaN with fewer
    than two points [rad, world frame]."""
    kept = min(c.seen_n, SEEN)
    older = min(age + 1, kept - 1)
    newer = max(age - 1, 0)
    if older == newer:
        return np.nan
    x0, y0 = point(c, older)
    x1, y1 = point(c, newer)
    if math.hypot(x1 - x0, y1 - y0) < MIN_SPACING_M:
        return np.nan
    return math.atan2(y1 - y0, x1 - x0)
