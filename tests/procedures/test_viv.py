"""Vortex-induced vibration (thesis 4.2): lock-in, the Scruton trend, hybrid = conventional, and
the Ehsan-Scanlan limit cycle against its closed form.

Closed form (derived from ``rtahs.rig.tunnel.viv_lift``): the self-excited lift on the span is
F = (rho D span / 2) U Y1(U_r) (1 - eps (y/D)^2) y', with Y1(U_r) = y1_peak exp(-((U_r - U_c)/w)^2 / 2)
and U_r = U / (f D). With y = A cos(w t), balancing the energy the structural damper
C = 2 M w zeta takes out per cycle against what F puts in (<y'^2> = A^2 w^2 / 2,
<y^2 y'^2> = A^4 w^2 / 8) gives C = c_a (1 - eps A^2 / (4 D^2)), c_a = rho D span U Y1 / 2, so
A = 2 D sqrt((1 - r) / eps), r = C / c_a = 4 M w zeta / (rho D span U Y1(U_r)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtahs.config import RigConfig
from rtahs.procedures.base import PlanError

from .runs import CONVENTIONAL, prepare, run_procedure

# 40 s: the slowest case (zeta 3.75 %) is within 0.2 % of its 90 s amplitude (checked by amplitude_settled)
DURATION_S, MEASURE_S = 40.0, 10.0
MASS_KG, FREQUENCY_HZ = 15.0, 3.0


def viv(rig: RigConfig, damping: float, wind: float, **params):
    return run_procedure("viv", rig, damping_pct=damping, wind_speed_m_s=wind, duration_s=DURATION_S, measure_s=MEASURE_S, **params)


def amplitude_mm(done, start_s: float, end_s: float) -> float:
    t = done.recording.time_s
    heave = done.recording["measured_heave_m"][(t >= start_s) & (t < end_s)].astype(float)
    return float(np.abs(heave - heave.mean()).max() * 1e3)


def amplitude_settled(done) -> bool:
    """The amplitude over the last 5 s is within 1 % of that over the 5 s before."""
    end = done.recording.time_s[-1]
    late, earlier = amplitude_mm(done, end - 5.0, end + 1.0), amplitude_mm(done, end - 10.0, end - 5.0)
    return abs(late / earlier - 1) < 0.01


def closed_form_amplitude_mm(damping_pct: float, wind_m_s: float, rig: RigConfig = CONVENTIONAL) -> float:
    viv_cfg, spec, rho = rig.tunnel.viv, rig.specimen, rig.tunnel.air_density
    depth = spec.depth_m
    reduced = wind_m_s / (FREQUENCY_HZ * depth)
    y1 = viv_cfg.y1_peak * math.exp(-0.5 * ((reduced - viv_cfg.lock_in_reduced_velocity) / viv_cfg.lock_in_width) ** 2)
    r = 4 * MASS_KG * 2 * math.pi * FREQUENCY_HZ * damping_pct / 100 / (rho * depth * spec.span_m * wind_m_s * y1)
    assert r < 1, "no limit cycle: structural damping beats the aerodynamic"
    return 2 * depth * math.sqrt((1 - r) / viv_cfg.epsilon) * 1e3


def test_lock_in_at_1_8_not_at_1_or_3_m_s():
    at_lock_in = viv(CONVENTIONAL, 1.2, 1.8)
    assert at_lock_in.metrics["rig"] == "conventional"
    assert at_lock_in.metrics["amplitude_max_mm"] > 2.0, at_lock_in.metrics
    assert at_lock_in.metrics["frequency_hz"] == pytest.approx(FREQUENCY_HZ, abs=0.02)
    for wind in (1.0, 3.0):
        m = viv(CONVENTIONAL, 1.2, wind).metrics
        assert m["amplitude_max_mm"] < 0.2, m


def test_peak_amplitude_falls_with_damping():
    amplitudes = [viv(CONVENTIONAL, zeta, 1.8).metrics["amplitude_max_mm"] for zeta in (1.2, 2.25, 3.75)]
    assert amplitudes[0] > amplitudes[1] > amplitudes[2] > 0.5, amplitudes


def test_hybrid_agrees_with_conventional_at_lock_in():
    """Simulated hybrid rig, sensor skew corrected (its apparent damping is the intended 1.2 %)."""
    hybrid = viv(RigConfig(), 1.2, 1.8, correct_sensor_skew=True)
    conventional = viv(CONVENTIONAL, 1.2, 1.8)
    assert hybrid.metrics["rig"] == "hybrid"
    assert amplitude_settled(hybrid)
    ratio = hybrid.metrics["amplitude_max_mm"] / conventional.metrics["amplitude_max_mm"]
    assert ratio == pytest.approx(1.0, abs=0.10), (hybrid.metrics, conventional.metrics)
    assert hybrid.metrics["frequency_hz"] == pytest.approx(conventional.metrics["frequency_hz"], abs=0.02)


@pytest.mark.parametrize("damping, wind", [(1.2, 1.8), (2.25, 1.8), (3.75, 1.8), (1.2, 1.6), (1.2, 1.7), (1.2, 2.0)])
def test_conventional_limit_cycle_matches_the_closed_form(damping, wind):
    done = viv(CONVENTIONAL, damping, wind)
    assert amplitude_settled(done), "the amplitude has not settled: lengthen DURATION_S"
    expected = closed_form_amplitude_mm(damping, wind)
    assert done.metrics["amplitude_max_mm"] == pytest.approx(expected, rel=0.05), (damping, wind, expected, done.metrics)


def test_closed_form_sanity():
    """The oracle itself: 1.2 % at 1.8 m/s (U_r = 10, the bell's centre) is ~5 mm; it falls with zeta."""
    assert closed_form_amplitude_mm(1.2, 1.8) == pytest.approx(4.99, abs=0.01)
    assert closed_form_amplitude_mm(1.2, 1.8) > closed_form_amplitude_mm(2.25, 1.8) > closed_form_amplitude_mm(3.75, 1.8)


def test_measure_window_longer_than_the_run_is_a_plan_error():
    with pytest.raises(PlanError) as info:
        prepare("viv", CONVENTIONAL, duration_s=10.0, measure_s=10.0)
    assert info.value.field == "params.measure_s"
