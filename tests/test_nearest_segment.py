"""The estimate's projection onto its curve (base_station/nearest_segment.py): the grid of
segments gives the brute force's answers bit for bit, near the curve, far from it and at its
vertices."""

from __future__ import annotations

import numpy as np

from base_station.nearest_segment import GRID_MIN_PAIRS, _brute, nearest_segments


def brute_force(xy, a, ab, len2):
    n = len(xy)
    seg, frac, best = np.zeros(n, dtype=np.int64), np.zeros(n), np.full(n, np.inf)
    for i in range(n):
        _brute(xy[i, 0], xy[i, 1], a, ab, len2, seg, frac, best, i)
    return seg, frac, best


def test_the_grid_finds_what_looking_at_every_segment_finds():
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 2.0 * np.pi, 431, endpoint=False)
    r = 0.5 + 0.12 * np.sin(3 * t)  # concave parts
    a = np.column_stack([0.8 * r * np.cos(t), 0.55 * r * np.sin(t)])
    ab = np.roll(a, -1, axis=0) - a
    len2 = np.einsum("nd,nd->n", ab, ab)
    xy = np.vstack(
        [
            a + rng.normal(0.0, 0.01, a.shape),  # crossings near the curve
            rng.uniform(-0.6, 0.6, (200, 2)),  # inside the grid, far from the curve
            rng.uniform(-3.0, 3.0, (50, 2)),  # outside the grid
            a[:40],  # on the vertices: ties between two segments
        ]
    )
    assert len(xy) * len(a) >= GRID_MIN_PAIRS  # the grid is what answers
    grid, brute = nearest_segments(xy, a, ab, len2), brute_force(xy, a, ab, len2)
    for got, want in zip(grid, brute, strict=True):
        np.testing.assert_array_equal(got, want)
