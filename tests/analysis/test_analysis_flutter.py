"""Flutter analysis (rtahs.analysis.flutter) against Theodorsen's closed forms and the harmonic
flutter condition solved independently of the p-k iteration."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import fsolve

from rtahs.analysis.flutter import (
    Section,
    flat_plate_derivatives,
    flutter_determinant,
    flutter_point,
    pk_modes,
    theodorsen,
)

# A bridge-deck section model that flutters inside a 23 m/s tunnel: 0.3 m wide, 3 kg/m,
# heave 2 Hz, pitch 4 Hz (the frequency ratio 2 makes a classical coupled flutter)
SECTION = Section(mass_kg_m=3.0, inertia_kgm2_m=0.03, frequency_heave_hz=2.0, frequency_pitch_hz=4.0,
                  damping_heave=0.003, damping_pitch=0.003, width_m=0.3)
SPEEDS = np.linspace(0.5, 40.0, 80)


@pytest.mark.parametrize(("k", "f", "g"), [(0.1, 0.8319, -0.1723), (0.5, 0.5979, -0.1507), (1.0, 0.5394, -0.1003)])
def test_theodorsen_function_matches_its_table(k, f, g):
    # Theodorsen's function as tabulated (Bisplinghoff, Ashley & Halfman, Table 5-1), 4 digits
    c = theodorsen(k)
    assert c.real == pytest.approx(f, abs=6e-5) and c.imag == pytest.approx(g, abs=6e-5)


def test_theodorsen_function_limits():
    assert theodorsen(1e-6).real == pytest.approx(1.0, abs=1e-4)
    assert theodorsen(1e4) == pytest.approx(0.5, abs=1e-4)
    with pytest.raises(ValueError, match="reduced frequency"):
        theodorsen(0.0)


@pytest.mark.parametrize("reduced_frequency", [0.2, 0.8, 2.5])
def test_flat_plate_derivatives_are_theodorsens_forces(reduced_frequency):
    """Theodorsen's lift (positive up) and moment about mid-chord (a = 0) of a harmonic motion,
    h positive down, written directly, equal Scanlan's form with the derivatives (L down = -L up)."""
    rho, b, U = 1.2, 0.15, 10.0
    B, K = 2 * b, reduced_frequency
    omega, k = K * U / B, K / 2
    c = theodorsen(k)
    h, alpha = 0.01 * np.exp(0.3j), 0.02 * np.exp(-1.1j)  # complex amplitudes
    hd, hdd, ad, add = 1j * omega * h, -omega**2 * h, 1j * omega * alpha, -omega**2 * alpha
    lift_up = np.pi * rho * b**2 * (hdd + U * ad) + 2 * np.pi * rho * U * b * c * (hd + U * alpha + b / 2 * ad)
    moment = (np.pi * rho * b**2 * (-U * b / 2 * ad - b**2 / 8 * add)
              + 2 * np.pi * rho * U * b**2 * 0.5 * c * (hd + U * alpha + b / 2 * ad))
    H1, H2, H3, H4, A1, A2, A3, A4 = flat_plate_derivatives(K)
    lift_down = 0.5 * rho * U**2 * B * (K * H1 * hd / U + K * H2 * B * ad / U + K**2 * H3 * alpha + K**2 * H4 * h / B)
    moment_scanlan = 0.5 * rho * U**2 * B**2 * (K * A1 * hd / U + K * A2 * B * ad / U + K**2 * A3 * alpha + K**2 * A4 * h / B)
    assert lift_down == pytest.approx(-lift_up, rel=1e-12)
    assert moment_scanlan == pytest.approx(moment, rel=1e-12)


def test_in_still_air_the_modes_are_the_structures_with_the_plates_apparent_mass():
    # U -> 0 leaves Theodorsen's non-circulatory terms: an apparent mass pi rho b^2 in heave and
    # an apparent inertia pi rho b^4 / 8 in pitch about mid-chord
    b, rho = SECTION.width_m / 2, SECTION.air_density_kg_m3
    heave_hz = 2.0 / np.sqrt(1 + np.pi * rho * b**2 / SECTION.mass_kg_m)
    pitch_hz = 4.0 / np.sqrt(1 + np.pi * rho * b**4 / 8 / SECTION.inertia_kgm2_m)
    heave, pitch = pk_modes(SECTION, [1e-4])
    assert heave[0].frequency_hz == pytest.approx(heave_hz, rel=1e-4)
    assert pitch[0].frequency_hz == pytest.approx(pitch_hz, rel=1e-4)
    assert heave[0].damping_ratio == pytest.approx(0.003, abs=2e-4)
    assert pitch[0].damping_ratio == pytest.approx(0.003, abs=2e-4)


def test_heave_gains_aerodynamic_damping_with_wind():
    # the flat plate's H1* < 0: wind damps heave (quasi-steady: zeta_aero = rho U B / (4 m omega) H1*-ish)
    heave, _ = pk_modes(SECTION, [2.0, 5.0])
    assert heave[1].damping_ratio > heave[0].damping_ratio > SECTION.damping_heave


def test_flutter_is_the_pitch_mode_and_solves_the_harmonic_flutter_condition():
    point = flutter_point(SECTION, SPEEDS)
    assert point is not None and point.mode == 1  # torsional branch, as classical flat-plate flutter
    assert SECTION.frequency_heave_hz < point.frequency_hz < SECTION.frequency_pitch_hz
    assert abs(flutter_determinant(SECTION, point.wind_speed_m_s, point.frequency_hz)) < 1e-7
    # solved on its own from a rough guess (10 % off), the harmonic condition gives the same point
    def residual(x):
        d = flutter_determinant(SECTION, x[0], x[1])
        return [d.real, d.imag]
    speed, frequency = fsolve(residual, [1.1 * point.wind_speed_m_s, 0.9 * point.frequency_hz], xtol=1e-12)
    assert speed == pytest.approx(point.wind_speed_m_s, rel=1e-6)
    assert frequency == pytest.approx(point.frequency_hz, rel=1e-6)
    assert abs(flutter_determinant(SECTION, 0.9 * point.wind_speed_m_s, point.frequency_hz)) > 1e-3


def test_the_damping_changes_sign_at_the_flutter_speed():
    point = flutter_point(SECTION, SPEEDS)
    _, pitch = pk_modes(SECTION, [0.97 * point.wind_speed_m_s, 1.03 * point.wind_speed_m_s])
    assert pitch[0].damping_ratio > 0 > pitch[1].damping_ratio


def test_a_stiffer_pitch_flutters_later():
    stiffer = Section(**{**SECTION.__dict__, "frequency_pitch_hz": 5.0})
    assert flutter_point(stiffer, SPEEDS).wind_speed_m_s > flutter_point(SECTION, SPEEDS).wind_speed_m_s


def test_no_crossing_on_the_grid_is_none():
    assert flutter_point(SECTION, np.linspace(0.5, 3.0, 6)) is None


@pytest.mark.parametrize("field", ["mass_kg_m", "width_m", "frequency_pitch_hz"])
def test_a_section_refuses_non_positive_values(field):
    with pytest.raises(ValueError, match=field):
        Section(**{**SECTION.__dict__, field: 0.0})


@pytest.mark.parametrize("frequency_ratio", [0.5, 0.7])
def test_flutter_speed_is_selbergs_within_his_formulas_accuracy(frequency_ratio):
    """Selberg's empirical fit to flat-plate flutter (1961), a few per cent from the exact
    solution for these mass and inertia ratios:
    U_F = 0.44 B omega_a sqrt((1 - (omega_h/omega_a)^2) sqrt(nu) / mu), nu = 8 r^2 / B^2,
    mu = pi rho B^2 / (2 m), r^2 = I / m."""
    section = Section(**{**SECTION.__dict__, "frequency_heave_hz": frequency_ratio * SECTION.frequency_pitch_hz})
    B, m, rho = section.width_m, section.mass_kg_m, section.air_density_kg_m3
    nu, mu = 8 * section.inertia_kgm2_m / m / B**2, np.pi * rho * B**2 / (2 * m)
    selberg = 0.44 * B * 2 * np.pi * section.frequency_pitch_hz * np.sqrt((1 - frequency_ratio**2) * np.sqrt(nu) / mu)
    assert flutter_point(section, SPEEDS).wind_speed_m_s == pytest.approx(selberg, rel=0.05)


def test_a_delay_of_the_forces_is_their_phase_lag_and_raises_the_flutter_speed():
    """``delay_s``: the delayed forces' real matrices are (i omega A_d + A_s) exp(-i omega tau)
    written out, a zero delay changes nothing, and a delay adds damping (a lag of the destabilising
    moment), so the flutter speed rises; at the delayed flutter point the harmonic determinant
    with the delayed forces vanishes."""
    section = Section(40.0, 0.4, 0.75, 1.5, 0.005, 0.005, 0.3)
    speed, K, tau = 12.0, 0.2, 0.003
    omega = K * speed / section.width_m
    damping, stiffness = section.aerodynamic(speed, K, flat_plate_derivatives)
    delayed_damping, delayed_stiffness = section.aerodynamic(speed, K, flat_plate_derivatives, tau)
    assert 1j * omega * delayed_damping + delayed_stiffness == pytest.approx((1j * omega * damping + stiffness) * np.exp(-1j * omega * tau))
    grid = np.linspace(0.25, 40.0, 160)
    plain, late = flutter_point(section, grid), flutter_point(section, grid, delay_s=tau)
    assert flutter_point(section, grid, delay_s=0.0) == plain
    assert plain.wind_speed_m_s < late.wind_speed_m_s < 1.03 * plain.wind_speed_m_s
    # at the delayed flutter point the motion is harmonic: the delayed forces' determinant vanishes
    mass, structural_damping, structural_stiffness = section.matrices()
    w = 2 * np.pi * late.frequency_hz
    a_d, a_s = section.aerodynamic(late.wind_speed_m_s, section.width_m * w / late.wind_speed_m_s, flat_plate_derivatives, tau)
    impedance = structural_stiffness - w**2 * mass + 1j * w * (structural_damping - a_d) - a_s
    assert abs(np.linalg.det(impedance) / np.linalg.det(structural_stiffness)) < 1e-6
