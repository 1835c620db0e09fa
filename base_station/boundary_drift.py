"""The boundary's rigid drift, fitted from how its crossings disagree over time.

A drifting spill carries its edge along: crossings made at one place of the edge at different
times disagree by how far it moved in between. Taken as a rigid body (velocity v, turn rate ω
about a pivot c that moves with it), a crossing made at t_i at p_i lies at time `now` at

    q_i = c(now) + R(ω·(now − t_i))·(p_i − c(t_i)),   c(t) = c_ref + v·(t − t_ref)

(`Drift.carry`). After each fit the crossings' residuals across the curve are regressed on how
each would move under a change δ = (δv_x, δv_y, δω) of the drift, a_i = Δ_i·(n_x, n_y,
n·J(q_i − c(now))) with Δ_i = now − t_i and J the quarter turn, each residual and each a_i
taken against the mean of its stretch of the curve (the curve itself absorbs what the
crossings of a stretch share), and the drift takes the step (`drift_step`). One step an update:
a drift the crossings show is found within a few updates of a stretch being crossed twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_POINTS = 12
"""Fewest crossings the regression takes."""
MIN_SPREAD_S = 3.0
"""A stretch shows the drift only when its crossings were made this far apart in time [s]:
within one pass a car's crossings are a fraction of a second apart, and their noise of a few
millimetres would read as centimetres a second."""
MAX_STEP_MPS = 0.02
"""Most the velocity moves in one step [m/s] (the turn rate in proportion: this over the
farthest crossing's distance from the pivot)."""
OUTLIER_K = 4.0
"""A crossing whose residual the step leaves more than this many robust deviations off is
left out of the second pass."""
ROBUST_SCALE = 1.4826
SIGNIFICANT = 25.0
"""A step is taken only when the crossings show it: its Wald statistic δᵀ·(aᵀa)·δ / s² (s² the
residuals' variance about the step) is at least this, χ² of 3 degrees of freedom beyond its
10⁻⁴ tail. A still edge then shows no drift, and one that moves shows it within an update or
two of a stretch being crossed again."""
RIDGE = 1e-3
"""The regression's ridge, relative to the mean of its normal matrix's diagonal: a direction
the crossings do not show stays where it was."""


@dataclass(frozen=True)
class Drift:
    """The edge's rigid motion: `velocity_mps` (x, y) [m/s], `angular_rate_rad_s` about a
    pivot at `pivot_m` (x, y) [m] at `t_ref_s` [s], moving with the edge."""

    velocity_mps: tuple[float, float] = (0.0, 0.0)
    angular_rate_rad_s: float = 0.0
    pivot_m: tuple[float, float] = (0.0, 0.0)
    t_ref_s: float = 0.0

    @property
    def moving(self) -> bool:
        """False for a drift of nothing (carrying by it is left out: the points stay as they
        were, bit for bit)."""
        return self.velocity_mps != (0.0, 0.0) or self.angular_rate_rad_s != 0.0

    def pivot_at(self, t_s) -> np.ndarray:
        """c(t) [m] for each of t_s: (..., 2)."""
        t = np.asarray(t_s, dtype=float)
        return np.asarray(self.pivot_m) + (t - self.t_ref_s)[..., None] * np.asarray(
            self.velocity_mps
        )

    def carry(self, xy_m, t_s, now_s: float) -> np.ndarray:
        """Points seen at t_s (one time per point, or one for all) where they lie at now_s:
        q = c(now) + R(ω·(now − t))·(p − c(t)) [m]."""
        p = np.asarray(xy_m, dtype=float)
        t = np.broadcast_to(np.asarray(t_s, dtype=float), p.shape[:-1])
        d = p - self.pivot_at(t)
        angle = self.angular_rate_rad_s * (now_s - t)
        cos, sin = np.cos(angle), np.sin(angle)
        turned = np.stack(
            [cos * d[..., 0] - sin * d[..., 1], sin * d[..., 0] + cos * d[..., 1]], -1
        )
        return self.pivot_at(now_s) + turned


def drift_step(
    drift: Drift,
    carried_m: np.ndarray,
    t_s: np.ndarray,
    now_s: float,
    s_m: np.ndarray,
    normal: np.ndarray,
    residual_m: np.ndarray,
    stretch_m: float,
) -> tuple[Drift, bool | None]:
    """The drift after one Gauss–Newton step from the crossings carried to now_s
    (`carried_m`, seen at `t_s`), with their feet `s_m` along the fitted curve, its unit
    normals there and their signed residuals across it (all of the crossings given count).

    Residuals and their sensitivities are taken against the means of their stretch of the
    curve (`stretch_m` long). The step is a ridge regression, then again without the crossings
    it leaves more than `OUTLIER_K` robust deviations off. Fewer than `MIN_POINTS` crossings,
    or none seen at different times in one stretch, leave the drift as it is.

    Also whether it moved: True when it took a step; False when the crossings show the drift
    as it is (steady); None when they show nothing (too few, none seen at different times in
    one stretch).
    """
    n = len(t_s)
    if n < MIN_POINTS:
        return drift, None
    age_s = now_s - np.asarray(t_s, dtype=float)
    d = carried_m - drift.pivot_at(now_s)
    turn = normal[:, 1] * d[:, 0] - normal[:, 0] * d[:, 1]  # n·J(q − c), J = quarter turn
    a = age_s[:, None] * np.column_stack([normal[:, 0], normal[:, 1], turn])
    stretch = np.floor(np.asarray(s_m) / stretch_m).astype(np.int64)
    a_c = a - _stretch_means(stretch, a)
    r_c = residual_m - _stretch_means(stretch, residual_m[:, None])[:, 0]
    keep = _stretch_spread(stretch, age_s) >= MIN_SPREAD_S
    step = None
    for _ in range(2):
        if np.count_nonzero(keep) < MIN_POINTS:
            break
        step = _ridge(a_c[keep], r_c[keep])
        if step is None:
            break
        left = r_c + a_c @ step
        scale = ROBUST_SCALE * float(np.median(np.abs(left[keep])))
        keep = np.abs(left) <= max(OUTLIER_K * scale, 1e-4)
    if step is None:
        return drift, None
    if not _significant(step, a_c[keep], r_c[keep]):
        return drift, False
    farthest_m = max(float(np.max(np.linalg.norm(d, axis=1))), 1e-3)
    step = step * min(1.0, MAX_STEP_MPS / max(math.hypot(step[0], step[1]), 1e-12))
    step[2] = float(np.clip(step[2], -MAX_STEP_MPS / farthest_m, MAX_STEP_MPS / farthest_m))
    v = np.asarray(drift.velocity_mps) + step[:2]
    pivot = drift.pivot_at(now_s)
    moved = Drift(
        (float(v[0]), float(v[1])),
        float(drift.angular_rate_rad_s + step[2]),
        (float(pivot[0]), float(pivot[1])),
        float(now_s),
    )
    return moved, True


def _stretch_means(stretch: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Each row's mean over the rows of its stretch: (n, k)."""
    ids, inverse, counts = np.unique(stretch, return_inverse=True, return_counts=True)
    sums = np.zeros((len(ids), values.shape[1]))
    np.add.at(sums, inverse, values)
    return (sums / counts[:, None])[inverse]


def _stretch_spread(stretch: np.ndarray, age_s: np.ndarray) -> np.ndarray:
    """Each row's stretch's span of ages (oldest − newest) [s]."""
    ids, inverse = np.unique(stretch, return_inverse=True)
    oldest = np.full(len(ids), -np.inf)
    newest = np.full(len(ids), np.inf)
    np.maximum.at(oldest, inverse, age_s)
    np.minimum.at(newest, inverse, age_s)
    return (oldest - newest)[inverse]


def _significant(step: np.ndarray, a: np.ndarray, r: np.ndarray) -> bool:
    """Whether `step` stands out of the residuals' noise (`SIGNIFICANT`)."""
    dof = len(r) - 3
    if dof <= 0:
        return False
    variance = float(np.sum((r + a @ step) ** 2)) / dof
    if not variance > 0.0:
        return True
    return float(step @ (a.T @ a) @ step) / variance >= SIGNIFICANT


def _ridge(a: np.ndarray, r: np.ndarray) -> np.ndarray | None:
    """δ minimising |r + a·δ|² + λ|δ|² (λ = `RIDGE` × the mean diagonal of aᵀa), or None
    when the crossings show no motion at all."""
    normal_matrix = a.T @ a
    scale = float(np.trace(normal_matrix)) / 3.0
    if not (math.isfinite(scale) and scale > 0.0):
        return None
    return np.linalg.solve(normal_matrix + RIDGE * scale * np.eye(3), -(a.T @ r))
