"""Shared builders for the controller, rig and execution tests: plans, configurations, runs.

Conventions used throughout (read from rtahs.control.loop, rtahs.rig.simulated, rtahs.runplan):

* row k of ``RunPlan.prescribed_target`` is the target x_t^k for time t_k = k dt;
* at tick i the controller records ``target_*`` = x_t^i and sends the command x_c^{i+1}
  (``command_*``), the set point for time t_{i+1};
* the driver interpolates the set points linearly (set point i reached at t_{i+1}) and adds the
  transport delay, so with ``compensation = none`` the servo's reference is x_t(t - tau) exactly;
* ``measured_*`` at tick i is read before the command, i.e. the servo position at t_i.
"""

from __future__ import annotations

import math

import numpy as np

from rtahs import channels as ch
from rtahs.config import CompensationConfig, ControllerConfig, RigConfig
from rtahs.execution import RunOutcome, execute
from rtahs.rig.simulated import SimulatedRig
from rtahs.runplan import RunPlan, StructureSegment, sdof_structure
from rtahs.signals import smooth_ramp

DT = 0.002


def rig_config(*, motor: dict | None = None, load_cell: dict | None = None, accelerometer: dict | None = None,
               tunnel: dict | None = None, viv: dict | None = None, quiet: bool = False) -> RigConfig:
    """RigConfig() with overrides per block; ``quiet`` switches the sensor noise off.

    Built through ``model_validate`` so that a misspelled field is an error, not a silent no-op.
    """
    data = RigConfig().model_dump()
    for block, values in (("motor", motor), ("load_cell", load_cell), ("accelerometer", accelerometer), ("tunnel", tunnel)):
        data[block].update(values or {})
    data["tunnel"]["viv"].update(viv or {})
    if quiet:
        data["load_cell"]["noise_n"] = 0.0
        data["accelerometer"]["noise_ms2"] = 0.0
    return RigConfig.model_validate(data, strict=False)


def controller_config(method: str = "improved_aic", *, feedback: str = "target", **compensation) -> ControllerConfig:
    """ControllerConfig() with a compensation method (and other compensation fields) and feedback."""
    return ControllerConfig(feedback=feedback, compensation=CompensationConfig(method=method, **compensation))


def prescribed_plan(heave: np.ndarray) -> RunPlan:
    """A plan whose heave target is ``heave`` (n_ticks + 1 samples) throughout: nothing integrates."""
    heave = np.asarray(heave, dtype=float)
    n_ticks = heave.size - 1
    target = np.zeros((n_ticks + 1, ch.N_DOF))
    target[:, ch.HEAVE] = heave
    return RunPlan(n_ticks=n_ticks, dt_s=DT, prescribed_target=target, release_tick=n_ticks + 1,
                   integrate_dof=(False, False), segments=(), force_feedback=False)


def tapered_sine(frequency_hz: float, amplitude_m: float, duration_s: float, rise_s: float = 1.0) -> np.ndarray:
    """A sin(2 pi f t) sampled at t_k = k dt (k = 0..n), faded in by a half cosine over ``rise_s``.

    The fade-in keeps the servo's start gentle (a sine switched on at full slope makes the fast
    servos accelerate beyond the accelerometer's range).
    """
    n_ticks = int(round(duration_s / DT))
    t = np.arange(n_ticks + 1) * DT
    window = np.where(t < rise_s, 0.5 - 0.5 * np.cos(np.pi * t / rise_s), 1.0)
    return amplitude_m * window * np.sin(2 * math.pi * frequency_hz * t)


def step_plan(step_m: float) -> RunPlan:
    """Smoothly to 10 mm in 2 s, hold, then a step of ``step_m`` in x_t from row 1500 (t = 3 s); 4 s."""
    heave = np.full(2001, 0.01)
    heave[:1000] = smooth_ramp(1000, 0.0, 0.01)
    heave[1500:] += step_m
    return prescribed_plan(heave)


def free_vibration_plan(mass_kg: float = 15.0, frequency_hz: float = 3.0, damping_ratio: float = 0.005,
                        initial_m: float = 0.01, ramp_s: float = 2.0, free_s: float = 25.0,
                        force_feedback: bool = False) -> RunPlan:
    """Smooth ramp to ``initial_m`` (prescribed), then the SDOF target is released at rest.

    The ramp fills rows 0 .. r-1 of the prescribed target (r = release tick), so x_t^{r-1} =
    x_t^{r-2} + O(1e-6) = ``initial_m``: the CDM starts from rest at the initial displacement. The
    structure segment starts at r - 1, the tick that integrates x_t^r (RunPlan docstring).
    ``metadata["release_tick"]`` is r - 1: the first recorded tick of the free vibration.
    """
    release = max(2, int(round(ramp_s / DT)))
    n_ticks = release + int(round(free_s / DT))
    target = np.zeros((n_ticks + 1, ch.N_DOF))
    target[:release, ch.HEAVE] = smooth_ramp(release, 0.0, initial_m)
    segment = StructureSegment(release - 1, *sdof_structure(mass_kg, frequency_hz, damping_ratio))
    return RunPlan(n_ticks=n_ticks, dt_s=DT, prescribed_target=target, release_tick=release,
                   integrate_dof=(True, False), segments=(segment,), force_feedback=force_feedback,
                   metadata={"release_tick": release - 1, "release_time_s": (release - 1) * DT})


def run(plan: RunPlan, rig: RigConfig, controller: ControllerConfig, seed: int = 0) -> RunOutcome:
    """The plan on a fresh simulated rig (compiled free run)."""
    return execute(plan, SimulatedRig(rig, controller.dt_s), controller, seed)


def times(n: int) -> np.ndarray:
    return np.arange(n) * DT


def zero_crossing_times(x: np.ndarray, dt_s: float) -> np.ndarray:
    """Times of the sign changes of ``x`` by linear interpolation between the samples around each."""
    negative = np.signbit(x)
    k = np.flatnonzero(negative[1:] != negative[:-1])
    return (k + x[k] / (x[k] - x[k + 1])) * dt_s


def refined_peaks(x: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Times and values of the positive local maxima of ``x``, refined by a 3-point parabola."""
    k = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]) & (x[1:-1] > 0)) + 1
    y0, y1, y2 = x[k - 1], x[k], x[k + 1]
    curvature = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / curvature
    return (k + shift) * dt_s, y1 - 0.25 * (y0 - y2) * shift
