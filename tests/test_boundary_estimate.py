"""The boundary estimator's core (base_station.boundary_estimate) on crossings with known truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from base_station.boundary_estimate import BoundaryEstimator, Crossing, EstimatorSettings
from scenario import boundary as shapes
from scenario.closed_curve import ClosedCurve

CAR_SPACING_M = (0.06, 0.22)
"""A car's distance between crossings, drawn uniformly (as at 0.3 m/s)."""
ZIGZAG_M = 0.006
"""How far past the edge a crossing's point lies, into the side crossed into."""
NOISE_M = 0.003


def crossings_along(curve, rng, *, cars=1, laps=2.0, offset_m=ZIGZAG_M, t0_s=0.0, shift=(0, 0)):
    """Crossings of `cars` cars driving round `curve` from evenly spaced starts, alternating
    sides, each `offset_m` past the edge into its side, with camera-like noise."""
    out = []
    for car in range(cars):
        arc = curve.length_m * car / cars
        travelled, side, t_s = 0.0, 1, t0_s
        while travelled < laps * curve.length_m:
            step = rng.uniform(*CAR_SPACING_M)
            arc, travelled, t_s = arc + step, travelled + step, t_s + step / 0.3
            xy, heading = curve.point_at(np.array([arc]))
            # Teal (inside, +1) is on the left of a counter-clockwise curve.
            left = np.array([-math.sin(heading[0]), math.cos(heading[0])])
            p = xy[0] + side * offset_m * left + rng.normal(0.0, NOISE_M, 2) + shift
            out.append(Crossing(t_s, float(p[0]), float(p[1]), car + 1, side, NOISE_M))
            side = -side
    return sorted(out, key=lambda c: c.t_s)


def distances_to(curve, estimate) -> np.ndarray:
    """Distance from each of the estimate's samples to the true curve [m]."""
    truth = BoundaryEstimatorLine(curve)
    return truth.distance_m(np.column_stack([estimate.x_m, estimate.y_m]))


class BoundaryEstimatorLine:
    """The true curve as a dense polyline, for distances."""

    def __init__(self, curve):
        self.xy = curve.points_m

    def distance_m(self, xy: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(xy[:, None, :] - self.xy[None, ::2, :], axis=2)
        return d.min(axis=1)


def estimate_of(crossings, settings=None, now_s=None):
    est = BoundaryEstimator(settings)
    for c in crossings:
        est.add(c)
    return est, est.update(crossings[-1].t_s if now_s is None else now_s)


def c_shape() -> ClosedCurve:
    """A 'C': star-shaped about no point, its notch 0.6 m wide and 1.1 m deep."""
    verts = [(-0.9, -0.8), (0.9, -0.8), (0.9, -0.3), (-0.2, -0.3), (-0.2, 0.3), (0.9, 0.3)]
    verts += [(0.9, 0.8), (-0.9, 0.8)]
    return shapes.rounded_polygon(verts, 0.2)


@pytest.mark.parametrize(
    "curve",
    [shapes.ellipse(0.5, 0.5), shapes.ellipse(0.85, 0.45), c_shape()],
    ids=["circle", "ellipse", "c-shape"],
)
def test_two_laps_of_one_car_give_the_curve_within_millimetres(curve):
    est, e = estimate_of(crossings_along(curve, np.random.default_rng(1)))
    d = distances_to(curve, e)
    assert e.closed
    assert abs(e.length_m - curve.length_m) < 0.01 * curve.length_m
    # The C's 0.2 m corners get two or three crossings a lap: they are cut by up to 2.5 cm.
    assert d.mean() < 0.006 and d.max() < 0.03, (d.mean(), d.max())
    assert e.covered.mean() > 0.97
    assert e.points_used >= 0.95 * est.n_points


def test_the_overshoot_past_the_edge_is_found_and_taken_out():
    curve = shapes.ellipse(0.85, 0.45)
    for overshoot_m in (0.0, 0.015):
        _, e = estimate_of(crossings_along(curve, np.random.default_rng(2), offset_m=overshoot_m))
        assert e.side_offset_m == pytest.approx(overshoot_m, abs=0.002)
        assert distances_to(curve, e).mean() < 0.004


def test_three_cars_from_three_places_make_one_closed_curve():
    curve = c_shape()
    _, e = estimate_of(crossings_along(curve, np.random.default_rng(3), cars=3, laps=0.5))
    assert e.closed
    assert abs(e.length_m - curve.length_m) < 0.015 * curve.length_m
    assert distances_to(curve, e).mean() < 0.006


def test_before_a_lap_the_estimate_is_open_and_covers_what_was_driven():
    curve = shapes.ellipse(0.85, 0.45)
    _, e = estimate_of(crossings_along(curve, np.random.default_rng(4), laps=0.4))
    assert not e.closed
    assert 0.3 * curve.length_m < e.length_m < 0.5 * curve.length_m
    assert distances_to(curve, e).max() < 0.015


def test_a_single_bad_crossing_does_not_move_the_curve_beyond_its_band():
    curve = shapes.ellipse(0.5, 0.5)
    good = crossings_along(curve, np.random.default_rng(5))
    t_s = 0.5 * (good[20].t_s + good[21].t_s)
    bad = Crossing(t_s, 0.0, 0.42, 1, 1, NOISE_M)  # 8 cm inside the circle
    _, clean = estimate_of(good)
    _, with_bad = estimate_of([*good[:21], bad, *good[21:]])
    assert with_bad.points_used == clean.points_used
    moved_m, _ = clean.nearest(with_bad.x_m, with_bad.y_m)
    assert np.all(moved_m <= with_bad.band_m)


def test_a_flip_and_a_flip_back_at_once_are_left_out():
    curve = shapes.ellipse(0.5, 0.5)
    good = crossings_along(curve, np.random.default_rng(9))
    t_s = 0.5 * (good[20].t_s + good[21].t_s)
    # The car poked 5 cm past the far border of the teal strip and came straight back.
    pair = [Crossing(t_s + dt, 0.0, 0.45, 1, s, NOISE_M) for dt, s in ((0.0, -1), (0.04, 1))]
    _, clean = estimate_of(good)
    _, e = estimate_of(sorted([*good, *pair], key=lambda c: c.t_s))
    assert e.points_used == clean.points_used
    moved_m, _ = clean.nearest(e.x_m, e.y_m)
    assert moved_m.max() < 0.001


def test_a_boundary_that_moved_is_followed_when_old_crossings_are_forgotten():
    curve = shapes.ellipse(0.5, 0.5)
    rng = np.random.default_rng(6)
    before = crossings_along(curve, rng)
    after = crossings_along(curve, rng, t0_s=before[-1].t_s, shift=(0.05, 0.0))
    moved = shapes.ellipse(0.5, 0.5, center_m=(0.05, 0.0))
    _, kept = estimate_of([*before, *after])
    _, forgot = estimate_of([*before, *after], EstimatorSettings(forget_s=5.0))
    assert distances_to(moved, forgot).mean() < 0.005
    assert distances_to(moved, kept).mean() > 0.01


def test_too_few_crossings_give_no_estimate_and_bad_ones_are_refused():
    est = BoundaryEstimator()
    for c in crossings_along(shapes.ellipse(0.5, 0.5), np.random.default_rng(7))[:5]:
        est.add(c)
    assert est.update(10.0) is None
    with pytest.raises(ValueError, match="finite"):
        est.add(Crossing(1.0, math.nan, 0.0, 1, 1, NOISE_M))


def test_the_nearest_distance_to_an_estimate():
    curve = shapes.ellipse(0.5, 0.5)
    _, e = estimate_of(crossings_along(curve, np.random.default_rng(8)))
    d, _ = e.nearest([0.0, 0.7], [0.0, 0.0])
    assert d == pytest.approx([0.5, 0.2], abs=0.005)


# ------------------------------------------------------------------------ a drifting edge


def drifting_run(velocity_mps, settings: EstimatorSettings, laps: float = 5.0, seed: int = 4):
    """One car's crossings of an ellipse carried at `velocity_mps`, fed to an estimator that
    is asked for an estimate once a second, as the base station asks: (estimator, last
    estimate, the curve where it lies at the end, whether each estimate from the curve's
    closing on was handed out as closed)."""
    curve = shapes.ellipse(0.8, 0.55)
    crossings = crossings_along(curve, np.random.default_rng(seed), laps=laps)
    v = np.asarray(velocity_mps, dtype=float)
    moved = [
        Crossing(c.t_s, c.x_m + v[0] * c.t_s, c.y_m + v[1] * c.t_s, c.car_id, c.side, c.sigma_m)
        for c in crossings
    ]
    est, due_s, held = BoundaryEstimator(settings), 1.0, []
    for c in moved:
        while c.t_s >= due_s:
            estimate = est.update(due_s)
            if estimate is not None and est.has_closed:
                held.append(estimate.closed)
            due_s += 1.0
        est.add(c)
    end_s = moved[-1].t_s
    last = est.update(end_s)
    now = ClosedCurve(curve.points_m + v * end_s)
    return est, last, now, np.array(held)


def test_a_drifting_edge_is_followed_once_its_drift_is_fitted():
    """A lone car, 1 cm/s of drift: every crossing carried to the present by the fitted
    drift, the estimate lies on the edge as it is now, and is handed out as closed."""
    velocity = (0.008, -0.006)
    est, last, now, held = drifting_run(velocity, EstimatorSettings(track_drift=True))
    np.testing.assert_allclose(est.drift.velocity_mps, velocity, atol=5e-4)
    assert abs(est.drift.angular_rate_rad_s) < 1e-3
    assert last.closed and held[10:].mean() > 0.9  # a lap and a half on
    assert not held[:4].any()  # not while the drift was yet to be found
    assert np.median(distances_to(now, last)) < 0.004


def test_a_drifting_edge_without_its_drift_is_mostly_no_closed_map():
    """Without `track_drift` the curve keeps to where the edge was; where the newest
    crossings lie off it, or off older ones of their stretch, it is handed out as open: the
    cars do not steer by a map they see is stale."""
    _, last, now, held = drifting_run((0.008, -0.006), EstimatorSettings(track_drift=False))
    assert held.mean() < 0.5
    assert np.median(distances_to(now, last)) > 0.05


def test_a_still_edge_shows_no_drift():
    est, last, now, held = drifting_run((0.0, 0.0), EstimatorSettings(track_drift=True))
    _, plain, _, plain_held = drifting_run((0.0, 0.0), EstimatorSettings(track_drift=False))
    assert est.drift.velocity_mps == (0.0, 0.0) and est.drift.angular_rate_rad_s == 0.0
    assert held.mean() > 0.9 and plain_held.mean() > 0.9
    np.testing.assert_array_equal(last.x_m, plain.x_m)
