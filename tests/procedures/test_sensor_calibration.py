"""Sensor calibration: the skew and the moving mass are measured, not assumed.

Oracles: the rig's configured sensor delays (skew = load cell's - accelerometer's) and specimen
mass and inertia, changed as a campaign's ``--set`` would; and, for the analysis alone, records
built with a known delay and gain.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtahs.analysis.calibration import averages_of, identify, phase_uncertainty_rad
from rtahs.config import RigConfig, TunnelConfig
from rtahs.procedures import registry
from rtahs.procedures.base import PlanError
from rtahs.signals import band_limited_random

from .runs import prepare, run_procedure

SKEW_TOLERANCE_MS = 0.05  # issue 14's criterion
MASS_TOLERANCE = 0.005  # 0.5 %
DEFAULT = RigConfig()


def calibrate(load_cell_ms: float = 2.0, accelerometer_ms: float = 1.0, mass_factor: float = 1.0, **params):
    rig = RigConfig.model_validate({"load_cell": {"delay_ms": load_cell_ms}, "accelerometer": {"delay_ms": accelerometer_ms},
                                    "specimen": {"mass_kg": DEFAULT.specimen.mass_kg * mass_factor}})
    return rig, run_procedure("sensor_calibration", rig, **params).metrics


def test_the_default_rig_has_a_skew_of_one_millisecond_and_its_specimen_mass():
    rig, m = calibrate()
    assert abs(m["skew_ms"] - 1.0) <= SKEW_TOLERANCE_MS, m
    assert abs(m["mass_kg"] / rig.specimen.mass_kg - 1) <= MASS_TOLERANCE, m
    assert abs(m["inertia_kgm2"] / rig.specimen.inertia_kgm2 - 1) <= MASS_TOLERANCE, m
    assert abs(m["pitch_skew_ms"] - 1.0) <= SKEW_TOLERANCE_MS, m  # the same sensors in pitch
    assert 0 < m["skew_uncertainty_ms"] < SKEW_TOLERANCE_MS / 5 and 0 < m["mass_uncertainty_kg"] < MASS_TOLERANCE * rig.specimen.mass_kg / 5


@pytest.mark.parametrize("load_cell_ms, accelerometer_ms", [(1.0, 2.0), (2.0, 2.0), (2.5, 1.0), (3.0, 1.0), (4.0, 1.0), (3.3, 1.7)])
def test_the_skew_follows_the_sensor_delays(load_cell_ms, accelerometer_ms):
    """Skews from -1 to +3 ms, whole ticks and fractions of one (linear interpolation in the rig)."""
    rig, m = calibrate(load_cell_ms, accelerometer_ms)
    assert abs(m["skew_ms"] - (load_cell_ms - accelerometer_ms)) <= SKEW_TOLERANCE_MS, m
    assert abs(m["mass_kg"] / rig.specimen.mass_kg - 1) <= MASS_TOLERANCE, m


@pytest.mark.parametrize("mass_factor", [0.9, 0.95, 1.05, 1.1])
def test_the_mass_follows_the_specimen(mass_factor):
    rig, m = calibrate(mass_factor=mass_factor)
    assert abs(m["mass_kg"] / rig.specimen.mass_kg - 1) <= MASS_TOLERANCE, m
    assert abs(m["skew_ms"] - 1.0) <= SKEW_TOLERANCE_MS, m


def test_the_metrics_later_steps_may_take_are_the_ones_analyze_gives():
    procedure = registry.get_procedure("sensor_calibration")
    rig, metrics = calibrate(3.0, 1.5, 1.1)
    assert set(metrics) == set(procedure.METRICS) | {"skew_configured_ms", "mass_configured_kg", "inertia_configured_kgm2"}
    assert (metrics["skew_configured_ms"], metrics["mass_configured_kg"]) == (1.5, rig.specimen.mass_kg)  # beside, never taken
    delay = registry.get_procedure("delay_identification")
    assert set(run_procedure("delay_identification", duration_s=20.0).metrics) == set(delay.METRICS)


def test_no_wind_and_the_stroke_are_checked_before_anything_runs():
    windy = RigConfig(tunnel=TunnelConfig(wind_speed_m_s=5.0))
    with pytest.raises(PlanError, match="rig.tunnel.wind_speed_m_s"):
        prepare("sensor_calibration", windy)
    with pytest.raises(PlanError, match="stroke"):
        prepare("sensor_calibration", peak_amplitude_mm=25.0)  # heave and pitch add to 50 mm at a support
    with pytest.raises(PlanError, match="Nyquist"):
        prepare("sensor_calibration", f_max_hz=300.0)
    with pytest.raises(PlanError, match="two FRF segments"):
        prepare("sensor_calibration", duration_s=5.0)
    _, _, _, plan = prepare("sensor_calibration")
    assert not plan.force_feedback and plan.release_tick > plan.n_ticks  # prescribed motion only
    assert np.abs(plan.prescribed_target).max(axis=0)[0] == pytest.approx(0.5e-3)  # 0.5 mm heave
    assert np.abs(plan.prescribed_target).max(axis=0)[1] == pytest.approx(0.5e-3 / DEFAULT.specimen.support_arm_m)


DT_S = 0.002


def record(delay_s: float, gain: float, noise: float, seed: int, n: int = 15_000) -> tuple[np.ndarray, np.ndarray]:
    """A broadband acceleration and -gain times it delayed by ``delay_s`` (exactly, in the
    frequency domain: the record is periodic), with white noise of ``noise`` on the force."""
    rng = np.random.default_rng(seed)
    a = band_limited_random(n, DT_S, 2.0, 20.0, 5.0, 0.0, rng)
    f = np.fft.rfftfreq(n, DT_S)
    force = -gain * np.fft.irfft(np.fft.rfft(a) * np.exp(-2j * np.pi * f * delay_s), n)
    return a, force + noise * rng.standard_normal(n)


@pytest.mark.parametrize("delay_ms", [-1.0, 0.37, 1.0, 3.0])
def test_identify_recovers_a_known_delay_and_gain(delay_ms):
    a, force = record(delay_ms * 1e-3, 2.5, 0.0, seed=1)
    fit = identify(a, force, 1 / DT_S, 2048, 2.0, 20.0, 0.9)
    assert fit.skew_ms == pytest.approx(delay_ms, abs=0.01)
    assert fit.gain == pytest.approx(2.5, rel=1e-3)


def test_the_stated_uncertainty_is_the_scatter_over_noise_realisations():
    """Twenty noisy records of one signal: the skews' standard deviation agrees with the mean
    stated uncertainty within the sampling error of twenty values (a factor 2 either way)."""
    fits = [identify(*record(1e-3, 2.5, 2.0, seed=k), 1 / DT_S, 2048, 2.0, 20.0, 0.5) for k in range(20)]
    scatter = np.std([fit.skew_ms for fit in fits], ddof=1)
    stated = np.mean([fit.skew_uncertainty_ms for fit in fits])
    assert 0.5 < scatter / stated < 2.0, (scatter, stated)
    gains = np.std([fit.gain for fit in fits], ddof=1) / np.mean([fit.gain_uncertainty for fit in fits])
    assert 0.5 < gains < 2.0


def test_phase_uncertainty_is_bendat_and_piersols():
    """sigma = sqrt(1 - g^2) / (g sqrt(2 n_d)): 0.1 rad at g^2 = 0.5 and 50 averages; 0 at coherence 1."""
    assert phase_uncertainty_rad(np.array([0.5, 1.0]), 50) == pytest.approx([0.1, 0.0])
    assert averages_of(15_000, 2048) == 13  # (15000 - 1024) // 1024, as scipy's Welch counts them
