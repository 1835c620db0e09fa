"""The decorators and types of the compiled code (`compiled.noise`, `sim_world.world_step` and
the kernels beside their concepts, `sim_world.*_kernels`).

Kernels use NumPy's error model (a division by zero gives inf or NaN, as NumPy does) and no
fast-math, so the results are the IEEE results of the operations as written. The loops called
from Python (`kernel`) declare their one signature, so they are compiled (or loaded from the
cache) when their module is imported, never in the middle of a run, and a call with other types
fails instead of compiling another specialization. numba's on-disk cache is keyed on the file of
the function it compiled; a loop that inlines a function of another file would not notice that
file change, so a package drops its whole cache when any of its sources, or of the packages
whose functions it inlines, changes (`tidemark.jit_cache`, from compiled/__init__.py and
sim_world/__init__.py).
"""

import numba
from numba import types

jit = numba.njit(cache=True, error_model="numpy")
"""Decorator of the scalar functions: cached on disk, NumPy's division semantics."""


def kernel(signature):
    """Decorator of the loops called from Python: `jit` compiled for `signature` at import."""
    return numba.njit(signature, cache=True, error_model="numpy")


F8, I8, U8, NONE = types.float64, types.int64, types.uint64, types.none
F8_1D, F8_2D, F8_3D = (types.Array(F8, ndim, "C") for ndim in (1, 2, 3))
I8_1D, U8_1D, U8_2D = (
    types.Array(I8, 1, "C"),
    types.Array(U8, 1, "C"),
    types.Array(U8, 2, "C"),
)
BOOL_1D = types.Array(types.boolean, 1, "C")


def each(n_args: int):
    """Signature of a loop over n_args float64 1-D arrays returning one."""
    return F8_1D(*([F8_1D] * n_args))
