"""The boundary families: closed, counter-clockwise, simple, in the arena, seeded, and as tight
as asked (sim_world/boundary_families.py)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from scenario import boundary_families as bf
from sim_world.surface import TapeSurface

CASES = [
    ("smooth", 0.36),
    ("smooth", 0.25),
    ("polygon", 0.30),
    ("polygon-concave", 0.30),
    ("stadium", 0.30),
    ("ellipse", 0.9),
    ("ellipse", 0.5),
]
SEEDS = (0, 1, 100)


@functools.cache
def _curve(family: str, parameter: float, seed: int):
    return bf.generate(family, seed, parameter)


def _cases():
    return [pytest.param(f, p, s, id=f"{f}-{p}-{s}") for f, p in CASES for s in SEEDS]


def _tightest_expected_m(family: str, parameter: float, curve) -> float:
    if family == "ellipse":
        a, b = curve.points_m.max(axis=0)
        return b * b / a
    return parameter


def _segments_cross(points: np.ndarray) -> bool:
    """Whether two non-adjacent segments of the closed polyline cross (a plain O(n²) test)."""
    a, b = points, np.roll(points, -1, axis=0)
    n = len(points)

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    j = np.arange(n)
    for i in range(n):
        far = (np.abs(j - i) > 1) & (np.abs(j - i) != n - 1)
        p, q, r, s = a[i], b[i], a[far], b[far]
        straddles = orient(p, q, r) * orient(p, q, s) < 0
        if np.any(straddles & (orient(r, s, p) * orient(r, s, q) < 0)):
            return True
    return False


@pytest.mark.parametrize(("family", "parameter", "seed"), _cases())
def test_closed_counter_clockwise_and_evenly_spaced(family, parameter, seed):
    curve = _curve(family, parameter, seed)
    seg = curve.seg_len_m
    # closed: the last vertex joins the first with a segment like every other one
    assert seg[-1] == pytest.approx(np.median(seg), rel=0.5)
    assert seg.max() < 2.0 * np.median(seg)
    x, y = curve.points_m.T
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0.0
    # interior on the left: 1 cm to the left of the edge reads inside, 1 cm to the right outside
    surface = TapeSurface(curve)
    xy, heading = curve.point_at(np.linspace(0.0, curve.length_m, 40, endpoint=False))
    left = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    assert np.all(surface.signed_distance_m(xy + 0.01 * left) > 0.0)
    assert np.all(surface.signed_distance_m(xy - 0.01 * left) < 0.0)


@pytest.mark.parametrize(("family", "parameter", "seed"), _cases())
def test_tightest_bend_is_the_one_asked_for(family, parameter, seed):
    curve = _curve(family, parameter, seed)
    expected = _tightest_expected_m(family, parameter, curve)
    assert curve.min_radius_of_curvature_m() == pytest.approx(expected, rel=0.02)


@pytest.mark.parametrize(("family", "parameter", "seed"), _cases())
def test_simple_with_clearance_and_inside_the_arena(family, parameter, seed):
    curve = _curve(family, parameter, seed)
    assert not _segments_cross(curve.points_m[::2])
    assert bf.has_clearance(curve)
    hx, hy = bf.EDGE_HALF_EXTENT_M
    assert np.all(np.abs(curve.points_m) <= np.array([hx, hy]) + 1e-4)
    # it fills the box in one direction at least (the polygons' and smooth curves' scaling)
    if family != "ellipse" and family != "stadium":
        extent = np.abs(curve.points_m).max(axis=0)
        assert np.any(extent >= np.array([hx, hy]) - 0.01)


@pytest.mark.parametrize("seed", SEEDS)
def test_concave_families_have_concave_parts_and_convex_ones_none(seed):
    assert bf.signed_curvature_per_m(_curve("smooth", 0.36, seed)).min() <= bf.CONCAVE_PER_M
    assert bf.signed_curvature_per_m(_curve("polygon-concave", 0.30, seed)).min() < -1.0
    assert bf.signed_curvature_per_m(_curve("polygon", 0.30, seed)).min() > -1e-6
    assert bf.signed_curvature_per_m(_curve("ellipse", 0.9, seed)).min() > 0.0


@pytest.mark.parametrize(("family", "parameter"), CASES)
def test_the_same_seed_gives_the_same_curve_and_another_seed_another(family, parameter):
    again = bf.generate(family, SEEDS[0], parameter)
    assert np.array_equal(again.points_m, _curve(family, parameter, SEEDS[0]).points_m)
    other = _curve(family, parameter, SEEDS[1]).points_m
    assert other.shape != again.points_m.shape or not np.allclose(other, again.points_m)


def test_straight_is_the_scenario_kinds_long_straight():
    curve = bf.generate("straight", 0)
    expected_m = 2 * 20.0 + 2 * np.pi * bf.STRAIGHT_END_RADIUS_M
    assert curve.length_m == pytest.approx(expected_m, rel=1e-3)
    assert curve.min_radius_of_curvature_m() == pytest.approx(bf.STRAIGHT_END_RADIUS_M, rel=0.02)


def test_placement_rotates_then_moves():
    base = bf.generate("stadium", 3, 0.3)
    placed = bf.generate("stadium", 3, 0.3, center_m=(0.1, -0.2), rotation_rad=np.pi / 2)
    expected = np.stack([-base.points_m[:, 1], base.points_m[:, 0]], axis=1) + [0.1, -0.2]
    assert np.allclose(placed.points_m, expected)


@pytest.mark.parametrize(
    ("family", "seed", "parameter", "match"),
    [
        ("blob", 0, None, "unknown boundary family 'blob'"),
        ("smooth", -1, None, "seed must be an integer >= 0"),
        ("smooth", 0, -0.1, "min_radius_m must be finite and > 0"),
        ("smooth", 0, 0.7, "no smooth curve with concave parts and a tightest radius of 0.7 m"),
        ("polygon", 0, 0.7, "no convex polygon with corners of 0.7 m fits"),
        ("ellipse", 0, 0.99, r"eccentricity must be in \[0, 0.95\]"),
        ("stadium", 0, 0.8, r"radius_m must be in \(0, 0.6\]"),
    ],
)
def test_impossible_parameters_are_refused_by_name(family, seed, parameter, match):
    with pytest.raises(ValueError, match=match):
        bf.generate(family, seed, parameter)


@pytest.mark.parametrize("seed", [12, 21])
def test_every_tune_seed_of_the_default_non_convex_polygon_fits(seed):
    """The suite's tune split runs shape seeds 0–19: seeds whose first fitting draw comes late
    (12 and 21 need about 1,300) still give a shape, simple and with clearance."""
    curve = _curve("polygon-concave", 0.30, seed)
    assert not _segments_cross(curve.points_m[::2])
    assert bf.has_clearance(curve)
