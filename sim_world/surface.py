"""The testbed surface: a black/teal tape pair laid along a closed curve on grey asphalt."""

import math

import numpy as np

from compiled.arrays import kernel_array
from scenario.closed_curve import ClosedCurve
from sim_world import surface_kernels

GREY, BLACK, TEAL = 0, 1, 2
"""Surface codes returned by `TapeSurface.surface_at`."""

_TOL_M = 1e-9
"""Slack on the distance bounds of the nearest-segment grid (float rounding only)."""


class TapeSurface:
    """The black/teal tape pair laid along a ClosedCurve on grey asphalt: teal strip inside
    (0 <= s < teal_width_m), black strip outside (-black_width_m <= s < 0), grey elsewhere,
    where s is the signed distance to the edge, positive inside.

    Queries are exact (same answer as comparing every segment) everywhere; a grid built once
    from `grid_cell_m` cells over the curve's bounding box plus `grid_margin_m` makes them fast.
    """

    def __init__(
        self,
        curve: ClosedCurve,
        black_width_m: float = 0.05,
        teal_width_m: float = 0.05,
        *,
        grid_cell_m: float = 0.01,
        grid_margin_m: float = 0.6,
    ):
        for name, value in (
            ("black_width_m", black_width_m),
            ("teal_width_m", teal_width_m),
            ("grid_cell_m", grid_cell_m),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not (math.isfinite(grid_margin_m) and grid_margin_m >= 0.0):
            raise ValueError(f"grid_margin_m must be finite and >= 0, got {grid_margin_m}")
        self.curve = curve
        self.black_width_m = float(black_width_m)
        self.teal_width_m = float(teal_width_m)
        self._grid = _NearestSegmentGrid(curve, grid_cell_m, grid_margin_m)

    def locate(self, xy_m) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance to the edge [m] (positive inside) and arc position of its nearest
        point [m, in [0, length)], for points xy_m (..., 2) [m; world frame]; each shape (...).
        """
        return self._grid.locate(xy_m)

    @property
    def segment_grid(self) -> surface_kernels.SegmentGrid:
        """The nearest-segment tables, as the compiled query reads them."""
        return self._grid.tables

    @property
    def segment_grid_fields(self) -> tuple:
        """`segment_grid` as a plain tuple, as the compiled loops take it (the world's step)."""
        return self._grid.table_fields

    def signed_distance_m(self, xy_m) -> np.ndarray:
        """Signed distance to the edge [m], positive inside, for points xy_m (..., 2) [m]."""
        return self._grid.locate(xy_m)[0]

    def surface_at(self, xy_m) -> np.ndarray:
        """GREY, BLACK or TEAL (int64, shape (...)) under points xy_m (..., 2) [m]."""
        s = self.signed_distance_m(xy_m)
        teal = (s >= 0.0) & (s < self.teal_width_m)
        return np.where(teal, TEAL, np.where(self.on_tape(s), BLACK, GREY)).astype(np.int64)

    def on_tape(self, signed_distance_m) -> np.ndarray:
        """True where a signed distance from the edge [m] lies over either strip."""
        s = np.asarray(signed_distance_m)
        return (s >= -self.black_width_m) & (s < self.teal_width_m)


class _NearestSegmentGrid:
    """Exact nearest segment of a closed polyline, accelerated by a grid of candidate windows.

    For every cell centre q the build finds the distance d(q) to the curve and the window of
    consecutive segments j with dist(q, seg_j) <= d(q) + 2h, h the cell's half-diagonal. For any
    point p in the cell |p − q| <= h, so a segment outside that window is farther from p than
    d(q) + h >= d(p): searching the window is exact. Cells whose window is not a short run of
    segments (near the medial axis, far inside a round shape) and points off the grid are
    answered by comparing every segment. Build and query are compiled
    (`surface_kernels.cell_windows`, `surface_kernels.locate`).
    """

    _MAX_RUN_BLOCKS = 13
    """Longest run of blocks a cell window may span before the cell is left to brute force."""

    def __init__(self, curve: ClosedCurve, cell_m: float, margin_m: float):
        n = len(curve.seg_len_m)
        start, vec, seg_len = curve.seg_start_m, curve.seg_vec_m, curve.seg_len_m
        # One row per segment (start x, start y, vector x, vector y, 1/length²), the table
        # repeated twice so that any window of up to n consecutive segments is contiguous.
        rows = np.stack([start[:, 0], start[:, 1], vec[:, 0], vec[:, 1], 1.0 / seg_len**2], 1)
        rows = np.ascontiguousarray(np.tile(rows, (2, 1)))
        # A point is inside iff (p − nearest point)·normal > 0, the normal being the segment's
        # left normal, or at a vertex the normalised sum of both edges' normals (pseudo-normal);
        # columns for t <= 0 (start vertex), 0 < t < 1, t >= 1 (end vertex).
        seg_normal = np.stack([-vec[:, 1], vec[:, 0]], axis=1) / seg_len[:, None]
        vert_normal = seg_normal + np.roll(seg_normal, 1, axis=0)
        vert_normal /= np.maximum(np.hypot(vert_normal[:, 0], vert_normal[:, 1]), 1e-300)[:, None]
        normals = np.stack([vert_normal, seg_normal, np.roll(vert_normal, -1, axis=0)], 1)

        # Blocks of consecutive segments about 5 cm long bound distances during the build.
        self._block = int(np.clip(round(0.05 / (curve.length_m / n)), 4, 64))
        max_window = min(self._MAX_RUN_BLOCKS * self._block, n)

        # Cells cover the bounding box plus the margin, plus a ring of one cell that catches
        # (by clamping) every point off the grid and sends it to brute force.
        origin = curve.points_m.min(axis=0) - margin_m - cell_m
        extent = curve.points_m.max(axis=0) + margin_m + cell_m - origin
        nx, ny = (int(v) for v in np.ceil(extent / cell_m))
        ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
        centres = origin + (np.stack([ix.ravel(), iy.ravel()], axis=1) + 0.5) * cell_m
        half_diag = 0.5 * math.sqrt(2.0) * cell_m
        win_start, win_width = self._build_windows(curve, rows, centres, half_diag)
        ring = (ix == 0) | (ix == nx - 1) | (iy == 0) | (iy == ny - 1)
        win_width[(win_width > max_window) | ring.ravel()] = n + 1
        self.tables = surface_kernels.SegmentGrid(
            origin_x_m=float(origin[0]),
            origin_y_m=float(origin[1]),
            inv_cell_m=1.0 / cell_m,
            nx=nx,
            max_ix=nx - 1.0,
            max_iy=ny - 1.0,
            win_start=win_start,
            win_width=win_width,
            rows=rows,
            normals=np.ascontiguousarray(normals),
            cum_len_m=np.array(curve.cum_len_m),
            seg_len_m=np.array(seg_len),
            length_m=float(curve.length_m),
        )
        """What the compiled query reads (writable private copies of the curve's arrays)."""
        self.table_fields = tuple(self.tables)

    def _build_windows(self, curve: ClosedCurve, rows, centres: np.ndarray, half_diag: float):
        """Window start and width [segments] for each cell centre; width n + 1 = brute force."""
        n, block = len(curve.seg_len_m), self._block
        n_blocks = math.ceil(n / block)
        first = np.arange(n_blocks) * block
        last = np.minimum(first + block, n)  # vertex closing the block's last segment
        pts = curve.points_m
        block_centre = pts[(first + last) // 2 % n]
        block_radius = np.array(
            [
                np.max(np.hypot(*(pts[np.arange(a, b + 1) % n] - c).T))
                for a, b, c in zip(first, last, block_centre, strict=True)
            ]
        )
        return surface_kernels.cell_windows(
            np.ascontiguousarray(centres[:, 0]),
            np.ascontiguousarray(centres[:, 1]),
            np.ascontiguousarray(block_centre[:, 0]),
            np.ascontiguousarray(block_centre[:, 1]),
            block_radius,
            block,
            self._MAX_RUN_BLOCKS // 2,
            rows,
            2.0 * half_diag,
            _TOL_M,
        )

    def locate(self, xy_m) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(xy_m, dtype=np.float64)
        if p.shape[-1:] != (2,):
            raise ValueError(f"points must have shape (..., 2), got {p.shape}")
        signed, arc = surface_kernels.locate_each(kernel_array(p.reshape(-1, 2)), self.table_fields)
        return signed.reshape(p.shape[:-1]), arc.reshape(p.shape[:-1])
