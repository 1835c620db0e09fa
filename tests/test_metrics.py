"""Metrics from a true trajectory: progress counts only near the edge (sim_world/metrics.py)."""

from __future__ import annotations

import numpy as np
import pytest

from scenario import boundary as shapes
from sim_world.metrics import PROGRESS_BAND_M, car_metrics
from sim_world.sensor import AdcLevels
from sim_world.surface import TapeSurface

DT_S = 0.02
SPEED_MPS = 0.3


@pytest.fixture(scope="module")
def surface() -> TapeSurface:
    return TapeSurface(shapes.ellipse(0.8, 0.55))


def _metrics(surface: TapeSurface, x_m: np.ndarray, y_m: np.ndarray) -> dict:
    n = len(x_m)
    return car_metrics(
        x_m, y_m, np.ones(n), np.zeros(n, bool), surface, AdcLevels(), 0.0025, 525.0, DT_S
    )


def test_a_car_crossing_the_middle_of_an_ellipse_makes_no_progress(surface):
    # straight along the major axis and back, 0.2 m short of the edge, then along the minor
    # axis: the nearest edge point jumps from one side of the shape to the other at the centre
    there_and_back = np.sin(2 * np.pi * np.arange(0.0, 30.0, DT_S) / 10.0)
    x = np.concatenate([0.6 * there_and_back, np.zeros(len(there_and_back))])
    y = np.concatenate([np.zeros(len(there_and_back)), 0.35 * there_and_back])
    m = _metrics(surface, x, y)
    assert m["distance_driven_m"] > 10.0
    assert m["progress_m"] == 0.0
    assert (m["laps"], m["progress_efficiency"]) == (0, 0.0)


def test_a_car_on_the_edge_progresses_as_far_as_it_drives(surface):
    curve = surface.curve
    arc = SPEED_MPS * np.arange(0.0, 40.0, DT_S)
    xy, heading = curve.point_at(arc)
    inward = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    wobble = 0.02 * np.sin(arc / 0.05)[:, None]  # 2 cm either side of the edge
    m = _metrics(surface, *(xy + wobble * inward).T)
    assert m["progress_m"] == pytest.approx(arc[-1], rel=0.01)
    assert m["laps"] == int(arc[-1] // curve.length_m)
    assert 0.85 < m["progress_efficiency"] <= 1.0


def test_only_the_time_near_the_edge_counts(surface):
    # half a lap on the edge, then the same half lap 0.2 m inside it
    curve = surface.curve
    arc = np.linspace(0.0, 0.5 * curve.length_m, 1000)
    xy, heading = curve.point_at(arc)
    inward = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    inside = xy[::-1] + 2 * PROGRESS_BAND_M * inward[::-1]
    m = _metrics(surface, *np.concatenate([xy, inside]).T)
    assert m["progress_m"] == pytest.approx(arc[-1], rel=0.01)


def test_progress_counts_in_the_sense_the_car_went_round(surface):
    """A car that goes round clockwise progresses as far as one going counter-clockwise; one
    that turns round off the edge counts both stretches; going back and forth over the same
    stretch of edge without leaving it counts only the net."""
    curve = surface.curve
    arc = np.linspace(0.0, 0.5 * curve.length_m, 1000)
    xy, heading = curve.point_at(arc)
    inward = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    clockwise = _metrics(surface, *xy[::-1].T)
    assert clockwise["progress_m"] == pytest.approx(arc[-1], rel=0.01)
    off_and_back = xy[-1] + np.linspace(0.0, 2 * PROGRESS_BAND_M, 50)[:, None] * inward[-1]
    turned_round = np.concatenate([xy, off_and_back, off_and_back[::-1], xy[::-1]])
    assert _metrics(surface, *turned_round.T)["progress_m"] == pytest.approx(2 * arc[-1], rel=0.01)
    back_and_forth = np.concatenate([xy, xy[::-1]])
    assert _metrics(surface, *back_and_forth.T)["progress_m"] == pytest.approx(0.0, abs=0.01)


def test_a_car_is_without_an_agent_from_its_leaving_until_it_joins_again():
    from sim_world.metrics import without_agent

    t = np.arange(0.0, 10.0, 0.5)
    events = [
        {"sim_time_s": 8.0, "part": "car/3", "event": "left"},
        {"sim_time_s": 2.0, "part": "car/2", "event": "left"},
        {"sim_time_s": 5.0, "part": "car/2", "event": "joined"},
        {"sim_time_s": 1.0, "part": "station", "event": "left"},
    ]
    mask = without_agent(t, [1, 2, 3], events)
    assert not mask[:, 0].any()
    assert np.array_equal(t[mask[:, 1]], np.arange(2.0, 5.0, 0.5))
    assert np.array_equal(t[mask[:, 2]], [8.0, 8.5, 9.0, 9.5])


def test_the_gap_across_an_absent_car_is_the_sum_of_the_gaps_between_while_it_is_away():
    from sim_world.metrics import gaps_across_absent

    # Order 3, 2, 1 (front first); car 2 away for steps 2-4, cars 2 and 1 both for step 6.
    gaps = np.array([[0.3, 0.3]] * 8)
    gaps[2:5] = [[0.5, 0.2]] * 3
    present = np.ones((8, 3), dtype=bool)
    present[2:5, 1] = False
    present[6, 1:] = False
    across = gaps_across_absent(gaps, present, [3, 2, 1], (0.3, 0.8))
    assert set(across) == {"3_1"}
    assert across["3_1"]["steps"] == 3
    assert across["3_1"]["mean_m"] == pytest.approx(0.7)
    assert across["3_1"]["in_band_fraction"] == 1.0


def test_no_gap_across_is_reported_when_nobody_was_away():
    from sim_world.metrics import gaps_across_absent

    gaps = np.full((5, 2), 0.3)
    assert gaps_across_absent(gaps, np.ones((5, 3), dtype=bool), [1, 2, 3], (0.2, 0.5)) == {}
