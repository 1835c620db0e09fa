"""The steering laws (eqs. 1–2) in tidemark's sign convention."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vehicle_agent.steering import (
    arc_turn_rate,
    bang_bang_turn,
    crossing_turn,
    improved_turn,
    wrap_angle,
)

THETA = np.deg2rad(10.0)


def test_bang_bang_by_hand():
    assert bang_bang_turn(+1, THETA) == pytest.approx(-THETA)  # teal: clockwise
    assert bang_bang_turn(-1, THETA) == pytest.approx(+THETA)  # black: counter-clockwise


@given(st.sampled_from([-1, 1]), st.floats(0.01, 1.5), st.floats(0.1, 5.0))
def test_improved_with_zero_elapsed_time_is_bang_bang(side, theta, omega):
    assert improved_turn(side, 0.0, omega, theta) == bang_bang_turn(side, theta)


def test_improved_by_hand():
    # entering teal Δt = 0.5 s after leaving it, at ω = 2 rad/s: α = 0.5 rad
    assert improved_turn(+1, 0.5, 2.0, THETA) == pytest.approx(-(0.5 + THETA))
    assert improved_turn(-1, 0.5, 2.0, THETA) == pytest.approx(+(0.5 + THETA))
    assert improved_turn(+1, 0.5, 2.0, THETA) == crossing_turn(+1, 0.5, THETA)


def test_crossing_turn_leaves_at_theta_ref():
    # Straight edge along +x, teal at y > 0 (the car's left). A car entering teal at 30°
    # (heading +30°) turns clockwise by 40° and heads out at −10°; one entering black at
    # −30° turns counter-clockwise to +10°.
    heading_in = np.deg2rad(30.0)
    assert heading_in + crossing_turn(+1, np.deg2rad(30), THETA) == pytest.approx(-THETA)
    assert -heading_in + crossing_turn(-1, np.deg2rad(30), THETA) == pytest.approx(+THETA)


def test_arc_direction_and_wrap():
    assert arc_turn_rate(+1, 2.0) == -2.0
    assert arc_turn_rate(-1, 2.0) == 2.0
    assert wrap_angle(3 * np.pi / 2) == pytest.approx(-np.pi / 2)
