"""The modal p-k analysis (rtahs.analysis.modal_flutter) against the 2-DOF section's
(rtahs.analysis.flutter), Theodorsen's heave damping solved on its own, and the N x N harmonic
flutter condition solved independently of the p-k iteration."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

from rtahs.analysis import flutter as section_flutter
from rtahs.analysis.flutter import Section, theodorsen
from rtahs.analysis.modal_flutter import ModalSection, StructuralMode, flutter_determinant, flutter_point, pk_modes

SECTION = Section(mass_kg_m=40.0, inertia_kgm2_m=0.4, frequency_heave_hz=0.75, frequency_pitch_hz=1.5,
                  damping_heave=0.005, damping_pitch=0.005, width_m=0.3)
SPEEDS = np.linspace(0.25, 40.0, 160)
# a deck section at a third of the span: 1st vertical bending, 1st torsion, 2nd vertical bending
BRIDGE = ModalSection((StructuralMode(40.0, 0.6, 0.005, 0.866, 0.0), StructuralMode(0.4, 1.5, 0.005, 0.0, 0.866),
                       StructuralMode(40.0, 1.1, 0.005, 0.866, 0.0)), width_m=0.3)


def test_two_modes_with_phi_the_identity_are_the_heave_pitch_section():
    modal = ModalSection.of_section(SECTION)
    np.testing.assert_array_equal(modal.shapes, np.eye(2))
    ours, theirs = pk_modes(modal, SPEEDS), section_flutter.pk_modes(SECTION, SPEEDS)
    for our_track, their_track in zip(ours, theirs):
        np.testing.assert_allclose([e.frequency_hz for e in our_track], [e.frequency_hz for e in their_track], rtol=1e-9)
        np.testing.assert_allclose([e.damping_ratio for e in our_track], [e.damping_ratio for e in their_track], rtol=1e-8, atol=1e-12)
    ours_point, theirs_point = flutter_point(modal, SPEEDS), section_flutter.flutter_point(SECTION, SPEEDS)
    assert ours_point.mode == theirs_point.mode == 1
    assert ours_point.wind_speed_m_s == pytest.approx(theirs_point.wind_speed_m_s, rel=1e-9)
    assert ours_point.frequency_hz == pytest.approx(theirs_point.frequency_hz, rel=1e-9)


def _theodorsen_heave_mode(mass_kg_m: float, frequency_hz: float, zeta: float, shape: float, speed: float, width: float,
                           rho: float = 1.225) -> complex:
    """A mode seen only in heave (phi_h = ``shape``), written out from Theodorsen's lift: per unit
    span the plate's lift on a heaving section is -pi rho b^2 h'' - 2 pi rho U b C(k) h' (b = B/2,
    h down). For a harmonic motion at omega (k = b omega / U, C = F + iG) that is
    pi rho b^2 omega^2 h - 2 pi rho U b F h' + 2 pi rho U b G omega h, so the mode obeys
    m q'' + (c + 2 pi rho U b F phi^2) q' + (k - (pi rho b^2 omega^2 + 2 pi rho U b G omega) phi^2) q = 0.
    Its root in the upper half-plane whose frequency is omega itself (the p-k condition), by Brent."""
    b, w0 = width / 2, 2 * np.pi * frequency_hz

    def root(omega: float) -> complex:
        c = complex(theodorsen(b * omega / speed))
        damping = 2 * zeta * mass_kg_m * w0 + 2 * np.pi * rho * speed * b * c.real * shape**2
        stiffness = mass_kg_m * w0**2 - (np.pi * rho * b**2 * omega**2 + 2 * np.pi * rho * speed * b * c.imag * omega) * shape**2
        return complex(np.roots([mass_kg_m, damping, stiffness])[0])

    omega = brentq(lambda w: abs(root(w).imag) - w, 0.5 * w0, 1.5 * w0, xtol=1e-14)
    r = root(omega)
    return complex(r.real, abs(r.imag))


@pytest.mark.parametrize("speed", [2.0, 8.0, 20.0])
@pytest.mark.parametrize("shape", [1.0, 0.6])
def test_a_mode_seen_only_in_heave_gets_theodorsens_aerodynamic_damping(speed, shape):
    mode = StructuralMode(40.0, 0.75, 0.005, shape, 0.0)
    (track,) = pk_modes(ModalSection((mode,), width_m=0.3), [speed])
    expected = _theodorsen_heave_mode(40.0, 0.75, 0.005, shape, speed, 0.3)
    assert track[0].frequency_hz == pytest.approx(expected.imag / (2 * np.pi), rel=1e-8)
    assert track[0].damping_ratio == pytest.approx(-expected.real / abs(expected), rel=1e-7)


def test_a_heave_mode_is_damped_quasi_steadily_at_high_reduced_velocity():
    """Far from the plate's own time scale (U / (f B) ~ 1300, k = 0.002: C(k) -> 1) the aerodynamic damping is
    the quasi-steady zeta_a = pi rho U B phi^2 / (2 m omega) (lift slope 2 pi)."""
    mass, frequency, speed, shape, rho, width = 2000.0, 0.05, 20.0, 0.8, 1.225, 0.3
    (track,) = pk_modes(ModalSection((StructuralMode(mass, frequency, 0.0, shape, 0.0),), width_m=width), [speed])
    quasi_steady = np.pi * rho * speed * width * shape**2 / (2 * mass * 2 * np.pi * frequency)
    assert track[0].damping_ratio == pytest.approx(quasi_steady, rel=0.01)


def test_three_modes_flutter_where_the_harmonic_condition_is_met():
    point = flutter_point(BRIDGE, SPEEDS)
    assert point is not None and point.mode == 1  # the torsional mode, coupled to both vertical modes by the wind
    assert 1.1 < point.frequency_hz < 1.5
    assert abs(flutter_determinant(BRIDGE, point.wind_speed_m_s, point.frequency_hz)) < 1e-7

    def residual(x):
        d = flutter_determinant(BRIDGE, x[0], x[1])
        return [d.real, d.imag]

    speed, frequency = fsolve(residual, [1.1 * point.wind_speed_m_s, 0.9 * point.frequency_hz], xtol=1e-12)  # from 10 % off
    assert speed == pytest.approx(point.wind_speed_m_s, rel=1e-6)
    assert frequency == pytest.approx(point.frequency_hz, rel=1e-6)
    assert abs(flutter_determinant(BRIDGE, 0.9 * point.wind_speed_m_s, point.frequency_hz)) > 1e-3


def test_the_second_vertical_mode_lowers_the_flutter_speed():
    """The same section without its 2nd vertical mode (1.1 Hz, closer to torsion than the 1st):
    a heave-torsion pair farther apart in frequency flutters later."""
    two = ModalSection(BRIDGE.modes[:2], width_m=0.3)
    assert flutter_point(BRIDGE, SPEEDS).wind_speed_m_s < 0.97 * flutter_point(two, SPEEDS).wind_speed_m_s


def test_the_modes_normalisation_and_order_do_not_matter():
    """Scaling a mode's shape by s and its modal mass by s^2 describes the same structure, and so
    does listing the modes in another order."""
    reference = flutter_point(BRIDGE, SPEEDS)
    v1, t1, v2 = BRIDGE.modes
    rescaled = StructuralMode(t1.mass_kg_m * 4.0, t1.frequency_hz, t1.damping_ratio, 0.0, 2 * t1.pitch_rad_per_m)
    other = ModalSection((v2, rescaled, v1), width_m=0.3)
    point = flutter_point(other, SPEEDS)
    assert point.mode == 1
    assert point.wind_speed_m_s == pytest.approx(reference.wind_speed_m_s, rel=1e-8)
    assert point.frequency_hz == pytest.approx(reference.frequency_hz, rel=1e-8)


@pytest.mark.parametrize("mode, message", [
    (StructuralMode(0.0, 1.0, 0.01, 1.0, 0.0), r"modes\[0\].mass_kg_m = 0.0: must be finite and > 0"),
    (StructuralMode(1.0, -1.0, 0.01, 1.0, 0.0), r"modes\[0\].frequency_hz = -1.0"),
    (StructuralMode(1.0, 1.0, 1.0, 1.0, 0.0), r"modes\[0\].damping_ratio = 1.0: must be in \[0, 1\)"),
    (StructuralMode(1.0, 1.0, 0.01, 0.0, 0.0), r"modes\[0\]: heave_m_per_m and pitch_rad_per_m must be finite and not both 0"),
])
def test_a_mode_that_cannot_be_is_refused(mode, message):
    with pytest.raises(ValueError, match=message):
        ModalSection((mode,), width_m=0.3)
