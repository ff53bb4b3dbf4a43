"""Skew correction and the stability prediction on the simulated rig (issue 14, parts 3 and 4).

* correction off/on at the default rig's 1 ms skew: Table 4.1's free vibration at 15 kg (the
  thesis's largest excess, +0.16 points) shows the Eq. 4.7 excess (~+0.19 at 3 Hz, ~+0.32 at
  5 Hz) without it and is within 0.02 of the target damping with it;
* the critical skew predicted by ``rtahs.analysis.hybrid_stability`` at 15 kg, 3 Hz with the
  default compensator is within 20 % of the simulation's: 0.8x the prediction runs, 1.2x trips,
  oscillating at the predicted phase crossover (~131 Hz);
* the compensator the prediction assumes is where the simulated Improved AIC comes to rest;
* the robust option (``lowpass_hz`` 60 Hz) keeps a 3 ms skew at 15 kg stable for the thesis's
  60 s, with or without the skew corrected, and the damping is within 0.03 of the target after
  correction (the delay line's, or Eq. 4.7's lowering of the target).
"""

from __future__ import annotations

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.analysis import hybrid_stability as hs
from rtahs.config import ControllerConfig
from rtahs.loop_model import predicted_loop
from rtahs.procedures.free_vibration import FreeVibration
from rtahs.recording import Recording

from .helpers import DT, prescribed_plan, rig_config, run, tapered_sine

TARGET_MASS_KG, TARGET_HZ = 15.0, 3.0


def free_vibration_run(rig, controller: ControllerConfig, **params):
    """A free-vibration run of the thesis's protocol (60 s, released from 10 mm): (outcome, plan, params)."""
    procedure = FreeVibration()
    params = procedure.Params(**{"mass_kg": TARGET_MASS_KG, "frequency_hz": TARGET_HZ, **params})
    controller = procedure.controller_for_run(params, controller)
    plan = procedure.prepare(params, rig, controller)
    return run(plan, rig, controller, seed=2021), plan, params


def free_vibration(rig, controller: ControllerConfig, **params):
    """(status, metrics) of ``free_vibration_run``; (status, reason) when it did not finish."""
    outcome, plan, params = free_vibration_run(rig, controller, **params)
    if outcome.status != "finished":
        return outcome.status, outcome.reason
    return outcome.status, FreeVibration().analyze(Recording.from_outcome(outcome, plan.metadata), params).metrics


def oscillation_hz(outcome, before_s: float = 0.5) -> float:
    """The accelerometer's spectral peak above 20 Hz over the ``before_s`` before the trip."""
    trip_tick = int(round(outcome.trip["time_s"] / DT))
    accel = outcome.record[trip_tick - int(before_s / DT) : trip_tick, ch.MEAS_ACCEL_HEAVE_MS2]
    n_fft = 2**14
    spectrum = np.abs(np.fft.rfft((accel - accel.mean()) * np.hanning(accel.size), n_fft))
    frequency = np.fft.rfftfreq(n_fft, DT)
    above = frequency > 20.0
    return float(frequency[above][np.argmax(spectrum[above])])


def corrected(skew_ms: float, lowpass_hz: float | None = None) -> ControllerConfig:
    return ControllerConfig.model_validate({"skew_correction": {"enabled": True, "skew_ms": skew_ms, "lowpass_hz": lowpass_hz}})


@pytest.mark.parametrize("frequency_hz, displacement_mm", [(3.0, 10.0), (5.0, 5.0)])
@pytest.mark.parametrize("damping_pct", [0.2, 0.8])
def test_the_correction_removes_the_skew_damping_at_15_kg(frequency_hz, displacement_mm, damping_pct):
    rig = rig_config()  # load cell 2 ms, accelerometer 1 ms: a 1 ms skew
    cases = {"frequency_hz": frequency_hz, "initial_displacement_mm": displacement_mm, "damping_pct": damping_pct}
    status, off = free_vibration(rig, ControllerConfig(), **cases)
    assert status == "finished"
    assert off["damping_measured_pct"] - damping_pct > 0.1  # Table 4.1: the hybrid test's excess
    status, on = free_vibration(rig, corrected(1.0), **cases)
    assert status == "finished"
    assert abs(on["damping_measured_pct"] - damping_pct) <= 0.02


def test_improved_aic_comes_to_rest_where_the_prediction_assumes():
    rig, controller = rig_config(), ControllerConfig()
    outcome = run(prescribed_plan(tapered_sine(TARGET_HZ, 0.01, 30.0)), rig, controller)  # a steady 3 Hz, 10 mm sine
    alpha = outcome.record[-1, ch.N_MEAS + ch.OUT_ALPHA + ch.HEAVE]
    gain = outcome.record[-1, ch.N_MEAS + ch.OUT_GAIN + ch.HEAVE]
    loop = predicted_loop(rig, controller, TARGET_MASS_KG, TARGET_HZ, 0.002)
    assert alpha == pytest.approx(loop.alpha, rel=0.01)
    assert gain == pytest.approx(loop.gain, rel=0.01)


@pytest.fixture(scope="module")
def predicted_critical_skew_ms() -> float:
    loop = predicted_loop(rig_config(), ControllerConfig(), TARGET_MASS_KG, TARGET_HZ, 0.002)
    return hs.critical_skew_s(loop) * 1e3


def test_the_predicted_critical_skew_is_the_simulations_within_20_percent(predicted_critical_skew_ms):
    assert 1.0 < predicted_critical_skew_ms < 2.0  # issue 14: ~1.5 ms
    accelerometer_ms = rig_config().accelerometer.delay_ms
    for factor, stable in ((0.8, True), (1.2, False)):
        rig = rig_config(load_cell={"delay_ms": accelerometer_ms + factor * predicted_critical_skew_ms})
        outcome, _, _ = free_vibration_run(rig, ControllerConfig(), damping_pct=0.2, duration_s=30.0)
        if stable:
            assert outcome.status == "finished", outcome.reason
        else:
            assert outcome.status == "aborted" and "accelerometer" in outcome.reason, (outcome.status, outcome.reason)
            predicted = hs.margins(predicted_loop(rig, ControllerConfig(), TARGET_MASS_KG, TARGET_HZ, 0.002))
            assert predicted.gain_margin < 1.0
            assert oscillation_hz(outcome) == pytest.approx(predicted.phase_crossover_hz, rel=0.03)  # the ~130 Hz that trips it


def test_the_prediction_says_which_settings_hold_a_3_ms_skew():
    rig = rig_config(load_cell={"delay_ms": 4.0})
    def stable(controller: ControllerConfig) -> bool:
        return hs.is_stable(predicted_loop(rig, controller, TARGET_MASS_KG, TARGET_HZ, 0.002))
    assert not stable(ControllerConfig())
    assert stable(corrected(3.0)) and stable(corrected(0.0, lowpass_hz=60.0)) and stable(corrected(3.0, lowpass_hz=60.0))


@pytest.mark.parametrize("skew_ms, correct_sensor_skew", [(3.0, False), (0.0, True)])
def test_the_lowpass_holds_a_3_ms_skew_at_15_kg_for_60_s(skew_ms, correct_sensor_skew):
    rig = rig_config(load_cell={"delay_ms": 4.0})  # accelerometer 1 ms: a 3 ms skew
    status, reason = free_vibration(rig, ControllerConfig(), damping_pct=0.8)
    assert status == "aborted" and "accelerometer" in reason  # uncorrected and unfiltered, it trips
    status, metrics = free_vibration(rig, corrected(skew_ms, lowpass_hz=60.0), damping_pct=0.8, correct_sensor_skew=correct_sensor_skew)
    assert status == "finished"
    assert abs(metrics["damping_measured_pct"] - 0.8) <= 0.03
