"""The compiled nearest segment of the tape's edge (sim_world/surface.py's grid and query; the
world's step, sim_world/world_step.py, inlines the very same scalar functions)."""

import math
from typing import NamedTuple

import numpy as np
from numba import types

from compiled.elementwise import maximum, minimum
from compiled.jit import (
    F8,
    F8_1D,
    F8_2D,
    F8_3D,
    I8,
    I8_1D,
    jit,
    kernel,
)


class SegmentGrid(NamedTuple):
    """The tables of surface.py's nearest-segment grid, as the compiled query reads them."""

    origin_x_m: float
    origin_y_m: float
    inv_cell_m: float
    """1 / cell size [1/m]."""
    nx: int
    max_ix: float
    """Largest cell column index (as float, for clamping)."""
    max_iy: float
    win_start: np.ndarray
    """(cells,) int64 first segment of each cell's window."""
    win_width: np.ndarray
    """(cells,) int64 segments in the window; more than the curve has: compare every segment."""
    rows: np.ndarray
    """(2N, 5) per segment: start x, start y, vector x, vector y, 1/length² (table twice)."""
    normals: np.ndarray
    """(N, 3, 2) inward unit normal at the start vertex, along the segment, at the end vertex."""
    cum_len_m: np.ndarray
    seg_len_m: np.ndarray
    length_m: float


# Loops called from Python take a SegmentGrid (and WorldConstants) as a plain tuple of its
# fields and rebuild the NamedTuple inside: numba dispatches on a plain tuple microseconds
# faster than on a NamedTuple, whose type it works out in Python at every call.
GRID_FIELDS = types.Tuple((F8, F8, F8, I8, F8, F8, I8_1D, I8_1D, F8_2D, F8_3D, F8_1D, F8_1D, F8))


@jit
def point_segment(px, py, rows, k):
    """Closest point on segment k of `rows` (a + t·v, t in [0, 1]) to point p.

    Returns t, the offset (ex, ey) = p − closest point [m] and the squared distance [m²].
    """
    dx = px - rows[k, 0]
    dy = py - rows[k, 1]
    vx = rows[k, 2]
    vy = rows[k, 3]
    # t = min(max((p − a)·v / |v|², 0), 1)
    t = minimum(maximum((dx * vx + dy * vy) * rows[k, 4], 0.0), 1.0)
    # e = p − a − t·v
    ex = dx - t * vx
    ey = dy - t * vy
    return t, ex, ey, ex * ex + ey * ey


@jit
def nearest_in_window(px, py, rows, first, count):
    """Row of the nearest of segments first .. first + count − 1 to p: the first of equal
    distances, or the first NaN distance if any (NumPy's argmin)."""
    best = first
    best_d2 = point_segment(px, py, rows, first)[3]
    for k in range(first + 1, first + count):
        if best_d2 != best_d2:
            break
        d2 = point_segment(px, py, rows, k)[3]
        if d2 < best_d2 or d2 != d2:
            best = k
            best_d2 = d2
    return best


@jit
def _cell_index(offset_m, inv_cell_m, max_index):
    """Grid column (or row) of a point offset_m [m] from the origin, clamped; NaN gives 0."""
    g = offset_m * inv_cell_m
    if not g > 0.0:
        g = 0.0
    if g > max_index:
        g = max_index
    return int(g)


@jit
def locate(px, py, grid):
    """Signed distance to the edge [m] (positive inside) and arc position of its nearest
    point [m, in [0, length)] for point p [m]: the nearest segment of the point's cell window,
    or of every segment where the cell holds no short window (ring cells catch off-grid points).
    """
    n = grid.seg_len_m.shape[0]
    ix = _cell_index(px - grid.origin_x_m, grid.inv_cell_m, grid.max_ix)
    iy = _cell_index(py - grid.origin_y_m, grid.inv_cell_m, grid.max_iy)
    cell = iy * grid.nx + ix
    first = grid.win_start[cell]
    count = grid.win_width[cell]
    if count > n:
        first = 0
        count = n
    k = nearest_in_window(px, py, grid.rows, first, count)
    t, ex, ey, d2 = point_segment(px, py, grid.rows, k)
    seg = k - n if k >= n else k
    # The normal at the nearest point: the start vertex's (t ≤ 0), the edge's, the end vertex's
    # (t ≥ 1); a vertex's is the normalised sum of both edges' normals (pseudo-normal).
    column = int(t > 0.0) + int(t >= 1.0)
    normal_x = grid.normals[seg, column, 0]
    normal_y = grid.normals[seg, column, 1]
    # s = ±|e|, positive when e points along the inward normal
    signed = math.copysign(math.sqrt(d2), ex * normal_x + ey * normal_y)
    # arc = cum_len[seg] + t·len[seg], wrapped into [0, length)
    arc = grid.cum_len_m[seg] + t * grid.seg_len_m[seg]
    if arc >= grid.length_m:
        arc -= grid.length_m
    return signed, arc


@kernel(types.UniTuple(F8_1D, 2)(F8_2D, GRID_FIELDS))
def locate_each(points_m, grid_fields):
    """`locate` of every row of points_m (m, 2) [m]: signed distances and arc positions."""
    grid = SegmentGrid(*grid_fields)
    m = points_m.shape[0]
    signed, arc = np.empty(m), np.empty(m)
    for i in range(m):
        signed[i], arc[i] = locate(points_m[i, 0], points_m[i, 1], grid)
    return signed, arc


@jit
def _block_run(qx, qy, block_x, block_y, block_radius, reach, two_half_diag, tol, dist):
    """First block and number of blocks of the run of consecutive blocks (within `reach` of
    the nearest block centre) holding every block that may hold q's nearest segment: those
    whose lower bound |q − c_b| − r_b does not exceed the upper bound min_b |q − c_b| (the
    centres lie on the curve) plus the cell's diameter. (0, blocks + 1) if no such run."""
    n_blocks = len(block_x)
    nearest = 0
    upper = np.inf
    for b in range(n_blocks):
        dx = qx - block_x[b]
        dy = qy - block_y[b]
        dist[b] = np.sqrt(dx * dx + dy * dy)
        if dist[b] < upper:
            nearest = b
            upper = dist[b]
    bound = upper + two_half_diag + tol
    total = 0
    for b in range(n_blocks):
        if dist[b] - block_radius[b] <= bound:
            total += 1
    head, tail, inside = -1, -1, 0
    for j in range(2 * reach + 1):
        b = (nearest - reach + j) % n_blocks
        if dist[b] - block_radius[b] <= bound:
            inside += 1
            if head < 0:
                head = j
            tail = j
    if inside != total:
        return 0, n_blocks + 1
    return (nearest - reach + head) % n_blocks, tail - head + 1


@jit
def _segment_window(qx, qy, rows, first, count, two_half_diag, tol):
    """Offset and width of the window of segments first .. first + count − 1 with
    dist(q, seg) <= d + 2h, d the least distance among them and 2h the cell's diameter."""
    d2_min = np.inf
    for k in range(first, first + count):
        d2_min = min(d2_min, point_segment(qx, qy, rows, k)[3])
    reach = np.sqrt(d2_min) + two_half_diag + tol
    head, tail = -1, -1
    for j in range(count):
        if point_segment(qx, qy, rows, first + j)[3] <= reach * reach:
            if head < 0:
                head = j
            tail = j
    return head, tail - head + 1


@kernel(types.UniTuple(I8_1D, 2)(*([F8_1D] * 5), I8, I8, F8_2D, F8, F8))
def cell_windows(
    centre_x, centre_y, block_x, block_y, block_radius, block, reach, rows, two_half_diag, tol
):
    """Window start and width [segments] of each cell centre q: the consecutive segments j
    with dist(q, seg_j) <= d(q) + 2h; width N + 1 (compare every segment) where the blocks
    that may hold the nearest segment are not a run of at most 2·reach + 1 blocks.

    Blocks (of `block` consecutive segments, centres and radii given) bound the distances
    first, then the segments of the run of blocks decide. With no more than 2·reach + 1
    blocks, every cell's run is the whole curve.
    """
    n = rows.shape[0] // 2
    n_blocks = len(block_x)
    m = len(centre_x)
    win_start = np.zeros(m, np.int64)
    win_width = np.full(m, n + 1, np.int64)
    dist = np.empty(n_blocks)
    for c in range(m):
        if n_blocks > 2 * reach + 1:
            run_start, run_blocks = _block_run(
                centre_x[c],
                centre_y[c],
                block_x,
                block_y,
                block_radius,
                reach,
                two_half_diag,
                tol,
                dist,
            )
        else:
            run_start, run_blocks = 0, n_blocks
        if run_blocks > n_blocks:
            continue
        first = run_start * block
        head, width = _segment_window(
            centre_x[c], centre_y[c], rows, first, min(run_blocks * block, n), two_half_diag, tol
        )
        win_start[c] = (first + head) % n
        win_width[c] = width
    return win_start, win_width
