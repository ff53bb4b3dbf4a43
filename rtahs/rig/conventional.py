"""The conventional rig (thesis Fig 1.1): the section on physical springs, no loop, no delays.

The plan's target structure is built physically: mass (section + added masses) M, oil dampers C
and springs K. The model is held at the plan's prescribed position until release (a hand, or a
holding force ramped off as the plan's ``applied_force`` says), then moves under the tunnel's
load, M y'' + C y' + K y = F_wind(y, y', t) + F_applied, solved directly: the linear part exactly
(matrix exponential over ``substeps`` sub-steps a tick), the wind load held over each sub-step.
With the self-excited forces (``tunnel.self_excited``) their apparent mass joins M and its
circulatory and damping forces join F_wind, evaluated at the start of each sub-step.

**The catch.** The rig has no controller to trip, but its model cannot travel past the motors'
stroke (``rig.motor.stroke_mm``, as |heave| + e |pitch|): a catch (snubbers and a brake) takes it
one encoder count (at least 1 um) inside it, so that no reading passes the stroke, and brings it to rest over ``CATCH_RAMP_S`` (half-cosine); the run ends ``aborted`` with a
``stroke`` safety event, as a hybrid run's trip does. A response that grows (flutter, a galloping
section) is thus stopped and recorded, never integrated to absurd amplitudes.
Only displacement is measured (a laser sensor, quantised like the encoders): the recording's
measured displacement, its motor reach, its target (the model's true position: there is no other)
and status are filled; the force, acceleration and compensator channels are NaN, because this rig
has none of them.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from scipy.linalg import expm

from rtahs import channels as ch
from rtahs.config import RigConfig
from rtahs.outcome import RunOutcome
from rtahs.rig import checks
from rtahs.rig.base import RigLimits
from rtahs.rig.tunnel import Tunnel, self_excited_load, viv_lift
from rtahs.runplan import RunPlan

SUBSTEPS = 10
CATCH_RAMP_S = 1.0  # the catch at the travel limit brings the model to rest over this time


def _transition(mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, h: float) -> np.ndarray:
    """Exact step of [y, v] over h with the force held: 4 x 6 block [Phi | Gamma]."""
    n = ch.N_DOF
    inverse_mass = np.linalg.inv(mass)
    augmented = np.zeros((3 * n, 3 * n))
    augmented[:n, n : 2 * n] = np.eye(n)
    augmented[n : 2 * n, :n] = -inverse_mass @ stiffness
    augmented[n : 2 * n, n : 2 * n] = -inverse_mass @ damping
    augmented[n : 2 * n, 2 * n :] = inverse_mass
    return expm(augmented * h)[: 2 * n, :]


@nb.njit(cache=True)
def _run(transitions, segment_ticks, prescribed, applied, release_tick, integrate_dof, wind_load, viv_state, wind_speed_m_s,
         resolution_m, support_arm_m, catch_m, catch_ramp_ticks, dt_s, record) -> int:
    """The record of the plan; returns the tick at which the catch took the model (-1: never)."""
    n_ticks = record.shape[0]
    n = ch.N_DOF
    state = np.zeros(2 * n)
    state[:n] = prescribed[0]
    record[:, :] = np.nan
    h = dt_s / SUBSTEPS
    k = -1
    caught = -1
    caught_at = np.zeros(n)
    for i in range(n_ticks):
        while k + 1 < segment_ticks.shape[0] and segment_ticks[k + 1] <= i:
            k += 1
        reach = abs(state[0]) + support_arm_m * abs(state[1])
        if caught < 0 and reach > catch_m:  # it crossed the limit during the last tick: the catch took it there
            caught = i
            caught_at[:] = state[:n] * (catch_m / reach)
        if caught >= 0:  # the catch brings the model to rest, half-cosine, from where it took it
            progress = min(1.0, (i - caught) / catch_ramp_ticks)
            for d in range(n):
                state[d] = caught_at[d] * 0.5 * (1.0 + np.cos(np.pi * progress))
                state[n + d] = -caught_at[d] * 0.5 * np.pi / (catch_ramp_ticks * dt_s) * np.sin(np.pi * progress)
        for d in range(n):
            y = state[d]
            if resolution_m > 0.0:
                y = resolution_m * round(y / resolution_m)
            record[i, ch.MEAS_HEAVE_M + d] = np.float32(y)
            record[i, ch.N_MEAS + ch.OUT_TARGET + d] = state[d]
        record[i, ch.MEAS_MOTOR_ABS_MAX_M] = np.float32(abs(state[0]) + support_arm_m * abs(state[1]))
        record[i, ch.N_MEAS + ch.OUT_STATUS] = 0.0 if caught < 0 else (1.0 if i - caught < catch_ramp_ticks else 2.0)
        if caught >= 0:
            continue
        if i + 1 < release_tick or k < 0:  # held by hand until release
            for d in range(n):
                state[d] = prescribed[i + 1, d]
                state[n + d] = (prescribed[i + 1, d] - prescribed[i, d]) / dt_s
            continue
        for _ in range(SUBSTEPS):
            force = np.zeros(n)
            for d in range(n):
                force[d] = applied[i, d] + wind_load[i, 1 + d]
            force[0] += viv_lift(viv_state, wind_speed_m_s, state[0], state[n], h)
            if viv_state[0].self_excited:  # its apparent mass is in the transitions' mass
                lift, moment = self_excited_load(viv_state, wind_speed_m_s, state[0], state[n], state[1], state[n + 1], 0.0, 0.0, h)
                force[0] += lift
                force[1] += moment
            new = np.zeros(2 * n)
            for r in range(2 * n):
                acc = 0.0
                for c in range(2 * n):
                    acc += transitions[k, r, c] * state[c]
                for c in range(n):
                    acc += transitions[k, r, 2 * n + c] * force[c]
                new[r] = acc
            state[:] = new
        for d in range(n):
            if not integrate_dof[d]:
                state[d] = prescribed[i + 1, d]
                state[n + d] = 0.0
    return caught


class ConventionalRig:
    """Spring-supported section model in the virtual tunnel; runs a whole plan directly."""

    kind = "conventional"
    channels = ch.MEASUREMENT_CHANNELS

    def __init__(self, config: RigConfig, dt_s: float) -> None:
        self.config = config
        self.dt_s = dt_s
        self.tunnel = Tunnel(config.tunnel, config.specimen)
        self.limits = RigLimits.from_config(config)

    def run(self, plan: RunPlan, seed: int) -> RunOutcome:
        """The model's response to the plan: no controller, no delays."""
        checks.check_conventional(self.config, self.dt_s, plan)  # validation refuses such a plan first
        wind_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
        wind_load = self.tunnel.motion_independent_load(plan.n_ticks, self.dt_s, wind_rng)
        h = self.dt_s / SUBSTEPS
        apparent_mass = self.tunnel.apparent_mass()  # the self-excited forces', else zero
        transitions = np.array([_transition(s.mass + apparent_mass if apparent_mass.any() else s.mass, s.damping, s.stiffness, h)
                                for s in plan.segments])
        ticks = np.array([s.start_tick for s in plan.segments], dtype=np.int64)
        record = np.zeros((plan.n_ticks, ch.N_RECORD))
        resolution_m = self.config.motor.encoder_resolution_um * 1e-6
        catch_m = self.config.motor.stroke_mm * 1e-3 - max(resolution_m, 1e-6)  # one count inside: a rounded reading stays inside
        caught = _run(transitions, ticks, plan.prescribed_target, plan.applied_force_array(), plan.release_tick,
                      np.array(plan.integrate_dof, dtype=np.uint8), wind_load, self.tunnel.viv_state(), self.config.tunnel.wind_speed_m_s,
                      resolution_m, self.config.specimen.support_arm_m, catch_m,
                      max(1, round(CATCH_RAMP_S / self.dt_s)), self.dt_s, record)
        if caught < 0:
            return RunOutcome(record, self.dt_s, "finished", "", "", pacing="conventional")
        event = {"rule": "stroke", "time_s": caught * self.dt_s, "value": catch_m, "limit": catch_m,
                 "description": f"stroke: the model reached the catch at its travel limit ({catch_m:.6g} m, |heave| + e |pitch|) "
                                f"at t = {caught * self.dt_s:.6g} s (tick {caught}); caught and brought to rest over {CATCH_RAMP_S:g} s"}
        return RunOutcome(record, self.dt_s, "aborted", event["description"], "stroke", pacing="conventional",
                          trip={key: event[key] for key in ("time_s", "value", "limit")}, safety_events=[event])
