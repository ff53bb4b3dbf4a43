"""Sine fit at a known frequency; delay and gain between two sines (thesis Fig 3.6)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtahs.analysis import delay_and_ratio, fit_sine

FS_HZ = 500.0
T_S = np.arange(0.0, 4.0, 1.0 / FS_HZ)


def test_fit_sine_recovers_amplitude_phase_offset():
    x = 0.012 * np.sin(2 * np.pi * 3.0 * T_S + 0.7) - 0.004
    fit = fit_sine(T_S, x, 3.0)
    assert fit.amplitude == pytest.approx(0.012, rel=1e-10)
    assert fit.phase_rad == pytest.approx(0.7, abs=1e-10)
    assert fit.offset == pytest.approx(-0.004, abs=1e-12)


def test_fit_sine_cosine_is_phase_half_pi():
    fit = fit_sine(T_S, 2.0 * np.cos(2 * np.pi * 1.5 * T_S), 1.5)
    assert fit.amplitude == pytest.approx(2.0)
    assert fit.phase_rad == pytest.approx(np.pi / 2)


def test_fit_sine_works_on_a_fraction_of_a_period_and_uneven_times():
    t = np.sort(np.random.default_rng(0).uniform(0.0, 0.3, 200))  # 0.3 of a 1 Hz period
    fit = fit_sine(t, 5.0 * np.sin(2 * np.pi * t - 2.0) + 1.0, 1.0)
    assert (fit.amplitude, fit.phase_rad, fit.offset) == pytest.approx((5.0, -2.0, 1.0), abs=1e-8)


@pytest.mark.parametrize(
    ("frequency_hz", "delay_ms", "gain"),
    [(1.0, 18.27, 1.0), (5.0, 18.27, 0.93), (10.0, 3.0, 1.05), (2.0, -4.0, 0.5)],
)
def test_delay_and_ratio_exact(frequency_hz, delay_ms, gain):
    w = 2 * np.pi * frequency_hz
    target = 0.01 * np.sin(w * T_S) + 0.002
    measured = gain * 0.01 * np.sin(w * (T_S - delay_ms / 1000.0)) - 0.001
    got_delay_ms, ratio = delay_and_ratio(T_S, target, measured, frequency_hz)
    assert got_delay_ms == pytest.approx(delay_ms, abs=1e-9)  # positive when measured lags
    assert ratio == pytest.approx(gain, rel=1e-10)


def test_delay_is_wrapped_to_half_a_period():
    # a lag of 0.7 T at 2 Hz (350 ms) is the same sine as a lead of 0.3 T (-150 ms)
    w = 2 * np.pi * 2.0
    delay_ms, _ = delay_and_ratio(T_S, np.sin(w * T_S), np.sin(w * (T_S - 0.35)), 2.0)
    assert delay_ms == pytest.approx(-150.0, abs=1e-8)
    # exactly half a period lands on +T/2 (the closed end of (-T/2, T/2])
    delay_ms, ratio = delay_and_ratio(T_S, np.sin(w * T_S), -np.sin(w * T_S), 2.0)
    assert delay_ms == pytest.approx(250.0, abs=1e-8)
    assert ratio == pytest.approx(1.0)


def test_delay_and_ratio_with_noise():
    # 8 s at 500 Hz, noise 1 % of the amplitude: each fit's phase standard error is
    # sigma / (A sqrt(N / 2)) = 0.01 / sqrt(2000) = 2.2e-4 rad; for the difference of two fits
    # 3.2e-4 rad = 0.052 ms at 1 Hz, and 3.1e-4 on the ratio (400 seeds: 0.0515 ms, 3.2e-4)
    t = np.arange(0.0, 8.0, 1.0 / FS_HZ)
    rng = np.random.default_rng(42)
    w = 2 * np.pi * 1.0
    target = np.sin(w * t) + 0.01 * rng.standard_normal(t.size)
    measured = 0.95 * np.sin(w * (t - 0.01827)) + 0.01 * rng.standard_normal(t.size)
    delay_ms, ratio = delay_and_ratio(t, target, measured, 1.0)
    assert delay_ms == pytest.approx(18.27, abs=0.25)  # 5 standard errors
    assert ratio == pytest.approx(0.95, abs=0.0016)  # 5 standard errors


@settings(max_examples=50, deadline=None)
@given(
    frequency_hz=st.floats(0.1, 20.0),
    delay_fraction=st.floats(-0.49, 0.49),
    gain=st.floats(0.1, 10.0),
    phase_rad=st.floats(-np.pi, np.pi),
)
def test_delay_and_ratio_property(frequency_hz, delay_fraction, gain, phase_rad):
    delay_s = delay_fraction / frequency_hz
    w = 2 * np.pi * frequency_hz
    t = np.arange(0.0, 2.0, 1.0 / FS_HZ)
    target = np.sin(w * t + phase_rad)
    measured = gain * np.sin(w * (t - delay_s) + phase_rad)
    delay_ms, ratio = delay_and_ratio(t, target, measured, frequency_hz)
    assert delay_ms == pytest.approx(delay_s * 1000.0, abs=1e-6 / frequency_hz)
    assert ratio == pytest.approx(gain, rel=1e-8)


def test_zero_target_raises():
    with pytest.raises(ValueError, match="no sine component"):
        delay_and_ratio(T_S, np.zeros(T_S.size), np.sin(T_S), 1.0)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="equal in length"):
        fit_sine(T_S, np.zeros(10), 1.0)
    with pytest.raises(ValueError, match="positive"):
        fit_sine(T_S, np.zeros(T_S.size), 0.0)
