"""Stability of the hybrid loop, predicted in discrete time from what a campaign knows.

With force feedback the loop is closed through the sensors: the numerical structure (Eq. 2.5)
turns the fed-back force F_W into the target x_t, the compensator (Eq. 2.11) into the command, the
servo into the motion, and the two sensors back into F_W = F_M + M_E a_M (Eq. 2.2). With no wind
the sensors see only the specimen's inertia, so F_W is the residue their skew and a wrong M_E leave:

    F_W = H_lp [ M_E H_a S_acc - M_spec H_f S_load ] (1 - z^-1)/dt V(z)

with V the sampled motor velocity, (1 - z^-1)/dt the sensors' tick average (the mean acceleration
over the last tick), S_s the rest of each sensor's delay (linear interpolation between ticks, as
``rtahs.rig.simulated`` models it), H_a, H_f the correction's delay lines and H_lp its low-pass
(``rtahs.control.skew``). The loop gain at z = exp(j w dt) is

    L(z) = F_W / F_W' = H_lp [M_E H_a S_acc - M_spec H_f S_load] (1 - z^-1)/dt G_v(z) k (alpha z - alpha + 1) / D(z)

with D(z) = M (z - 2 + z^-1)/dt^2 + C (z - z^-1)/(2 dt) + K the central difference (Eq. 2.5;
x_t^{i+1} from F_W^i), k (alpha z - (alpha - 1)) the compensator (Eq. 2.11, alpha and k frozen at
their values) and G_v the servo from set point to sampled velocity:

    G_v(w) = sum_n  j w_n G_c(j w_n) sinc^2(w_n dt / 2) exp(-j w_n (tau + dt)),   w_n = w + 2 pi n / dt

the set points interpolated linearly one tick behind (a triangle of two ticks), the transport
delay tau, the cascaded P / PI servo G_c(s) = C_v k_pp / (s^2 + C_v s + C_v k_pp), C_v = k_vp + k_vi/s
(``rtahs.rig.servo``), sampled (the sum over aliases; |n| <= ``ALIASES``).

The force feeds the structure positively, so the closed loop's characteristic is 1 - L(z) = 0.
Every open-loop factor is stable (a damped structure, a stable servo, FIRs), so by the Nyquist
criterion the loop is stable if and only if 1 - L(exp(j theta)) does not wind around 0 as theta
goes round the unit circle (``is_stable``). The low-frequency part of L is the skew's damping
(Eq. 4.7: a positive skew damps, a negative one beyond the structure's damping destabilises it);
the high-frequency part (~100-150 Hz at 2 ms) is the residue multiplied by the compensator's
extrapolation |alpha - (alpha - 1) exp(-j w dt)| (about 12 at 120 Hz for alpha = 9): its
crossing of +1 is the oscillation that trips the accelerometer at low target mass
(``margins``: gain and phase margin above twice the structure's frequency).
``critical_skew_s`` bisects on the load cell's delay for the largest stable skew;
``converged_compensator`` gives the alpha and k at which Improved AIC comes to rest for a sine at
the structure's frequency (the measured motion equal to the target, where TI and AI stop moving).

Pure functions of plain numbers (numpy only); nothing of the controller or the rig is imported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

ALIASES = 20  # terms each side of the servo's sampled response (they fall as 1/n^3)
GRID_POINTS = 2**14  # uniform points over [0, pi] in theta = w dt, plus a fine patch at the resonance
RESONANCE_POINTS = 4001  # points over +-60 half-bandwidths of the structure's resonance

Filter = tuple[tuple[float, ...], tuple[float, ...]]  # (b, a) in powers of z^-1, a[0] = 1
IDENTITY: Filter = ((1.0,), (1.0,))


@dataclass(frozen=True)
class Servo:
    """The motors and drivers: transport delay and the cascaded P position / PI velocity loop."""

    transport_delay_s: float
    position_bandwidth_hz: float
    velocity_bandwidth_hz: float
    velocity_damping_ratio: float

    def position_response(self, s: np.ndarray) -> np.ndarray:
        """G_c(s): position over reference of the servo alone (no delay, no interpolation)."""
        k_pp = 2 * math.pi * self.position_bandwidth_hz
        w_v = 2 * math.pi * self.velocity_bandwidth_hz
        c_v = 2 * self.velocity_damping_ratio * w_v + w_v**2 / s
        return c_v * k_pp / (s * s + c_v * s + c_v * k_pp)


@dataclass(frozen=True)
class HybridLoop:
    """Everything the loop gain depends on (SI units; delays are each sensor's total delay)."""

    dt_s: float
    structure_mass_kg: float  # M of the target structure (Eq. 2.5)
    structure_frequency_hz: float
    structure_damping_ratio: float
    servo: Servo
    load_cell_delay_s: float
    accelerometer_delay_s: float
    specimen_mass_kg: float  # the mass whose inertia the load cell sees
    experimental_mass_kg: float  # M_E of Eq. 2.2
    alpha: float = 9.0  # the compensator's (Eq. 2.11)
    gain: float = 1.0  # k of Eq. 2.11
    accelerometer_filter: Filter = IDENTITY  # the correction's delay line on a_M
    force_filter: Filter = IDENTITY  # ... on F_M
    lowpass: Filter = IDENTITY  # on F_W

    @property
    def skew_s(self) -> float:
        return self.load_cell_delay_s - self.accelerometer_delay_s


def filter_response(filt: Filter, z: np.ndarray) -> np.ndarray:
    """b(z^-1)/a(z^-1) at ``z``."""
    b, a = (np.polyval(np.asarray(c, dtype=float)[::-1], 1.0 / z) for c in filt)
    return b / a


def sensor_delay_response(delay_s: float, dt_s: float, z: np.ndarray) -> np.ndarray:
    """What follows a sensor's tick average: the rest of its delay, interpolated linearly between ticks.

    The tick average is centred half a tick back, so ``delay_s - dt/2`` (at least 0) remains.
    """
    remaining = max(delay_s / dt_s - 0.5, 0.0)
    whole = math.floor(remaining)
    fraction = remaining - whole
    return ((1.0 - fraction) + fraction / z) * z ** (-whole)


def _sampled_servo(servo: Servo, dt_s: float, omega: np.ndarray, order: int) -> np.ndarray:
    """The sampled response of the servo's ``order``-th derivative of position (0: position,
    1: velocity) to the set-point sequence: the sum over aliases of (j w_n)^order G_c(j w_n) times
    the interpolation's triangle and the delays."""
    total = np.zeros(omega.shape, dtype=complex)
    for n in range(-ALIASES, ALIASES + 1):
        w = omega + 2 * math.pi * n / dt_s
        s = 1j * w
        with np.errstate(divide="ignore", invalid="ignore"):
            term = s**order * servo.position_response(s) * np.sinc(w * dt_s / (2 * math.pi)) ** 2 * np.exp(-s * (servo.transport_delay_s + dt_s))
        total += np.where(w == 0.0, 1.0 if order == 0 else 0.0, term)  # G_c(0) = 1: a constant set point is followed, still
    return total


def servo_velocity_response(servo: Servo, dt_s: float, omega: np.ndarray) -> np.ndarray:
    """G_v: sampled motor velocity over the set-point sequence, at ``omega`` (rad/s, below pi/dt)."""
    return _sampled_servo(servo, dt_s, omega, 1)


def servo_position_response(servo: Servo, dt_s: float, omega: np.ndarray) -> np.ndarray:
    """Sampled motor position over the set-point sequence, at ``omega`` (rad/s, below pi/dt)."""
    return _sampled_servo(servo, dt_s, omega, 0)


def loop_gain(loop: HybridLoop, frequency_hz: np.ndarray) -> np.ndarray:
    """L(exp(j w dt)) at ``frequency_hz`` (between 0 and the Nyquist frequency): F_W over F_W one loop earlier."""
    dt = loop.dt_s
    omega = 2 * math.pi * np.asarray(frequency_hz, dtype=float)
    z = np.exp(1j * omega * dt)
    w_n = 2 * math.pi * loop.structure_frequency_hz
    m = loop.structure_mass_kg
    structure = m * (z - 2 + 1 / z) / dt**2 + 2 * loop.structure_damping_ratio * m * w_n * (z - 1 / z) / (2 * dt) + m * w_n**2
    compensator = loop.gain * (loop.alpha * z - (loop.alpha - 1.0))
    sensed = (loop.experimental_mass_kg * filter_response(loop.accelerometer_filter, z) * sensor_delay_response(loop.accelerometer_delay_s, dt, z)
              - loop.specimen_mass_kg * filter_response(loop.force_filter, z) * sensor_delay_response(loop.load_cell_delay_s, dt, z))
    residue = filter_response(loop.lowpass, z) * sensed * (1 - 1 / z) / dt
    return residue * servo_velocity_response(loop.servo, dt, omega) * compensator / structure


def _grid_hz(loop: HybridLoop) -> np.ndarray:
    """Frequencies over [0, Nyquist] with the structure's resonance resolved."""
    nyquist = 0.5 / loop.dt_s
    f_n, zeta = loop.structure_frequency_hz, max(loop.structure_damping_ratio, 1e-5)
    patch = f_n + np.linspace(-60, 60, RESONANCE_POINTS) * zeta * f_n
    return np.unique(np.concatenate([np.linspace(0.0, nyquist, GRID_POINTS), patch[(patch > 0) & (patch < nyquist)]]))


def winding_number(loop: HybridLoop) -> int:
    """How often 1 - L(exp(j theta)) winds around 0 as theta goes once round the unit circle.

    L has real coefficients, so the lower half circle mirrors the upper: twice the upper half's
    change of argument, over 2 pi.
    """
    one_minus = 1.0 - loop_gain(loop, _grid_hz(loop))
    change = np.unwrap(np.angle(one_minus))
    return int(round((change[-1] - change[0]) / math.pi))


def is_stable(loop: HybridLoop) -> bool:
    """The Nyquist criterion on 1 - L: every open-loop factor is stable, so no winding means stable."""
    return winding_number(loop) == 0


@dataclass(frozen=True)
class Margins:
    """The high-frequency loop's margins (above twice the structure's frequency).

    ``gain_margin`` = 1/|L| where L's phase crosses 0 (the critical point +1), the smallest such;
    ``phase_margin_deg`` = |arg L| where |L| = 1, the smallest (None: |L| < 1 throughout).
    """

    gain_margin: float
    phase_crossover_hz: float
    phase_margin_deg: float | None
    gain_crossover_hz: float | None

    @property
    def gain_margin_db(self) -> float:
        return 20 * math.log10(self.gain_margin)


def margins(loop: HybridLoop) -> Margins:
    """Gain and phase margin of the loop above twice the structure's frequency (see ``Margins``)."""
    f = _grid_hz(loop)
    f = f[f > 2 * loop.structure_frequency_hz]
    gain = loop_gain(loop, f)
    phase = np.angle(gain)
    crossing = np.flatnonzero((np.sign(phase[:-1]) != np.sign(phase[1:])) & (np.abs(phase[:-1] - phase[1:]) < math.pi))
    if crossing.size:
        k = crossing[np.argmax(np.abs(gain[crossing]))]
        gain_margin, phase_hz = 1.0 / abs(gain[k]), float(f[k])
    else:
        k = int(np.argmin(np.abs(phase)))
        gain_margin, phase_hz = math.inf, float(f[k])
    above = np.abs(gain) >= 1.0
    cross = np.flatnonzero(above[:-1] != above[1:])
    if cross.size:
        k = cross[np.argmin(np.abs(phase[cross]))]
        return Margins(gain_margin, phase_hz, math.degrees(abs(phase[k])), float(f[k]))
    return Margins(gain_margin, phase_hz, None, None)


def critical_skew_s(loop: HybridLoop, largest_s: float = 0.01, tolerance_s: float = 1e-6) -> float:
    """The largest load-cell-minus-accelerometer skew (the load cell's delay raised) the loop is stable at.

    Bisection between the loop's own skew (must be stable) and ``largest_s`` (returned if still
    stable there); assumes one boundary in between.
    """
    def at(skew_s: float) -> HybridLoop:
        return replace(loop, load_cell_delay_s=loop.accelerometer_delay_s + skew_s)

    low, high = loop.skew_s, largest_s
    if not is_stable(at(low)):
        raise ValueError(f"the loop is unstable at its own skew {low * 1e3:.3f} ms")
    if is_stable(at(high)):
        return high
    while high - low > tolerance_s:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if is_stable(at(middle)) else (low, middle)
    return low


def converged_compensator(servo: Servo, dt_s: float, frequency_hz: float) -> tuple[float, float]:
    """(alpha, k) with which Eq. 2.11 makes the measured motion follow a sine at ``frequency_hz``
    in phase and amplitude: where Improved AIC's indicators TI and AI (Eq. 2.14-2.15) come to rest."""
    omega = 2 * math.pi * frequency_hz
    z = np.exp(1j * omega * dt_s)
    plant = complex(servo_position_response(servo, dt_s, np.array([omega]))[0])
    # k (alpha (z - 1) + 1) plant = 1: the measured x_m^i equals the target x_t^i (what TI and AI compare)
    wanted = 1.0 / plant
    k_alpha = wanted.imag / (z - 1).imag
    k = wanted.real - (z - 1).real * k_alpha
    return float(k_alpha / k), float(k)
