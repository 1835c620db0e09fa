"""Elementwise helpers of the compiled code with NumPy's semantics, NaN and signed zeros
included (np.maximum, np.minimum and np.clip of floats)."""

from compiled.jit import jit


@jit
def maximum(a, b):
    """np.maximum of two floats (NaN if either is; b when they compare equal)."""
    return a if (a > b or a != a) else b


@jit
def minimum(a, b):
    """np.minimum of two floats (NaN if either is; b when they compare equal)."""
    return a if (a < b or a != a) else b


@jit
def clip(x, lo, hi):
    """np.clip of a float: x unless below lo or above hi (so NaN and −0.0 pass through)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x
