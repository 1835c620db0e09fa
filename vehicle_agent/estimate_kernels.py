"""The agent's checks against the fleet's estimate, for many cars at once (compiled): which
sample of the estimate is nearest each car, and whether a car lies inside the closed curve.
Each car's answer is computed on its own, so it does not depend on the cars asked with it."""

import numpy as np
from numba import njit


@njit(cache=True)
def nearest_samples(x_m, y_m, xy):
    """For each point (x_m[i], y_m[i]): the index of the nearest row of xy (ties to the
    lowest) and its distance [m]."""
    n = x_m.shape[0]
    index = np.zeros(n, dtype=np.int64)
    distance = np.empty(n)
    for i in range(n):
        best = np.inf
        for j in range(xy.shape[0]):
            dx = xy[j, 0] - x_m[i]
            dy = xy[j, 1] - y_m[i]
            d2 = dx * dx + dy * dy
            if d2 < best:
                best = d2
                index[i] = j
        distance[i] = np.sqrt(best)
    return index, distance


@njit(cache=True)
def inside_closed(x_m, y_m, xy):
    """For each point: whether it lies inside the closed polygon xy (an even-odd ray cast
    toward +x)."""
    n, m = x_m.shape[0], xy.shape[0]
    inside = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        px, py = x_m[i], y_m[i]
        odd = False
        for j in range(m):
            x0, y0 = xy[j, 0], xy[j, 1]
            x1, y1 = xy[(j + 1) % m, 0], xy[(j + 1) % m, 1]
            if (y0 > py) != (y1 > py):
                if x0 + (py - y0) * (x1 - x0) / (y1 - y0) > px:
                    odd = not odd
        inside[i] = odd
    return inside


def warm_up() -> None:
    """Call each kernel once (numba compiles it, or loads it from its cache, at the first
    call: seconds on a fresh checkout, which must not fall inside a lockstep tick)."""
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    point = np.array([0.5])
    nearest_samples(point, point, square)
    inside_closed(point, point, square)
