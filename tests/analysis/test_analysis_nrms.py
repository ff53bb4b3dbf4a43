"""NRMS (thesis Eq. 3.2) against the analytic value for a delayed sine."""

import numpy as np
import pytest

from rtahs.analysis import nrms_pct, pure_delay_nrms

FS_HZ = 500.0


@pytest.mark.parametrize(
    ("frequency_hz", "delay_s"), [(1.0, 0.01827), (2.7, 0.01827), (5.0, 0.002), (0.3, 0.1)]
)
def test_delayed_sine_matches_analytic_nrms(frequency_hz, delay_s):
    t = np.arange(10_000) / FS_HZ  # 20 s: a whole number of periods at every frequency here
    assert (frequency_hz * 20.0) % 1.0 == pytest.approx(0.0, abs=1e-9)
    target = np.sin(2 * np.pi * frequency_hz * t)
    measured = np.sin(2 * np.pi * frequency_hz * (t - delay_s))
    expected_pct = 100.0 * 2.0 * abs(np.sin(np.pi * frequency_hz * delay_s))
    # over whole periods the discrete sums are exact: only rounding separates the two
    assert nrms_pct(target, measured) == pytest.approx(expected_pct, rel=1e-9)
    assert pure_delay_nrms(frequency_hz, delay_s) * 100.0 == pytest.approx(expected_pct, rel=1e-12)


def test_pure_delay_nrms_hand_values():
    assert pure_delay_nrms(1.0, 0.01827) == pytest.approx(2 * np.sin(np.pi * 0.01827), rel=1e-12)
    assert pure_delay_nrms(1.0, 0.01827) == pytest.approx(0.11473, abs=1e-5)
    assert pure_delay_nrms(10.0, 0.05) == pytest.approx(2.0)  # half a period: the error doubles the signal
    assert pure_delay_nrms(10.0, 0.1) == pytest.approx(0.0, abs=1e-12)  # a whole period
    assert pure_delay_nrms(3.0, -0.01) == pure_delay_nrms(3.0, 0.01)


def test_hand_example():
    # errors (0, 1, -1) against (1, 2, 2): sqrt(2 / 9) = 47.14 %
    assert nrms_pct([1.0, 2.0, 2.0], [1.0, 1.0, 3.0]) == pytest.approx(100 * np.sqrt(2 / 9))


def test_normalised_by_target_not_measured():
    assert nrms_pct([1.0, 1.0], [0.0, 0.0]) == pytest.approx(100.0)
    assert nrms_pct([2.0, 2.0], [1.0, 1.0]) == pytest.approx(50.0)


def test_identical_signals_give_zero():
    x = np.sin(np.linspace(0, 30, 1000))
    assert nrms_pct(x, x.copy()) == 0.0


def test_zero_target_raises():
    with pytest.raises(ValueError, match="zero"):
        nrms_pct(np.zeros(10), np.ones(10))


def test_length_mismatch_raises():
    with pytest.raises(ValueError, match="differ"):
        nrms_pct(np.ones(10), np.ones(9))


def test_non_finite_raises():
    with pytest.raises(ValueError, match="finite"):
        nrms_pct([1.0, np.nan], [1.0, 1.0])
