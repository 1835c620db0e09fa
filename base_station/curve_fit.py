"""A penalised cubic B-spline curve through weighted points: the fit under the boundary estimate.

The curve is C(s) = Σ_j c_j · b_j(s) in the plane, over a parameter s [m] (arc length, near
enough): cubic B-splines on knots `knot_m` apart, periodic for a closed curve, clamped to
[s0, s1] for an open one. The coefficients minimise

    Σ_i w_i · |p_i − C(s_i)|²  +  λ · Σ_j |c_{j−1} − 2·c_j + c_{j+1}|²

(Eilers and Marx's P-spline: least squares plus a second-difference penalty), the same normal
equations A·c = Bᵀ·W·p for x and y. λ is set from the data's weight per knot and the length
`smoothing_m` over which the fit averages (λ = ρ·(smoothing_m / knot_m)⁴, ρ the weight per
coefficient), so the curve's stiffness does not change as crossings accumulate.

With each point's weight 1/σ_i² and φ the fit's reduced chi-square, the variance of C(s) along
any direction is φ · b(s)ᵀ·A⁻¹·b(s): the band of the estimate. It grows where there are no points.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

RIDGE = 1e-9
"""A ridge on A's diagonal, relative to its mean: keeps A invertible with too few points."""


@dataclass(frozen=True)
class Domain:
    """Where the parameter runs: [s0_m, s1_m), periodic when `closed`."""

    s0_m: float
    s1_m: float
    closed: bool

    @property
    def length_m(self) -> float:
        return self.s1_m - self.s0_m


@dataclass(frozen=True)
class SplineCurve:
    """A fitted curve: its coefficients and knots, and what its uncertainty is made from."""

    domain: Domain
    knot_m: float
    coef: np.ndarray
    """(M, 2) control points [m]."""
    normal_matrix: np.ndarray
    """(M, M) the penalised normal matrix A."""
    data_matrix: np.ndarray
    """(M, M) its data part BᵀWB."""
    weighted_rss_m2: float
    """Σ w_i·|p_i − C(s_i)|² (dimensionless with w = 1/σ²)."""
    n_points: int

    @cached_property
    def covariance(self) -> np.ndarray:
        """A⁻¹·φ, the covariance of either coordinate of the coefficients [m²], with φ the
        reduced chi-square. Each point's parameter is its projection on the curve: its residual
        is along the normal, one degree of freedom a point; the effective number of
        parameters is tr(A⁻¹·BᵀWB). Made when first asked for: an update refits several times
        and needs it of its last fit only (the inverse costs several solves)."""
        a_inv = np.linalg.inv(self.normal_matrix)
        dof = max(1.0, self.n_points - float(np.sum(a_inv * self.data_matrix)))
        return a_inv * max(self.weighted_rss_m2 / dof, 1e-12)

    def evaluate(self, s_m: np.ndarray) -> np.ndarray:
        """C(s) as (n, 2) [m]."""
        idx, b = basis(self.domain, self.knot_m, len(self.coef), s_m)
        return np.einsum("nk,nkd->nd", b, self.coef[idx])

    def tangent(self, s_m: np.ndarray) -> np.ndarray:
        """C'(s) normalised, (n, 2)."""
        idx, db = basis_derivative(self.domain, self.knot_m, len(self.coef), s_m)
        d = np.einsum("nk,nkd->nd", db, self.coef[idx])
        return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)

    def std_m(self, s_m: np.ndarray) -> np.ndarray:
        """Standard deviation of C(s) along any one direction [m]."""
        idx, b = basis(self.domain, self.knot_m, len(self.coef), s_m)
        cov = self.covariance[idx[:, :, None], idx[:, None, :]]
        return np.sqrt(np.maximum(np.einsum("nk,nkl,nl->n", b, cov, b), 0.0))


def coefficient_count(domain: Domain, knot_m: float) -> int:
    """M: one coefficient per knot interval round a closed curve (at least 4), or the
    intervals plus 3 along an open one."""
    intervals = max(1, int(np.ceil(domain.length_m / knot_m - 1e-9)))
    return max(4, intervals) if domain.closed else intervals + 3


def knot_spacing(domain: Domain, knot_m: float) -> float:
    """The knot spacing actually used: a closed curve's period holds a whole number of them."""
    if not domain.closed:
        return knot_m
    return domain.length_m / coefficient_count(domain, knot_m)


def _local(domain: Domain, knot_m: float, m: int, s_m: np.ndarray):
    u = (np.asarray(s_m, dtype=float) - domain.s0_m) / knot_m
    if domain.closed:
        u = np.mod(u, m)
        j = np.floor(u).astype(np.int64)
        f = u - j
        idx = (j[:, None] + np.arange(4)[None, :]) % m
    else:
        u = np.clip(u, 0.0, m - 3.0)
        j = np.minimum(np.floor(u).astype(np.int64), m - 4)
        f = u - j
        idx = j[:, None] + np.arange(4)[None, :]
    return idx, f


def basis(domain: Domain, knot_m: float, m: int, s_m: np.ndarray):
    """The four nonzero cubic B-spline values at each s: (indices (n, 4), values (n, 4))."""
    idx, f = _local(domain, knot_m, m, s_m)
    f2, f3 = f * f, f * f * f
    b = (
        np.stack([(1 - f) ** 3, 3 * f3 - 6 * f2 + 4, -3 * f3 + 3 * f2 + 3 * f + 1, f3], axis=1)
        / 6.0
    )
    return idx, b


def basis_derivative(domain: Domain, knot_m: float, m: int, s_m: np.ndarray):
    """d/ds of `basis` [1/m]."""
    idx, f = _local(domain, knot_m, m, s_m)
    f2 = f * f
    db = np.stack([-3 * (1 - f) ** 2, 9 * f2 - 12 * f, -9 * f2 + 6 * f + 3, 3 * f2], axis=1)
    return idx, db / (6.0 * knot_m)


def second_difference_penalty(m: int, closed: bool) -> np.ndarray:
    """DᵀD for second differences of the coefficients (wrapping round a closed curve)."""
    rows = np.arange(m if closed else m - 2)
    d = np.zeros((len(rows), m))
    for k, v in enumerate((1.0, -2.0, 1.0)):
        d[rows, (rows + k) % m] += v
    return d.T @ d


def fit(
    domain: Domain,
    knot_m: float,
    smoothing_m: float,
    s_m: np.ndarray,
    xy_m: np.ndarray,
    weight: np.ndarray,
) -> SplineCurve:
    """The penalised spline through points xy_m (n, 2) at parameters s_m with weights
    1/σ² [1/m²] (zero weights are left out)."""
    knot_m = knot_spacing(domain, knot_m)
    m = coefficient_count(domain, knot_m)
    keep = weight > 0
    s_m, xy_m, weight = np.asarray(s_m)[keep], np.asarray(xy_m)[keep], np.asarray(weight)[keep]
    idx, b = basis(domain, knot_m, m, s_m)
    wb = b * weight[:, None]
    flat = (idx[:, :, None] * m + idx[:, None, :]).ravel()
    normal = np.bincount(flat, (wb[:, :, None] * b[:, None, :]).ravel(), minlength=m * m)
    normal = normal.reshape(m, m)
    rhs = np.zeros((m, 2))
    for d in range(2):
        rhs[:, d] = np.bincount(idx.ravel(), (wb * xy_m[:, d : d + 1]).ravel(), minlength=m)
    covered = max(1, np.count_nonzero(np.bincount(idx.ravel(), minlength=m)))
    per_coefficient = weight.sum() / covered
    lam = per_coefficient * (smoothing_m / knot_m) ** 4
    a = normal + lam * second_difference_penalty(m, domain.closed)
    a[np.diag_indices(m)] += RIDGE * max(np.trace(a) / m, 1e-12)
    coef = np.linalg.solve(a, rhs)
    resid = xy_m - np.einsum("nk,nkd->nd", b, coef[idx])
    rss = float(np.sum(weight[:, None] * resid**2))
    return SplineCurve(domain, knot_m, coef, a, normal, rss, len(s_m))
