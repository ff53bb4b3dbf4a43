"""Physics of the simulated rig (DESIGN.md section 5) against analytic expectations.

* motors: ~18 ms equivalent delay, |H| ~ 1 over 0.1-10 Hz (thesis Eq. 3.1), identified (never
  assumed) by the random-signal procedure; the transport delay adds one for one;
* accelerometer: the specimen's acceleration, -w^2 A sin(w (t - tau_acc) + phi) for a measured
  displacement A sin(w t + phi), with its own delay (the tick average is centred half a tick back
  and is part of ``delay_ms``);
* load cells: the force through the supports, F_ext - M_E a, with their own delay;
* encoders quantised to their resolution; sensor noise of the configured size.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtahs.analysis.sine_fit import fit_sine
from rtahs.execution import execute
from rtahs.procedures.delay_identification import DelayIdentification
from rtahs.recording import Recording
from rtahs.rig.simulated import SimulatedRig

from control.helpers import DT, controller_config, prescribed_plan, rig_config, run, tapered_sine


def identify(rig, dof: str = "heave"):
    procedure = DelayIdentification()
    params = procedure.Params(dof=dof)
    controller = procedure.controller_for_run(params, controller_config())
    plan = procedure.prepare(params, rig, controller)
    outcome = run(plan, rig, controller)
    assert outcome.status == "finished", outcome.reason
    return procedure.analyze(Recording.from_outcome(outcome, plan.metadata), params).metrics


@pytest.fixture(scope="module")
def default_identification():
    return identify(rig_config())


def test_default_rig_has_the_thesis_delay(default_identification):
    metrics = default_identification
    assert metrics["delay_ms"] == pytest.approx(18.0, abs=0.5)  # Eq. 3.1: 6.578 deg/Hz = 18.27 ms
    assert metrics["magnitude_mean"] == pytest.approx(1.0, abs=0.03)
    assert metrics["phase_slope_deg_per_hz"] == pytest.approx(-0.36 * metrics["delay_ms"], rel=1e-12)


def test_transport_delay_adds_one_for_one(default_identification):
    base = rig_config().motor.transport_delay_ms
    longer = identify(rig_config(motor=dict(transport_delay_ms=base + 6.0)))
    assert longer["delay_ms"] - default_identification["delay_ms"] == pytest.approx(6.0, abs=0.1)
    assert longer["magnitude_mean"] == pytest.approx(default_identification["magnitude_mean"], abs=0.01)


def test_pitch_servo_has_the_heave_servo_delay(default_identification):
    """The pitch loop has the heave loop's closed-loop poles (rtahs.rig.servo docstring)."""
    pitch = identify(rig_config(), dof="pitch")
    assert pitch["delay_ms"] == pytest.approx(default_identification["delay_ms"], abs=0.1)


def sine_run(frequency_hz: float, rig, amplitude_m: float = 0.01, duration_s: float = 5.0):
    outcome = run(prescribed_plan(tapered_sine(frequency_hz, amplitude_m, duration_s)), rig, controller_config("none"))
    assert outcome.status == "finished", outcome.reason
    t = np.arange(outcome.record.shape[0]) * DT
    steady = slice(int(1.5 / DT), None)
    fit = fit_sine(t[steady], outcome.channel("measured_heave_m")[steady], frequency_hz)
    return outcome, t, steady, fit


@pytest.mark.parametrize("accelerometer_delay_ms", [1.0, 2.5])
@pytest.mark.parametrize("frequency_hz", [1.0, 3.0, 5.0])
def test_accelerometer_reads_the_delayed_acceleration(frequency_hz, accelerometer_delay_ms):
    rig = rig_config(accelerometer=dict(delay_ms=accelerometer_delay_ms), quiet=True)
    outcome, t, steady, fit = sine_run(frequency_hz, rig)
    omega = 2 * math.pi * frequency_hz
    expected = -omega**2 * fit.amplitude * np.sin(omega * (t - accelerometer_delay_ms * 1e-3) + fit.phase_rad)
    error = outcome.channel("accel_heave_ms2")[steady] - expected[steady]
    assert np.abs(error).max() < 0.005 * omega**2 * fit.amplitude
    # one tick of delay more or less would not pass: it is w dt = 1.3 % (1 Hz) to 6.3 % (5 Hz) of the peak
    wrong = -omega**2 * fit.amplitude * np.sin(omega * (t - accelerometer_delay_ms * 1e-3 - DT) + fit.phase_rad)
    assert np.abs(outcome.channel("accel_heave_ms2")[steady] - wrong[steady]).max() > 0.005 * omega**2 * fit.amplitude


@pytest.mark.parametrize("load_cell_delay_ms", [2.0, 3.3])
@pytest.mark.parametrize("frequency_hz", [1.0, 3.0, 5.0])
def test_load_cell_reads_minus_the_specimen_inertia_without_wind(frequency_hz, load_cell_delay_ms):
    rig = rig_config(load_cell=dict(delay_ms=load_cell_delay_ms), quiet=True)
    outcome, t, steady, fit = sine_run(frequency_hz, rig)
    omega, mass = 2 * math.pi * frequency_hz, rig.specimen.mass_kg
    # F_M = F_ext - M_E a with F_ext = 0 and a = -w^2 A sin(...): + M_E w^2 A sin(w (t - tau_lc) + phi)
    expected = mass * omega**2 * fit.amplitude * np.sin(omega * (t - load_cell_delay_ms * 1e-3) + fit.phase_rad)
    error = outcome.channel("force_lift_n")[steady] - expected[steady]
    assert np.abs(error).max() < 0.005 * mass * omega**2 * fit.amplitude
    # nothing in drag or moment for a pure heave
    assert np.all(outcome.channel("force_drag_n") == 0.0)
    assert np.all(outcome.channel("force_moment_nm") == 0.0)


def test_inertial_force_removal_leaves_only_the_sensor_skew():
    """F_W = F_M + M_E a_M (Eq. 2.2) with equal sensor delays is zero without wind (to float32)."""
    rig = rig_config(load_cell=dict(delay_ms=1.0), accelerometer=dict(delay_ms=1.0), quiet=True)
    outcome, t, steady, fit = sine_run(3.0, rig)
    peak = rig.specimen.mass_kg * (2 * math.pi * 3.0) ** 2 * fit.amplitude
    assert np.abs(outcome.channel("wind_force_lift_n")).max() < 1e-6 * peak


def held_in_the_wind(rig) -> tuple[object, SimulatedRig]:
    """The motors held at 0 for 4 s with the tunnel's wind on the specimen."""
    controller = controller_config("none")
    simulated = SimulatedRig(rig, controller.dt_s)
    outcome = execute(prescribed_plan(np.zeros(2001)), simulated, controller, seed=3)
    assert outcome.status == "finished", outcome.reason
    return outcome, simulated


def steady_wind(**tunnel):
    return rig_config(tunnel=dict(wind_speed_m_s=8.0, attack_angle_deg=3.0, turbulence_intensity=0.0) | tunnel,
                      viv=dict(enabled=False, shedding_lift_coefficient=0.0), quiet=True)


def test_load_cell_reads_the_static_wind_load():
    rig = steady_wind()
    outcome, simulated = held_in_the_wind(rig)
    q = 0.5 * rig.tunnel.air_density * 8.0**2
    spec = rig.specimen
    # thesis Table 3.3 at +3 deg: CD 0.259385, CL 0.320959, CM -0.03668 (Eq. 3.3 normalisation, whole span)
    expected = (q * spec.width_m * 0.259385 * spec.span_m, q * spec.width_m * 0.320959 * spec.span_m,
                q * spec.width_m**2 * -0.03668 * spec.span_m)
    late = slice(-500, None)  # after the servo has absorbed the load's onset: a = 0
    for name, value in zip(("force_drag_n", "force_lift_n", "force_moment_nm"), expected):
        np.testing.assert_allclose(outcome.channel(name)[late], value, rtol=1e-5)
    np.testing.assert_allclose(outcome.channel("wind_force_lift_n")[late], expected[1], rtol=1e-5)
    # the PI velocity loop leaves no static position error under the load
    assert np.abs(outcome.channel("measured_heave_m")[late]).max() <= 1e-6


def test_load_cell_wind_part_has_the_inertial_parts_timing():
    """The load cell cannot tell the wind from the inertia: both parts of F_ext - M_E a share its filter.

    The rig applies the external force computed at tick i during [t_i, t_{i+1}]
    (``send_and_advance``), and its sensors average over the last tick. With the load cell and the
    accelerometer both at the minimum delay (1 ms: the tick average alone) the inertia cancels
    exactly in Eq. 2.2, and F_W = F_M + M_E a_M at tick i must be the force that acted during
    [t_{i-1}, t_i]: the tunnel's load of tick i - 1. Buffeting (5 % turbulence) makes every tick's
    load different. (An earlier rig put the load of tick i into the average over [t_{i-1}, t_i]:
    the wind part of F_M arrived one tick before its inertial part.)
    """
    rig = steady_wind(turbulence_intensity=0.05)
    rig = rig.model_copy(update={"load_cell": rig.load_cell.model_copy(update={"delay_ms": 1.0}),
                                 "accelerometer": rig.accelerometer.model_copy(update={"delay_ms": 1.0})})
    outcome, simulated = held_in_the_wind(rig)
    lift = simulated.wind_load[:, 1]
    assert np.std(np.diff(lift)) > 1e-3 * np.abs(lift).mean()  # a load that changes every tick
    wind_force = outcome.channel("wind_force_lift_n")
    np.testing.assert_allclose(wind_force[1:], lift[:-1], rtol=1e-6)


def test_sensor_noise_has_the_configured_size():
    rig = rig_config()  # noise on: 0.02 N per load-cell axis, 0.005 m/s^2
    outcome = run(prescribed_plan(np.zeros(10001)), rig, controller_config("none"))
    # four cells summed: lift sigma = 2 x 0.02 N; heave is the mean of two accelerometers: sigma/sqrt(2)
    assert np.std(outcome.channel("force_lift_n")) == pytest.approx(2 * rig.load_cell.noise_n, rel=0.03)
    assert np.std(outcome.channel("force_drag_n")) == pytest.approx(2 * rig.load_cell.noise_n, rel=0.03)
    assert np.std(outcome.channel("accel_heave_ms2")) == pytest.approx(rig.accelerometer.noise_ms2 / np.sqrt(2), rel=0.03)
    # white: neighbouring samples uncorrelated
    accel = outcome.channel("accel_heave_ms2")
    assert abs(np.corrcoef(accel[1:], accel[:-1])[0, 1]) < 0.05
    # the motors do not move at rest, and the encoders read exactly zero
    assert np.all(outcome.channel("measured_heave_m") == 0.0)


def test_encoders_are_quantised_to_their_resolution():
    rig = rig_config(motor=dict(encoder_resolution_um=5.0))
    outcome, t, steady, fit = sine_run(2.0, rig)
    heave_um = outcome.channel("measured_heave_m") * 1e6
    np.testing.assert_allclose(heave_um / 5.0, np.round(heave_um / 5.0), atol=1e-3)  # float32 of multiples of 5 um
    assert np.unique(np.round(heave_um / 5.0)).size > 100  # and it does move
