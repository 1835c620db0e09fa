"""The nearest segment of a polyline to each of many points (compiled: the estimate's hot loop).

Every refit projects every crossing onto the curve, a few times. Looking at every segment for
every point costs points × segments; a grid of square cells over the segments lets each point
look only at the cells round its own, ring by ring, until no unseen cell can hold a nearer
segment. The answer is the brute force's, bit for bit: the same arithmetic per pair, ties to
the lowest segment index, and a ring is left unseen only when it lies strictly farther away
than the best found.
"""

import numpy as np
from numba import njit

GRID_MIN_PAIRS = 20_000
"""Below this many point-segment pairs the brute force is as quick as building a grid."""
CELL_SEGMENTS = 4.0
"""A cell's side, in mean segment lengths."""


@njit(cache=True)
def _pair(px, py, a, ab, len2, j):
    """Squared distance from (px, py) to segment j, and the unclipped fraction of its foot."""
    dx, dy = px - a[j, 0], py - a[j, 1]
    f = (dx * ab[j, 0] + dy * ab[j, 1]) / len2[j]
    fc = min(max(f, 0.0), 1.0)
    ex, ey = dx - fc * ab[j, 0], dy - fc * ab[j, 1]
    return ex * ex + ey * ey, f


@njit(cache=True)
def nearest_segments(xy, a, ab, len2):
    """For each point of xy (n, 2): the index of its nearest segment a[j] → a[j] + ab[j],
    the unclipped fraction along it of the point's foot, and the squared distance to it."""
    n, m = xy.shape[0], a.shape[0]
    seg = np.zeros(n, dtype=np.int64)
    frac = np.zeros(n)
    best = np.full(n, np.inf)
    if n * m < GRID_MIN_PAIRS:
        for i in range(n):
            _brute(xy[i, 0], xy[i, 1], a, ab, len2, seg, frac, best, i)
        return seg, frac, best
    lo_x = min(np.min(a[:, 0]), np.min(a[:, 0] + ab[:, 0]))
    lo_y = min(np.min(a[:, 1]), np.min(a[:, 1] + ab[:, 1]))
    hi_x = max(np.max(a[:, 0]), np.max(a[:, 0] + ab[:, 0]))
    hi_y = max(np.max(a[:, 1]), np.max(a[:, 1] + ab[:, 1]))
    cell = max(CELL_SEGMENTS * np.mean(np.sqrt(len2)), 1e-9)
    nx = int((hi_x - lo_x) / cell) + 1
    ny = int((hi_y - lo_y) / cell) + 1
    # Each segment in every cell its bounding box touches, as offsets into one index array.
    counts = np.zeros(nx * ny + 1, dtype=np.int64)
    for pass_ in range(2):
        if pass_ == 1:
            for c in range(nx * ny):
                counts[c + 1] += counts[c]
            members = np.empty(counts[nx * ny], dtype=np.int64)
            filled = counts[:-1].copy()
        for j in range(m):
            x0, x1 = a[j, 0], a[j, 0] + ab[j, 0]
            y0, y1 = a[j, 1], a[j, 1] + ab[j, 1]
            cx0 = int((min(x0, x1) - lo_x) / cell)
            cx1 = int((max(x0, x1) - lo_x) / cell)
            cy0 = int((min(y0, y1) - lo_y) / cell)
            cy1 = int((max(y0, y1) - lo_y) / cell)
            for cx in range(cx0, cx1 + 1):
                for cy in range(cy0, cy1 + 1):
                    c = cx * ny + cy
                    if pass_ == 0:
                        counts[c + 1] += 1
                    else:
                        members[filled[c]] = j
                        filled[c] += 1
    for i in range(n):
        px, py = xy[i, 0], xy[i, 1]
        if not (lo_x <= px <= hi_x and lo_y <= py <= hi_y):
            _brute(px, py, a, ab, len2, seg, frac, best, i)
            continue
        cx, cy = int((px - lo_x) / cell), int((py - lo_y) / cell)
        ring = 0
        while True:
            for gx in range(cx - ring, cx + ring + 1):
                if gx < 0 or gx >= nx:
                    continue
                step = 1 if abs(gx - cx) == ring else 2 * ring
                gy = cy - ring
                while gy <= cy + ring:
                    if 0 <= gy < ny:
                        c = gx * ny + gy
                        for k in range(counts[c], counts[c + 1]):
                            j = members[k]
                            d2, f = _pair(px, py, a, ab, len2, j)
                            if d2 < best[i] or (d2 == best[i] and j < seg[i]):
                                best[i] = d2
                                seg[i] = j
                                frac[i] = f
                    gy += max(step, 1)
            # Every cell of the next ring lies at least ring · cell from the point.
            if np.sqrt(best[i]) < ring * cell:
                break
            if cx - ring <= 0 and cy - ring <= 0 and cx + ring >= nx - 1 and cy + ring >= ny - 1:
                break
            ring += 1
    return seg, frac, best


@njit(cache=True)
def _brute(px, py, a, ab, len2, seg, frac, best, i):
    for j in range(a.shape[0]):
        d2, f = _pair(px, py, a, ab, len2, j)
        if d2 < best[i]:
            best[i] = d2
            seg[i] = j
            frac[i] = f


def warm_up() -> None:
    """Compile (or load from the cache) both ways of `nearest_segments` before a run needs
    them: a station compiling at its first refit would hold a lockstep tick for seconds."""
    t = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)
    a = np.column_stack([np.cos(t), np.sin(t)])
    ab = np.roll(a, -1, axis=0) - a
    len2 = np.einsum("nd,nd->n", ab, ab)
    for n in (2, GRID_MIN_PAIRS // len(a) + 1):
        nearest_segments(np.ascontiguousarray(a[:n] * 1.01), a, ab, len2)
