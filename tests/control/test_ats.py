"""The adaptive time-series compensator (Chae, Kazemibidokhti & Ricles 2013) on plants with exact answers.

The plants are discrete and simulated here: the set point u^j (the command for time t_j) reaches
the measurement d ticks late with gain g, x_m^j = g u^{j-d}. The exact inverse u^j = x_m^{j+d}/g
in backward differences (z^-1 = 1 - dt D) is (1 - dt D)^-d / g, so the coefficients ATS
identifies are (``rtahs.control.ats``)

    a0 = 1/g,   a1 = tau/g,   a2 = tau (tau + dt)/(2 g)        (tau = d dt)

up to the third-order term: a gain error alone (d = 0) is exactly in the model class, a delay
leaves a residue of relative size (w tau)^3/6 at frequency w, which bounds the tolerances below.
"""

from __future__ import annotations

import math
from typing import get_args

import numpy as np
import pydantic
import pytest

from rtahs.config import CompensationConfig, CompensationMethod, ControllerConfig
from rtahs.control.compensation import METHOD_CODES, compensate, new_compensators

from .helpers import DT

FREQUENCIES_HZ = (0.3, 0.7, 1.1, 1.6)  # a broadband target: all three coefficients are determined


def multi_sine(duration_s: float, amplitude_m: float = 0.003, frequencies_hz=FREQUENCIES_HZ) -> np.ndarray:
    t = np.arange(int(round(duration_s / DT)) + 1) * DT
    phases = np.random.default_rng(3).uniform(0, 2 * math.pi, len(frequencies_hz))
    return sum(amplitude_m * np.sin(2 * math.pi * f * t + p) for f, p in zip(frequencies_hz, phases))


def drive_delay_plant(target: np.ndarray, delay_ticks: int, gain: float, **ats):
    """Run ATS against x_m^j = g u^{j-d}; returns measured and the coefficients (a0, a1, a2) per tick."""
    states = new_compensators(CompensationConfig(method="ats", ats=ats), DT, 1)
    c = states[0]
    n = target.size
    sent = np.full(n, target[0])  # sent[j]: the set point for t_j (at rest before the first command)
    measured = np.empty(n)
    coefficients = np.empty((n, 3))
    for i in range(n - 1):
        measured[i] = gain * sent[max(i - delay_ticks, 0)]
        sent[i + 1] = compensate(c, target[i + 1], target[i], measured[i])
        coefficients[i] = c["ats_coefficients"]
    measured[-1] = gain * sent[max(n - 1 - delay_ticks, 0)]
    coefficients[-1] = coefficients[-2]
    return measured, coefficients


def analytic(delay_ticks: int, gain: float) -> np.ndarray:
    tau = delay_ticks * DT
    return np.array([1.0, tau, tau * (tau + DT) / 2]) / gain


def third_order_residue(delay_ticks: int) -> float:
    """(w tau)^3 / 6 at the target's highest frequency: the relative size of what the model leaves."""
    return (2 * math.pi * max(FREQUENCIES_HZ) * delay_ticks * DT) ** 3 / 6


def test_method_codes_keep_their_numbers():
    """New methods are appended (ats, then pi_lead): the codes of the others (stored in compiled state) are unchanged."""
    assert get_args(CompensationMethod)[-2:] == ("ats", "pi_lead")
    assert METHOD_CODES == {"none": 0, "inverse": 1, "aic": 2, "improved_aic": 3, "ats": 4, "pi_lead": 5}


@pytest.mark.parametrize("gain", [1.1, 0.8])
def test_ats_removes_a_pure_gain_error(gain):
    """x_m = g u: a0 -> 1/g, a1 and a2 -> 0, from the rig's default start (18 ms of delay)."""
    target = multi_sine(20.0)
    measured, coefficients = drive_delay_plant(target, 0, gain)
    np.testing.assert_allclose(coefficients[-1], analytic(0, gain), rtol=0, atol=1e-9)
    error = np.abs(measured - target)
    scale = np.abs(target).max()
    assert error[:500].max() > 0.05 * scale  # the gain error (and the wrong initial delay) are there at first...
    assert error[-2000:].max() < 1e-6 * scale  # ...and gone once identified


def test_ats_removes_a_pure_delay():
    """x_m^j = u^{j-9} (18 ms), from a1 = a2 = 0: the coefficients of the backward-difference series."""
    delay = 9
    target = multi_sine(30.0)
    measured, coefficients = drive_delay_plant(target, delay, 1.0, a1_initial_s=0.0, a2_initial_s2=0.0)
    expected = analytic(delay, 1.0)
    residue = third_order_residue(delay)  # 0.001: what the three terms cannot represent
    w_tau = 2 * math.pi * max(FREQUENCIES_HZ) * delay * DT
    term_sizes = np.array([1.0, w_tau, w_tau**2 / 2])  # each term's size relative to x at the highest frequency
    # each coefficient within twice the residue, relative to its term's size (a2: 12 %, a1: 1.1 %, a0: 0.2 %)
    np.testing.assert_array_less(np.abs(coefficients[-1] / expected - 1), 2 * residue / term_sizes)
    error = np.abs(measured - target)
    scale = np.abs(target).max()
    assert error[:500].max() > 0.05 * scale  # uncompensated: 18 ms of lag
    assert error[-5000:].max() < residue * scale  # converged: what the third-order term leaves


def test_ats_removes_a_delay_with_a_gain_error():
    """Both at once: every coefficient scales with 1/g."""
    delay, gain = 9, 1.15
    target = multi_sine(30.0)
    _, with_gain = drive_delay_plant(target, delay, gain)
    _, without = drive_delay_plant(target, delay, 1.0)
    np.testing.assert_allclose(with_gain[-1], without[-1] / gain, rtol=1e-3)
    np.testing.assert_allclose(with_gain[-1], analytic(delay, gain), rtol=0.1)


def test_ats_tracks_a_single_sine_exactly_once_identified():
    """At one frequency the three coefficients can match the inverse exactly (the ridge holds the
    direction a single sine leaves undetermined): 18 ms of delay and 10 % gain error vanish."""
    target = 0.01 * np.sin(2 * math.pi * 2.0 * np.arange(int(10 / DT) + 1) * DT)
    measured, coefficients = drive_delay_plant(target, 9, 1.1)
    assert np.abs(measured - target)[-1000:].max() < 1e-6 * 0.01
    # the identified response at 2 Hz is the inverse of the plant's, 1.1 exp(-i w tau)
    w = 2 * math.pi * 2.0
    z_inverse = np.exp(-1j * w * DT)
    backward = (1 - z_inverse) / DT
    a0, a1, a2 = coefficients[-1]
    response = a0 + a1 * backward + a2 * backward**2
    assert response == pytest.approx(np.exp(1j * w * 9 * DT) / 1.1, abs=1e-6)


def test_coefficients_stay_within_bounds_and_rates():
    """A delay beyond a1's upper bound: a1 stops at the bound, no coefficient moves faster than its rate."""
    ats = dict(a1_bounds_s=[0.0, 0.01], a1_initial_s=0.0, a2_initial_s2=0.0, a0_rate_per_s=0.5)
    _, coefficients = drive_delay_plant(multi_sine(20.0), 9, 1.0, **ats)
    config = CompensationConfig(method="ats", ats=ats).ats
    assert coefficients[-1, 1] == pytest.approx(0.01, abs=1e-15)
    for k, (bounds, rate) in enumerate(((config.a0_bounds, config.a0_rate_per_s), (config.a1_bounds_s, config.a1_rate_s_per_s),
                                        (config.a2_bounds_s2, config.a2_rate_s2_per_s))):
        assert bounds[0] <= coefficients[:, k].min() and coefficients[:, k].max() <= bounds[1]
        assert np.abs(np.diff(coefficients[:, k])).max() <= rate * DT * (1 + 1e-9)


def test_fixed_coefficient_leaves_the_others_fitted():
    """Equal bounds fix a2 at 0: a0 and a1 are fitted with it fixed (not clamped after a free fit),
    so a single sine is still tracked exactly."""
    target = 0.01 * np.sin(2 * math.pi * 3.0 * np.arange(int(10 / DT) + 1) * DT)
    measured, coefficients = drive_delay_plant(target, 9, 1.0, a2_initial_s2=0.0, a2_bounds_s2=[0.0, 0.0])
    assert np.all(coefficients[:, 2] == 0.0)
    assert np.abs(measured - target)[-1000:].max() < 1e-6 * 0.01


def test_no_identification_below_the_threshold():
    """A motion whose RMS stays below threshold_mm leaves the initial coefficients."""
    target = multi_sine(5.0, amplitude_m=1e-4)  # RMS 0.14 mm < 0.254 mm
    _, coefficients = drive_delay_plant(target, 9, 1.1)
    initial = CompensationConfig().ats
    np.testing.assert_array_equal(coefficients[-1], [initial.a0_initial, initial.a1_initial_s, initial.a2_initial_s2])


def test_ats_settings_are_left_out_of_run_inputs_at_their_defaults():
    assert "ats" not in ControllerConfig().model_dump(mode="json")["compensation"]
    changed = ControllerConfig(compensation=CompensationConfig(method="ats", ats={"window_s": 0.5}))
    assert changed.model_dump(mode="json")["compensation"]["ats"]["window_s"] == 0.5


@pytest.mark.parametrize("ats, message", [
    ({"a0_bounds": [2.0, 0.5]}, "a0_bounds = [2, 0.5]: the lower bound must not be above the upper one"),
    ({"a1_initial_s": 0.2}, "a1_initial_s = 0.2 must be within a1_bounds_s [0, 0.1]"),
    ({"window_s": 10.0}, "compensation.ats.window_s (10) is 5000 ticks of dt_s; it must be 16 to 4096 ticks"),
    ({"lowpass_hz": 300.0}, "compensation.ats.lowpass_hz (300) must be below the Nyquist frequency"),
])
def test_bad_ats_settings_are_refused(ats, message):
    with pytest.raises(pydantic.ValidationError, match=message.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
        ControllerConfig.model_validate({"compensation": {"method": "ats", "ats": ats}})


def test_window_and_lowpass_limits_apply_to_ats_only():
    """A coarse tick with another method does not trip on ATS's window (10 ticks of 0.1 s here)."""
    assert ControllerConfig(dt_s=0.1).compensation.method == "improved_aic"
