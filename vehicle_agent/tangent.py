"""The boundary's direction and curvature as a car infers them from its own crossings.

Two consecutive crossing points lie on the edge, so the chord between them gives the edge's
direction at the chord's midpoint; the turn between consecutive chords over the straight
distance between their midpoints gives the edge's curvature, which carries the direction on
to the latest crossing. All in the car's dead-reckoned path frame. Every chord of a usable
length is taken, however far from the prediction: at a bend it is the prediction that lags
(docs/algorithm.md §3); a chord too short or too long to say anything keeps the prediction.
"""

import math

import numpy as np
from numba import njit

from vehicle_agent.steering import wrap_angle


@njit(cache=True)
def predicted_direction(c, x_m, y_m):
    """Edge direction at the edge point (x_m, y_m), ahead of the last chord (NaN if none)."""
    ahead = math.hypot(x_m - c.mid_x_m, y_m - c.mid_y_m)
    return c.chord_rad + c.curvature_1_m * ahead


@njit(cache=True)
def add_crossing(p, c, x_m, y_m):
    """Add a crossing point; returns True when the edge direction is known."""
    chord_m = math.hypot(x_m - c.point_x_m, y_m - c.point_y_m)
    chord = math.atan2(y_m - c.point_y_m, x_m - c.point_x_m)
    mid_x = 0.5 * (x_m + c.point_x_m)
    mid_y = 0.5 * (y_m + c.point_y_m)
    fresh = np.isfinite(chord_m) and 0.003 < chord_m < p.max_chord_m
    prior = predicted_direction(c, mid_x, mid_y)
    has_prior = np.isfinite(prior)
    if fresh:
        spacing = math.hypot(mid_x - c.mid_x_m, mid_y - c.mid_y_m)
        if has_prior and spacing > 0.003:
            bend = wrap_angle(chord - c.chord_rad) / spacing
            kappa = min(max(bend, -p.max_curvature_1_m), p.max_curvature_1_m)
            s = p.curvature_smoothing
            c.curvature_1_m = (1.0 - s) * c.curvature_1_m + s * kappa
        c.chord_rad = chord
        c.last_chord_m = chord_m
    elif has_prior:
        c.chord_rad = prior
    if fresh or has_prior:
        c.mid_x_m = mid_x
        c.mid_y_m = mid_y
    c.point_x_m = x_m
    c.point_y_m = y_m
    return np.isfinite(c.chord_rad)


@njit(cache=True)
def forget(c):
    """Start afresh (after a recovery the old crossings say nothing of where the car is)."""
    c.point_x_m = np.nan
    c.point_y_m = np.nan
    c.chord_rad = np.nan
    c.mid_x_m = np.nan
    c.mid_y_m = np.nan
    c.last_chord_m = np.nan
    c.curvature_1_m = 0.0
