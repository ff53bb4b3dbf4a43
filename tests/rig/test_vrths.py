"""The vRTHS benchmark's plant (``rig.kind: vrths``): exact discretisation, delay, noise, limits."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from rtahs import channels as ch
from rtahs.config import CompensationConfig, ControllerConfig, RigConfig, VrthsConfig
from rtahs.control.compensation import tustin_lead
from rtahs.execution import execute, run_stepped
from rtahs.rig.registry import backend, build_rig
from rtahs.rig.vrths import VrthsRig, plant_matrices, transfer_function, zero_order_hold
from rtahs.runplan import RunPlan

DT_S = 1 / 4096


@pytest.mark.parametrize("parameters", [{}, {"a3": 5.0, "b1": 430.0, "b2": 1.03e5, "specimen_stiffness_n_per_m": 1.14e6}])
def test_the_zero_order_hold_plant_is_the_closed_form_times_half_a_tick(parameters: dict) -> None:
    config = VrthsConfig(**parameters)
    ad, bd = zero_order_hold(*plant_matrices(config), DT_S)
    frequency_hz = np.array([0.5, 3.6, 16.0, 38.0])  # up to the frames' highest mode
    z = np.exp(2j * np.pi * frequency_hz * DT_S)
    discrete = np.array([np.linalg.solve(zk * np.eye(5) - ad, bd)[3] for zk in z])
    # the hold is a half-tick delay to second order in w dt: the rest is below (w dt)^2 / 12 at 38 Hz
    rest = (2 * np.pi * frequency_hz[-1] * DT_S) ** 2 / 12
    np.testing.assert_allclose(discrete * np.exp(1j * np.pi * frequency_hz * DT_S), transfer_function(config, frequency_hz), rtol=rest)


def _run(rig_config: RigConfig, command_m: np.ndarray, seed: int = 3, stepped: bool = False):
    """The rig's measured record when the controller's target (compensation none) is ``command_m``
    (compiled free run, or ``stepped`` tick by tick)."""
    n = command_m.size - 1
    target = np.column_stack([command_m, np.zeros(n + 1)])
    plan = RunPlan(n_ticks=n, dt_s=DT_S, prescribed_target=target, release_tick=n + 1, integrate_dof=(False, False), segments=(),
                   force_feedback=False)
    controller = ControllerConfig(dt_s=DT_S, compensation=CompensationConfig(method="none"))
    return (run_stepped if stepped else execute)(plan, build_rig(rig_config, DT_S), controller, seed)


def test_the_measured_force_is_one_sample_old_and_a_run_is_the_same_bytes_by_seed() -> None:
    quiet = RigConfig(kind="vrths", vrths=VrthsConfig(displacement_noise_m=0.0, force_noise_n=0.0, converter_resolution=0.0))
    command = 1e-3 * np.sin(2 * np.pi * 2.0 * np.arange(4097) * DT_S)
    outcome = _run(quiet, command)
    rig = VrthsRig(quiet, DT_S)
    rig.reset(seed=0, n_ticks=10, initial_position=np.zeros(2))
    forces = []
    for i in range(10):
        forces.append(rig.state["z"][0, 2])
        measurement = rig.read()
        assert measurement[ch.MEAS_LIFT_N] == (-forces[i - 1] if i else 0.0)
        rig.command(outcome.record[i, ch.N_MEAS + ch.OUT_COMMAND : ch.N_MEAS + ch.OUT_COMMAND + 2])
    noisy = RigConfig(kind="vrths")
    first, again = _run(noisy, command, seed=5), _run(noisy, command, seed=5)
    assert first.record.tobytes() == again.record.tobytes()
    error = first.record[:, ch.MEAS_HEAVE_M] - outcome.record[:, ch.MEAS_HEAVE_M]
    assert np.std(error) == pytest.approx(1.6e-5, rel=0.05)  # the displacement noise (quantised to 2^-18)


@pytest.mark.parametrize("stepped", [False, True])
def test_a_command_too_fast_for_the_actuator_trips_the_velocity_limit_and_the_run_stops_at_rest(stepped: bool) -> None:
    command = 5e-3 * np.sin(2 * np.pi * 30.0 * np.arange(8193) * DT_S)  # 0.94 m/s asked for: beyond 300 mm/s
    outcome = _run(RigConfig(kind="vrths", vrths=VrthsConfig(stroke_mm=50.0)), command, stepped=stepped)
    assert outcome.status == "aborted"
    assert outcome.trip_rule == "actuator_velocity"
    assert outcome.trip["limit"] == pytest.approx(0.3)
    assert outcome.record[-1, ch.N_MEAS + ch.OUT_STATUS] == 2  # ramped to rest, stopped
    assert np.all(np.abs(outcome.record[:, ch.MEAS_MOTOR_ABS_MAX_M]) < 50e-3)


def test_the_stroke_limit_is_the_safety_layers_stroke_rule() -> None:
    command = np.minimum(np.arange(20001) * DT_S * 2e-3, 9e-3)  # a slow ramp to 9 mm: beyond the 7 mm stroke
    outcome = _run(RigConfig(kind="vrths", vrths=VrthsConfig(velocity_limit_mm_s=1e4)), command)
    assert outcome.status == "aborted" and outcome.trip_rule in ("stroke", "command_stroke")


def test_a_plant_parameter_is_validated_and_only_for_the_vrths_rig() -> None:
    with pytest.raises(ValidationError, match="b2"):
        RigConfig(kind="vrths", vrths={"b2": -1.0})
    with pytest.raises(ValidationError, match="rig.vrths is only for"):
        RigConfig(kind="simulated", vrths={"a3": 4.0})
    assert backend("vrths").compiled and backend("vrths").benchmark_plant
    assert "vrths" not in RigConfig().model_dump()  # absent from other rigs' run inputs


def test_the_lead_filter_is_tustins_first_order_section() -> None:
    """GT = (g s + p)/(s + p) by Tustin: unity at 0 Hz, g at the Nyquist frequency."""
    b0, b1, a1 = tustin_lead(50.8316, 8570.40, DT_S)
    assert (b0 + b1) / (1 + a1) == pytest.approx(1.0, rel=1e-12)
    assert (b0 - b1) / (1 - a1) == pytest.approx(50.8316, rel=1e-12)
