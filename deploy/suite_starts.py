"""Where the boundary suite sets a car down off the tape (docs/boundary-suite.md).

An off-tape start is a point drawn uniformly among the points whose distance to the edge lies in
a band (the suite's `--off-tape-band`, 0.5–1.0 m by default), inside or
outside the edge, with a heading drawn uniformly; both from the run's noise seed (the first of
`N_CANDIDATES` points drawn uniformly over the shape's bounding box grown by the band's far
end that falls in the band). Inside a shape too thin for the band [lo, hi] (its deepest point,
the depth, less than hi from the edge; the depth is the largest of the candidates') the band is
[min(lo, 0.8·depth), min(hi, depth)] m.
"""

from __future__ import annotations

import numpy as np

from scenario.closed_curve import ClosedCurve
from sim_world.surface import TapeSurface

N_CANDIDATES = 4000
_STREAM = 0x5A7E
"""Mixed into the noise seed: the start's draws are not the world's."""


def inside_band_m(depth_m: float, band_m: tuple[float, float]) -> tuple[float, float]:
    """The band of distances inside the edge that starts are drawn from, for a shape whose
    deepest point is depth_m from the edge [m]."""
    lo, hi = band_m
    return min(lo, 0.8 * depth_m), min(hi, depth_m)


def off_tape_start(
    curve: ClosedCurve, inside: bool, noise_seed: int, band_m: tuple[float, float]
) -> dict:
    """{x_m, y_m, heading_deg, distance_m} of an off-tape start `band_m` from the edge
    (distance_m: from the edge, positive inside)."""
    margin = band_m[1]
    surface = TapeSurface(curve, grid_cell_m=0.1, grid_margin_m=margin)
    lo_xy = curve.points_m.min(axis=0) - margin
    hi_xy = curve.points_m.max(axis=0) + margin
    rng = np.random.default_rng([int(noise_seed), _STREAM])
    grid = rng.uniform(lo_xy, hi_xy, size=(N_CANDIDATES, 2))
    signed = surface.signed_distance_m(grid)
    if inside:
        lo, hi = inside_band_m(float(signed.max()), band_m)
        chosen = (signed >= lo) & (signed <= hi)
    else:
        lo, hi = band_m
        chosen = (-signed >= lo) & (-signed <= hi)
    k = int(np.flatnonzero(chosen)[0])
    return {
        "x_m": float(grid[k, 0]),
        "y_m": float(grid[k, 1]),
        "heading_deg": float(rng.uniform(0.0, 360.0)),
        "distance_m": float(signed[k]),
    }
