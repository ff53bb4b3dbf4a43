"""The buffeting prediction (rtahs.analysis.buffeting) against closed forms and known values.

Oracles: Sears's function in its Hankel-function form, 1 / (pi k / 2 (H0(k) - i H1(k))) (Blake,
*Mechanics of flow-induced sound and vibration*; independent of the Theodorsen-Bessel form the
code evaluates), its limits S(0+) = 1 and |S| sqrt(2 pi k) -> 1, and Liepmann's approximation; von
Karman's spectrum integrating to sigma_w^2; a single-degree-of-freedom resonance under a white
force, sigma^2 = pi f_n S_F / (4 zeta k^2); the RMS uncertainty formula against repeated records
of a process of known spectrum.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import hankel2

from rtahs.analysis import buffeting as b
from rtahs.analysis.flutter import Section


def test_sears_function_equals_its_hankel_form_and_its_limits():
    k = np.array([0.01, 0.05, 0.2, 1.0, 3.0, 10.0])
    hankel_form = 2.0 / (np.pi * k * (hankel2(0, k) - 1j * hankel2(1, k)))
    assert b.sears(k) == pytest.approx(hankel_form, rel=1e-12)
    assert abs(b.sears(1e-6)) == pytest.approx(1.0, abs=1e-4)
    big = np.array([100.0, 1000.0])
    assert np.abs(b.sears(big)) * np.sqrt(2 * np.pi * big) == pytest.approx([1.0, 1.0], abs=1e-4)
    # Liepmann's |S|^2 ~ 1/(1 + 2 pi k) lies below it, by at most 17 %; the published |S(1)| = 0.3896
    grid = np.logspace(-3, 1, 50)
    ratio = np.abs(b.sears(grid)) ** 2 * (1 + 2 * np.pi * grid)
    assert np.all((ratio > 1.0) & (ratio < 1.17))
    assert abs(b.sears(1.0)) == pytest.approx(0.3896, abs=1e-4)


def test_the_fitted_filters_are_within_their_stated_errors_and_reproduce_their_fit():
    assert b.sears_fit_error() < 0.02  # the stated 1.9 %
    assert b.von_karman_fit_error() < 0.014  # the stated 1.3 %
    k = np.logspace(-3, 1, 400)
    zeros, poles, error = b.fit_minimum_phase(k, np.abs(b.sears(k)) ** 2, 1.0, (0.1, 1, 10), (0.07, 0.5, 5, 30))
    assert zeros == pytest.approx(b.SEARS_ZEROS, rel=1e-5) and poles == pytest.approx(b.SEARS_POLES, rel=1e-5)
    n = np.logspace(-3, 1, 400)
    zeros, poles, _ = b.fit_minimum_phase(2 * np.pi * n, b.von_karman_vertical(n, 1.0, 1.0, 1.0), b.VON_KARMAN_GAIN,
                                          (0.1, 1, 10), (0.07, 0.5, 5, 30))
    assert zeros == pytest.approx(b.VON_KARMAN_ZEROS, rel=1e-5) and poles == pytest.approx(b.VON_KARMAN_POLES, rel=1e-5)


def test_von_karman_spectrum_holds_the_gust_variance():
    f = np.logspace(-5, 4, 200_001)
    assert np.trapezoid(b.von_karman_vertical(f, 10.0, 0.3, 0.5), f) == pytest.approx(0.09, rel=3e-3)


def test_the_state_space_realises_the_fitted_spectrum_and_admittance():
    a, bb, c = b.gust_state_space(10.0, 0.5, 0.2, 0.15)
    f = np.array([0.05, 0.5, 5.0, 50.0])
    response = np.array([c @ np.linalg.solve(2j * np.pi * x * np.eye(a.shape[0]) - a, bb) for x in f])[:, :, 0]
    assert np.abs(response[:, 0]) ** 2 == pytest.approx(b.von_karman_fitted(f, 10.0, 0.5, 0.2), rel=1e-10)
    assert response[:, 1] / response[:, 0] == pytest.approx(b.sears_fitted(np.pi * f * 0.3 / 10.0), rel=1e-10)


def test_without_aerodynamics_each_mode_is_a_resonance_under_a_white_force():
    """Zero flutter derivatives, unit admittance and a flat gust spectrum S0: the lift spectrum is
    S_F = (pi rho U B)^2 S0, the heave sigma^2 = pi f_h S_F / (4 zeta_h k_h^2) and the pitch the
    same with the moment arm B/4."""
    section = Section(40.0, 0.4, 0.75, 1.5, 0.02, 0.03, 0.3)
    s0 = 1e-3
    response = b.buffeting_response(section, 10.0, 1.0, 1.0, 40.0, lambda K: np.zeros((8, *np.shape(K))), lambda k: np.ones_like(k),
                                    lambda f, *_: np.full_like(f, s0))
    force = (np.pi * 1.225 * 10.0 * 0.3) ** 2 * s0
    k_h, k_a = 40.0 * (2 * np.pi * 0.75) ** 2, 0.4 * (2 * np.pi * 1.5) ** 2
    assert response.rms_heave_m**2 == pytest.approx(np.pi * 0.75 * force / (4 * 0.02 * k_h**2), rel=5e-3)
    assert response.rms_pitch_rad**2 == pytest.approx(np.pi * 1.5 * force * (0.3 / 4) ** 2 / (4 * 0.03 * k_a**2), rel=5e-3)


def test_the_rms_uncertainty_formula_against_repeated_records():
    """A resonant AR(2) process of known spectrum: the scatter of the RMS over 300 records of
    100 s is the formula's (within three of the scatter's own 4.1 % standard errors)."""
    dt, f_n, zeta, seconds, records = 0.02, 1.0, 0.02, 100.0, 300
    r, theta = np.exp(-zeta * 2 * np.pi * f_n * dt), 2 * np.pi * f_n * dt * np.sqrt(1 - zeta**2)
    a1, a2 = 2 * r * np.cos(theta), -(r**2)
    from scipy.signal import lfilter

    rng = np.random.default_rng(7)
    n = int(seconds / dt)
    drive = rng.standard_normal((records, n + 2000))
    x = lfilter([1.0], [1.0, -a1, -a2], drive, axis=1)[:, 2000:]
    rms = np.sqrt(np.mean(x**2, axis=1))
    f = np.linspace(0.0, 0.5 / dt, 200_001)
    z = np.exp(-2j * np.pi * f * dt)
    spectrum = 2 * dt / np.abs(1 - a1 * z - a2 * z**2) ** 2  # one-sided, unit-variance drive
    expected = b.rms_relative_uncertainty(f, spectrum, seconds)
    scatter = rms.std(ddof=1) / rms.mean()
    assert scatter == pytest.approx(expected, rel=3 / np.sqrt(2 * (records - 1)))
    assert b.record_length_s(f, spectrum, expected) == pytest.approx(seconds)
