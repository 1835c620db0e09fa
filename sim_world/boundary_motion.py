"""A drifting boundary: the tape's rigid motion over time (a spill carried by a current).

The tape keeps its shape and is carried as a rigid body: turned at a constant rate about a
pivot, and translated at a constant velocity. A point b of the boundary as drawn (its own
frame, the one the scenario's boundary is given in) lies at time t at

    p(t) = c + R(ω·t)·(b − c) + v·t

in the world frame (c the pivot, R(θ) the rotation by θ counter-clockwise). The world, the
truth metrics and the recording take every world point back into the boundary's own frame,
b = c + R(−ω·t)·(p − c − v·t), and read the tape there: the cars and the camera stay in the
world frame and never learn that the tape moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STILL_POSE = (0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
"""`BoundaryMotion.pose_at` of a tape that does not move (the compiled step skips it)."""


@dataclass(frozen=True)
class BoundaryMotion:
    """The tape's drift: `velocity_mps` (x, y) [m/s], `angular_rate_rad_s` [rad/s,
    counter-clockwise] about `pivot_m` (x, y) [m; world frame at t = 0]."""

    velocity_mps: tuple[float, float] = (0.0, 0.0)
    angular_rate_rad_s: float = 0.0
    pivot_m: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        values = (*self.velocity_mps, self.angular_rate_rad_s, *self.pivot_m)
        if len(self.velocity_mps) != 2 or len(self.pivot_m) != 2:
            raise ValueError("velocity_mps and pivot_m must be (x, y) pairs")
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"a boundary motion must be finite, got {self}")

    @property
    def still(self) -> bool:
        """True when the tape does not move."""
        return self.velocity_mps == (0.0, 0.0) and self.angular_rate_rad_s == 0.0

    def pose_at(self, t_s: float) -> tuple[float, ...]:
        """The pose at t_s as the compiled step takes it: (c_x, c_y, v_x·t, v_y·t, cos ω·t,
        sin ω·t, moving), with moving 1.0 or 0.0 [m, m, m, m, 1, 1, 1]."""
        if self.still:
            return STILL_POSE
        angle = self.angular_rate_rad_s * t_s
        return (
            float(self.pivot_m[0]),
            float(self.pivot_m[1]),
            float(self.velocity_mps[0] * t_s),
            float(self.velocity_mps[1] * t_s),
            math.cos(angle),
            math.sin(angle),
            1.0,
        )

    def to_boundary(self, xy_m, t_s) -> np.ndarray:
        """World points xy_m (..., 2) [m] at times t_s (a scalar, or one per point, shape
        (...)) in the boundary's own frame: b = c + R(−ω·t)·(p − c − v·t)."""
        p = np.asarray(xy_m, dtype=np.float64)
        if self.still:
            return p
        t = np.asarray(t_s, dtype=np.float64)
        c = np.asarray(self.pivot_m)
        q = p - c - t[..., None] * np.asarray(self.velocity_mps)
        cos, sin = np.cos(self.angular_rate_rad_s * t), np.sin(self.angular_rate_rad_s * t)
        return c + np.stack(
            [cos * q[..., 0] + sin * q[..., 1], -sin * q[..., 0] + cos * q[..., 1]], axis=-1
        )

    def to_world(self, xy_m, t_s) -> np.ndarray:
        """Points of the boundary's own frame (..., 2) [m] where they lie at t_s: p = c +
        R(ω·t)·(b − c) + v·t."""
        b = np.asarray(xy_m, dtype=np.float64)
        if self.still:
            return b
        t = np.asarray(t_s, dtype=np.float64)
        c = np.asarray(self.pivot_m)
        q = b - c
        cos, sin = np.cos(self.angular_rate_rad_s * t), np.sin(self.angular_rate_rad_s * t)
        turned = np.stack(
            [cos * q[..., 0] - sin * q[..., 1], sin * q[..., 0] + cos * q[..., 1]], axis=-1
        )
        return c + turned + t[..., None] * np.asarray(self.velocity_mps)

    def transforms(self, t_s) -> tuple[np.ndarray, np.ndarray]:
        """The frame's placement at each of t_s (n,) [s]: translations (n, 2) [m] and
        rotations (n,) [rad], such that p = R(rotation)·b + translation."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        rotation = self.angular_rate_rad_s * t
        origin = self.to_world(np.zeros((len(t), 2)), t)
        return origin, rotation


STILL = BoundaryMotion()
"""The tape of a scenario without `world.boundary_motion`."""
