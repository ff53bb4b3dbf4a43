"""The skew correction's parts (``rtahs.control.skew``) against analytic answers.

* the cubic Lagrange delay line delays a sine by a non-integer number of ticks with amplitude and
  phase errors inside the Lagrange remainder bound |prod_k (D - k0 - k)| / 4! (w dt)^4 at 1-10 Hz;
* a whole number of ticks is an exact delay; a negative skew delays the load cell instead;
* the low-pass is a Butterworth: unit gain at 0 Hz, -3 dB at its cut-off, no start-up transient;
* the enabled tick runs as plain Python (``NUMBA_DISABLE_JIT=1``) with the compiled bytes;
* off by default: the fields are left out of a run's inputs, the kernel's state says disabled,
  and the controller's M_E / I_E come from the rig unless the controller sets them.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.config import ControllerConfig, SkewCorrectionConfig
from rtahs.control import skew
from rtahs.execution import build_controller
from rtahs.rig.simulated import SimulatedRig

from .helpers import DT, free_vibration_plan, rig_config, run


def run_line(config: SkewCorrectionConfig, force: np.ndarray, accel: np.ndarray, mass: float = 1.0) -> np.ndarray:
    """F_W = F_M + m a_M per tick (heave) through the compiled correction."""
    state = skew.new_sensor_filter(config, DT)
    measurement = np.zeros(ch.N_MEAS)
    out = np.zeros(ch.N_DOF)
    result = np.zeros(force.size)
    for i in range(force.size):
        measurement[ch.MEAS_LIFT_N] = force[i]
        measurement[ch.MEAS_ACCEL_HEAVE_MS2] = accel[i]
        skew.wind_force(state, measurement, np.array([mass, 0.0]), out)
        result[i] = out[0]
    return result


def sine_fit(t: np.ndarray, y: np.ndarray, omega: float) -> complex:
    """Complex amplitude c of y = Im(c exp(j w t)) by least squares."""
    design = np.column_stack([np.sin(omega * t), np.cos(omega * t)])
    s, c = np.linalg.lstsq(design, y, rcond=None)[0]
    return complex(s, c)


@pytest.mark.parametrize("skew_ms", [0.5, 1.0, 1.7, 3.0, 5.3])
@pytest.mark.parametrize("frequency_hz", [1.0, 3.0, 10.0])
def test_the_delay_line_delays_a_sine_by_a_fraction_of_a_tick(skew_ms, frequency_hz):
    n = 4000
    t = np.arange(n) * DT
    omega = 2 * math.pi * frequency_hz
    delayed = run_line(SkewCorrectionConfig(enabled=True, skew_ms=skew_ms), np.zeros(n), np.sin(omega * t))
    steady = slice(100, None)  # past the first readings, which the line repeats
    fitted = sine_fit(t[steady], delayed[steady], omega)
    delay_ticks = skew_ms * 1e-3 / DT
    first, _ = skew.lagrange_taps(delay_ticks)
    bound = abs(np.prod([delay_ticks - first - k for k in range(4)])) / 24 * (omega * DT) ** 4
    assert abs(abs(fitted) - 1.0) <= bound + 1e-12
    phase_error = np.angle(fitted) + omega * skew_ms * 1e-3  # ideal: exp(-j w skew)
    assert abs((phase_error + math.pi) % (2 * math.pi) - math.pi) <= bound + 1e-12
    assert bound < 2e-5  # the bound itself: what the 1-10 Hz band asks of a 2 ms loop


def test_a_whole_number_of_ticks_is_an_exact_delay_and_a_negative_skew_delays_the_force():
    rng = np.random.default_rng(3)
    signal = rng.normal(size=50)
    accel = run_line(SkewCorrectionConfig(enabled=True, skew_ms=6.0), np.zeros(50), signal)
    np.testing.assert_array_equal(accel[3:], signal[:-3])
    np.testing.assert_array_equal(accel[:3], signal[0])  # before its first reading, the line holds it
    force = run_line(SkewCorrectionConfig(enabled=True, skew_ms=-4.0), signal, np.zeros(50))
    np.testing.assert_array_equal(force[2:], signal[:-2])


def test_the_lowpass_is_a_butterworth_that_starts_at_rest():
    b, a = skew.butterworth_lowpass(60.0, DT)
    response = [np.polyval(b[::-1], 1 / z) / np.polyval(a[::-1], 1 / z) for z in np.exp(1j * 2 * math.pi * np.array([0.0, 60.0]) * DT)]
    assert abs(response[0]) == pytest.approx(1.0, abs=1e-12)
    assert abs(response[1]) == pytest.approx(1 / math.sqrt(2), abs=1e-12)  # pre-warped: -3 dB at the cut-off
    constant = run_line(SkewCorrectionConfig(enabled=True, lowpass_hz=60.0), np.full(20, 5.0), np.full(20, 2.0), mass=3.0)
    np.testing.assert_allclose(constant, 11.0, rtol=1e-14)


def test_the_correction_is_off_and_out_of_the_run_inputs_by_default():
    dumped = ControllerConfig().model_dump(mode="json")
    assert not {"skew_correction", "experimental_mass_kg", "experimental_inertia_kgm2"} & dumped.keys()
    assert not skew.new_sensor_filter(ControllerConfig().skew_correction, DT)[0]["enabled"]
    on = ControllerConfig.model_validate({"skew_correction": {"enabled": True, "skew_ms": 1.0}}).model_dump(mode="json")
    assert on["skew_correction"] == {"enabled": True, "skew_ms": 1.0}


@pytest.mark.parametrize("document, message", [
    ({"skew_correction": {"skew_ms": 10.5}}, "less than or equal to 10"),
    ({"dt_s": 0.001, "skew_correction": {"skew_ms": 6.0}}, "within 5 ticks"),
    ({"skew_correction": {"lowpass_hz": 250.0}}, "less than 250"),
    ({"dt_s": 0.004, "skew_correction": {"lowpass_hz": 200.0}}, "below the Nyquist"),
    ({"experimental_mass_kg": 0.0}, "greater than 0"),
])
def test_bad_settings_are_refused(document, message):
    with pytest.raises(ValueError, match=message):
        ControllerConfig.model_validate(document)


def test_the_controller_takes_m_e_and_i_e_from_its_config_else_from_the_rig():
    rig = SimulatedRig(rig_config(), DT)
    plan = free_vibration_plan(force_feedback=True)
    assert tuple(build_controller(ControllerConfig(), rig, plan).state["experimental_mass"][0]) == (2.974, 0.0232)
    config = ControllerConfig(experimental_mass_kg=3.1, experimental_inertia_kgm2=0.025)
    assert tuple(build_controller(config, rig, plan).state["experimental_mass"][0]) == (3.1, 0.025)


NOJIT_RUN = """
import sys
import numpy as np
sys.path.insert(0, {tests!r})
from control.helpers import free_vibration_plan, rig_config, run
from rtahs.config import ControllerConfig
config = ControllerConfig.model_validate({{"skew_correction": {{"enabled": True, "skew_ms": -1.3, "lowpass_hz": 60.0}}}})
outcome = run(free_vibration_plan(force_feedback=True, ramp_s=0.5, free_s=1.0), rig_config(), config)
np.save({out!r}, outcome.record)
"""


def test_the_corrected_loop_runs_as_plain_python_with_the_same_results(tmp_path):
    """``NUMBA_DISABLE_JIT=1`` (docs/architecture.md): the enabled path of the tick, as Python, gives the compiled bytes."""
    out = tmp_path / "record.npy"
    tests = str(Path(__file__).resolve().parents[1])
    subprocess.run([sys.executable, "-c", NOJIT_RUN.format(tests=tests, out=str(out))], check=True,
                   env={**os.environ, "NUMBA_DISABLE_JIT": "1"}, timeout=600)
    config = ControllerConfig.model_validate({"skew_correction": {"enabled": True, "skew_ms": -1.3, "lowpass_hz": 60.0}})
    compiled = run(free_vibration_plan(force_feedback=True, ramp_s=0.5, free_s=1.0), rig_config(), config).record
    np.testing.assert_array_equal(np.load(out), compiled)
