"""Counter-based random draws: the value for (seed, car, step, stream) never depends on the batch.

A car's noise is a pure function of the run's seed, the car's id, the world step and a stream
number naming the use (sensor noise, spikes, speed noise, camera...). So car 0 of a batch of a
thousand draws exactly what it draws alone, a separate-process world draws what the in-process
world draws, and no generator object is shared between cars.

The hash is SplitMix64's finalizer applied to a mix of the four words (`mix64`). The world's
compiled step draws its noise through the scalar functions here (`uniform`, `normal_from`).
"""

import math

import numpy as np

from compiled.arrays import flat_float64, scalar_if_0d
from compiled.jit import F8_2D, I8, U8, U8_1D, U8_2D, each, jit, kernel

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MUL_1 = np.uint64(0xBF58476D1CE4E5B9)
_MUL_2 = np.uint64(0x94D049BB133111EB)
_TO_UNIT = 1.0 / float(1 << 53)


@jit
def mix64(z):
    """SplitMix64's finalizer of a uint64 word, arithmetic mod 2⁶⁴."""
    # z ← (z ⊕ (z ≫ 30))·M₁;  z ← (z ⊕ (z ≫ 27))·M₂;  z ⊕ (z ≫ 31)
    z = (z ^ (z >> np.uint64(30))) * _MUL_1
    z = (z ^ (z >> np.uint64(27))) * _MUL_2
    return z ^ (z >> np.uint64(31))


@kernel(U8(U8, U8))
def seed_key(seed, salt):
    """Key of a run's seed and a source's salt (uint64 words)."""
    # k_seed = mix(seed·γ + salt·M₁)
    return mix64(seed * _GOLDEN + salt * _MUL_1)


@kernel(U8(U8, U8))
def step_key(key_seed, step):
    """Key of one step (uint64) of a source keyed `key_seed`."""
    # k_step = mix(k_seed ⊕ step·M₁)
    return mix64(key_seed ^ (step * _MUL_1))


@jit
def uniform(lane, key):
    """Draw in (0, 1) of one lane (stream, car) at one step key: 53 bits of the hash, centred."""
    # u = (⌊mix(lane ⊕ k_step) / 2¹¹⌋ + 1/2) / 2⁵³
    return (np.float64(mix64(lane ^ key) >> np.uint64(11)) + 0.5) * _TO_UNIT


@jit
def normal_from(u1, u2):
    """Standard normal draw from two independent uniform draws (Box–Muller)."""
    # n = √(−2 ln u₁) · cos(2π u₂)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@kernel(U8_2D(U8_1D, I8))
def lanes_each(car_ids, n_streams):
    """(n_streams, n_cars) uint64 lane words of cars `car_ids` (uint64)."""
    lanes = np.empty((n_streams, len(car_ids)), np.uint64)
    for s in range(n_streams):
        for i in range(len(car_ids)):
            # lane = mix(id·M₂ + stream·γ)
            lanes[s, i] = mix64(car_ids[i] * _MUL_2 + np.uint64(s) * _GOLDEN)
    return lanes


@kernel(F8_2D(U8_2D, U8))
def uniforms_each(lanes, key):
    """`uniform` of every lane (2-D uint64) at one step key."""
    out = np.empty(lanes.shape)
    for s in range(lanes.shape[0]):
        for i in range(lanes.shape[1]):
            out[s, i] = uniform(lanes[s, i], key)
    return out


@kernel(each(2))
def normals_each(u1, u2):
    """`normal_from` of every element of equal-length 1-D arrays."""
    out = np.empty_like(u1)
    for i in range(len(out)):
        out[i] = normal_from(u1[i], u2[i])
    return out


_MASK = (1 << 64) - 1


class NoiseSource:
    """Uniform draws for a fixed set of cars and streams, one independent lane per (stream, car)."""

    def __init__(self, seed: int, car_ids, n_streams: int, salt: int = 0):
        ids = np.ascontiguousarray(np.asarray(car_ids, dtype=np.uint64).reshape(-1))
        self.lanes = lanes_each(ids, int(n_streams))
        """(n_streams, n_cars) uint64: lane = mix(car id·M₂ + stream·γ)."""
        self.seed_key = np.uint64(
            seed_key(np.uint64(int(seed) & _MASK), np.uint64(int(salt) & _MASK))
        )
        """uint64: mix(seed·γ + salt·M₁)."""

    def step_key(self, step: int) -> np.uint64:
        """The key of world step `step`: mix(seed key ⊕ step·M₁)."""
        return np.uint64(step_key(self.seed_key, np.uint64(int(step) & _MASK)))

    def uniforms(self, step: int) -> np.ndarray:
        """Draws in (0, 1) for world step `step`, shape (n_streams, n_cars):
        u = (⌊mix(lane ⊕ step key) / 2¹¹⌋ + 1/2) / 2⁵³."""
        return uniforms_each(self.lanes, self.step_key(step))


def normals_from(u1, u2) -> np.ndarray:
    """Standard normal draws from two independent uniform draws (Box–Muller):
    √(−2 ln u1)·cos(2π u2). Arguments broadcast."""
    shape, args = flat_float64(u1, u2)
    return scalar_if_0d(normals_each(*args).reshape(shape))
