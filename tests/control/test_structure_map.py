"""A numerical substructure of any size mapped onto the rig's two DOFs (``RunPlan.rig_map``)."""

from __future__ import annotations

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.config import CompensationConfig, ControllerConfig
from rtahs.control.integrator import cdm_response
from rtahs.control.loop import Controller

DT_S = 1 / 4096
MASS = np.diag([2.0, 1.0, 1.5])
STIFFNESS = np.array([[3e4, -1e4, 0.0], [-1e4, 2e4, -1e4], [0.0, -1e4, 1e4]])
DAMPING = 1e-3 * STIFFNESS
PHI = np.array([[1.0, 0.5, 0.0], [0.0, 0.0, 2.0]])  # heave: y0 + y1/2; pitch: 2 y2


def _controller(force_feedback: bool) -> Controller:
    config = ControllerConfig(dt_s=DT_S, compensation=CompensationConfig(method="none"))
    controller = Controller(config, experimental_mass=(0.0, 0.0), integrate_dof=(True, True, True), force_feedback=force_feedback,
                            stroke_m=1.0, load_cell_range_n=1e9, accelerometer_range_ms2=1e9, support_arm_m=0.0, rig_map=PHI)
    controller.set_structure(MASS, DAMPING, STIFFNESS)
    controller.set_initial_target(np.zeros(3), np.zeros(3))
    return controller


def _ground_load(n_ticks: int) -> np.ndarray:
    t = np.arange(n_ticks) * DT_S
    return -np.outer(np.sin(2 * np.pi * 3 * t), MASS @ np.ones(3))


def test_a_three_dof_structure_follows_eq_2_5_and_the_rig_is_driven_by_phi_y() -> None:
    n_ticks = 2000
    load = _ground_load(n_ticks)
    controller = _controller(force_feedback=False)
    targets = np.zeros((n_ticks, ch.N_DOF))
    measurement = np.zeros(ch.N_MEAS)
    for i in range(n_ticks):
        out = controller.tick(measurement, np.zeros(3), load[i], True)
        targets[i] = out[ch.OUT_TARGET : ch.OUT_TARGET + ch.N_DOF]
    reference = cdm_response(MASS, DAMPING, STIFFNESS, load, DT_S)
    np.testing.assert_allclose(targets, reference[:n_ticks] @ PHI.T, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(controller.command, PHI @ reference[n_ticks])  # compensation none: the command is Phi y^{i+1}


def test_the_fed_back_force_enters_as_phi_transpose_f_w() -> None:
    """A constant measured lift and moment act on the structure as the load Phi^T F_W."""
    n_ticks = 500
    wind = np.array([3.0, -2.0])
    controller = _controller(force_feedback=True)
    measurement = np.zeros(ch.N_MEAS)
    measurement[ch.MEAS_LIFT_N], measurement[ch.MEAS_MOMENT_NM] = wind
    for _ in range(n_ticks):
        controller.tick(measurement, np.zeros(3), np.zeros(3), True)
    reference = cdm_response(MASS, DAMPING, STIFFNESS, np.tile(PHI.T @ wind, (n_ticks, 1)), DT_S)
    np.testing.assert_allclose(controller.state["x_current"][0, :3], reference[n_ticks], rtol=1e-12, atol=0)


@pytest.mark.parametrize("kwargs, message", [
    ({"integrate_dof": (True, True, True)}, "needs a rig map"),
    ({"integrate_dof": (True,) * 3, "rig_map": np.ones((2, 2))}, "must be 2 x 3"),
    ({"integrate_dof": (True,) * (ch.N_STRUCTURE_MAX + 1), "rig_map": np.ones((2, ch.N_STRUCTURE_MAX + 1))}, "1 to 8 DOFs"),
])
def test_a_structure_that_does_not_fit_the_rig_is_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Controller(ControllerConfig(), experimental_mass=(0.0, 0.0), force_feedback=False, stroke_m=1.0, load_cell_range_n=1.0,
                   accelerometer_range_ms2=1.0, support_arm_m=0.0, **kwargs)


def test_a_held_force_enters_eq_2_5_as_the_mean_of_two_samples() -> None:
    """``force_held``: the structure sees (F_W^i + F_W^{i-1})/2, e.g. half a force step at its first tick."""
    config = ControllerConfig(dt_s=DT_S, compensation=CompensationConfig(method="none"))
    controller = Controller(config, experimental_mass=(0.0, 0.0), integrate_dof=(True, True, True), force_feedback=True, stroke_m=1.0,
                            load_cell_range_n=1e9, accelerometer_range_ms2=1e9, support_arm_m=0.0, rig_map=PHI, force_held=True)
    controller.set_structure(MASS, DAMPING, STIFFNESS)
    controller.set_initial_target(np.zeros(3), np.zeros(3))
    lift = np.sin(np.arange(300) * 0.05) + 1.0
    measurement = np.zeros(ch.N_MEAS)
    for value in lift:
        measurement[ch.MEAS_LIFT_N] = value
        controller.tick(measurement, np.zeros(3), np.zeros(3), True)
    held = 0.5 * (lift + np.concatenate([[0.0], lift[:-1]]))
    reference = cdm_response(MASS, DAMPING, STIFFNESS, np.outer(held, PHI[0]), DT_S)
    np.testing.assert_allclose(controller.state["x_current"][0, :3], reference[-1], rtol=1e-12, atol=0)
