"""Siegmund's approximation of a one-sided CUSUM's average run length (Siegmund 1985, for
Gaussian increments; the corrected barrier b = h + 1.166·σ)."""

from __future__ import annotations

import math

BARRIER_CORRECTION = 1.166
"""2ρ, ρ = −ζ(1/2)/√(2π) = 0.583 the mean overshoot of a Gaussian random walk over a barrier:
the barrier is moved out by the overshoot at both of its ends [σ]."""


def cusum_arl(mean: float, std: float, h: float) -> float:
    """E[T] for S(k) = max(0, S(k−1) + X(k)), T the first S > h, X independent with this mean
    and standard deviation (any distribution's first two moments are taken for a normal's)
    [samples]: (e^(−2Δb) + 2Δb − 1) / (2Δ²), Δ = mean/std, b = h/std + 1.166; b² at Δ = 0."""
    if std <= 0.0:
        raise ValueError(f"std must be > 0, got {std}")
    delta, b = mean / std, h / std + BARRIER_CORRECTION
    if abs(delta) < 1e-9:
        return b * b
    x = -2.0 * delta * b
    if x > 700.0:
        return math.inf
    return (math.exp(x) - x - 1.0) / (2.0 * delta * delta)


def filtered_std(std: float, gain: float) -> float:
    """Standard deviation of the pre-filter's output on white noise of `std` (eqs. 5–6):
    √(G/(2 − G))·σ. Its long-run standard deviation (of long sums, per sample) stays σ: the
    filter's gain at zero frequency is 1, and its AR(1) correlation (1 − G per lag) puts back
    in long sums what it takes out of each sample."""
    return std * math.sqrt(gain / (2.0 - gain))
