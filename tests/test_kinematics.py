"""The car's bicycle model and its steering servo (sim_world/kinematics.py), as units.

References are written out here from the formulas (ψ̇ = v·tan δ / L, δ = atan(L·ω/v)), not
taken from the compiled kernels the module wraps.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_world.kinematics import CarPhysics, bicycle_step, slew, steer_for_turn_rate

PHYSICS = CarPhysics()
L = PHYSICS.wheelbase_m


@pytest.mark.parametrize("omega", [-2.0, -0.5, 0.0, 0.3, 1.5])
@pytest.mark.parametrize("v", [0.1, 0.3, 0.48])
def test_steer_angle_turns_at_the_asked_rate(omega, v):
    delta = steer_for_turn_rate(omega, v, PHYSICS)
    expected = math.atan(L * omega / v)
    if abs(expected) <= PHYSICS.max_steer_rad:
        assert delta == pytest.approx(expected, abs=1e-12)
        assert v * math.tan(delta) / L == pytest.approx(omega, abs=1e-9)
    else:
        assert delta == pytest.approx(math.copysign(PHYSICS.max_steer_rad, omega))


def test_steer_angle_is_clipped_and_odd():
    deltas = steer_for_turn_rate(np.array([-50.0, -3.0, 3.0, 50.0]), 0.3, PHYSICS)
    assert np.all(np.abs(deltas) <= PHYSICS.max_steer_rad + 1e-12)
    assert deltas[0] == pytest.approx(-deltas[3]) and deltas[1] == pytest.approx(-deltas[2])
    assert deltas[3] == pytest.approx(PHYSICS.max_steer_rad)


def test_standstill_keeps_the_angle_of_a_slow_roll():
    at_rest = steer_for_turn_rate(1.0, 0.0, PHYSICS)
    assert at_rest == pytest.approx(steer_for_turn_rate(1.0, 0.1, PHYSICS))
    assert math.isfinite(at_rest)


def test_slew_moves_at_most_its_rate_and_lands_on_the_target():
    current = np.array([0.0, 0.0, 0.5, -0.2])
    target = np.array([1.0, -1.0, 0.52, -0.2])
    moved = slew(current, target, 0.1)
    assert np.allclose(moved, [0.1, -0.1, 0.52, -0.2])
    assert np.all(np.abs(moved - current) <= 0.1 + 1e-12)


def test_straight_step_moves_along_the_heading():
    x, y, psi = bicycle_step(1.0, 2.0, math.pi / 6, 0.0, 0.3, 0.5, L)
    assert (x, y) == pytest.approx((1.0 + 0.15 * math.cos(math.pi / 6), 2.0 + 0.075))
    assert psi == pytest.approx(math.pi / 6)


@pytest.mark.parametrize("delta", [0.2, -0.4, PHYSICS.max_steer_rad])
def test_constant_steer_drives_an_exact_arc(delta):
    v, radius = 0.3, L / math.tan(abs(delta))
    # The centre of the turn is one radius to the side the wheel points (heading 0 at the origin).
    centre = np.array([0.0, math.copysign(radius, delta)])
    one = bicycle_step(0.0, 0.0, 0.0, delta, v, 0.4, L)
    x, y, psi = 0.0, 0.0, 0.0
    for _ in range(40):
        x, y, psi = bicycle_step(x, y, psi, delta, v, 0.01, L)
    assert (x, y, psi) == pytest.approx(one, abs=1e-12)  # the step size does not bend the path
    assert psi == pytest.approx(v * math.tan(delta) / L * 0.4)
    assert np.hypot(x - centre[0], y - centre[1]) == pytest.approx(radius, rel=1e-9)


def test_a_full_circle_comes_back():
    delta, v = 0.3, 0.25
    period_s = 2 * math.pi * L / math.tan(delta) / v
    x, y, psi = bicycle_step(0.5, -0.5, 1.0, delta, v, period_s, L)
    assert (x, y) == pytest.approx((0.5, -0.5), abs=1e-9)
    assert math.remainder(psi - 1.0, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_steps_broadcast_over_cars():
    zeros, steer = np.zeros(3), np.array([0.0, 0.2, -0.2])
    x, y, psi = bicycle_step(zeros, zeros, zeros, steer, 0.3, 0.1, L)
    assert x.shape == y.shape == psi.shape == (3,)
    assert y[1] == pytest.approx(-y[2]) and y[0] == 0.0
