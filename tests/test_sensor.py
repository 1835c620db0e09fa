"""The IR sensor model: footprint geometry, levels across the tape, ADC quantisation and noise."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_world.sensor import (
    AdcLevels,
    adc_reading,
    disk_fraction_below,
    footprint_level,
    sample_adc,
)

R = 0.0025
WB = WT = 0.05
LEVELS = AdcLevels()

radii = st.floats(1e-4, 0.1)
fractions_of_r = st.floats(-2.0, 2.0)


def test_disk_fraction_at_the_rim_and_centre():
    np.testing.assert_array_equal(disk_fraction_below([-R, 0.0, R], R), [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(disk_fraction_below([-1.0, 1.0], R), [0.0, 1.0])


def test_disk_fraction_matches_segment_area():
    # Area below u = r/2: r²·(π − acos(1/2)) + (r/2)·√(r² − r²/4), a closed form.
    r = 2.0
    area = r * r * (math.pi - math.acos(0.5)) + 0.5 * r * math.sqrt(r * r - r * r / 4)
    assert disk_fraction_below(r / 2, r) == pytest.approx(area / (math.pi * r * r), rel=1e-12)


@given(u=fractions_of_r, r=radii)
def test_disk_fraction_is_symmetric(u, r):
    total = disk_fraction_below(u * r, r) + disk_fraction_below(-u * r, r)
    assert total == pytest.approx(1.0, abs=1e-12)


@given(u1=fractions_of_r, u2=fractions_of_r, r=radii)
def test_disk_fraction_is_monotone(u1, u2, r):
    lo, hi = sorted((u1, u2))
    assert disk_fraction_below(lo * r, r) <= disk_fraction_below(hi * r, r)


def test_disk_fraction_rejects_bad_radius():
    with pytest.raises(ValueError, match="radius_m must be > 0"):
        disk_fraction_below(0.0, 0.0)


def _level(s):
    return footprint_level(s, R, WB, WT, LEVELS)


def test_footprint_level_is_pure_away_from_edges():
    s = np.array([-0.3, -WB - R, -WB + R, -0.03, -R, R, 0.02, WT - R, WT + R, 0.4])
    expected = [400, 400, 250, 250, 250, 800, 800, 800, 400, 400]
    np.testing.assert_array_equal(_level(s), expected)


def test_footprint_level_at_the_edge_is_the_midpoint():
    assert _level(0.0) == (LEVELS.black + LEVELS.teal) / 2


def test_footprint_level_rises_across_the_edge():
    s = np.linspace(-WB + R, WT - R, 2001)
    level = _level(s)
    assert np.all(np.diff(level) >= 0.0)
    across = (s > -R) & (s < R)
    assert np.all(np.diff(level[across]) > 0.0)


def test_footprint_level_matches_numerical_integration():
    # Reference: mean of the surface levels over a fine grid of points in the disk.
    g = np.linspace(-R, R, 801)
    x, y = np.meshgrid(g, g)
    in_disk = x * x + y * y <= R * R
    for s in (-WB - 0.5 * R, -0.7 * R, 0.3 * R, WT - 0.2 * R):
        sp = s + x[in_disk]
        surface = np.select(
            [sp < -WB, sp < 0.0, sp < WT], [LEVELS.grey, LEVELS.black, LEVELS.teal], LEVELS.grey
        )
        assert _level(s) == pytest.approx(surface.mean(), abs=0.5)


def test_footprint_level_is_vectorized_over_radius():
    level = footprint_level(np.zeros(3), np.array([0.001, 0.002, 0.003]), WB, WT, LEVELS)
    np.testing.assert_array_equal(level, [525.0, 525.0, 525.0])


levels_st = st.floats(-5000.0, 5000.0)


@given(
    level=st.lists(levels_st, min_size=1, max_size=20),
    noise_std=st.floats(0.0, 500.0),
    spike_prob=st.floats(0.0, 1.0),
    amplitude=st.floats(0.0, 1000.0),
    gain=st.floats(0.5, 1.5),
    offset=st.floats(-200.0, 200.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_sample_adc_is_integer_in_range(
    level, noise_std, spike_prob, amplitude, gain, offset, seed
):
    rng = np.random.default_rng(seed)
    z = sample_adc(np.array(level), rng, noise_std, spike_prob, amplitude, gain, offset)
    assert z.dtype == np.float64 and z.shape == (len(level),)
    assert np.all((z >= 0.0) & (z <= 1023.0))
    np.testing.assert_array_equal(z, np.round(z))


def test_noise_free_reading_is_rounded_calibrated_level():
    level = np.array([250.0, 400.2, 525.5, 800.0, 2000.0, -10.0])
    gain = np.array([1.0, 0.9, 1.0, 1.1, 1.0, 1.0])
    offset = np.array([0.0, 10.0, 0.0, -20.0, 0.0, 0.0])
    z = sample_adc(level, np.random.default_rng(0), 0.0, 0.0, 300.0, gain, offset)
    expected = [
        min(max(round(g * v + o), 0), 1023) for v, g, o in zip(level, gain, offset, strict=True)
    ]
    np.testing.assert_array_equal(z, expected)


def test_spike_frequency_and_sign():
    n = 100_000
    z = sample_adc(np.full(n, 400.0), np.random.default_rng(12345), 0.0, 0.03, 300.0, 1.0, 0.0)
    spikes = z != 400.0
    sigma = math.sqrt(n * 0.03 * 0.97)
    assert abs(spikes.sum() - 0.03 * n) < 4 * sigma
    assert set(np.unique(z)) == {100.0, 400.0, 700.0}
    assert abs(np.mean(z[spikes] > 400.0) - 0.5) < 0.05


def test_noise_has_the_given_spread():
    z = sample_adc(np.full(50_000, 500.0), np.random.default_rng(5), 40.0, 0.0, 0.0, 1.0, 0.0)
    assert np.std(z) == pytest.approx(40.0, rel=0.02)
    assert np.mean(z) == pytest.approx(500.0, abs=1.0)


def test_sample_adc_draws_normal_then_spike_then_sign():
    level = np.array([300.0, 500.0, 700.0])
    args = (25.0, 0.4, 200.0, np.array([1.0, 0.95, 1.05]), 3.0)
    z = sample_adc(level, np.random.default_rng(9), *args)
    rng = np.random.default_rng(9)
    normal, spike_u, sign_u = rng.standard_normal(3), rng.random(3), rng.random(3)
    np.testing.assert_array_equal(z, adc_reading(level, normal, spike_u, sign_u, *args))
    again = sample_adc(level, np.random.default_rng(9), *args)
    np.testing.assert_array_equal(z, again)


def test_adc_reading_spike_rule():
    z = adc_reading(
        np.full(4, 400.0),
        normal=np.zeros(4),
        spike_u=np.array([0.01, 0.01, 0.5, 0.5]),
        sign_u=np.array([0.2, 0.8, 0.2, 0.8]),
        noise_std=10.0,
        spike_prob=0.05,
        spike_amplitude=300.0,
        adc_gain=1.0,
        adc_offset=0.0,
    )
    np.testing.assert_array_equal(z, [100.0, 700.0, 400.0, 400.0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"noise_std": -1.0}, "noise_std"),
        ({"spike_prob": 1.5}, "spike_prob"),
        ({"spike_amplitude": -3.0}, "spike_amplitude"),
    ],
)
def test_sample_adc_rejects_bad_noise(kwargs, match):
    params = {"noise_std": 1.0, "spike_prob": 0.1, "spike_amplitude": 10.0} | kwargs
    with pytest.raises(ValueError, match=match):
        sample_adc(np.zeros(2), np.random.default_rng(0), adc_gain=1.0, adc_offset=0.0, **params)
