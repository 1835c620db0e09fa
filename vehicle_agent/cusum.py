"""Page's CUSUM pair of the paper (eqs. 3–4) and the crossing decision built on it."""

import numpy as np
from numba import njit

TEAL = 1
BLACK = -1
UNKNOWN = 0


@njit(cache=True)
def cusum_upper_step(upper, z, threshold_b, drift_up):
    """U(k) = max(0, z(k) − B − c_u + U(k−1))   (eq. 3)  [ADC counts]."""
    return np.maximum(0.0, z - threshold_b - drift_up + upper)


@njit(cache=True)
def cusum_lower_step(lower, z, threshold_b, drift_low):
    """L(k) = min(0, z(k) − B + c_l + L(k−1))   (eq. 4)  [ADC counts]."""
    return np.minimum(0.0, z - threshold_b + drift_low + lower)


@njit(cache=True)
def decide_side(side, upper, lower, flip_threshold):
    """The side a car is on after this sample: TEAL (+1), BLACK (−1) or UNKNOWN (0).

    High U says teal, low L says black (the paper's rising edge of U, falling edge of L): the
    declared side turns teal when U > h and black when L < −h. Only the sum of the other side
    is watched: on teal a large U changes nothing. Should both fire, the larger one wins.
    """
    to_teal = np.logical_and(upper > flip_threshold, side != TEAL)
    to_black = np.logical_and(lower < -flip_threshold, side != BLACK)
    teal_wins = np.logical_and(to_teal, np.logical_or(np.logical_not(to_black), upper >= -lower))
    black_wins = np.logical_and(to_black, np.logical_not(teal_wins))
    return side + teal_wins * (TEAL - side) + black_wins * (BLACK - side)


@njit(cache=True)
def threshold_side(z, threshold_b):
    """The side read directly from a sample against B, with no filtering (eq. 1's z > B)."""
    return BLACK + (z > threshold_b) * (TEAL - BLACK)


class Cusum:
    """Two one-sided CUSUM sums and the side they declare, one entry per car.

    State: `upper` (U ≥ 0), `lower` (L ≤ 0), `side`. Both sums reset to 0 whenever the declared
    side changes, so the sum of the side just left cannot hold the decision back.
    """

    def __init__(self, threshold_b, drift_up, drift_low, flip_threshold, n_cars: int = 1):
        self.threshold_b = float(threshold_b)
        self.drift_up = float(drift_up)
        self.drift_low = float(drift_low)
        self.flip_threshold = float(flip_threshold)
        self.upper = np.zeros(n_cars)
        self.lower = np.zeros(n_cars)
        self.side = np.zeros(n_cars, dtype=np.int64)

    def step(self, z) -> np.ndarray:
        """Feed one sample per car; returns the mask of cars whose declared side changed."""
        z = np.asarray(z, dtype=float)
        upper = cusum_upper_step(self.upper, z, self.threshold_b, self.drift_up)
        lower = cusum_lower_step(self.lower, z, self.threshold_b, self.drift_low)
        side = decide_side(self.side, upper, lower, self.flip_threshold)
        changed = side != self.side
        self.upper = np.where(changed, 0.0, upper)
        self.lower = np.where(changed, 0.0, lower)
        self.side = side
        return changed
