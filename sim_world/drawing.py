"""The testbed as a picture: the black/teal edge and the centrelines of the two tape strips.

Pure geometry for whatever draws the surface (the Rerun recording): a strip drawn as a line of
its own width along its centreline covers exactly the tape.
"""

from dataclasses import dataclass

import numpy as np

from sim_world.boundary_motion import BoundaryMotion
from sim_world.surface import TapeSurface

_MIN_MITER_COS = 0.1
"""Miter joins are capped at 1/0.1 = 10 times the offset (only sharp corners come near it)."""


@dataclass(frozen=True, eq=False)
class TapeDrawing:
    """Closed polylines [m; world frame], each with its first vertex repeated at the end."""

    edge_xy_m: np.ndarray
    """(N + 1, 2) the black/teal edge, the boundary to track."""
    black_xy_m: np.ndarray
    """(N + 1, 2) centreline of the black strip (outside the edge)."""
    black_width_m: float
    teal_xy_m: np.ndarray
    """(N + 1, 2) centreline of the teal strip (inside the edge)."""
    teal_width_m: float

    def bounds_m(self, margin_m: float = 0.0) -> tuple[tuple[float, float], tuple[float, float]]:
        """(x_min, x_max), (y_min, y_max) of the tape [m], widened by margin_m on every side."""
        half = 0.5 * max(self.black_width_m, self.teal_width_m)
        lo = np.minimum(self.black_xy_m.min(axis=0), self.teal_xy_m.min(axis=0)) - half - margin_m
        hi = np.maximum(self.black_xy_m.max(axis=0), self.teal_xy_m.max(axis=0)) + half + margin_m
        return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


def swept_bounds_m(
    drawing: TapeDrawing, motion: BoundaryMotion, until_s: float, margin_m: float = 0.0
) -> tuple[tuple[float, float], tuple[float, float]]:
    """`TapeDrawing.bounds_m` of the tape over the times 0..until_s [s] as `motion` carries
    it (the top view of a drifting boundary keeps it in sight for the whole run)."""
    if motion.still or until_s <= 0.0:
        return drawing.bounds_m(margin_m)
    strips = np.vstack([drawing.black_xy_m, drawing.teal_xy_m])
    placed = np.vstack([motion.to_world(strips, t_s) for t_s in np.linspace(0, until_s, 25)])
    pad = 0.5 * max(drawing.black_width_m, drawing.teal_width_m) + margin_m
    lo, hi = placed.min(axis=0) - pad, placed.max(axis=0) + pad
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


def offset_closed_polyline(points_m, distance_m: float) -> np.ndarray:
    """The vertices of a closed counter-clockwise polyline moved distance_m [m] to its left
    (inside for distance_m > 0), with miter joins so each segment keeps its distance.

    points_m (N, 2) holds the vertices once (the first not repeated); returns (N, 2).
    """
    pts = np.asarray(points_m, dtype=np.float64)
    seg = np.roll(pts, -1, axis=0) - pts
    unit = seg / np.hypot(seg[:, 0], seg[:, 1])[:, None]
    n_out = np.stack([-unit[:, 1], unit[:, 0]], axis=1)  # left normal of the segment leaving i
    n_in = np.roll(n_out, 1, axis=0)  # left normal of the segment arriving at i
    # The miter direction (n_in + n_out) / (1 + n_in·n_out) has length 1 / cos(turn / 2).
    cos_turn = np.sum(n_in * n_out, axis=1)
    miter = (n_in + n_out) / np.maximum(1.0 + cos_turn, 2.0 * _MIN_MITER_COS**2)[:, None]
    return pts + distance_m * miter


def tape_drawing(surface: TapeSurface) -> TapeDrawing:
    """The edge and the strip centrelines of a TapeSurface."""
    pts = surface.curve.points_m
    black = offset_closed_polyline(pts, -0.5 * surface.black_width_m)
    teal = offset_closed_polyline(pts, 0.5 * surface.teal_width_m)
    return TapeDrawing(
        edge_xy_m=_closed(pts),
        black_xy_m=_closed(black),
        black_width_m=surface.black_width_m,
        teal_xy_m=_closed(teal),
        teal_width_m=surface.teal_width_m,
    )


def _closed(pts: np.ndarray) -> np.ndarray:
    return np.concatenate([pts, pts[:1]])
