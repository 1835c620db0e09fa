"""The nearest segment of a polyline to each of many points (compiled: the estimate's hot loop)."""

import numpy as np
from numba import njit


@njit(cache=True)
def nearest_segments(xy, a, ab, len2):
    """For each point of xy (n, 2): the index of its nearest segment a[j] → a[j] + ab[j],
    the unclipped fraction along it of the point's foot, and the squared distance to it."""
    n, m = xy.shape[0], a.shape[0]
    seg = np.zeros(n, dtype=np.int64)
    frac = np.zeros(n)
    best = np.full(n, np.inf)
    for i in range(n):
        px, py = xy[i, 0], xy[i, 1]
        for j in range(m):
            dx, dy = px - a[j, 0], py - a[j, 1]
            f = (dx * ab[j, 0] + dy * ab[j, 1]) / len2[j]
            fc = min(max(f, 0.0), 1.0)
            ex, ey = dx - fc * ab[j, 0], dy - fc * ab[j, 1]
            d2 = ex * ex + ey * ey
            if d2 < best[i]:
                best[i] = d2
                seg[i] = j
                frac[i] = f
    return seg, frac, best
