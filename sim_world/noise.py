"""Counter-based random draws: the value for (seed, car, step, stream) never depends on the batch.

A car's noise is a pure function of the run's seed, the car's id, the world step and a stream
number naming the use (sensor noise, spikes, speed noise, camera...). So car 0 of a batch of a
thousand draws exactly what it draws alone, a separate-process world draws what the in-process
world draws, and no generator object is shared between cars.

The hash is SplitMix64's finalizer applied to a mix of the four words.
"""

import numpy as np

_MASK = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
_MUL_1 = 0xBF58476D1CE4E5B9
_MUL_2 = 0x94D049BB133111EB
_TO_UNIT = 1.0 / float(1 << 53)


def _mix_int(z: int) -> int:
    z = ((z ^ (z >> 30)) * _MUL_1) & _MASK
    z = ((z ^ (z >> 27)) * _MUL_2) & _MASK
    return z ^ (z >> 31)


def _mix(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> np.uint64(30))) * np.uint64(_MUL_1)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(_MUL_2)
    return z ^ (z >> np.uint64(31))


class NoiseSource:
    """Uniform draws for a fixed set of cars and streams, one independent lane per (stream, car)."""

    def __init__(self, seed: int, car_ids, n_streams: int, salt: int = 0):
        ids = np.asarray(car_ids, dtype=np.uint64).reshape(1, -1)
        streams = np.arange(n_streams, dtype=np.uint64).reshape(-1, 1)
        with np.errstate(over="ignore"):
            self._lanes = _mix(ids * np.uint64(_MUL_2) + streams * np.uint64(_GOLDEN))
        self._seed_key = _mix_int((seed * _GOLDEN + salt * _MUL_1) & _MASK)

    def uniforms(self, step: int) -> np.ndarray:
        """Draws in (0, 1) for world step `step`, shape (n_streams, n_cars)."""
        key = np.uint64(_mix_int(self._seed_key ^ ((step * _MUL_1) & _MASK)))
        with np.errstate(over="ignore"):
            z = _mix(self._lanes ^ key)
        return ((z >> np.uint64(11)).astype(np.float64) + 0.5) * _TO_UNIT


def normals_from(u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Standard normal draws from two independent uniform draws (Box–Muller)."""
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
