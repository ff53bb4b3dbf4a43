"""The virtual tunnel's self-excited flat plate (``tunnel.self_excited.model: flat_plate``) against
the frequency-domain flutter analysis (rtahs.analysis.flutter), which is computed without it.

The section: 10 kg/m and 0.1 kg m^2/m on the default specimen's 0.30 m chord and 0.75 m span,
heave 1.5 Hz and pitch 3 Hz, 0.5 % damping each: the p-k analysis with Theodorsen's function puts
its flutter at 16.1 m/s and 2.07 Hz, inside the tunnel's 23 m/s.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.analysis import flutter as fl
from rtahs.analysis.modal import era_modes
from rtahs.config import RigConfig
from rtahs.rig.conventional import ConventionalRig
from rtahs.rig.tunnel import Tunnel, self_excited_load
from rtahs.runplan import RunPlan, StructureSegment

DT_S = 0.002
SPAN_M, CHORD_M = 0.75, 0.30
SECTION = fl.Section(mass_kg_m=10.0, inertia_kgm2_m=0.1, frequency_heave_hz=1.5, frequency_pitch_hz=3.0,
                     damping_heave=0.005, damping_pitch=0.005, width_m=CHORD_M)
FLAT = {"attack_angle_deg": [-6, 0, 6], "cd": [0, 0, 0], "cl": [0, 0, 0], "cm": [0, 0, 0]}  # symmetric: no static load


def _rig_config(speed_m_s: float) -> RigConfig:
    return RigConfig.model_validate({"kind": "conventional", "tunnel": {
        "wind_speed_m_s": speed_m_s, "turbulence_intensity": 0.0, "coefficients": FLAT,
        "viv": {"enabled": False, "shedding_lift_coefficient": 0.0}, "self_excited": {"model": "flat_plate"}}})


def _free_decay(speed_m_s: float, duration_s: float = 30.0) -> np.ndarray:
    """Heave [m] and pitch [rad] of the section released from 5 mm and 0.01 rad, every tick, up to
    the tick where the rig's catch took the model (a growing response reaches it)."""
    mass = np.diag([SECTION.mass_kg_m, SECTION.inertia_kgm2_m]) * SPAN_M
    omega = 2 * np.pi * np.array([SECTION.frequency_heave_hz, SECTION.frequency_pitch_hz])
    damping = np.diag(2 * np.array([SECTION.damping_heave, SECTION.damping_pitch]) * omega) @ mass
    stiffness = np.diag(omega**2) @ mass
    n = round(duration_s / DT_S)
    plan = RunPlan(n, DT_S, np.tile([0.005, 0.01], (n + 1, 1)), 1, (True, True),
                   (StructureSegment(0, mass, damping, stiffness),), True)
    record = ConventionalRig(_rig_config(speed_m_s), DT_S).run(plan, seed=1).record
    caught = np.flatnonzero(record[:, ch.N_MEAS + ch.OUT_STATUS] != 0.0)
    end = int(caught[0]) if caught.size else n
    return record[:end, ch.N_MEAS + ch.OUT_TARGET : ch.N_MEAS + ch.OUT_TARGET + 2]


def _identified(speed_m_s: float) -> list:
    """The two modes of the decay after its first 2 s, sampled every 10 ms, by ERA."""
    return era_modes(_free_decay(speed_m_s)[1000::5], 5 * DT_S, 2)


def test_the_time_domain_plate_has_the_frequency_response_it_claims():
    """Driven harmonically, ``self_excited_load`` settles to the forces of the derivatives of
    Jones's C(k) (``flat_plate_derivatives(K, jones_theodorsen)``), to the lag's hold error."""
    speed, frequency = 10.0, 2.0
    tunnel = Tunnel(_rig_config(speed).tunnel, _rig_config(speed).specimen)
    state, omega, dt = tunnel.viv_state(), 2 * np.pi * frequency, 1e-5
    t = np.arange(round(3.0 / dt)) * dt
    h, a = 0.004 * np.sin(omega * t), 0.01 * np.cos(omega * t)  # heave up, pitch nose up
    forces = np.array([self_excited_load(state, speed, h[i], 0.004 * omega * np.cos(omega * t[i]), a[i],
                                         -0.01 * omega * np.sin(omega * t[i]), -omega**2 * h[i], -omega**2 * a[i], dt)
                       for i in range(t.size)])
    last = t >= 2.0  # the lags have settled (slowest time constant b / (0.0455 U) = 0.33 s)
    basis = np.exp(1j * omega * t[last])
    lift, moment = (2 * np.mean(f[last] * basis.conj()) for f in forces.T)  # complex amplitudes
    B, K, rho = CHORD_M, CHORD_M * omega / speed, 1.225
    H1, H2, H3, H4, A1, A2, A3, A4 = fl.flat_plate_derivatives(K, fl.jones_theodorsen)
    h_down, a_c = -0.004 / 1j, 0.01  # complex amplitudes of sin and cos, heave made positive down
    hd, ad = 1j * omega * h_down, 1j * omega * a_c
    lift_down = 0.5 * rho * speed**2 * B * (K * H1 * hd / speed + K * H2 * B * ad / speed + K**2 * H3 * a_c + K**2 * H4 * h_down / B)
    moment_fd = 0.5 * rho * speed**2 * B**2 * (K * A1 * hd / speed + K * A2 * B * ad / speed + K**2 * A3 * a_c + K**2 * A4 * h_down / B)
    assert lift / SPAN_M == pytest.approx(-lift_down, rel=2e-3)
    assert moment / SPAN_M == pytest.approx(moment_fd, rel=2e-3)


def test_jones_approximation_is_within_its_stated_error():
    k = np.geomspace(0.005, 3.0, 500)
    assert np.max(np.abs(fl.jones_theodorsen(k) - fl.theodorsen(k))) < 0.015


@pytest.mark.parametrize("speed_m_s", [4.0, 8.0, 12.0])
def test_below_flutter_each_modes_damping_is_the_eigenvalue_analysis(speed_m_s):
    """The issue's criterion: within 0.2 points of the p-k analysis with Theodorsen's function, and
    the frequencies within 1 %."""
    heave, pitch = fl.pk_modes(SECTION, [speed_m_s])
    identified = _identified(speed_m_s)
    for mode, analytic in zip(identified, (heave[0], pitch[0])):
        assert 100 * mode.damping_ratio == pytest.approx(100 * analytic.damping_ratio, abs=0.2)
        assert mode.frequency_hz == pytest.approx(analytic.frequency_hz, rel=0.01)


@pytest.mark.slow
def test_the_time_domain_flutter_speed_is_within_3_percent_of_the_analytic_one():
    point = fl.flutter_point(SECTION, np.linspace(0.5, 23.0, 46))
    assert point is not None and 15.0 < point.wind_speed_m_s < 17.0
    below, above = _identified(0.97 * point.wind_speed_m_s), _identified(1.03 * point.wind_speed_m_s)
    assert below[1].damping_ratio > 0 > above[1].damping_ratio  # the pitch-like mode crosses zero in between
    assert above[1].frequency_hz == pytest.approx(point.frequency_hz, rel=0.03)


def test_without_the_model_there_is_no_self_excited_force():
    config = RigConfig()
    state = Tunnel(config.tunnel, config.specimen).viv_state()
    assert self_excited_load(state, 10.0, 0.01, 0.1, 0.02, 0.3, 1.0, 2.0, DT_S) == (0.0, 0.0)
    assert not Tunnel(config.tunnel, config.specimen).apparent_mass().any()
