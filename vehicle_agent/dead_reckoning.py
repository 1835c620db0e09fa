"""The path a car believes it drove, integrated from its own commands.

On board there is no positioning for boundary following (the paper's point): the car knows
only what it commanded. Integrating the commanded curvature over the commanded distance gives
the shape of the path, whatever the car's speed error: the steering sets the curvature, and a
speed error only changes how fast the same path is driven.

Each car keeps a ring of the last HISTORY poses, rows (x_m, y_m, heading_rad, distance_m) in
its own path frame (it starts at the origin heading +x); `k` counts the samples.
"""

import math

import numpy as np
from numba import njit

X, Y, HEADING, DISTANCE = 0, 1, 2, 3


@njit(cache=True)
def pose_now(rows, k):
    """The current row (x_m, y_m, heading_rad, distance_m)."""
    return rows[k % rows.shape[0]]


@njit(cache=True)
def pose_back(rows, k, samples):
    """The row `samples` samples ago, linear between neighbours (at most HISTORY − 2 back)."""
    history = rows.shape[0]
    samples = min(max(samples, 0.0), history - 2.0)
    lo = int(math.floor(samples))
    frac = samples - lo
    newer = rows[(k - lo) % history]
    older = rows[(k - lo - 1) % history]
    return (1.0 - frac) * newer + frac * older


@njit(cache=True)
def advance(rows, k, turn_rate_rad_s, speed_mps, dt_s):
    """Write the pose one sample period of the commands later; returns the new k.

    ψ' = ψ + ω·dt, position along the chord of the arc at the mid heading.
    """
    history = rows.shape[0]
    now = rows[k % history]
    step_m = speed_mps * dt_s
    mid = now[HEADING] + 0.5 * turn_rate_rad_s * dt_s
    nxt = rows[(k + 1) % history]
    nxt[X] = now[X] + step_m * math.cos(mid)
    nxt[Y] = now[Y] + step_m * math.sin(mid)
    nxt[HEADING] = now[HEADING] + turn_rate_rad_s * dt_s
    nxt[DISTANCE] = now[DISTANCE] + step_m
    return k + 1


def new_rows(n_cars: int, history: int) -> np.ndarray:
    return np.zeros((n_cars, history, 4))
