"""The smooth family's curves (scenario/boundary_families.py): a stretched polar curve
r(θ) = 1 + λ Σ c_k cos(kθ + φ_k), drawn at random, scaled to fill a box, and the λ at which its
tightest bend has a given radius."""

from dataclasses import dataclass

import numpy as np

_THETA = np.linspace(0.0, 2.0 * np.pi, 4096, endpoint=False)
"""The angles at which the smooth family's curvature is computed."""
_COS, _SIN = np.cos(_THETA), np.sin(_THETA)


@dataclass(frozen=True, eq=False)
class Harmonics:
    """One smooth curve's draw: r(θ) = 1 + λ Σ c_k cos(kθ + φ_k) with Σ|c_k| = 1 (so r > 0
    for λ < 1), stretched by `aspect` along x; the θ-dependent terms tabulated once."""

    c: np.ndarray
    aspect: float
    cos_k: np.ndarray
    """(dense, k) cos(kθ + φ_k)"""
    sin_k: np.ndarray
    k: np.ndarray


def draw_harmonics(rng: np.random.Generator) -> Harmonics:
    k = np.arange(2, 6)
    c = rng.normal(size=len(k)) / k
    c /= np.sum(np.abs(c))
    phase = rng.uniform(0.0, 2.0 * np.pi, len(k))
    aspect = float(rng.uniform(1.0, 1.5))
    arg = np.outer(_THETA, k) + phase
    return Harmonics(c, aspect, np.cos(arg), np.sin(arg), k)


def polar_curve(
    h: Harmonics, lam: float, half_extent_m: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Dense points of the stretched polar curve scaled to fill the box of `half_extent_m`
    [m; x, y] about the origin, and its curvature at each [1/m]."""
    r = 1.0 + lam * (h.cos_k @ h.c)
    dr = -lam * (h.sin_k @ (h.c * h.k))
    ddr = -lam * (h.cos_k @ (h.c * h.k * h.k))
    cos, sin = _COS, _SIN
    x, y = h.aspect * r * cos, r * sin
    dx, dy = h.aspect * (dr * cos - r * sin), dr * sin + r * cos
    ddx = h.aspect * (ddr * cos - 2.0 * dr * sin - r * cos)
    ddy = ddr * sin + 2.0 * dr * cos - r * sin
    # κ = (x'y'' − y'x'') / (x'² + y'²)^(3/2)
    kappa = (dx * ddy - dy * ddx) / (dx * dx + dy * dy) ** 1.5
    cx, cy = 0.5 * (x.max() + x.min()), 0.5 * (y.max() + y.min())
    hx, hy = half_extent_m
    scale = min(hx / (0.5 * (x.max() - x.min())), hy / (0.5 * (y.max() - y.min())))
    return scale * np.stack([x - cx, y - cy], axis=1), kappa / scale


def _tightest_m(h: Harmonics, lam: float, half_extent_m: tuple[float, float]) -> float:
    return 1.0 / float(np.max(np.abs(polar_curve(h, lam, half_extent_m)[1])))


def lambda_for_radius(
    h: Harmonics, radius_m: float, half_extent_m: tuple[float, float]
) -> float | None:
    """The smallest λ at which the curve's tightest radius falls to radius_m, by a scan then
    bisection; None when even λ = 0 is tighter, or no λ < 0.95 is."""
    grid = np.linspace(0.0, 0.95, 39)
    radii = [_tightest_m(h, lam, half_extent_m) for lam in grid]
    if radii[0] < radius_m:
        return None
    below = next((i for i, r in enumerate(radii) if r <= radius_m), None)
    if below is None:
        return None
    lo, hi = grid[below - 1], grid[below]
    while hi - lo > 1e-6:
        mid = 0.5 * (lo + hi)
        if _tightest_m(h, mid, half_extent_m) > radius_m:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
