"""Central difference method (thesis Eq. 2.5, 2.6) against its closed-form discrete solution.

The undamped CDM recursion x_{k+1} = (2 - w^2 dt^2) x_k - x_{k-1} has the characteristic roots
z = exp(+-i W dt) with sin(W dt / 2) = w dt / 2: an exactly sampled sinusoid at
W / w = (2 / (w dt)) asin(w dt / 2) (period shortening), stable for w dt <= 2, i.e. dt / T_n <= 1 / pi.
With damping |z|^2 = (M - C dt / 2) / (M + C dt / 2), so the envelope decays as exp(-zeta w t) to
O((zeta w dt)^2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.config import RigConfig
from rtahs.control.integrator import cdm_matrices, cdm_step
from rtahs.control.stability import cdm_frequency_ratio, cdm_stability_ratio
from rtahs.control.loop import Controller
from rtahs.runplan import sdof_structure

from .helpers import DT, controller_config, refined_peaks, zero_crossing_times


def simulate_sdof(frequency_hz: float, damping_ratio: float, n_steps: int, x0: float = 1.0,
                  x_before: float | None = None, mass_kg: float = 2.0, dt_s: float = DT) -> np.ndarray:
    """x_0 .. x_n of a free SDOF through ``cdm_step`` (1 DOF), from x_{-1} = ``x_before`` (default: rest)."""
    omega = 2 * math.pi * frequency_hz
    mass = np.array([[mass_kg]])
    lhs, current, previous = cdm_matrices(mass, np.array([[2 * damping_ratio * mass_kg * omega]]), mass * omega**2, dt_s)
    x = np.empty(n_steps + 1)
    x[0] = x0
    x_current = np.array([x0])
    x_previous = np.array([x0 if x_before is None else x_before])
    force = np.zeros(1)
    x_next = np.zeros(1)
    for k in range(n_steps):
        cdm_step(x_current, x_previous, force, dt_s, lhs, current, previous, x_next, np.empty_like(x_next))
        x[k + 1] = x_next[0]
        x_previous[0] = x_current[0]
        x_current[0] = x_next[0]
    return x


@pytest.mark.parametrize("frequency_hz", [1.0, 5.0, 20.0])
def test_undamped_period_is_shortened_by_the_cdm_factor(frequency_hz):
    omega = 2 * math.pi * frequency_hz
    n_cycles = 200
    x = simulate_sdof(frequency_hz, 0.0, int(round(n_cycles / frequency_hz / DT)))
    crossings = zero_crossing_times(x, DT)
    assert crossings.size >= 2 * n_cycles - 2
    half_period = np.polyfit(np.arange(crossings.size), crossings, 1)[0]  # least-squares over ~400 crossings
    measured_ratio = 1.0 / (2 * half_period) / frequency_hz
    expected = cdm_frequency_ratio(omega, DT)
    assert expected == pytest.approx(2 / (omega * DT) * math.asin(omega * DT / 2), rel=1e-15)
    assert measured_ratio == pytest.approx(expected, rel=1e-6)
    # the shortening itself is resolved (at 1 Hz it is 6.6e-6, at 20 Hz 2.7e-3)
    assert abs(measured_ratio - 1.0) > 5 * 1e-6
    # and the amplitude is kept: from rest, x_k = cos(Theta (k - 1/2)) / cos(Theta / 2), Theta = W dt,
    # a sampled cosine whose samples over 200 cycles come arbitrarily close to its crest
    amplitude = 1.0 / math.cos(math.asin(omega * DT / 2))
    assert amplitude * (1 - 1e-6) <= np.abs(x).max() <= amplitude * (1 + 1e-12)


@pytest.mark.parametrize(("frequency_hz", "damping_ratio"), [(1.0, 0.02), (5.0, 0.02), (20.0, 0.05), (3.0, 0.005)])
def test_damped_envelope_decays_as_exp_minus_zeta_omega_t(frequency_hz, damping_ratio):
    omega = 2 * math.pi * frequency_hz
    x = simulate_sdof(frequency_hz, damping_ratio, int(round(8 / frequency_hz / DT)))
    t_peak, a_peak = refined_peaks(x, DT)
    assert t_peak.size >= 6
    # successive peaks of a viscous decay: A_{k+1} / A_k = exp(-zeta w (t_{k+1} - t_k))
    zeta = np.log(a_peak[:-1] / a_peak[1:]) / (omega * np.diff(t_peak))
    np.testing.assert_allclose(zeta, damping_ratio, rtol=0.01)


def test_stability_limit_is_dt_over_tn_one_over_pi():
    mass = np.array([[3.0]])
    for omega_dt, stable in [(1.99, True), (2.01, False)]:
        omega = omega_dt / DT
        ratio = cdm_stability_ratio(mass, mass * omega**2, DT)
        assert ratio == pytest.approx(omega_dt / (2 * math.pi), rel=1e-12)
        assert (ratio < 1 / math.pi) is stable
        x = simulate_sdof(omega / (2 * math.pi), 0.0, 2000, mass_kg=3.0)
        if stable:
            # from rest at x0 = 1: x_k = cos(Theta (k - 1/2)) / cos(Theta / 2), cos Theta = 1 - (w dt)^2 / 2
            theta = math.acos(1 - omega_dt**2 / 2)
            amplitude = 1 / math.cos(theta / 2)
            assert np.abs(x).max() <= amplitude * (1 + 1e-9)
            assert np.abs(x[-200:]).max() >= 0.99 * amplitude  # bounded, not decaying either
        else:
            # the dominant root of z^2 - (2 - (w dt)^2) z + 1 = 0 is real and below -1
            b = omega_dt**2 - 2
            growth = (b + math.sqrt(b * b - 4)) / 2
            assert growth == pytest.approx(1.2213, abs=1e-4)
            assert x[200] / x[199] == pytest.approx(-growth, rel=1e-9)
            assert abs(x[200]) > 1e15


def test_controller_integrates_the_same_recursion():
    """Controller.tick with target feedback and no force feedback reproduces cdm_step exactly."""
    frequency_hz, zeta, mass_kg = 5.0, 0.01, 15.0
    limits = RigConfig().motor
    controller = Controller(controller_config("none"), experimental_mass=(2.974, 0.0232), integrate_dof=(True, False),
                            force_feedback=False, stroke_m=limits.stroke_mm * 1e-3, load_cell_range_n=890.0,
                            accelerometer_range_ms2=19.6, support_arm_m=0.1)
    controller.set_structure(*sdof_structure(mass_kg, frequency_hz, zeta))
    x0 = 0.01
    controller.set_initial_target(np.array([x0, 0.0]), np.array([x0, 0.0]))
    n = 1000
    targets = np.empty(n)
    commands = np.empty(n)
    measurement = np.zeros(ch.N_MEAS)
    measurement[ch.MEAS_LIFT_N] = 100.0  # ignored: no force feedback
    for i in range(n):
        out = controller.tick(measurement, np.zeros(ch.N_DOF), np.zeros(ch.N_DOF), True)
        targets[i] = out[ch.OUT_TARGET]
        commands[i] = out[ch.OUT_COMMAND]
        assert out[ch.OUT_TARGET + 1] == 0.0
    assert controller.status == 0
    expected = simulate_sdof(frequency_hz, zeta, n, x0=x0, mass_kg=mass_kg)
    np.testing.assert_allclose(targets, expected[:n], rtol=0, atol=1e-15)
    np.testing.assert_allclose(commands, expected[1 : n + 1], rtol=0, atol=1e-15)  # command at tick i is x_t^{i+1}
