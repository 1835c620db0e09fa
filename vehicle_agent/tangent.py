"""The boundary's direction and curvature as a car infers them from its own crossings.

Two consecutive crossing points lie on the edge, so the chord between them gives the edge's
direction at the chord's midpoint; the turn between consecutive chords over the path driven
between their midpoints gives the edge's curvature, which carries the direction forward to
where the car is now. Everything is in the car's dead-reckoned path frame.
"""

import numpy as np

from vehicle_agent.steering import wrap_angle


class TangentEstimate:
    """Per-car state: last crossing point, last chord, curvature estimate.

    Distances between chords are measured straight between their midpoints, which lie on
    the edge: a long excursion between two crossings does not dilute the curvature.
    """

    def __init__(
        self,
        n_cars: int,
        max_jump_rad: float = np.deg2rad(45.0),
        max_curvature_1_m: float = 10.0,
        max_chord_m: float = 0.5,
        smoothing: float = 0.5,
    ):
        nan = np.full(n_cars, np.nan)
        self.point_x = nan.copy()
        self.point_y = nan.copy()
        self.chord_rad = nan.copy()
        self.mid_x = nan.copy()
        self.mid_y = nan.copy()
        self.curvature_1_m = np.zeros(n_cars)
        self.last_chord_m = nan.copy()
        self.max_jump_rad = max_jump_rad
        self.max_curvature_1_m = max_curvature_1_m
        self.max_chord_m = max_chord_m
        self.smoothing = smoothing

    def forget(self, mask):
        """Start afresh (after a recovery the old crossings say nothing of where the car is)."""
        for a in (self.point_x, self.point_y, self.chord_rad, self.mid_x, self.mid_y):
            a[mask] = np.nan
        self.last_chord_m[mask] = np.nan
        self.curvature_1_m[mask] = 0.0

    def predicted(self, x_m, y_m) -> np.ndarray:
        """Edge direction at the edge point (x_m, y_m) ahead of the last chord (NaN if none)."""
        ahead = np.hypot(x_m - self.mid_x, y_m - self.mid_y)
        return self.chord_rad + self.curvature_1_m * ahead

    def on_crossing(self, mask, x_m, y_m):
        """Add a crossing point for the cars in `mask`; returns the cars with a usable chord."""
        dx = x_m - self.point_x
        dy = y_m - self.point_y
        chord_m = np.hypot(dx, dy)
        chord = np.arctan2(dy, dx)
        mid_x = 0.5 * (x_m + self.point_x)
        mid_y = 0.5 * (y_m + self.point_y)
        fresh = mask & np.isfinite(chord_m) & (chord_m > 0.003) & (chord_m < self.max_chord_m)
        prior = self.predicted(mid_x, mid_y)
        has_prior = np.isfinite(prior)
        jump = np.abs(wrap_angle(chord - np.where(has_prior, prior, chord)))
        # A chord far from what the last ones predict is taken for a false crossing.
        agrees = fresh & (~has_prior | (jump <= self.max_jump_rad))
        spacing = np.hypot(mid_x - self.mid_x, mid_y - self.mid_y)
        with np.errstate(invalid="ignore", divide="ignore"):
            bend = wrap_angle(chord - self.chord_rad) / spacing
        bend_ok = agrees & has_prior & np.isfinite(bend) & (spacing > 0.003)
        kappa = np.clip(bend, -self.max_curvature_1_m, self.max_curvature_1_m)
        smoothed = (1.0 - self.smoothing) * self.curvature_1_m + self.smoothing * kappa
        self.curvature_1_m = np.where(bend_ok, smoothed, self.curvature_1_m)
        keep_prior = mask & ~agrees & has_prior
        self.chord_rad = np.where(agrees, chord, np.where(keep_prior, prior, self.chord_rad))
        self.mid_x = np.where(agrees | keep_prior, mid_x, self.mid_x)
        self.mid_y = np.where(agrees | keep_prior, mid_y, self.mid_y)
        self.last_chord_m = np.where(agrees, chord_m, self.last_chord_m)
        self.point_x = np.where(mask, x_m, self.point_x)
        self.point_y = np.where(mask, y_m, self.point_y)
        return mask & np.isfinite(self.chord_rad)
