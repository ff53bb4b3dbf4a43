"""Sensor-skew correction before Eq. 2.2: a fractional-delay line and the robust low-pass.

The load cell and the accelerometer see the motion with different delays; F_W = F_M + M_E a_M
(Eq. 2.2) then leaves a residue M_E (a(t - t_acc) - a(t - t_load)) that acts as damping at the
structure's frequency (Eq. 4.7) and, multiplied by the compensator's high-frequency gain, can
destabilise the loop at low target mass. ``skew_ms`` = t_load - t_acc; the faster sensor's reading
is delayed by |skew| (the accelerometer's for a positive skew, the load cell's lift and moment for
a negative one), so that both see the same instant.

**Fractional delay: a cubic Lagrange FIR.** The skew (0.5-3 ms) is rarely a whole number of 2 ms
ticks. The delay D = |skew|/dt goes through the four taps of the Lagrange interpolator of order 3
on the ticks k0 .. k0 + 3 back, k0 = max(0, floor(D) - 1), so that D lies in the middle interval
whenever D >= 1 (where the interpolator is most accurate):

    h_k = prod_{j != k} (D - k0 - j) / (k - j),   k, j in 0..3                       (Lagrange)

It is exact for any cubic in time, so at 1-10 Hz (w dt <= 0.13) its phase and magnitude errors
are below 2e-5 (the Lagrange remainder; ``tests/control/test_skew.py``). Towards the Nyquist
frequency it falls to 0 when D lies in the middle interval and rises to at most 1.19 when D < 1
(1.08 at 130 Hz for D = 0.5); the stability prediction uses its exact response. A FIR has no
state to converge and is stable for every delay. A Thiran all-pass was the alternative: flat
magnitude and a maximally flat delay at 0 Hz, but recursive, with its pole at -(N - D)/(N + D)
for order N: at order 1 a skew of a small fraction of a tick puts it next to -1 (ringing at the
Nyquist frequency), and its state starts from nothing. A first-order (linear) interpolator is
the simplest FIR but droops 0.2 % in magnitude at 10 Hz for D = 0.5. The delay line keeps
``HISTORY`` readings: taps up to 7 ticks back, |skew| up to ``SKEW_MAX_TICKS`` = 5 ticks (10 ms at 2 ms).

**Low-pass** (``lowpass_hz``): a second-order Butterworth (bilinear transform, pre-warped at the
cut-off) on F_W, after the alignment: both sensors are filtered alike, so their alignment is kept,
and the loop gain the compensator's extrapolation (about 12x at 120 Hz for alpha = 9) puts at high
frequency falls with the filter's. Its lag at the structure's frequency is part of the loop
(``rtahs.analysis.hybrid_stability``). Started at its steady state for the first F_W (no start-up
transient).

The state is one record array (``new_sensor_filter``), updated by compiled code only when the
correction is enabled; disabled, ``rtahs.control.loop.tick`` does exactly what it did without it.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from rtahs import channels as ch
from rtahs.config import SKEW_MAX_TICKS, SkewCorrectionConfig

N_TAPS = 4  # cubic Lagrange interpolator
HISTORY = SKEW_MAX_TICKS + N_TAPS - 1  # readings kept: |skew| up to 5 ticks puts the last tap 7 ticks back
FORCE_CHANNELS = (ch.MEAS_LIFT_N, ch.MEAS_MOMENT_NM)  # per DOF: the load cell's reading
ACCEL_CHANNELS = (ch.MEAS_ACCEL_HEAVE_MS2, ch.MEAS_ACCEL_PITCH_RADS2)  # and the accelerometer's

# np.record elements: state[0].field works in plain Python (NUMBA_DISABLE_JIT=1) as it does compiled
SENSOR_FILTER_DTYPE = np.dtype(
    (np.record, [
        ("enabled", np.bool_),
        ("delay_force", np.bool_),  # True: the load cell's reading is delayed (a negative skew)
        ("offset_ticks", np.int64),  # how far back the first tap reads
        ("taps", np.float64, (N_TAPS,)),
        ("history", np.float64, (HISTORY, ch.N_DOF)),  # the delayed sensor's last readings (ring)
        ("count", np.int64),  # readings stored so far
        ("lowpass", np.bool_),
        ("lowpass_b", np.float64, (3,)),
        ("lowpass_a", np.float64, (3,)),  # a[0] = 1
        ("lowpass_state", np.float64, (2, ch.N_DOF)),  # transposed direct form II
    ])
)


def lagrange_taps(delay_ticks: float) -> tuple[int, np.ndarray]:
    """(k0, h): the cubic Lagrange fractional delay of ``delay_ticks`` >= 0 reads ticks k0 .. k0 + 3 back.

    y[i] = sum_k h[k] x[i - k0 - k]; a whole number of ticks gives a single tap of 1.
    """
    if not 0.0 <= delay_ticks <= SKEW_MAX_TICKS:
        raise ValueError(f"delay_ticks = {delay_ticks!r}: must be in [0, {SKEW_MAX_TICKS}]")
    first = max(0, int(math.floor(delay_ticks)) - 1)
    d = delay_ticks - first
    taps = np.ones(N_TAPS)
    for k in range(N_TAPS):
        for j in range(N_TAPS):
            if j != k:
                taps[k] *= (d - j) / (k - j)
    return first, taps


def butterworth_lowpass(cutoff_hz: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the second-order Butterworth low-pass at ``cutoff_hz`` (bilinear, pre-warped), a[0] = 1."""
    k = math.tan(math.pi * cutoff_hz * dt_s)
    norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
    b0 = k * k * norm
    b = np.array([b0, 2.0 * b0, b0])
    a = np.array([1.0, 2.0 * (k * k - 1.0) * norm, (1.0 - math.sqrt(2.0) * k + k * k) * norm])
    return b, a


@nb.njit(cache=True)
def lowpass_step(b, a, state, column: int, x: float, start: bool) -> float:
    """One step of the second-order section (``butterworth_lowpass``'s b, a; transposed direct
    form II) on the signal whose state is ``state[:, column]``; ``start``: begin at the steady
    state of ``x`` (no start-up transient)."""
    if start:
        state[0, column] = (1.0 - b[0]) * x
        state[1, column] = (b[2] - a[2]) * x
    y = b[0] * x + state[0, column]
    state[0, column] = b[1] * x - a[1] * y + state[1, column]
    state[1, column] = b[2] * x - a[2] * y
    return y


def new_sensor_filter(config: SkewCorrectionConfig, dt_s: float) -> np.ndarray:
    """The correction's state at rest: the delay line's taps and the low-pass's coefficients."""
    state = np.zeros(1, dtype=SENSOR_FILTER_DTYPE)
    s = state[0]
    s["enabled"] = config.enabled
    s["delay_force"] = config.skew_ms < 0.0
    first, taps = lagrange_taps(min(abs(config.skew_ms) * 1e-3 / dt_s, SKEW_MAX_TICKS))  # ControllerConfig bounds it
    s["offset_ticks"] = first
    s["taps"] = taps
    if config.lowpass_hz is not None:
        s["lowpass"] = True
        s["lowpass_b"], s["lowpass_a"] = butterworth_lowpass(config.lowpass_hz, dt_s)
    return state


@nb.njit(cache=True)
def _delayed(f, d: int) -> float:
    """The delay line's output for DOF d (the taps over the stored readings; before the first, the first)."""
    total = 0.0
    for k in range(N_TAPS):
        back = max(f.count - 1 - f.offset_ticks - k, 0)
        total += f.taps[k] * f.history[back % HISTORY, d]
    return total


@nb.njit(cache=True)
def wind_force(sensor_filter, measurement, experimental_mass, out) -> None:
    """F_W = F_M + M_E a_M (Eq. 2.2) with the faster sensor delayed by the skew, then the low-pass.

    ``out`` receives (lift, moment); the state advances one tick.
    """
    f = sensor_filter[0]
    slot = f.count % HISTORY
    for d in range(ch.N_DOF):
        force = measurement[FORCE_CHANNELS[d]]
        accel = measurement[ACCEL_CHANNELS[d]]
        f.history[slot, d] = force if f.delay_force else accel
    f.count += 1
    for d in range(ch.N_DOF):
        force = measurement[FORCE_CHANNELS[d]]
        accel = measurement[ACCEL_CHANNELS[d]]
        if f.delay_force:
            force = _delayed(f, d)
        else:
            accel = _delayed(f, d)
        x = force + experimental_mass[d] * accel  # Eq. 2.2
        if f.lowpass:
            x = lowpass_step(f.lowpass_b, f.lowpass_a, f.lowpass_state, d, x, f.count == 1)
        out[d] = x
