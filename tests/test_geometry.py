"""Boundary curves and the tape surface, checked against closed forms and a brute-force search."""

import math

import numpy as np
import pytest

from scenario.boundary import ellipse, polyline_file, rounded_polygon, stadium
from scenario.closed_curve import ClosedCurve
from sim_world.surface import BLACK, GREY, TEAL, TapeSurface

SQUARE = [(-0.6, -0.6), (0.6, -0.6), (0.6, 0.6), (-0.6, 0.6)]

# A non-convex outline (an "L" with a notch), written clockwise to exercise the reorientation.
L_SHAPE_CW = [(-0.7, -0.5), (-0.7, 0.5), (-0.1, 0.5), (-0.1, -0.05), (0.2, 0.1), (0.7, -0.5)]


def _write_polyline(path, vertices) -> None:
    lines = ["# L-shaped outline, metres", ""]
    lines += [f"{x}, {y}   # vertex {i}" for i, (x, y) in enumerate(vertices)]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def polyline_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("boundary") / "l_shape.txt"
    _write_polyline(path, L_SHAPE_CW)
    return path


SHAPES = {
    "ellipse": lambda _: ellipse(0.8, 0.55),
    "stadium": lambda _: stadium(0.8, 0.4, center_m=(0.1, -0.05), rotation_rad=0.3),
    "rounded_square": lambda _: rounded_polygon(SQUARE, 0.1),
    "polyline_file": lambda path: polyline_file(path, center_m=(0.05, 0.02), rotation_rad=-0.2),
}


@pytest.fixture(scope="module", params=sorted(SHAPES))
def curve(request, polyline_path) -> ClosedCurve:
    return SHAPES[request.param](polyline_path)


@pytest.fixture(scope="module")
def surface(curve) -> TapeSurface:
    return TapeSurface(curve)


def _brute_force(curve: ClosedCurve, p: np.ndarray):
    """Reference: distance to every segment, sign by crossing number, nearest point."""
    a, v = curve.seg_start_m, curve.seg_vec_m
    d = p[:, None, :] - a[None]
    t = np.clip(np.sum(d * v, axis=2) / np.sum(v * v, axis=1), 0.0, 1.0)
    closest = a[None] + t[..., None] * v[None]
    dist = np.linalg.norm(p[:, None, :] - closest, axis=2)
    j = dist.argmin(axis=1)
    b = a + v
    straddles = (a[None, :, 1] > p[:, None, 1]) != (b[None, :, 1] > p[:, None, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (p[:, None, 1] - a[:, 1]) * v[:, 0] / v[:, 1]
    inside = np.sum(straddles & (p[:, None, 0] < x_cross), axis=1) % 2 == 1
    return dist[np.arange(len(p)), j], inside


def _random_points(curve: ClosedCurve, rng: np.random.Generator, n: int) -> np.ndarray:
    """Half near the edge, half uniform over the bounding box plus 0.7 m (some off the grid)."""
    xy, heading = curve.point_at(rng.uniform(0.0, curve.length_m, n // 2))
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    near = xy + normal * rng.normal(0.0, 0.06, (n // 2, 1))
    lo, hi = curve.points_m.min(axis=0) - 0.7, curve.points_m.max(axis=0) + 0.7
    return np.concatenate([near, rng.uniform(lo, hi, (n - n // 2, 2))])


def _arc_gap_m(a, b, length_m):
    d = np.mod(np.asarray(a) - np.asarray(b), length_m)
    return np.minimum(d, length_m - d)


def test_curves_are_counter_clockwise_closed_and_evenly_spaced(curve):
    pts = curve.points_m
    area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    assert area > 0.0
    assert not np.array_equal(pts[0], pts[-1])
    assert curve.seg_len_m.max() < 0.0041
    assert curve.seg_len_m.min() > 0.0035
    assert curve.length_m == pytest.approx(curve.seg_len_m.sum())
    assert curve.cum_len_m[0] == 0.0
    assert np.all(np.diff(curve.cum_len_m) > 0.0)


def test_clockwise_input_is_reversed():
    cw = rounded_polygon(SQUARE[::-1], 0.1)
    ccw = rounded_polygon(SQUARE, 0.1)
    assert cw.length_m == pytest.approx(ccw.length_m)
    assert TapeSurface(cw).signed_distance_m((0.0, 0.0)) > 0.5


def test_ellipse_length_matches_ramanujan():
    a, b = 0.8, 0.55
    ramanujan = math.pi * (3 * (a + b) - math.sqrt((3 * a + b) * (a + 3 * b)))
    assert ellipse(a, b).length_m == pytest.approx(ramanujan, rel=1e-5)


def test_stadium_length():
    assert stadium(0.8, 0.4).length_m == pytest.approx(2 * 0.8 + 2 * math.pi * 0.4, rel=1e-5)


def test_rounded_square_length():
    side, r = 1.2, 0.1
    expected = 4 * (side - 2 * r) + 2 * math.pi * r
    assert rounded_polygon(SQUARE, r).length_m == pytest.approx(expected, rel=1e-5)


def test_centre_and_rotation_place_the_shape():
    c = ellipse(0.8, 0.55, center_m=(0.3, -0.2), rotation_rad=math.pi / 2)
    lo, hi = c.points_m.min(axis=0), c.points_m.max(axis=0)
    np.testing.assert_allclose(lo, [0.3 - 0.55, -0.2 - 0.8], atol=1e-4)
    np.testing.assert_allclose(hi, [0.3 + 0.55, -0.2 + 0.8], atol=1e-4)


def test_point_at_heading_is_counter_clockwise():
    xy, heading = ellipse(0.8, 0.55).point_at(0.0)
    np.testing.assert_allclose(xy, [0.8, 0.0], atol=1e-12)
    assert heading == pytest.approx(math.pi / 2, abs=0.01)


def test_point_at_wraps_and_keeps_shape(curve):
    arcs = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    xy, heading = curve.point_at(arcs)
    assert xy.shape == (2, 3, 2) and heading.shape == (2, 3)
    xy_wrapped, _ = curve.point_at(arcs + 2 * curve.length_m)
    np.testing.assert_allclose(xy_wrapped, xy, atol=1e-9)


def test_point_at_round_trips_through_locate(curve, surface):
    arcs = np.random.default_rng(3).uniform(0.0, curve.length_m, 2000)
    xy, _ = curve.point_at(arcs)
    signed, arc = surface.locate(xy)
    np.testing.assert_allclose(signed, 0.0, atol=1e-9)
    assert np.max(_arc_gap_m(arc, arcs, curve.length_m)) < 1e-9


def test_locate_matches_brute_force(curve, surface):
    p = _random_points(curve, np.random.default_rng(7), 4000)
    signed, arc = surface.locate(p)
    dist, inside = _brute_force(curve, p)
    near = dist < 0.15
    assert near.sum() > 1500
    np.testing.assert_allclose(np.abs(signed[near]), dist[near], rtol=0.0, atol=1e-6)
    np.testing.assert_allclose(np.abs(signed), dist, rtol=0.0, atol=1e-6)
    off_edge = dist > 1e-9
    np.testing.assert_array_equal(signed[off_edge] > 0.0, inside[off_edge])
    # The arc position names a point of the curve at the returned distance.
    assert np.all((arc >= 0.0) & (arc < curve.length_m))
    foot, _ = curve.point_at(arc)
    np.testing.assert_allclose(np.linalg.norm(p - foot, axis=1), dist, rtol=0.0, atol=1e-6)


def test_sign_far_inside_and_outside(curve, surface):
    lo, hi = curve.points_m.min(axis=0), curve.points_m.max(axis=0)
    far_out = np.array([[hi[0] + 5.0, 0.0], [0.0, lo[1] - 7.0], [lo[0] - 3.0, hi[1] + 3.0]])
    assert np.all(surface.signed_distance_m(far_out) < -2.0)
    grid = np.stack(np.meshgrid(*np.linspace(lo, hi, 60).T), axis=-1).reshape(-1, 2)
    dist, inside = _brute_force(curve, grid)
    deepest = np.argmax(np.where(inside, dist, 0.0))
    assert dist[deepest] > 0.25
    assert surface.signed_distance_m(grid[deepest]) == pytest.approx(dist[deepest], abs=1e-9)


def test_locate_keeps_batch_shape(surface):
    signed, arc = surface.locate(np.zeros((2, 3, 2)))
    assert signed.shape == (2, 3) and arc.shape == (2, 3)
    signed, arc = surface.locate([0.0, 0.0])
    assert signed.shape == () and arc.shape == ()
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 2\)"):
        surface.locate(np.zeros((4, 3)))


def test_surface_codes_across_the_tape(curve, surface):
    arcs = np.linspace(0.0, curve.length_m, 50, endpoint=False) + 0.001
    xy, heading = curve.point_at(arcs)
    inward = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    offsets = [1e-6, 0.01, 0.049, 0.051, 0.3, -1e-6, -0.01, -0.049, -0.051, -0.3]
    naive = [TEAL, TEAL, TEAL, GREY, GREY, BLACK, BLACK, BLACK, GREY, GREY]
    for offset_m, naive_code in zip(offsets, naive, strict=True):
        p = xy + offset_m * inward
        dist, inside = _brute_force(curve, p)
        s_ref = np.where(inside, dist, -dist)
        # Near a sharp corner the offset point's distance is not |offset|: expect what the
        # reference distance says, and most points to be the plain case.
        expected = np.where(
            (s_ref >= 0.0) & (s_ref < 0.05),
            TEAL,
            np.where((s_ref < 0.0) & (s_ref >= -0.05), BLACK, GREY),
        )
        np.testing.assert_array_equal(surface.surface_at(p), expected, err_msg=f"{offset_m}")
        assert np.mean(expected == naive_code) > 0.8
    # On the edge itself (s = 0) is teal.
    assert np.all(surface.surface_at(curve.points_m) == TEAL)


def test_strip_widths_are_respected():
    c = ellipse(0.8, 0.55)
    s = TapeSurface(c, black_width_m=0.02, teal_width_m=0.08)
    xy, heading = c.point_at(np.array([0.5]))
    inward = np.array([-np.sin(heading[0]), np.cos(heading[0])])
    assert s.surface_at(xy + 0.07 * inward)[0] == TEAL
    assert s.surface_at(xy - 0.03 * inward)[0] == GREY


def test_min_radius_of_curvature():
    a, b = 0.8, 0.55
    assert ellipse(a, b).min_radius_of_curvature_m() == pytest.approx(b * b / a, rel=0.01)
    assert stadium(0.8, 0.4).min_radius_of_curvature_m() == pytest.approx(0.4, rel=0.01)
    assert rounded_polygon(SQUARE, 0.1).min_radius_of_curvature_m() == pytest.approx(0.1, rel=0.02)


def test_polyline_file_reads_vertices(polyline_path):
    c = polyline_file(polyline_path)
    for vertex in L_SHAPE_CW:
        assert np.min(np.linalg.norm(c.points_m - vertex, axis=1)) < 0.004


def test_too_few_vertices():
    with pytest.raises(ValueError, match="at least 3 vertices"):
        rounded_polygon([(0.0, 0.0), (1.0, 0.0)], 0.1)


def test_degenerate_edge():
    with pytest.raises(ValueError, match="degenerate edge 1"):
        rounded_polygon([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (0.0, 1.0)], 0.1)


def test_collinear_vertices():
    with pytest.raises(ValueError, match="encloses no area"):
        rounded_polygon([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)], 0.0)


def test_crossing_edges():
    bowtie = [(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)]
    with pytest.raises(ValueError, match="cross"):
        rounded_polygon(bowtie, 0.05)


def test_radius_too_big():
    with pytest.raises(ValueError, match=r"corner_radius_m=0\.7 does not fit"):
        rounded_polygon(SQUARE, 0.7)


def test_radius_that_just_fits_gives_a_circle():
    c = rounded_polygon(SQUARE, 0.6)
    assert c.length_m == pytest.approx(2 * math.pi * 0.6, rel=1e-5)


def test_bad_file_line_names_path_and_line(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text("# outline\n0.0,0.0\n1.0;0.0\n0.0,1.0\n")
    with pytest.raises(ValueError, match=r"bad\.txt, line 3: expected 'x,y'"):
        polyline_file(path)


def test_file_with_too_few_vertices_names_path(tmp_path):
    path = tmp_path / "short.txt"
    path.write_text("0,0\n1,0\n")
    with pytest.raises(ValueError, match=r"short\.txt: polyline needs at least 3 vertices"):
        polyline_file(path)


def test_missing_file_names_path(tmp_path):
    with pytest.raises(ValueError, match="missing.txt"):
        polyline_file(tmp_path / "missing.txt")


def test_spacing_too_coarse():
    with pytest.raises(ValueError, match="too coarse"):
        ellipse(0.1, 0.05, spacing_m=0.2)


def test_closed_curve_rejects_clockwise_points():
    with pytest.raises(ValueError, match="counter-clockwise"):
        ClosedCurve(np.array(SQUARE[::-1]))
