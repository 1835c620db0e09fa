"""Arguments of the public functions made into what the compiled loops take.

Every compiled loop called from Python (`sim_world.*_kernels`, `compiled.noise`) is called with
writable, C-contiguous arrays of one dtype (float64 unless said otherwise), so numba compiles
one specialization of each.
"""

import math

import numpy as np


def flat_float64(*values) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """The broadcast shape of `values` and each value as a float64 1-D array of that size."""
    arrays = [np.asarray(v, dtype=np.float64) for v in values]
    shape = np.broadcast_shapes(*(a.shape for a in arrays))
    size = math.prod(shape)
    return shape, [
        kernel_array(a if a.shape == shape else np.broadcast_to(a, shape)).reshape(size)
        for a in arrays
    ]


def kernel_array(a: np.ndarray) -> np.ndarray:
    """`a` itself if writable and C-contiguous, else a copy that is."""
    if a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, order="C")


def per_car(value, n: int, dtype=np.float64) -> np.ndarray:
    """`value` broadcast to one entry per car, shape (n,), as a writable contiguous array."""
    a = np.asarray(value, dtype=dtype)
    if a.shape != (n,):
        a = np.broadcast_to(a, (n,))
    return kernel_array(a)


def scalar_if_0d(a: np.ndarray):
    """A 0-d result as a NumPy scalar (as NumPy's own arithmetic returns), else `a`."""
    return a[()] if a.ndim == 0 else a
