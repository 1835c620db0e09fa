"""Counter-based random draws: the value for (seed, car, step, stream) never depends on the batch.

A car's noise is a pure function of the run's seed, the car's id, the world step and a stream
number naming the use (sensor noise, spikes, speed noise, camera...). So car 0 of a batch of a
thousand draws exactly what it draws alone, a separate-process world draws what the in-process
world draws, and no generator object is shared between cars.

The hash is SplitMix64's finalizer applied to a mix of the four words (`_kernels.mix64`).
"""

import numpy as np

from sim_world import _kernels
from sim_world._broadcast import flat_float64, scalar_if_0d

_MASK = (1 << 64) - 1


class NoiseSource:
    """Uniform draws for a fixed set of cars and streams, one independent lane per (stream, car)."""

    def __init__(self, seed: int, car_ids, n_streams: int, salt: int = 0):
        ids = np.ascontiguousarray(np.asarray(car_ids, dtype=np.uint64).reshape(-1))
        self.lanes = _kernels.lanes_each(ids, int(n_streams))
        """(n_streams, n_cars) uint64: lane = mix(car id·M₂ + stream·γ)."""
        self.seed_key = np.uint64(
            _kernels.seed_key(np.uint64(int(seed) & _MASK), np.uint64(int(salt) & _MASK))
        )
        """uint64: mix(seed·γ + salt·M₁)."""

    def step_key(self, step: int) -> np.uint64:
        """The key of world step `step`: mix(seed key ⊕ step·M₁)."""
        return np.uint64(_kernels.step_key(self.seed_key, np.uint64(int(step) & _MASK)))

    def uniforms(self, step: int) -> np.ndarray:
        """Draws in (0, 1) for world step `step`, shape (n_streams, n_cars):
        u = (⌊mix(lane ⊕ step key) / 2¹¹⌋ + 1/2) / 2⁵³."""
        return _kernels.uniforms_each(self.lanes, self.step_key(step))


def normals_from(u1, u2) -> np.ndarray:
    """Standard normal draws from two independent uniform draws (Box–Muller):
    √(−2 ln u1)·cos(2π u2). Arguments broadcast."""
    shape, args = flat_float64(u1, u2)
    return scalar_if_0d(_kernels.normals_each(*args).reshape(shape))
