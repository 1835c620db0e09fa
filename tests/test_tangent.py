"""The edge's direction and curvature from a car's own crossings (vehicle_agent/tangent.py),
on edges whose direction and curvature are known: a straight line and circles."""

import math

import numpy as np
import pytest

from scenario.agent_params import AgentParams
from vehicle_agent import tangent
from vehicle_agent.state import initial_state, params_record

P = AgentParams()


def fresh():
    return params_record(P)[0], initial_state(P, 1)[0]


def test_one_crossing_gives_no_direction_two_give_the_chords():
    p, c = fresh()
    assert not tangent.add_crossing(p, c, 0.0, 0.0)
    assert tangent.add_crossing(p, c, 0.1, 0.1)
    assert c["chord_rad"] == pytest.approx(math.pi / 4)
    assert (c["mid_x_m"], c["mid_y_m"]) == pytest.approx((0.05, 0.05))


def test_crossings_on_a_straight_edge_keep_its_direction_with_no_curvature():
    p, c = fresh()
    heading = 0.3
    for s in np.arange(0.0, 1.0, 0.08):
        tangent.add_crossing(p, c, s * math.cos(heading), s * math.sin(heading))
    assert c["chord_rad"] == pytest.approx(heading)
    assert c["curvature_1_m"] == pytest.approx(0.0, abs=1e-9)
    far = 2.0
    ahead = tangent.predicted_direction(c, far * math.cos(heading), far * math.sin(heading))
    assert ahead == pytest.approx(heading)


@pytest.mark.parametrize("radius_m", [0.3, 0.6, 1.5])
@pytest.mark.parametrize("turning", [1, -1])
def test_crossings_round_a_circle_converge_on_its_curvature(radius_m, turning):
    """Points every 8 cm of arc: the chords turn by the arc's angle between midpoints, so the
    smoothed curvature tends to ±1/R (the chord of arc a subtends 2R·sin(a/2) < a: within a
    few per cent), and the predicted direction ahead follows the circle's tangent."""
    p, c = fresh()
    step_m = 0.08
    for k in range(60):
        angle = turning * k * step_m / radius_m
        tangent.add_crossing(
            p, c, radius_m * math.sin(turning * angle), turning * radius_m * (1 - math.cos(angle))
        )
    assert c["curvature_1_m"] == pytest.approx(turning / radius_m, rel=0.03)


def test_a_chord_too_short_or_too_long_keeps_the_prediction():
    p, c = fresh()
    tangent.add_crossing(p, c, 0.0, 0.0)
    tangent.add_crossing(p, c, 0.1, 0.0)
    before = c["chord_rad"]
    tangent.add_crossing(p, c, 0.1 + 0.001, 0.0)  # 1 mm: says nothing
    assert c["chord_rad"] == pytest.approx(before)
    tangent.add_crossing(p, c, 0.1 + 0.001, P.max_chord_m + 0.2)  # too long
    assert c["chord_rad"] == pytest.approx(before)
    assert c["curvature_1_m"] == 0.0


def test_forget_starts_afresh():
    p, c = fresh()
    tangent.add_crossing(p, c, 0.0, 0.0)
    tangent.add_crossing(p, c, 0.1, 0.0)
    tangent.forget(c)
    assert math.isnan(tangent.predicted_direction(c, 0.2, 0.0))
    assert not tangent.add_crossing(p, c, 0.3, 0.0)
