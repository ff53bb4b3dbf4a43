"""End stops of the simulated rig (``rtahs.rig.simulated_limits.EndStops``).

* physics: a steady force presses a side's bumper in by F / k, with k from the documented contact
  frequency and damping on the moving mass; a force beyond the bumper leaves the motor on the
  rigid frame;
* the promise: no recorded displacement beyond the stroke, whatever the faults (any combination
  of the fault kinds, extreme magnitudes included), while runs that stay clear of the bumpers are
  integrated exactly as without stops.
"""

from __future__ import annotations

import math

import numpy as np
import pydantic
from hypothesis import given, reject, settings
from hypothesis import strategies as st

from rtahs import channels as ch
from rtahs.config import FAULT_MAGNITUDE_DEFAULT, FAULT_MAGNITUDES, ConfigError, RigConfig
from rtahs.rig.simulated import SimulatedRig
from rtahs.rig.checks import check_rig
from rtahs.rig.simulated_limits import END_STOP_BUMPER_M, END_STOP_FREQUENCY_HZ, EndStops

from rtahs.runplan import RunPlan

from control.helpers import DT, controller_config, rig_config, run, tapered_sine

STROKE_M = RigConfig().motor.stroke_mm * 1e-3
ARM_M = RigConfig().specimen.support_arm_m


def side_stiffness_n_per_m(rig: RigConfig) -> float:
    """k of one side's bumpers: the stiffest contact mode (heave 2k/M or pitch 2k e^2/I) at 250 Hz."""
    mass = 4 * rig.motor.carriage_mass_kg + rig.specimen.mass_kg
    inertia = 4 * rig.motor.carriage_mass_kg * rig.specimen.support_arm_m**2 + rig.specimen.inertia_kgm2
    return (2 * math.pi * END_STOP_FREQUENCY_HZ) ** 2 / max(2 / mass, 2 * rig.specimen.support_arm_m**2 / inertia)


def free_mass_rig(**tunnel) -> RigConfig:
    """The default rig with motors that exert no force (a saturation at 0 N all run), no encoder
    rounding and no noise, in a steady wind with lift coefficient 1 and no moment or drag."""
    data = rig_config(quiet=True).model_dump()
    data["motor"]["encoder_resolution_um"] = 0.0
    data["tunnel"].update(turbulence_intensity=0.0, attack_angle_deg=0.0, **tunnel)
    data["tunnel"]["viv"].update(enabled=False, shedding_lift_coefficient=0.0)
    data["tunnel"]["coefficients"].update(cd=[0.0] * 5, cl=[1.0] * 5, cm=[0.0] * 5)
    data["faults"] = [{"kind": "motor_saturation", "at_s": 0.0, "duration_s": 100.0, "magnitude": 0.0}]
    return RigConfig.model_validate(data, strict=False)


def readings(rig: RigConfig, n_ticks: int) -> np.ndarray:
    """Every tick's measurement of the rig stepped on its own, the set point at rest (no controller,
    so no safety layer: the physics alone)."""
    sim = SimulatedRig(rig, DT)
    sim.reset(seed=0, n_ticks=n_ticks, initial_position=np.zeros(ch.N_DOF))
    out = np.empty((n_ticks, ch.N_MEAS))
    for i in range(n_ticks):
        out[i] = sim.read()
        sim.command(np.zeros(ch.N_DOF))
    return out


def test_a_steady_force_settles_on_the_bumper_with_the_computed_deflection():
    """Lift q B L (c_L = 1) on a mass the motors do not hold: it rises onto both upper bumpers and
    settles at the face plus L / (2 k) (the two sides share it; the damping takes the bounce)."""
    rig = free_mass_rig(wind_speed_m_s=20.0)
    lift_n = 0.5 * rig.tunnel.air_density * 20.0**2 * rig.specimen.width_m * rig.specimen.span_m
    stops = EndStops.from_config(rig)
    deflection_m = lift_n / (2 * side_stiffness_n_per_m(rig))
    assert 1e-6 < deflection_m < END_STOP_BUMPER_M  # 3 um: a stiff bumper, far from solid
    measured = readings(rig, 1500)
    heave = measured[:, ch.MEAS_HEAVE_M]
    assert heave[0] == 0.0 and heave.max() > stops.face_m  # it rose from rest onto the bumpers
    np.testing.assert_allclose(heave[-200:], stops.face_m + deflection_m, rtol=0, atol=2e-8)  # float32 steps are 3.7 nm here
    assert np.abs(measured[-200:, ch.MEAS_PITCH_RAD]).max() < 1e-7  # no moment: level on both sides
    assert measured[:, ch.MEAS_MOTOR_ABS_MAX_M].max() <= STROKE_M


def test_a_force_beyond_the_bumper_leaves_the_motor_on_the_frame():
    """The largest overload a campaign may ask for (1e5 N), grown over 0.8 s, passes what the bumpers
    hold (2 k x 1 mm, 17.6 kN) within 0.15 s: the rigid frame stops the carriage there and holds it."""
    data = free_mass_rig().model_dump()
    data["faults"].append({"kind": "load_cell_overload", "at_s": 0.1, "duration_s": 0.8, "magnitude": 1e5})
    rig = RigConfig.model_validate(data)
    stops = EndStops.from_config(rig)
    assert 1e5 * 0.15 / 0.8 > 2 * side_stiffness_n_per_m(rig) * END_STOP_BUMPER_M
    heave = readings(rig, 440)[:, ch.MEAS_HEAVE_M]  # the overload acts until tick 450
    assert heave.max() == np.float32(stops.frame_m)  # on the frame, not past it
    assert np.all(heave[-150:] == np.float32(stops.frame_m))  # and held there
    assert np.float32(stops.frame_m) < STROKE_M


SENSOR_CHANNELS = [c.name for c in ch.MEASUREMENT_CHANNELS[: ch.MEAS_ACCEL_PITCH_RADS2 + 1]]
EXTREME = st.sampled_from([0.0, 1e-3, 3.0, 500.0, 8000.0, 1e6, 1e9, 1e15])
SIGNED = st.one_of(EXTREME, EXTREME.map(lambda x: -x), st.floats(-1e5, 1e5, allow_nan=False))
FAULT = st.fixed_dictionaries({
    "kind": st.sampled_from(["sensor_dropout", "sensor_spike", "delay_spike", "motor_saturation", "load_cell_overload"]),
    "at_s": st.sampled_from([0.0, 0.3, 0.9, 1.4]),
    "duration_s": st.sampled_from([0.002, 0.05, 0.4, 3.0]),
    "channel": st.sampled_from(SENSOR_CHANNELS),
    "mode": st.sampled_from(["nan", "freeze"]),
    "magnitude": SIGNED,
})


def _fault(fault: dict) -> dict:
    """A drawn fault with its magnitude clipped into what a campaign may ask for of its kind
    (``config.FAULT_MAGNITUDES``: extremes land on the bounds, 1e5 N, 1e6), a delay spike also to
    what the rig's buffers hold."""
    low, high, _ = FAULT_MAGNITUDES.get(fault["kind"], FAULT_MAGNITUDE_DEFAULT)
    if fault["kind"] == "delay_spike":
        high = 200.0
    return {**fault, "magnitude": min(max(fault["magnitude"], low), high)}


STOP_PLAN = RunPlan(n_ticks=1000, dt_s=DT, prescribed_target=np.stack([tapered_sine(2.0, 0.030, 2.0, 0.5), tapered_sine(1.5, 0.05, 2.0, 0.5)], axis=1),
                    release_tick=1001, integrate_dof=(False, False), segments=(), force_feedback=False)


@settings(max_examples=60)
@given(faults=st.lists(FAULT, min_size=1, max_size=5), compensation=st.sampled_from(["none", "improved_aic"]))
def test_no_recorded_displacement_passes_the_stroke_whatever_the_faults(faults, compensation):
    """Any combination of the fault kinds, at extreme magnitudes too, on a motion reaching 35 mm."""
    try:
        rig = RigConfig.model_validate({"faults": [_fault(f) for f in faults]})
        check_rig(rig, DT)
    except (pydantic.ValidationError, ConfigError):
        reject()  # a fault the configuration refuses cannot reach the rig
    outcome = run(STOP_PLAN, rig, controller_config(compensation))
    heave = np.abs(outcome.channel("measured_heave_m"))
    pitch = np.abs(outcome.channel("measured_pitch_rad"))
    motors = outcome.channel("motor_abs_max_m")
    for recorded in (heave, ARM_M * pitch, motors):
        assert not np.nanmax(recorded, initial=0.0) > STROKE_M, outcome.reason
