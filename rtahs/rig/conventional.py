"""The conventional rig (thesis Fig 1.1): the section on physical springs, no loop, no delays.

The plan's target structure is built physically: mass (section + added masses) M, oil dampers C
and springs K. The model is held at the plan's prescribed position until release (a hand, or a
holding force ramped off as the plan's ``applied_force`` says), then moves under the tunnel's
load, M y'' + C y' + K y = F_wind(y, y', t) + F_applied, solved directly: the linear part exactly
(matrix exponential over ``substeps`` sub-steps a tick), the wind load held over each sub-step.
With the self-excited flat plate (``tunnel.self_excited``) its apparent mass joins M and its
circulatory and damping forces join F_wind, evaluated at the start of each sub-step.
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
         resolution_m, support_arm_m, dt_s, record) -> None:
    n_ticks = record.shape[0]
    n = ch.N_DOF
    state = np.zeros(2 * n)
    state[:n] = prescribed[0]
    record[:, :] = np.nan
    h = dt_s / SUBSTEPS
    k = -1
    for i in range(n_ticks):
        while k + 1 < segment_ticks.shape[0] and segment_ticks[k + 1] <= i:
            k += 1
        for d in range(n):
            y = state[d]
            if resolution_m > 0.0:
                y = resolution_m * round(y / resolution_m)
            record[i, ch.MEAS_HEAVE_M + d] = np.float32(y)
            record[i, ch.N_MEAS + ch.OUT_TARGET + d] = state[d]
        record[i, ch.MEAS_MOTOR_ABS_MAX_M] = np.float32(abs(state[0]) + support_arm_m * abs(state[1]))
        record[i, ch.N_MEAS + ch.OUT_STATUS] = 0.0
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
            if viv_state[0].flat_plate:  # its apparent mass is in the transitions' mass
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
        apparent_mass = np.diag(self.tunnel.apparent_mass())  # the self-excited flat plate's, else zero
        transitions = np.array([_transition(s.mass + apparent_mass if apparent_mass.any() else s.mass, s.damping, s.stiffness, h)
                                for s in plan.segments])
        ticks = np.array([s.start_tick for s in plan.segments], dtype=np.int64)
        record = np.zeros((plan.n_ticks, ch.N_RECORD))
        _run(transitions, ticks, plan.prescribed_target, plan.applied_force_array(), plan.release_tick,
             np.array(plan.integrate_dof, dtype=np.uint8), wind_load, self.tunnel.viv_state(), self.config.tunnel.wind_speed_m_s,
             self.config.motor.encoder_resolution_um * 1e-6, self.config.specimen.support_arm_m, self.dt_s, record)
        return RunOutcome(record, self.dt_s, "finished", "", "", pacing="conventional")
