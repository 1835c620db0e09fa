"""A closed boundary curve: a dense counter-clockwise polyline, its length, points along it and
its tightest bend (the shapes that build one are in scenario/boundary.py)."""

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class ClosedCurve:
    """A closed curve as a dense counter-clockwise polyline (interior on the left).

    `points_m` [m; world frame] holds the N vertices in order, the first not repeated at the
    end; segment i runs from vertex i to vertex (i + 1) mod N. The arrays are read-only.
    """

    points_m: np.ndarray
    seg_start_m: np.ndarray = field(init=False, repr=False)
    """(N, 2) start vertex of each segment [m]."""
    seg_vec_m: np.ndarray = field(init=False, repr=False)
    """(N, 2) end minus start of each segment [m]."""
    seg_len_m: np.ndarray = field(init=False, repr=False)
    """(N,) length of each segment [m]."""
    cum_len_m: np.ndarray = field(init=False, repr=False)
    """(N,) arc length from vertex 0 to each vertex [m]."""
    length_m: float = field(init=False)
    """Total length of the closed curve [m]."""

    def __post_init__(self):
        pts = np.array(self.points_m, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points_m must have shape (N, 2), got {pts.shape}")
        if len(pts) < 3:
            raise ValueError(f"a closed curve needs at least 3 vertices, got {len(pts)}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("points_m contains non-finite values")
        vec = np.roll(pts, -1, axis=0) - pts
        seg_len = np.hypot(vec[:, 0], vec[:, 1])
        if np.any(seg_len <= 0.0):
            i = int(np.argmin(seg_len))
            raise ValueError(
                f"vertices {i} and {(i + 1) % len(pts)} coincide (zero-length segment)"
            )
        if signed_area_m2(pts) <= 0.0:
            raise ValueError("points_m must be counter-clockwise with positive enclosed area")
        cum = np.concatenate(([0.0], np.cumsum(seg_len)[:-1]))
        for name, value in (
            ("points_m", pts),
            ("seg_start_m", pts),
            ("seg_vec_m", vec),
            ("seg_len_m", seg_len),
            ("cum_len_m", cum),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "length_m", float(np.sum(seg_len)))

    def __repr__(self) -> str:
        return f"ClosedCurve(n_vertices={len(self.points_m)}, length_m={self.length_m:.4f})"

    def point_at(self, arc_m) -> tuple[np.ndarray, np.ndarray]:
        """Point [m] (shape (..., 2)) and tangent heading [rad] (shape (...)) at arc length arc_m.

        arc_m [m] is measured from vertex 0 along the curve and wraps modulo `length_m`; the
        heading is that of the polyline segment holding the point.
        """
        s = np.mod(np.asarray(arc_m, dtype=np.float64), self.length_m)
        i = np.clip(
            np.searchsorted(self.cum_len_m, s, side="right") - 1, 0, len(self.cum_len_m) - 1
        )
        frac = (s - self.cum_len_m[i]) / self.seg_len_m[i]
        vec = self.seg_vec_m[i]
        xy = self.seg_start_m[i] + frac[..., None] * vec
        return xy, np.arctan2(vec[..., 1], vec[..., 0])

    def min_radius_of_curvature_m(self) -> float:
        """Smallest radius of curvature [m], inf if the curve has no bend.

        Curvature at each vertex is the inverse circumradius of it and its two neighbours,
        κ = 2·(b − a)×(c − b) / (|b − a|·|c − b|·|c − a|), averaged over 5 consecutive vertices.
        """
        a = np.roll(self.points_m, 1, axis=0)
        b = self.points_m
        c = np.roll(self.points_m, -1, axis=0)
        ab, bc, ac = b - a, c - b, c - a
        cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
        norms = np.hypot(*ab.T) * np.hypot(*bc.T) * np.hypot(*ac.T)
        kappa = 2.0 * cross / norms
        smoothed = sum(np.roll(kappa, k) for k in range(-2, 3)) / 5.0
        kappa_max = float(np.max(np.abs(smoothed)))
        return math.inf if kappa_max < 1e-12 else 1.0 / kappa_max


def signed_area_m2(pts: np.ndarray) -> float:
    """Shoelace area [m²], positive for counter-clockwise vertices."""
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
