"""How far the fleet's boundary estimate is from the true edge (truth metrics, docs/metrics.md)."""

from __future__ import annotations

import numpy as np

from base_station.boundary_estimate import CurveEstimate
from sim_world.boundary_motion import STILL, BoundaryMotion
from sim_world.surface import TapeSurface

COVERED_WITHIN_M = 0.05
"""A point of the true edge is covered when a covered sample of the estimate is this close [m]."""


def estimate_error(
    estimate: CurveEstimate | None, surface: TapeSurface, motion: BoundaryMotion = STILL
) -> dict:
    """The estimate's distance from the true edge over its covered samples (mean, p95, max
    [m]), the fraction of the true edge it covers, and what it is (closed, length, crossings
    used); a drifting tape (`motion`) as it lay at the estimate's time. Without an estimate:
    only ``{"estimated": False}``."""
    if estimate is None or not estimate.covered.any():
        return {"estimated": False}
    xy = np.column_stack([estimate.x_m, estimate.y_m])[estimate.covered]
    xy = motion.to_boundary(xy, estimate.t_s)
    distance_m = np.abs(surface.locate(xy)[0])
    edge = surface.curve.points_m
    near_m = np.full(len(edge), np.inf)
    for lo in range(0, len(xy), 256):
        block = xy[lo : lo + 256]
        d = np.linalg.norm(edge[:, None, :] - block[None, :, :], axis=2).min(axis=1)
        near_m = np.minimum(near_m, d)
    return {
        "estimated": True,
        "closed": bool(estimate.closed),
        "t_s": float(estimate.t_s),
        "mean_m": float(distance_m.mean()),
        "p95_m": float(np.percentile(distance_m, 95)),
        "max_m": float(distance_m.max()),
        "covered_fraction": float(np.mean(near_m <= COVERED_WITHIN_M)),
        "length_m": float(estimate.length_m),
        "true_length_m": float(surface.curve.length_m),
        "crossings_used": int(estimate.points_used),
        "side_offset_m": float(estimate.side_offset_m),
        "band_median_m": float(np.median(estimate.band_m[estimate.covered])),
    }
