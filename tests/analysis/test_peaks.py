"""``rtahs.analysis.peaks.find_peaks`` gives ``scipy.signal.find_peaks``'s peaks, index for index."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from rtahs.analysis.peaks import find_peaks


def scipy_peaks(x, height, distance):
    return signal.find_peaks(x, height=height, distance=distance)[0]


def test_plateaus_edges_and_nan():
    x = np.array([1.0, 1.0, 0.0, 2.0, 2.0, 2.0, 2.0, 1.0, 3.0, np.nan, 0.0, 1.0, 1.0, 0.5, 5.0, 5.0])
    expected = scipy_peaks(x, None, None)
    assert find_peaks(x).tolist() == expected.tolist() == [4, 11]  # plateau middles rounded down; no peak at an edge
    assert find_peaks(x, height=1.5).tolist() == [4]


def test_distance_ties_in_scipys_order():
    x = np.zeros(60)
    x[[5, 9, 13, 17, 30, 33, 50]] = [1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 1.0]  # equal heights closer than the distance
    for distance in (1, 3, 4, 5, 7.5, 20):
        assert find_peaks(x, height=0.0, distance=distance).tolist() == scipy_peaks(x, 0.0, distance).tolist()


@pytest.mark.parametrize("noise", [0.0, 1e-6, 1e-4])
def test_a_quantised_noisy_decay(noise):
    t = np.arange(0.0, 60.0, 0.002)
    x = 0.01 * np.exp(-0.05 * t) * np.cos(2 * np.pi * 3.0 * t) + noise * np.random.default_rng(3).standard_normal(t.size)
    x = np.round(x / 1e-6) * 1e-6  # the encoder's counts: plateaus everywhere near the peaks
    distance = int(0.7 * 500 / 3.0)
    assert find_peaks(x, height=0.0, distance=distance).tolist() == scipy_peaks(x, 0.0, distance).tolist()


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(-3, 3), min_size=0, max_size=80), st.one_of(st.none(), st.integers(-1, 2)),
       st.one_of(st.none(), st.floats(1.0, 12.0)))
def test_any_small_integer_record(values, height, distance):
    x = np.array(values, dtype=float)  # small integers: many plateaus and ties
    assert find_peaks(x, height, distance).tolist() == scipy_peaks(x, height, distance).tolist()


def test_bad_distance():
    with pytest.raises(ValueError, match="distance"):
        find_peaks(np.zeros(5), distance=0.5)
