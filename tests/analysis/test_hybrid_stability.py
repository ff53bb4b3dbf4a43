"""The hybrid loop's stability prediction (``rtahs.analysis.hybrid_stability``) against analytic answers.

* at the structure's frequency the loop's residue is Eq. 4.7: its damping part equals
  0.5 (sin w t_load - sin w t_acc) M_E / M, and a wrong M_E alone adds (M_E - M) a(t - t_acc);
* a negative skew destabilises the structure where Eq. 4.7 cancels its damping;
* aligned sensors and the right M_E leave no loop at all;
* at the critical skew the high-frequency gain margin is 1, its phase crossover the ~120 Hz of
  the observed oscillation (the simulation is compared in tests/control/test_skew_correction.py).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from rtahs.analysis import hybrid_stability as hs
from rtahs.analysis.damping import equivalent_damping_ratio

DT = 0.002
SERVO = hs.Servo(transport_delay_s=0.014, position_bandwidth_hz=40.0, velocity_bandwidth_hz=150.0, velocity_damping_ratio=0.7)
SPECIMEN_KG, MASS_KG, ZETA = 2.974, 15.0, 0.002


def loop(frequency_hz: float = 3.0, load_cell_s: float = 2e-3, accelerometer_s: float = 1e-3, experimental_kg: float = SPECIMEN_KG) -> hs.HybridLoop:
    alpha, gain = hs.converged_compensator(SERVO, DT, frequency_hz)
    return hs.HybridLoop(DT, MASS_KG, frequency_hz, ZETA, SERVO, load_cell_s, accelerometer_s, SPECIMEN_KG, experimental_kg,
                         alpha=alpha, gain=gain)


def residue_per_metre(l: hs.HybridLoop) -> complex:
    """F_W per metre of target motion at the structure's frequency: L times the CDM's D(z)."""
    omega = 2 * math.pi * l.structure_frequency_hz
    z = np.exp(1j * omega * DT)
    m = l.structure_mass_kg
    d = m * (z - 2 + 1 / z) / DT**2 + 2 * l.structure_damping_ratio * m * omega * (z - 1 / z) / (2 * DT) + m * omega**2
    return complex(hs.loop_gain(l, np.array([l.structure_frequency_hz]))[0] * d)


@pytest.mark.parametrize("frequency_hz", [3.0, 5.0])
@pytest.mark.parametrize("load_cell_s", [1.5e-3, 2e-3, 3e-3])
def test_the_residue_at_the_structure_frequency_is_eq_4_7(frequency_hz, load_cell_s):
    l = loop(frequency_hz, load_cell_s)
    omega = 2 * math.pi * frequency_hz
    added = -residue_per_metre(l).imag / (2 * MASS_KG * omega**2)  # c_added / (2 M w)
    assert added == pytest.approx(equivalent_damping_ratio(frequency_hz, load_cell_s, 1e-3, SPECIMEN_KG, MASS_KG), rel=2e-3)


def test_a_wrong_experimental_mass_alone_adds_mass_seen_through_the_accelerometer_delay():
    l = loop(load_cell_s=1e-3, experimental_kg=1.05 * SPECIMEN_KG)  # no skew, M_E 5 % high
    omega = 2 * math.pi * 3.0
    expected = -0.05 * SPECIMEN_KG * omega**2 * np.exp(-1j * omega * 1e-3)  # (M_E - M_spec) a(t - t_acc)
    assert abs(residue_per_metre(l) - expected) < 2e-3 * abs(expected)


def test_aligned_sensors_and_the_right_mass_leave_no_loop():
    l = loop(load_cell_s=3e-3, accelerometer_s=3e-3)
    assert np.abs(hs.loop_gain(l, np.linspace(0.0, 250.0, 101))).max() == 0.0
    assert hs.is_stable(l) and hs.margins(l).gain_margin == math.inf


def test_a_negative_skew_destabilises_where_eq_4_7_cancels_the_damping():
    accelerometer_s = 3e-3  # room for the load cell to be faster
    expected = brentq(lambda skew: ZETA + equivalent_damping_ratio(3.0, accelerometer_s + skew, accelerometer_s, SPECIMEN_KG, MASS_KG), -3e-3, 0.0)
    l = loop(load_cell_s=accelerometer_s, accelerometer_s=accelerometer_s)
    assert hs.is_stable(replace(l, load_cell_delay_s=accelerometer_s + 0.97 * expected))
    assert not hs.is_stable(replace(l, load_cell_delay_s=accelerometer_s + 1.03 * expected))


def test_at_the_critical_skew_the_high_frequency_gain_margin_is_one():
    l = loop(load_cell_s=1e-3)
    critical = hs.critical_skew_s(l)
    assert 1e-3 < critical < 2e-3  # issue 14: ~1.5 ms at 15 kg, 3 Hz
    at_critical = hs.margins(replace(l, load_cell_delay_s=1e-3 + critical))
    assert at_critical.gain_margin == pytest.approx(1.0, abs=0.01)
    assert 100.0 < at_critical.phase_crossover_hz < 150.0
    below = hs.margins(replace(l, load_cell_delay_s=1e-3 + 0.5 * critical))
    assert below.gain_margin == pytest.approx(2.0, rel=0.02)  # below a tick the residue grows linearly with the skew
    assert below.phase_margin_deg is None  # |L| < 1 above the structure's band
