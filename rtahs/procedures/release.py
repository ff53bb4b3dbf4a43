"""Bringing the model to an initial displacement and letting it go: shared by free vibration and VIV.

The model is brought smoothly (half-cosine, ``lead_in_s``) to the initial displacement and held
there by a numerical force K x_0 on the target structure, which is then let go over ``release_s``
(a half-cosine, short against the period). A sudden release would turn the step in the target's
acceleration into a step in the compensated command's velocity (the inverse compensation leads by
~16 ms): a jolt of ~20 m/s^2 at 4 Hz and 10 mm that trips the +-2 g accelerometer.
"""

from __future__ import annotations

import math

import numpy as np

from rtahs.analysis.damping import equivalent_damping_ratio
from rtahs.config import RigConfig
from rtahs.control.stability import cdm_stability_ratio
from rtahs.procedures.base import PlanError, check_run_ticks
from rtahs.rig.registry import is_hybrid
from rtahs.runplan import RunPlan, StructureSegment, sdof_structure
from rtahs.signals import smooth_ramp


def check_stability(mass_kg: float, frequency_hz: float, dt_s: float, field: str = "params.frequency_hz") -> None:
    """PlanError (on ``field``) unless the CDM is stable for this mode: dt/T_n < 1/pi (Eq. 2.6)."""
    mass, _, stiffness = sdof_structure(mass_kg, frequency_hz, 0.0)
    ratio = cdm_stability_ratio(mass, stiffness, dt_s)
    if ratio >= 1 / math.pi:
        raise PlanError(field, frequency_hz, f"dt/T_n = {ratio:.3f} must be < 1/pi (Eq. 2.6): f < {1 / (math.pi * dt_s):.1f} Hz")


def skew_damping_pct(frequency_hz: float, mass_kg: float, rig: RigConfig) -> float:
    """Damping the sensor skew adds on this rig (Eq. 4.7, from its configured sensor delays), in %."""
    return 100 * equivalent_damping_ratio(frequency_hz, rig.load_cell.delay_ms * 1e-3, rig.accelerometer.delay_ms * 1e-3,
                                          rig.specimen.mass_kg, mass_kg)


def structural_damping_pct(damping_pct: float, frequency_hz: float, mass_kg: float, rig: RigConfig, correct_sensor_skew: bool) -> float:
    """The target damping to integrate: the intended one, less Eq. 4.7's skew damping on a hybrid
    rig when ``correct_sensor_skew`` (the thesis's preliminary-test correction, section 4.1.2)."""
    if not (correct_sensor_skew and is_hybrid(rig.kind)):
        return damping_pct
    structural = damping_pct - skew_damping_pct(frequency_hz, mass_kg, rig)
    if structural < 0:
        raise PlanError("params.damping_pct", damping_pct, f"must exceed the sensor skew's added damping (Eq. 4.7: "
                        f"{skew_damping_pct(frequency_hz, mass_kg, rig):.3f} %) when correct_sensor_skew is set")
    return structural


def released_heave_plan(mass_kg: float, frequency_hz: float, damping_pct: float, initial_displacement_mm: float, lead_in_s: float,
                        hold_s: float, release_s: float, duration_s: float, force_feedback: bool, dt_s: float) -> RunPlan:
    """Lead-in, hold and release of a heave SDOF target; ``metadata['release_time_s']`` marks t = 0."""
    mass, damping, stiffness = sdof_structure(mass_kg, frequency_hz, damping_pct / 100)
    return released_plan(mass, damping, stiffness, (initial_displacement_mm * 1e-3, 0.0), (True, False), lead_in_s, hold_s,
                         release_s, duration_s, force_feedback, dt_s)


def released_plan(mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, initial_position: tuple[float, ...],
                  integrate_dof: tuple[bool, ...], lead_in_s: float, hold_s: float, release_s: float, duration_s: float,
                  force_feedback: bool, dt_s: float, rig_map: np.ndarray | None = None) -> RunPlan:
    """Lead-in, hold and release of the target (M, C, K) from ``initial_position`` (the structure's
    DOFs: heave [m] and pitch [rad] without a ``rig_map``, the modal coordinates with one; a DOF not
    integrated stays at zero): each integrated DOF is moved there smoothly, held by the numerical
    force K_jj x_0,j (K diagonal: no static coupling), which is let go over ``release_s``;
    ``metadata['release_time_s']`` marks t = 0, and the free record lasts ``duration_s``.
    ``rig_map``: the plan's Phi (``RunPlan.rig_map``), for a structure of other DOFs than the rig's."""
    ramp = max(2, int(round(lead_in_s / dt_s)))
    release = ramp + int(round(hold_s / dt_s))
    n_ticks = check_run_ticks("params.duration_s", duration_s, release + int(round(duration_s / dt_s)), dt_s)
    n_dof = len(integrate_dof)
    target = np.zeros((n_ticks + 1, n_dof))
    holding = np.zeros((n_ticks, n_dof))
    n_release = int(round(release_s / dt_s))
    for dof in range(n_dof):
        if not integrate_dof[dof]:
            continue
        x0 = initial_position[dof]
        target[:ramp, dof] = smooth_ramp(ramp, 0.0, x0)
        target[ramp:release, dof] = x0
        holding_n = stiffness[dof, dof] * x0
        holding[: release - 1, dof] = holding_n
        holding[release - 1 : release - 1 + n_release, dof] = smooth_ramp(n_release, holding_n, 0.0)
    return RunPlan(n_ticks=n_ticks, dt_s=dt_s, prescribed_target=target, release_tick=release, integrate_dof=integrate_dof,
                   segments=(StructureSegment(release - 1, mass, damping, stiffness),), force_feedback=force_feedback,
                   applied_force=holding, metadata={"release_time_s": (release - 1) * dt_s}, rig_map=rig_map)
