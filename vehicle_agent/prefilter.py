"""The fixed-gain pre-filter of the paper (eqs. 5–6): a Kalman filter frozen at its steady gain."""

import numpy as np
from numba import njit


@njit(cache=True)
def prefilter_step(z_hat, z, gain):
    """One update of the fixed-gain pre-filter; returns ẑ(k+1).

    Inn = z(k) − ẑ(k)                (eq. 5)
    ẑ(k+1) = ẑ(k) + Gain·Inn         (eq. 6)

    On white noise of variance σ² the output keeps G/(2 − G)·σ² and lags by (1 − G)/G samples.
    Works on scalars and on arrays (one entry per car).
    """
    innovation = z - z_hat
    return z_hat + gain * innovation


class PreFilter:
    """Named state for eqs. 5–6: `z_hat` starts at the first sample it sees."""

    def __init__(self, gain: float, n_cars: int = 1):
        self.gain = gain
        self.z_hat = np.full(n_cars, np.nan)

    def step(self, z) -> np.ndarray:
        """Filter one sample per car; returns ẑ after the sample."""
        z = np.asarray(z, dtype=float)
        start = np.isnan(self.z_hat)
        self.z_hat = np.where(start, z, prefilter_step(self.z_hat, z, self.gain))
        return self.z_hat.copy()
