"""The pre-filter (eqs. 5–6) and the CUSUM pair (eqs. 3–4) against values worked by hand."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vehicle_agent.cusum import BLACK, TEAL, UNKNOWN, Cusum, cusum_lower_step, cusum_upper_step
from vehicle_agent.prefilter import PreFilter, prefilter_step


def test_prefilter_step_by_hand():
    # ẑ = 500, z = 800, G = 0.7: Inn = 300, ẑ' = 500 + 210 = 710
    assert prefilter_step(500.0, 800.0, 0.7) == pytest.approx(710.0)
    # then z = 200: Inn = −510, ẑ'' = 710 − 357 = 353
    assert prefilter_step(710.0, 200.0, 0.7) == pytest.approx(353.0)


def test_prefilter_class_equals_pure_function():
    rng = np.random.default_rng(3)
    z = rng.uniform(0, 1023, size=200)
    f = PreFilter(0.4)
    by_class = [f.step([v])[0] for v in z]
    z_hat = z[0]
    by_function = [z_hat]
    for v in z[1:]:
        z_hat = prefilter_step(z_hat, v, 0.4)
        by_function.append(z_hat)
    np.testing.assert_array_equal(by_class, by_function)


def test_prefilter_variance_on_white_noise():
    rng = np.random.default_rng(5)
    f = PreFilter(0.7)
    out = np.array([f.step([v])[0] for v in rng.normal(0, 100, 20000)])
    assert np.var(out[100:]) == pytest.approx(0.7 / 1.3 * 100**2, rel=0.05)


def test_cusum_sums_by_hand():
    # B = 525, c_u = c_l = 40
    u = cusum_upper_step(0.0, 600.0, 525.0, 40.0)  # 600 − 525 − 40 = 35
    assert u == pytest.approx(35.0)
    assert cusum_upper_step(u, 560.0, 525.0, 40.0) == pytest.approx(30.0)  # 35 − 5
    assert cusum_upper_step(30.0, 400.0, 525.0, 40.0) == 0.0  # max(0, −135)
    low = cusum_lower_step(0.0, 450.0, 525.0, 40.0)  # 450 − 525 + 40 = −35
    assert low == pytest.approx(-35.0)
    assert cusum_lower_step(low, 500.0, 525.0, 40.0) == pytest.approx(-20.0)  # −35 + 15
    assert cusum_lower_step(-20.0, 700.0, 525.0, 40.0) == 0.0


def test_cusum_declares_flips_and_resets():
    c = Cusum(threshold_b=525, drift_up=40, drift_low=40, flip_threshold=50)
    assert c.side[0] == UNKNOWN
    # 300: L = 300 − 485 = −185 < −50: black declared, sums reset
    assert c.step([300.0])[0]
    assert c.side[0] == BLACK and c.upper[0] == 0.0 and c.lower[0] == 0.0
    # 600: U = 35, not yet; 600: U = 70 > 50 → teal
    assert not c.step([600.0])[0]
    assert c.upper[0] == pytest.approx(35.0)
    assert c.step([600.0])[0]
    assert c.side[0] == TEAL and c.upper[0] == 0.0
    # on teal a large U changes nothing
    assert not c.step([900.0])[0]
    assert c.side[0] == TEAL


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0, 1023), min_size=1, max_size=300), st.floats(0, 200), st.floats(1, 300))
def test_cusum_sums_keep_their_signs(samples, drift, h):
    c = Cusum(525.0, drift, drift, h)
    for z in samples:
        c.step([z])
        assert c.upper[0] >= 0.0
        assert c.lower[0] <= 0.0


def test_cusum_vectorized_equals_one_at_a_time():
    rng = np.random.default_rng(9)
    z = rng.uniform(0, 1023, size=(300, 5))
    batch = Cusum(525, 60, 60, 80, n_cars=5)
    singles = [Cusum(525, 60, 60, 80) for _ in range(5)]
    for row in z:
        flips = batch.step(row)
        for i, c in enumerate(singles):
            assert c.step([row[i]])[0] == flips[i]
    np.testing.assert_array_equal(batch.upper, [c.upper[0] for c in singles])
    np.testing.assert_array_equal(batch.side, [c.side[0] for c in singles])
