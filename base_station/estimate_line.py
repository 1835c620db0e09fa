"""The estimate's curve as samples: arc length along it, and the projection of points onto it
(each point's foot, its distance across, how far beyond an open curve's end it lies)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from base_station.curve_fit import SplineCurve
from base_station.nearest_segment import nearest_segments

AHEAD_SLOPE = 0.1
AHEAD_SLACK_M = 0.03
"""A point straight ahead of an open curve's end lies within this plus `AHEAD_SLOPE` of the
distance ahead of the end's tangent line [m]."""


@dataclass(frozen=True)
class Projection:
    s_m: np.ndarray
    """Arc length along the line of each point's foot; beyond an open line's ends, the
    distance along its end tangent (negative before the start) [m]."""
    normal_m: np.ndarray
    """Signed distance across the line (positive on its left) [m]."""
    normal: np.ndarray
    """(n, 2) unit normal (left) at the foot."""
    beyond_m: np.ndarray
    """How far past an open line's end the point lies (0 within it) [m]."""
    distance_m: np.ndarray
    """Distance from each point to the line [m]."""
    vertex: np.ndarray
    """Index of the segment (its first sample) each point's foot is on."""

    def inside(self, reach_m: float, straight_reach_m: float) -> np.ndarray:
        """Points the fit takes: near the line, or beyond an end within `reach_m`, or
        straight ahead of it within `straight_reach_m`."""
        across_m = np.abs(self.normal_m)
        near = (self.beyond_m <= reach_m) & (across_m <= reach_m)
        ahead = (self.beyond_m <= straight_reach_m) & (
            across_m <= AHEAD_SLACK_M + AHEAD_SLOPE * self.beyond_m
        )
        return near | ahead


class Polyline:
    """Samples of a curve, with arc length, and projection of points onto it."""

    def __init__(self, xy: np.ndarray, closed: bool, param_m: np.ndarray | None = None):
        self.xy = np.asarray(xy, dtype=float)
        self.closed = closed
        ring = np.vstack([self.xy, self.xy[:1]]) if closed else self.xy
        seg = np.linalg.norm(np.diff(ring, axis=0), axis=1)
        self.s_m = np.concatenate([[0.0], np.cumsum(seg)])[: len(self.xy)]
        self.length_m = float(seg.sum())
        self.param_m = self.s_m if param_m is None else param_m

    @classmethod
    def of(cls, curve: SplineCurve, sample_m: float) -> Polyline:
        d = curve.domain
        n = max(4, int(math.ceil(d.length_m / sample_m)))
        s = np.linspace(d.s0_m, d.s1_m, n, endpoint=not d.closed)
        return cls(curve.evaluate(s), d.closed, s)

    def project(self, xy: np.ndarray) -> Projection:
        a = self.xy
        b = np.roll(a, -1, axis=0) if self.closed else a[1:]
        a = a if self.closed else a[:-1]
        seg_s = self.s_m if self.closed else self.s_m[:-1]
        ab = b - a
        len2 = np.maximum(np.einsum("nd,nd->n", ab, ab), 1e-18)
        n = len(xy)
        seg, frac, best = nearest_segments(np.ascontiguousarray(xy, dtype=float), a, ab, len2)
        seg_len = np.sqrt(len2[seg])
        tangent = ab[seg] / seg_len[:, None]
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        beyond = np.zeros(n)
        if not self.closed:
            last = len(a) - 1
            before = (seg == 0) & (frac < 0)
            after = (seg == last) & (frac > 1)
            beyond = np.where(before, -frac * seg_len, beyond)
            beyond = np.where(after, (frac - 1) * seg_len, beyond)
            # Beyond an end the foot runs on along the end's tangent.
            frac = np.where(before | after, frac, np.clip(frac, 0.0, 1.0))
        else:
            frac = np.clip(frac, 0.0, 1.0)
        s = seg_s[seg] + frac * seg_len
        foot = a[seg] + frac[:, None] * ab[seg]
        normal_m = np.einsum("nd,nd->n", xy - foot, normal)
        return Projection(s, normal_m, normal, beyond, np.sqrt(best), seg)
