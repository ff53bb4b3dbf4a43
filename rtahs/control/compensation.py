"""Actuator delay compensation behind one interface: none, inverse, AIC, Improved AIC, ATS, PI + lead.

The first four are the same extrapolation with different adaptation (thesis Eq. 2.10-2.15):

    x_c^{i+1} = (k_est + dk) [ (alpha + d_alpha) x_t^{i+1} - (alpha + d_alpha - 1) x_t^i ]   (2.11)

* ``none``          x_c = x_t^{i+1}
* ``inverse``       d_alpha = dk = 0 (Chen & Ricles 2009, Eq. 2.10); exact for the first-order
                    plant x_m^{i+1} = x_m^i + (x_c^{i+1} - x_m^i)/alpha (Eq. 2.7)
* ``aic``           d_alpha from the tracking indicator (Chen & Ricles 2010), dk = 0
* ``improved_aic``  d_alpha and dk (Chen et al. 2012)

``ats`` is the adaptive time-series compensator (Chae, Kazemibidokhti & Ricles 2013) of
``rtahs.control.ats``: u = a0 x_t + a1 x_t' + a2 x_t'', its coefficients fitted by least squares
over a moving window; its state is the ``ats_*`` fields of the same record.

``pi_lead`` is a feedback tracking controller, the vRTHS benchmark's sample controller
(Silva, Dyke et al. 2020): x_c = PI(GT(x_t) - x_m) with PI = kp + ki/s and the phase lead
GT = (g s + p)/(s + p) (defaults 2 + 95/s and (50.8316 s + 8570.40)/(s + 8570.40)), both
discretised by Tustin's rule at the controller's tick. It acts on the tick's own target x_t^i and
measurement x_m^i (as the benchmark's loop does: the command held over the next tick), not on
x_t^{i+1}.

Indicators (Eq. 2.14-2.19, with the erratum of DESIGN.md section 6: Eq. 2.19 defines TB):

    A  += 0.5 (t1 + t0)(m1 - m0)      TA += 0.5 (t1 - t0)(m1 + m0)      TI = 0.5 (A - TA)
    B  += 0.5 (m1 - m0)^2             TB += 0.5 (t1 - t0)^2             AI = 0.5 (B - TB)

with t = target, m = measured displacement divided by ``indicator_unit_m``. Sign conventions:
A - TA = sum(t0 m1 - t1 m0), so TI = (A - TA)/2 grows by pi a^2 sin(phi) per cycle when the
measurement lags by phi: TI > 0 for a lagging motor and ``d_alpha = +(kp TI + ki int TI)`` increases alpha. B/TB is the
ratio of the squared path lengths, (measured/target amplitude)^2 for any phase, so AI > 0 when the
motor overshoots and ``dk = -(kp_k AI + ki_k int AI)`` lowers the gain: a pure gain error drives
dk to 1/gain - k_est, a pure lag drives d_alpha to the lag in ticks.

Units of the gains: TI and AI are areas. For a sine of amplitude a the adaptation rate of alpha is
about g kp with g = 2 pi^2 f^2 (a/unit)^2 dt per second (and of k about the same through kp_k).
With the thesis's kp = 0.4 and displacements in metres (unit = 1 m) g kp ~ 1e-5/s: alpha never
moves. In millimetres a 10 mm sine at 3 Hz gives g kp ~ 14/s and, with kp_k = 2, the amplitude
loop ~ 35/s: against the 18 ms loop delay that is too fast, and the adaptation diverges at the
sweep's 3 Hz step. ``indicator_unit_m = 2 mm`` (4x slower) reproduces and betters the thesis's
Table 3.1 and Fig 3.6 on the simulated rig; ``rtahs.config.CompensationConfig`` lists the
measured alternatives and the stability envelope.
"""

from __future__ import annotations

from typing import get_args

import numba as nb
import numpy as np

from rtahs.config import CompensationConfig, CompensationMethod
from rtahs.control import ats

METHOD_CODES = {method: code for code, method in enumerate(get_args(CompensationMethod))}  # none 0, inverse 1, aic 2, improved_aic 3, ats 4, pi_lead 5
NONE, AIC, IMPROVED_AIC, ATS, PI_LEAD = (METHOD_CODES[m] for m in ("none", "aic", "improved_aic", "ats", "pi_lead"))

# np.record elements: state[0].field works in plain Python (NUMBA_DISABLE_JIT=1) as it does compiled
COMPENSATOR_DTYPE = np.dtype(
    (np.record, [
        ("method", np.int64),
        ("alpha_es", np.float64),
        ("k_est", np.float64),
        ("kp", np.float64),
        ("ki", np.float64),
        ("kp_k", np.float64),
        ("ki_k", np.float64),
        ("unit_m", np.float64),
        ("dt_s", np.float64),
        ("primed", np.bool_),
        ("target_previous", np.float64),
        ("measured_previous", np.float64),
        ("area_a", np.float64),
        ("area_ta", np.float64),
        ("area_b", np.float64),
        ("area_tb", np.float64),
        ("ti_integral", np.float64),
        ("ai_integral", np.float64),
        ("d_alpha", np.float64),
        ("d_k", np.float64),
        # pi_lead: Tustin coefficients and states
        ("lead_now", np.float64),  # GT: out_i = lead_now in_i + lead_before in_{i-1} - lead_feedback out_{i-1}
        ("lead_before", np.float64),
        ("lead_feedback", np.float64),
        ("lead_in", np.float64),
        ("lead_out", np.float64),
        ("pi_kp", np.float64),
        ("pi_ki", np.float64),
        ("error_previous", np.float64),
        ("error_integral", np.float64),
        *ats.ATS_FIELDS,
    ])
)


def new_compensators(config: CompensationConfig, dt_s: float, n_dof: int) -> np.ndarray:
    """One compensator state per DOF, at rest (d_alpha = dk = 0)."""
    states = np.zeros(n_dof, dtype=COMPENSATOR_DTYPE)
    states["method"] = METHOD_CODES[config.method]
    states["alpha_es"] = config.alpha
    states["k_est"] = config.k_est
    states["kp"] = config.kp
    states["ki"] = config.ki
    states["kp_k"] = config.kp_k
    states["ki_k"] = config.ki_k
    states["unit_m"] = config.indicator_unit_m
    states["dt_s"] = dt_s
    states["lead_now"], states["lead_before"], states["lead_feedback"] = tustin_lead(config.lead_high_frequency_gain, config.lead_pole_rad_s, dt_s)
    states["pi_kp"] = config.pi_kp
    states["pi_ki"] = config.pi_ki_per_s
    ats.configure(states, config, dt_s)
    return states


def tustin_lead(high_frequency_gain: float, pole_rad_s: float, dt_s: float) -> tuple[float, float, float]:
    """GT(s) = (g s + p)/(s + p) by Tustin's rule s = (2/dt)(1 - z^-1)/(1 + z^-1):
    out_i = b0 in_i + b1 in_{i-1} - a1 out_{i-1}; returns (b0, b1, a1)."""
    k = 2.0 / dt_s
    return ((high_frequency_gain * k + pole_rad_s) / (k + pole_rad_s), (pole_rad_s - high_frequency_gain * k) / (k + pole_rad_s),
            (pole_rad_s - k) / (k + pole_rad_s))


@nb.njit(cache=True)
def pi_lead(c, target: float, measured: float) -> float:
    """u_i = PI(GT(x_t^i) - x_m^i), both by Tustin (module docstring); filters at rest before tick 0."""
    lead = c.lead_now * target + c.lead_before * c.lead_in - c.lead_feedback * c.lead_out
    c.lead_in = target
    c.lead_out = lead
    error = lead - measured
    c.error_integral += 0.5 * c.dt_s * (error + c.error_previous)
    c.error_previous = error
    return c.pi_kp * error + c.pi_ki * c.error_integral


@nb.njit(cache=True)
def update_indicators(c, target: float, measured: float) -> None:
    """Accumulate A, TA, B, TB (Eq. 2.16-2.19) and adapt d_alpha, dk (Eq. 2.12-2.15)."""
    t1 = target / c.unit_m
    m1 = measured / c.unit_m
    if not c.primed:
        c.target_previous = t1
        c.measured_previous = m1
        c.primed = True
        return
    t0 = c.target_previous
    m0 = c.measured_previous
    c.area_a += 0.5 * (t1 + t0) * (m1 - m0)  # Eq. 2.16
    c.area_ta += 0.5 * (t1 - t0) * (m1 + m0)  # Eq. 2.17
    c.area_b += 0.5 * (m1 - m0) * (m1 - m0)  # Eq. 2.18 (measured)
    c.area_tb += 0.5 * (t1 - t0) * (t1 - t0)  # Eq. 2.19 (target, TB)
    c.target_previous = t1
    c.measured_previous = m1
    tracking = 0.5 * (c.area_a - c.area_ta)  # Eq. 2.14
    amplitude = 0.5 * (c.area_b - c.area_tb)  # Eq. 2.15
    c.ti_integral += tracking * c.dt_s
    c.ai_integral += amplitude * c.dt_s
    if c.method == AIC or c.method == IMPROVED_AIC:  # AIC and Improved AIC adapt alpha
        c.d_alpha = c.kp * tracking + c.ki * c.ti_integral  # Eq. 2.12
    if c.method == IMPROVED_AIC:
        c.d_k = -(c.kp_k * amplitude + c.ki_k * c.ai_integral)  # Eq. 2.13


@nb.njit(cache=True)
def compensate(c, target_next: float, target_current: float, measured_current: float) -> float:
    """Command x_c^{i+1} for the target x_t^{i+1}, given x_t^i and the measured x_m^i."""
    if c.method == NONE:
        return target_next
    if c.method == ATS:
        return ats.compensate(c, target_next, target_current, measured_current)
    if c.method == PI_LEAD:
        return pi_lead(c, target_current, measured_current)
    update_indicators(c, target_current, measured_current)
    alpha = c.alpha_es + c.d_alpha
    gain = c.k_est + c.d_k
    return gain * (alpha * target_next - (alpha - 1.0) * target_current)  # Eq. 2.11 / 2.10
