"""Delay compensation (thesis Eq. 2.7-2.19) on discrete plants simulated here, with exact answers.

The plant of Eq. 2.7 is the first-order lag x_m^{i+1} = x_m^i + (g x_c^{i+1} - x_m^i) / alpha_true
(g = 1: no gain error). With x_c^{i+1} = k [a x_t^{i+1} - (a - 1) x_t^i] (Eq. 2.11, a = alpha) and
a = alpha_true the error obeys e^{i+1} = (1 - 1/a) e^i + (g k - 1) [x_t^{i+1} - (1 - 1/a) x_t^i], so:

* inverse compensation (k = 1, a = alpha_true, g = 1) is exact for any target once x_m^0 = x_t^0,
  and an initial error decays exactly as (1 - 1/alpha)^i;
* a pure gain error is removed by k = 1/g, i.e. dk = 1/g - k_est;
* a pure lag (alpha_true > alpha_es) is removed by d_alpha = alpha_true - alpha_es.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtahs.config import CompensationConfig
from rtahs.control.compensation import compensate, new_compensators, update_indicators

from .helpers import DT

UNIT_M = CompensationConfig().indicator_unit_m  # the default indicator unit (2 mm)


def drive_first_order_plant(target: np.ndarray, method: str, alpha_true: float, gain: float = 1.0,
                            alpha_es: float = 9.0, measured_start: float | None = None):
    """Run ``compensate`` against the Eq. 2.7 plant; returns measured, d_alpha and d_k per tick."""
    states = new_compensators(CompensationConfig(method=method, alpha=alpha_es), DT, 1)
    c = states[0]  # a view: compensate updates the record in place
    n = target.size - 1
    measured = np.empty(n + 1)
    measured[0] = target[0] if measured_start is None else measured_start
    d_alpha = np.empty(n)
    d_k = np.empty(n)
    for i in range(n):
        command = compensate(c, target[i + 1], target[i], measured[i])
        measured[i + 1] = measured[i] + (gain * command - measured[i]) / alpha_true  # Eq. 2.7
        d_alpha[i] = c["d_alpha"]
        d_k[i] = c["d_k"]
    return measured, d_alpha, d_k


def sine(frequency_hz: float, amplitude_m: float, duration_s: float) -> np.ndarray:
    return amplitude_m * np.sin(2 * math.pi * frequency_hz * np.arange(int(round(duration_s / DT)) + 1) * DT)


# --- inverse compensation (Chen & Ricles 2009, Eq. 2.10) ------------------------------------------

@pytest.mark.parametrize("alpha", [2.0, 9.0, 23.5])
def test_inverse_compensation_is_exact_on_the_first_order_plant(alpha):
    rng = np.random.default_rng(7)
    n = 3000
    # an arbitrary target: a random walk plus a chirp plus steps, nothing smooth about it
    target = 1e-3 * np.cumsum(rng.standard_normal(n + 1)) + 0.01 * np.sin(np.linspace(0, 40, n + 1) ** 1.5)
    target[1000:] += 0.003
    measured, d_alpha, d_k = drive_first_order_plant(target, "inverse", alpha_true=alpha, alpha_es=alpha)
    scale = np.abs(target).max()
    np.testing.assert_allclose(measured, target, rtol=0, atol=1e-12 * scale)
    assert np.all(d_alpha == 0.0) and np.all(d_k == 0.0)  # inverse never adapts


def test_inverse_compensation_initial_error_decays_geometrically():
    alpha = 9.0
    target = sine(2.0, 0.01, 1.0)
    measured, _, _ = drive_first_order_plant(target, "inverse", alpha_true=alpha, alpha_es=alpha, measured_start=0.002)
    expected_error = 0.002 * (1 - 1 / alpha) ** np.arange(target.size)
    np.testing.assert_allclose(measured - target, expected_error, rtol=1e-9, atol=1e-15)


def test_no_compensation_is_the_plain_lag():
    target = sine(2.0, 0.01, 1.0)
    measured, _, _ = drive_first_order_plant(target, "none", alpha_true=9.0)
    # x_c = x_t^{i+1}: the plant is the plain first-order lag of the target
    expected = np.empty_like(target)
    expected[0] = target[0]
    for i in range(target.size - 1):
        expected[i + 1] = expected[i] + (target[i + 1] - expected[i]) / 9.0
    np.testing.assert_array_equal(measured, expected)


# --- Improved AIC (Chen et al. 2012, Eq. 2.11-2.15) -----------------------------------------------

def test_improved_aic_removes_a_pure_gain_error():
    gain = 1.1
    target = sine(2.0, 0.01, 20.0)
    measured, d_alpha, d_k = drive_first_order_plant(target, "improved_aic", alpha_true=9.0, gain=gain)
    k_est = CompensationConfig().k_est
    assert d_k[-1] == pytest.approx(1 / gain - k_est, rel=0.01)  # -0.0909
    assert abs(d_alpha[-1]) < 0.01  # the lag was right all along
    error = np.abs(measured - target)
    assert error[:1000].max() > 0.05 * 0.01  # the gain error is there at first (10 % overshoot)...
    assert error[-1000:].max() < 1e-3 * 0.01  # ...and gone after 20 s
    # still closing in (the integral term's slow tail): the distance to 1/g - k_est shrinks
    distance = np.abs(d_k - (1 / gain - k_est))
    assert distance[-1] < 0.5 * distance[len(d_k) // 2]


def test_improved_aic_removes_a_pure_lag():
    target = sine(2.0, 0.01, 20.0)
    measured, d_alpha, d_k = drive_first_order_plant(target, "improved_aic", alpha_true=10.5, alpha_es=9.0)
    assert d_alpha[-1] == pytest.approx(1.5, rel=0.05)
    assert abs(d_k[-1]) < 2e-3  # no gain error to correct
    error = np.abs(measured - target)
    assert error[:1000].max() > 0.01 * 0.01
    assert error[-1000:].max() < 1e-3 * 0.01


def test_aic_adapts_alpha_only():
    target = sine(2.0, 0.01, 20.0)
    measured, d_alpha, d_k = drive_first_order_plant(target, "aic", alpha_true=10.5, alpha_es=9.0)
    assert d_alpha[-1] == pytest.approx(1.5, rel=0.05)
    assert np.all(d_k == 0.0)
    assert np.abs(measured - target)[-1000:].max() < 1e-3 * 0.01


# --- indicator signs and magnitudes (Eq. 2.14-2.19) ------------------------------------------------

def feed_indicators(method: str, target: np.ndarray, measured: np.ndarray):
    states = new_compensators(CompensationConfig(method=method), DT, 1)
    for t, m in zip(target, measured):
        update_indicators(states[0], t, m)
    return states[0]


@pytest.mark.parametrize("lag_s", [0.004, -0.004])
def test_tracking_indicator_sign_and_size(lag_s):
    """Sum(t0 m1 - t1 m0) = N a^2 sin(theta) sin(phi) exactly for sampled sines with lag phi.

    (t = a sin(theta k), m = a sin(theta k - phi): every step adds a^2 sin(theta) sin(phi).)
    A lagging measurement (phi > 0) gives TI > 0 and raises alpha; a leading one lowers it.
    """
    frequency_hz, amplitude_m, n_cycles = 2.0, 0.01, 4
    theta = 2 * math.pi * frequency_hz * DT
    phi = 2 * math.pi * frequency_hz * lag_s
    k = np.arange(int(round(n_cycles / frequency_hz / DT)) + 1)
    target = amplitude_m * np.sin(theta * k)
    measured = amplitude_m * np.sin(theta * k - phi)
    c = feed_indicators("improved_aic", target, measured)
    n_steps = k.size - 1  # the first sample only primes the indicators
    a = amplitude_m / UNIT_M
    tracking = 0.5 * (c["area_a"] - c["area_ta"])  # Eq. 2.14
    assert tracking == pytest.approx(0.5 * n_steps * a**2 * math.sin(theta) * math.sin(phi), rel=1e-9)
    # per cycle that is ~ pi a^2 sin(phi) (sin(theta)/theta -> 1)
    assert tracking / n_cycles == pytest.approx(math.pi * a**2 * math.sin(phi), rel=1e-3)
    assert np.sign(tracking) == np.sign(lag_s)
    assert np.sign(c["d_alpha"]) == np.sign(lag_s)  # lag -> alpha increases
    # equal amplitudes over whole cycles: no amplitude indicator (dk keeps its integral term of
    # the within-cycle excursions of B - TB, so it is not asserted here)
    assert abs(c["area_b"] - c["area_tb"]) < 1e-9 * c["area_tb"]


@pytest.mark.parametrize("ratio", [1.2, 0.8])
def test_amplitude_indicator_sign_and_size(ratio):
    """B / TB is (measured / target)^2 exactly for m = ratio * t; an overshoot lowers k."""
    frequency_hz, amplitude_m = 2.0, 0.01
    k = np.arange(int(round(2 / frequency_hz / DT)) + 1)
    target = amplitude_m * np.sin(2 * math.pi * frequency_hz * DT * k)
    c = feed_indicators("improved_aic", target, ratio * target)
    assert c["area_b"] / c["area_tb"] == pytest.approx(ratio**2, rel=1e-12)
    amplitude_indicator = 0.5 * (c["area_b"] - c["area_tb"])  # Eq. 2.15
    assert np.sign(amplitude_indicator) == np.sign(ratio - 1)  # AI > 0 when the motor overshoots
    assert np.sign(c["d_k"]) == -np.sign(ratio - 1)  # and then k decreases
    assert c["area_a"] - c["area_ta"] == pytest.approx(0.0, abs=1e-12 * c["area_tb"])  # in phase: no TI
    assert c["d_alpha"] == pytest.approx(0.0, abs=1e-12)


def test_indicator_unit_scales_the_adaptation_as_unit_squared():
    """TI and AI are areas: halving indicator_unit_m multiplies them by four."""
    k = np.arange(501)
    target = 0.01 * np.sin(2 * math.pi * 2.0 * DT * k)
    measured = 1.1 * 0.01 * np.sin(2 * math.pi * 2.0 * DT * k - 0.1)
    values = []
    for unit in (2e-3, 1e-3):
        states = new_compensators(CompensationConfig(indicator_unit_m=unit), DT, 1)
        for t, m in zip(target, measured):
            update_indicators(states[0], t, m)
        values.append((states[0]["area_a"] - states[0]["area_ta"], states[0]["area_b"] - states[0]["area_tb"]))
    assert values[1][0] == pytest.approx(4 * values[0][0], rel=1e-12)
    assert values[1][1] == pytest.approx(4 * values[0][1], rel=1e-12)
