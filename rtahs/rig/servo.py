"""The motor + driver of one degree of freedom as an exactly discretised linear system.

Continuous model, per unit moving mass (gains are tuned for the actual moving mass m):

    v_ref = k_pp (u - p)                             position loop, P
    p''   = k_vp (v_ref - v) + k_vi w + F_ext / m    velocity loop, PI, on the mass
    w'    = v_ref - v                                velocity-error integral

with k_pp = 2 pi f_p, k_vi = w_v^2, k_vp = 2 zeta_v w_v (velocity closed loop with bandwidth w_v
and damping zeta_v). The reference u(t) is the linear interpolation of the controller's set points
(one tick behind, as drives interpolate), delayed by the transport delay. Within a tick u(t) is
piecewise linear with one break where a delayed set point arrives, so the tick is integrated
exactly in two sub-intervals with matrix exponentials of the augmented system
[state, u, du/dt, F_ext] (u' = du/dt, the others constant): no integration error at any dt.

The four motors of the rig are identical and symmetric about the centre, so their loops decouple
into a heave servo (mass 4 m_c + M_E) and a pitch servo (inertia 4 m_c e^2 + I_E) with the same
closed-loop poles (DESIGN.md section 1: same direction = heave, opposite = pitch).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from rtahs.config import MotorConfig

N_STATE = 3  # position, velocity, velocity-error integral


@dataclass(frozen=True)
class ServoGains:
    position_gain_per_s: float
    velocity_gain_per_s: float
    velocity_integral_gain_per_s2: float

    @classmethod
    def from_config(cls, motor: MotorConfig) -> "ServoGains":
        w_v = 2 * math.pi * motor.velocity_bandwidth_hz
        return cls(2 * math.pi * motor.bandwidth_hz, 2 * motor.damping_ratio * w_v, w_v**2)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B_u, B_f per unit 1/m): x' = A x + B_u u + B_f F/m with x = (p, v, w)."""
        kpp, kvp, kvi = self.position_gain_per_s, self.velocity_gain_per_s, self.velocity_integral_gain_per_s2
        a = np.array([[0.0, 1.0, 0.0], [-kvp * kpp, -kvp, kvi], [-kpp, -1.0, 0.0]])
        b_u = np.array([0.0, kvp * kpp, kpp])
        b_f = np.array([0.0, 1.0, 0.0])
        return a, b_u, b_f

    def frequency_response(self, frequency_hz: np.ndarray) -> np.ndarray:
        """Closed-loop position/reference response of the servo alone (no delay, no ZOH)."""
        a, b_u, _ = self.matrices()
        s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        return np.array([np.linalg.solve(si * np.eye(N_STATE) - a, b_u)[0] for si in s])


@functools.lru_cache(maxsize=32)
def transition(gains: ServoGains, duration_s: float) -> np.ndarray:
    """Exact transition over ``duration_s`` of [x, u, du/dt, F/m] -> x (3 x 6 block, read-only).

    Columns: x (3), u at the start of the interval, du/dt over it, F/m over it. Cached: every
    run of a campaign on the same motor shares it.
    """
    a, b_u, b_f = gains.matrices()
    augmented = np.zeros((6, 6))
    augmented[:3, :3] = a
    augmented[:3, 3] = b_u
    augmented[:3, 5] = b_f
    augmented[3, 4] = 1.0
    block = expm(augmented * duration_s)[:3, :]
    block.flags.writeable = False
    return block
