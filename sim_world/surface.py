"""The testbed surface: a black/teal tape pair laid along a closed curve on grey asphalt."""

import math

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from sim_world.boundary import ClosedCurve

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

    def signed_distance_m(self, xy_m) -> np.ndarray:
        """Signed distance to the edge [m], positive inside, for points xy_m (..., 2) [m]."""
        return self._grid.locate(xy_m)[0]

    def surface_at(self, xy_m) -> np.ndarray:
        """GREY, BLACK or TEAL (int64, shape (...)) under points xy_m (..., 2) [m]."""
        s = self.signed_distance_m(xy_m)
        teal = (s >= 0.0) & (s < self.teal_width_m)
        black = (s < 0.0) & (s >= -self.black_width_m)
        return np.where(teal, TEAL, np.where(black, BLACK, GREY)).astype(np.int64)


class _NearestSegmentGrid:
    """Exact nearest segment of a closed polyline, accelerated by a grid of candidate windows.

    For every cell centre q the build finds the distance d(q) to the curve and the window of
    consecutive segments j with dist(q, seg_j) <= d(q) + 2h, h the cell's half-diagonal. For any
    point p in the cell |p − q| <= h, so a segment outside that window is farther from p than
    d(q) + h >= d(p): searching the window is exact. Cells whose window is not a short run of
    segments (near the medial axis, far inside a round shape) and points off the grid are
    answered by comparing every segment.
    """

    _MAX_RUN_BLOCKS = 13
    """Longest run of blocks a cell window may span before the cell is left to brute force."""
    _TIERS = (18, 32, 64)
    """Query window widths [segments] tried before the widest window the grid holds."""
    _BRUTE_CHUNK = 256

    def __init__(self, curve: ClosedCurve, cell_m: float, margin_m: float):
        n = len(curve.seg_len_m)
        self._n = n
        self._length_m = curve.length_m
        start, vec, seg_len = curve.seg_start_m, curve.seg_vec_m, curve.seg_len_m
        # One row per segment (start x, start y, vector x, vector y, 1/length²), the table
        # repeated twice so that any window of up to n consecutive segments is contiguous.
        rows = np.stack([start[:, 0], start[:, 1], vec[:, 0], vec[:, 1], 1.0 / seg_len**2], 1)
        self._rows = np.ascontiguousarray(np.tile(rows, (2, 1)))
        self._all_segments = np.ascontiguousarray(rows.T)[None]  # (1, 5, n)
        # A point is inside iff (p − nearest point)·normal > 0, the normal being the segment's
        # left normal, or at a vertex the normalised sum of both edges' normals (pseudo-normal);
        # columns for t <= 0 (start vertex), 0 < t < 1, t >= 1 (end vertex).
        seg_normal = np.stack([-vec[:, 1], vec[:, 0]], axis=1) / seg_len[:, None]
        vert_normal = seg_normal + np.roll(seg_normal, 1, axis=0)
        vert_normal /= np.maximum(np.hypot(vert_normal[:, 0], vert_normal[:, 1]), 1e-300)[:, None]
        self._normals = np.stack([vert_normal, seg_normal, np.roll(vert_normal, -1, axis=0)], 1)
        self._cum_len_m = curve.cum_len_m
        self._seg_len_m = seg_len

        # Blocks of consecutive segments about 5 cm long bound distances during the build.
        self._block = int(np.clip(round(0.05 / (curve.length_m / n)), 4, 64))
        max_window = min(self._MAX_RUN_BLOCKS * self._block, n)
        self._tiers = tuple(w for w in self._TIERS if w < max_window) + (max_window,)
        self._window_views = {w: sliding_window_view(self._rows, w, axis=0) for w in self._tiers}

        # Cells cover the bounding box plus the margin, plus a ring of one cell that catches
        # (by clamping) every point off the grid and sends it to brute force.
        origin = curve.points_m.min(axis=0) - margin_m - cell_m
        extent = curve.points_m.max(axis=0) + margin_m + cell_m - origin
        nx, ny = (int(v) for v in np.ceil(extent / cell_m))
        self._nx = nx
        self._origin_m = origin
        self._inv_cell = 1.0 / cell_m
        self._clamp = np.array([nx - 1.0, ny - 1.0])
        ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
        centres = origin + (np.stack([ix.ravel(), iy.ravel()], axis=1) + 0.5) * cell_m
        half_diag = 0.5 * math.sqrt(2.0) * cell_m
        win_start, win_width = self._build_windows(curve, centres, half_diag)
        ring = (ix == 0) | (ix == nx - 1) | (iy == 0) | (iy == ny - 1)
        win_width[(win_width > max_window) | ring.ravel()] = n + 1
        self._win_start, self._win_width = win_start, win_width

    def _windows(self, width: int) -> np.ndarray:
        """View (n, 5, width): entry i holds segments i .. i + width − 1 (mod n)."""
        view = self._window_views.get(width)
        return sliding_window_view(self._rows, width, axis=0) if view is None else view

    def _build_windows(self, curve: ClosedCurve, centres: np.ndarray, half_diag: float):
        """Window start and width [segments] for each cell centre; width n + 1 = brute force."""
        n, block = self._n, self._block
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

        # Stage 1, per block: the block centres lie on the curve, so min |q − c_b| bounds d(q)
        # from above, and |q − c_b| − r_b bounds the distance to block b from below.
        run_start = np.zeros(len(centres), dtype=np.int64)
        run_blocks = np.full(len(centres), n_blocks, dtype=np.int64)
        reach = self._MAX_RUN_BLOCKS // 2
        offsets = np.arange(-reach, reach + 1)
        if n_blocks > len(offsets):
            for lo in range(0, len(centres), 4096):
                q = centres[lo : lo + 4096]
                dx = q[:, 0, None] - block_centre[None, :, 0]
                dy = q[:, 1, None] - block_centre[None, :, 1]
                d = np.sqrt(dx * dx + dy * dy)
                nearest = d.argmin(axis=1)
                upper = d[np.arange(len(q)), nearest]
                cand = d - block_radius <= (upper + 2.0 * half_diag + _TOL_M)[:, None]
                near = np.take_along_axis(cand, (nearest[:, None] + offsets) % n_blocks, axis=1)
                ok = near.sum(axis=1) == cand.sum(axis=1)
                head = np.argmax(near, axis=1)
                tail = 2 * reach - np.argmax(near[:, ::-1], axis=1)
                sl = slice(lo, lo + len(q))
                run_start[sl] = np.where(ok, (nearest - reach + head) % n_blocks, 0)
                run_blocks[sl] = np.where(ok, tail - head + 1, n_blocks + 1)

        # Stage 2, per segment, over each cell's run of blocks (grouped by run length).
        win_start = np.zeros(len(centres), dtype=np.int64)
        win_width = np.full(len(centres), n + 1, dtype=np.int64)
        for length in np.unique(run_blocks):
            if length > n_blocks:
                continue
            cells = np.flatnonzero(run_blocks == length)
            width = min(int(length) * block, n)
            windows = self._windows(width)
            for lo in range(0, len(cells), 2048):
                c = cells[lo : lo + 2048]
                seg0 = run_start[c] * block
                d2 = _window_dist2(centres[c], windows[seg0])
                dmin = np.sqrt(d2.min(axis=1))
                close = d2 <= ((dmin + 2.0 * half_diag + _TOL_M) ** 2)[:, None]
                head = np.argmax(close, axis=1)
                tail = width - 1 - np.argmax(close[:, ::-1], axis=1)
                win_start[c] = (seg0 + head) % n
                win_width[c] = tail - head + 1
        return win_start, win_width

    def locate(self, xy_m) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(xy_m, dtype=np.float64)
        if p.shape[-1:] != (2,):
            raise ValueError(f"points must have shape (..., 2), got {p.shape}")
        shape = p.shape[:-1]
        p = p.reshape(-1, 2)
        # fmax/fmin also send NaN to a ring cell (brute force, NaN out).
        g = np.fmin(np.fmax((p - self._origin_m) * self._inv_cell, 0.0), self._clamp)
        g = g.astype(np.int64)
        cell = g[:, 1] * self._nx + g[:, 0]
        start = self._win_start[cell]
        width = self._win_width[cell]
        widest = width.max() if len(p) else 0
        # One window width for all points if the batch is small or all fit the narrowest tier.
        tier = 0
        for tier in self._tiers:
            if tier >= widest:
                break
        if tier >= widest and (tier == self._tiers[0] or len(p) <= 32):
            k, t, ex, ey, d2 = _nearest_in_windows(p, self._window_views[tier][start])
            seg = start + k
        else:
            seg, t, ex, ey, d2 = self._nearest_by_tier(p, start, width)
        seg %= self._n

        normal = self._normals[seg, (t > 0.0).astype(np.intp) + (t >= 1.0)]
        signed = np.copysign(np.sqrt(d2), ex * normal[:, 0] + ey * normal[:, 1])
        arc = self._cum_len_m[seg] + t * self._seg_len_m[seg]
        arc -= self._length_m * (arc >= self._length_m)
        return signed.reshape(shape), arc.reshape(shape)

    def _nearest_by_tier(self, p: np.ndarray, start: np.ndarray, width: np.ndarray):
        """`_nearest_in_windows` with each point in the narrowest tier holding its window."""
        out = (np.empty(len(p), dtype=np.int64),) + tuple(np.empty(len(p)) for _ in range(4))
        groups = []
        lower = 0
        for w in self._tiers:
            rows = np.flatnonzero((width > lower) & (width <= w))
            lower = w
            if len(rows):
                groups.append((rows, self._window_views[w][start[rows]], start[rows]))
        rows = np.flatnonzero(width > lower)
        for lo in range(0, len(rows), self._BRUTE_CHUNK):
            r = rows[lo : lo + self._BRUTE_CHUNK]
            groups.append((r, self._all_segments, 0))
        for rows, windows, offset in groups:
            k, *rest = _nearest_in_windows(p[rows], windows)
            out[0][rows] = offset + k
            for dst, src in zip(out[1:], rest, strict=True):
                dst[rows] = src
        return out


def _nearest_in_windows(p: np.ndarray, windows: np.ndarray):
    """For points p (m, 2) and segment windows (m or 1, 5, w): the index in the window of the
    nearest segment, and its `_point_segment` values t, ex, ey, d2, each of shape (m,)."""
    t, ex, ey, d2 = _point_segment(p[:, 0, None], p[:, 1, None], *windows.transpose(1, 0, 2))
    k = d2.argmin(axis=1)
    flat = k if len(p) == 1 else k + d2.shape[1] * np.arange(len(p))
    return k, t.ravel()[flat], ex.ravel()[flat], ey.ravel()[flat], d2.ravel()[flat]


def _window_dist2(p: np.ndarray, windows: np.ndarray) -> np.ndarray:
    """Squared distances [m²] (m, w) from points p (m, 2) to windows (m or 1, 5, w) of segments."""
    return _point_segment(p[:, 0, None], p[:, 1, None], *windows.transpose(1, 0, 2))[3]


def _point_segment(px, py, ax, ay, vx, vy, inv_len2):
    """Closest point on segments a + t·v, t in [0, 1], to points p (arrays broadcast).

    Returns t, the offset (ex, ey) = p − closest point [m] and the squared distance [m²].
    """
    dx = px - ax
    dy = py - ay
    # t = clip((p − a)·v / |v|², 0, 1)
    t = (dx * vx + dy * vy) * inv_len2
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    ex = dx - t * vx
    ey = dy - t * vy
    return t, ex, ey, ex * ex + ey * ey
