"""Adaptive time-series (ATS) delay compensation (Chae, Kazemibidokhti & Ricles 2013).

The command for the target x_t^{i+1} is a time series of the target and its derivatives,

    u^{i+1} = a0 x_t^{i+1} + a1 D x_t^{i+1} + a2 D^2 x_t^{i+1}                        (ATS command)

with backward differences D x^j = (x^j - x^{j-1})/dt and D^2 x^j = (x^j - 2 x^{j-1} + x^{j-2})/dt^2.
The coefficients are identified online from the inverse relation between the set point u^j (the
command for time t_j) and the displacement x_m^j measured at t_j,

    u^j ~ a0 x_m^j + a1 D x_m^j + a2 D^2 x_m^j,    j over the last q samples              (identification)

by least squares over a moving window of q samples, A = (X^T X)^-1 X^T U, every
``update_ticks``; each new coefficient is limited to its rate (per second, times the update
interval) and then to its bounds. The same difference operators act on both sides, so whatever
they do to phase and magnitude cancels: for a pure delay of d ticks with gain g,
x_m^j = g u^{j-d}, the exact inverse u^j = x_m^{j+d}/g is, as a series in backward differences
(z^-1 = 1 - dt D), z^d/g = (1 - dt D)^-d / g = (1 + d dt D + d (d + 1)/2 dt^2 D^2 + ...)/g, so

    a0 = 1/g,    a1 = tau/g,    a2 = tau (tau + dt) / (2 g)       (tau = d dt)

up to the third-order term (relative size (w tau)^3/6 at frequency w).

*The ridge.* For a single sine x and D^2 x are collinear (D^2 x ~ -w^2 x): only a0 - a2 w^2 and
a1 are determined. The normal equations are solved with their columns scaled to unit diagonal
and a ridge ``RIDGE`` that pulls toward the current coefficients,
(N + eps diag N) a = X^T U + eps diag(N) a_current: a direction the window determines is fitted as
before (at convergence the fixed point is the least-squares solution), the undetermined one stays
where it is. The identification waits until the window is full and the RMS of the measured
displacement over it reaches ``threshold_mm`` (the authors' trigger).

The state lives in the fields ``ATS_FIELDS`` of the compensator record
(``rtahs.control.compensation``): the window is a ring buffer of fixed length ``ATS_MAX_WINDOW``,
nothing is allocated per tick. ``d_alpha`` and ``d_k`` of the record carry the Eq. 2.11
equivalent of the coefficients for the recorded ``alpha`` and ``gain`` channels: k = a0 and
alpha = 1 + a1/(a0 dt) (the same first-order extrapolation).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from rtahs.config import ATS_MAX_WINDOW, CompensationConfig
from rtahs.control.skew import butterworth_lowpass, lowpass_step

RIDGE = 1e-2  # relative ridge on the unit-diagonal normal equations (see the module docstring)
N_COEFFICIENTS = 3
W_COMMAND, W_X, W_DX, W_DDX = range(4)  # columns of the window: u^j, x_m^j, D x_m^j, D^2 x_m^j (low-passed)

ATS_FIELDS = [
    ("ats_window_ticks", np.int64),
    ("ats_update_ticks", np.int64),
    ("ats_threshold_m", np.float64),
    ("ats_lower", np.float64, (N_COEFFICIENTS,)),
    ("ats_upper", np.float64, (N_COEFFICIENTS,)),
    ("ats_step_limit", np.float64, (N_COEFFICIENTS,)),  # largest change per tick: rate x dt
    ("ats_coefficients", np.float64, (N_COEFFICIENTS,)),  # a0 [-], a1 [s], a2 [s^2]
    ("ats_goal", np.float64, (N_COEFFICIENTS,)),  # the last fit, which the coefficients approach at their rates
    ("ats_lowpass_b", np.float64, (3,)),
    ("ats_lowpass_a", np.float64, (3,)),  # a[0] = 1
    ("ats_lowpass_state", np.float64, (2, 2)),  # transposed direct form II; columns: command, measured
    ("ats_window", np.float64, (ATS_MAX_WINDOW, 4)),  # ring buffer, columns W_*
    ("ats_normal", np.float64, (N_COEFFICIENTS, N_COEFFICIENTS)),  # the identification's scratch: X^T X (upper)
    ("ats_rhs", np.float64, (N_COEFFICIENTS,)),  # X^T U
    ("ats_scale", np.float64, (N_COEFFICIENTS,)),  # sqrt of X^T X's diagonal
    ("ats_system", np.float64, (N_COEFFICIENTS, N_COEFFICIENTS)),
    ("ats_system_rhs", np.float64, (N_COEFFICIENTS,)),
    ("ats_fitted", np.float64, (N_COEFFICIENTS,)),
    ("ats_fixed", np.uint8, (N_COEFFICIENTS,)),  # fixed at a bound in this fit
    ("ats_next", np.int64),  # the ring buffer's next row
    ("ats_filled", np.int64),  # rows holding samples (up to ats_window_ticks)
    ("ats_seen", np.int64),  # measurements seen
    ("ats_measured", np.float64, (2,)),  # low-passed x_m^{i-1}, x_m^{i-2}
    ("ats_target_previous", np.float64),  # x_t^{i-1}
    ("ats_command_sent", np.float64),  # u^i: the command returned at the previous tick
]


def configure(states: np.ndarray, config: CompensationConfig, dt_s: float) -> None:
    """Fill the ATS fields of fresh compensator records (``new_compensators``)."""
    ats = config.ats
    states["ats_window_ticks"] = min(max(ats.window_ticks(dt_s), 1), ATS_MAX_WINDOW)  # in range for method ats (ControllerConfig)
    states["ats_update_ticks"] = ats.update_ticks
    states["ats_threshold_m"] = ats.threshold_mm * 1e-3
    states["ats_lower"] = (ats.a0_bounds[0], ats.a1_bounds_s[0], ats.a2_bounds_s2[0])
    states["ats_upper"] = (ats.a0_bounds[1], ats.a1_bounds_s[1], ats.a2_bounds_s2[1])
    states["ats_step_limit"] = (ats.a0_rate_per_s * dt_s, ats.a1_rate_s_per_s * dt_s, ats.a2_rate_s2_per_s * dt_s)
    states["ats_coefficients"] = (ats.a0_initial, ats.a1_initial_s, ats.a2_initial_s2)
    states["ats_goal"] = states["ats_coefficients"]
    states["ats_lowpass_b"], states["ats_lowpass_a"] = butterworth_lowpass(min(ats.lowpass_hz, 0.49 / dt_s), dt_s)  # in range for ats


@nb.njit(cache=True)
def _record(c, measured_raw: float) -> None:
    """Put the sample of this tick, (u^i, x_m^i, D x_m^i, D^2 x_m^i) low-passed, into the window."""
    dt = c.dt_s
    start = c.ats_seen == 0  # the low-pass starts at the steady state of the first values
    command = lowpass_step(c.ats_lowpass_b, c.ats_lowpass_a, c.ats_lowpass_state, 0, c.ats_command_sent, start)
    measured = lowpass_step(c.ats_lowpass_b, c.ats_lowpass_a, c.ats_lowpass_state, 1, measured_raw, start)
    if c.ats_seen >= 2:
        row = c.ats_window[c.ats_next]
        row[W_COMMAND] = command
        row[W_X] = measured
        row[W_DX] = (measured - c.ats_measured[0]) / dt
        row[W_DDX] = (measured - 2.0 * c.ats_measured[0] + c.ats_measured[1]) / (dt * dt)
        c.ats_next = (c.ats_next + 1) % c.ats_window_ticks
        c.ats_filled = min(c.ats_filled + 1, c.ats_window_ticks)
    c.ats_measured[1] = c.ats_measured[0]
    c.ats_measured[0] = measured
    c.ats_seen += 1


@nb.njit(cache=True)
def _solve(m, rhs, out) -> bool:
    """Solve the 3 x 3 system m y = rhs into ``out`` (Gaussian elimination with partial
    pivoting; ``m`` and ``rhs`` are overwritten). False if it is singular."""
    n = N_COEFFICIENTS
    for col in range(n):
        pivot = col
        for r in range(col + 1, n):
            if abs(m[r, col]) > abs(m[pivot, col]):
                pivot = r
        if m[pivot, col] == 0.0:
            return False
        if pivot != col:
            for k in range(n):
                m[col, k], m[pivot, k] = m[pivot, k], m[col, k]
            rhs[col], rhs[pivot] = rhs[pivot], rhs[col]
        for r in range(col + 1, n):
            factor = m[r, col] / m[col, col]
            for k in range(col, n):
                m[r, k] -= factor * m[col, k]
            rhs[r] -= factor * rhs[col]
    for r in range(n - 1, -1, -1):
        total = rhs[r]
        for k in range(r + 1, n):
            total -= m[r, k] * out[k]
        out[r] = total / m[r, r]
    return True


@nb.njit(cache=True)
def _identify(c) -> None:
    """Least squares over the window (ridge toward the current coefficients, within the bounds):
    the new goal of the coefficients."""
    n = c.ats_filled
    window = c.ats_window
    normal, rhs = c.ats_normal, c.ats_rhs
    normal[:, :] = 0.0
    rhs[:] = 0.0
    for j in range(n):
        for r in range(N_COEFFICIENTS):
            regressor = window[j, W_X + r]
            rhs[r] += regressor * window[j, W_COMMAND]
            for k in range(r, N_COEFFICIENTS):
                normal[r, k] += regressor * window[j, W_X + k]
    if normal[0, 0] < n * c.ats_threshold_m**2:
        return  # too little motion to identify
    scale = c.ats_scale
    for r in range(N_COEFFICIENTS):
        if normal[r, r] <= 0.0:
            return
        scale[r] = math.sqrt(normal[r, r])
    a_now, lower, upper, fitted = c.ats_coefficients, c.ats_lower, c.ats_upper, c.ats_fitted
    fixed = c.ats_fixed
    fixed[:] = 0
    for _ in range(N_COEFFICIENTS):  # a coefficient fitted beyond a bound is fixed there, the others fitted again
        m, b = c.ats_system, c.ats_system_rhs
        for r in range(N_COEFFICIENTS):  # unit-diagonal equations in y = scale * a, the ridge toward a_now
            for k in range(N_COEFFICIENTS):
                m[r, k] = normal[min(r, k), max(r, k)] / (scale[r] * scale[k])
            m[r, r] += RIDGE
            b[r] = rhs[r] / scale[r] + RIDGE * scale[r] * a_now[r]
        for k in range(N_COEFFICIENTS):
            if fixed[k]:
                value = scale[k] * fitted[k]
                for r in range(N_COEFFICIENTS):
                    b[r] -= m[r, k] * value
                    m[r, k] = 0.0
                    m[k, r] = 0.0
                m[k, k] = 1.0
                b[k] = value
        if not _solve(m, b, fitted):
            return
        beyond = False
        for k in range(N_COEFFICIENTS):
            fitted[k] /= scale[k]
            if not fixed[k] and (fitted[k] < lower[k] or fitted[k] > upper[k]):
                fitted[k] = min(max(fitted[k], lower[k]), upper[k])
                fixed[k] = 1
                beyond = True
        if not beyond:
            break
    for k in range(N_COEFFICIENTS):  # (a fixed one comes back from the solve within rounding of its bound)
        c.ats_goal[k] = min(max(fitted[k], lower[k]), upper[k])


@nb.njit(cache=True)
def compensate(c, target_next: float, target_current: float, measured_current: float) -> float:
    """ATS command u^{i+1} for the target x_t^{i+1}, given x_t^i and the measured x_m^i."""
    if c.ats_seen == 0:  # the first tick: the set point in force is the current target
        c.ats_command_sent = target_current
        c.ats_target_previous = target_current
    _record(c, measured_current)
    if c.ats_filled == c.ats_window_ticks and c.ats_seen % c.ats_update_ticks == 0:
        _identify(c)
    a = c.ats_coefficients
    for k in range(N_COEFFICIENTS):  # toward the last fit at the rate limits: the command has no steps
        gap = c.ats_goal[k] - a[k]
        if abs(gap) <= c.ats_step_limit[k]:
            a[k] = c.ats_goal[k]
        else:
            a[k] += math.copysign(c.ats_step_limit[k], gap)
    dt = c.dt_s
    velocity = (target_next - target_current) / dt
    acceleration = (target_next - 2.0 * target_current + c.ats_target_previous) / (dt * dt)
    command = a[0] * target_next + a[1] * velocity + a[2] * acceleration
    c.ats_target_previous = target_current
    c.ats_command_sent = command
    c.d_k = a[0] - c.k_est  # the recorded gain: k = a0
    c.d_alpha = 1.0 + a[1] / (a[0] * dt) - c.alpha_es  # the recorded alpha: the same first-order extrapolation
    return command
