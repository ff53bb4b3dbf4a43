"""The simulated rig: motors and drivers, specimen kinematics, load cells and accelerometer.

Physics per tick (all of it compiled, state in one record array):

* motors: ``rtahs.rig.servo`` (exact discretisation, transport delay, interpolated set points);
  four motors at chordwise +-e, z = h -+ e theta, encoders quantised to their resolution;
* specimen: rigid, mass M_E and inertia I_E, moved by the motors; the wind load acts on it;
* load cells: the force through the supports, F_W - M_E a (and M_W - I_E theta''), delayed by the
  load cell's ``delay_ms`` with white noise per axis (four 2-axis cells summed);
* accelerometer: the specimen's accelerations delayed by its ``delay_ms``, with white noise;
* anti-aliasing: both sensors average over the last tick (the mean acceleration over a tick is
  the velocity change over it, exactly). The set points are interpolated linearly, so the true
  acceleration ripples at the tick rate; a point sample would alias that ripple into a ~10 %
  error. The average is centred half a tick back, so a sensor's ``delay_ms`` (its total delay)
  is at least half a tick;
* every reading is rounded to float32, as a 32-bit acquisition delivers it;
* end stops at +-stroke (``EndStops``): each motor meets a stiff, damped bumper 1 mm before a
  rigid frame that stands just inside the stroke. A tick with a motor near its bumper (or a motor
  force limit in force) is integrated in sub-steps with the contact force; every other tick
  exactly, as without stops. The encoders' scale ends at the frame.

Noise comes from a numpy ``Generator`` seeded per run, drawn ``BLOCK_TICKS`` ticks at a time as the
run goes (row-major draws: the same numbers as one draw of the whole run): same seed, same bytes,
whether the run is stepped from Python or inside the compiled loop, and a long run's memory does
not grow with its length.
"""

from __future__ import annotations

import math
from typing import get_args

import numba as nb
import numpy as np

from rtahs import channels as ch
from rtahs.config import MAX_FAULTS, FaultKind, RigConfig
from rtahs.rig.base import RigLimits
from rtahs.rig.checks import check_rig
from rtahs.rig.simulated_limits import COMMAND_RING, END_STOP_FREQUENCY_HZ, SENSOR_RING, EndStops, moving_inertia
from rtahs.rig.servo import ServoGains, transition
from rtahs.rig.tunnel import Tunnel, WindLoadStream, self_excited_load, viv_lift

FAULT_CODES = {kind: code for code, kind in enumerate(get_args(FaultKind), 1)}  # config's fault kinds, numbered from 1
DROPOUT, SPIKE, DELAY_SPIKE, SATURATION, OVERLOAD = (FAULT_CODES[kind] for kind in (
    "sensor_dropout", "sensor_spike", "delay_spike", "motor_saturation", "load_cell_overload"))
SUBSTEPS_PER_PERIOD = 40  # a sub-stepped tick: sub-steps per period of the fastest mode (contact or servo)
BLOCK_TICKS = 2048  # ticks of noise and wind drawn at a time (4 s at 2 ms); a compiled run's chunk
N_TRUE = 5  # drag, lift, moment through the supports; heave and pitch accelerations
TRUE_DRAG, TRUE_LIFT, TRUE_MOMENT, TRUE_ACCEL_HEAVE, TRUE_ACCEL_PITCH = range(N_TRUE)

# np.record elements: state[0].field works in plain Python (NUMBA_DISABLE_JIT=1) as it does compiled
RIG_DTYPE = np.dtype(
    (np.record, [
        ("dt_s", np.float64),
        ("tick", np.int64),
        ("delay_ticks", np.int64),
        ("delay_fraction_s", np.float64),
        ("first_part", np.float64, (3, 6)),
        ("second_part", np.float64, (3, 6)),
        ("inverse_mass", np.float64, (ch.N_DOF,)),
        ("servo", np.float64, (ch.N_DOF, 3)),
        ("velocity_previous", np.float64, (ch.N_DOF,)),
        ("external_now", np.float64, (3,)),
        ("wind_speed_m_s", np.float64),
        ("commands", np.float64, (COMMAND_RING, ch.N_DOF)),
        ("history", np.float64, (SENSOR_RING, N_TRUE)),
        ("load_cell_delay_ticks", np.float64),
        ("accelerometer_delay_ticks", np.float64),
        ("noise_std", np.float64, (N_TRUE,)),
        ("encoder_resolution_m", np.float64),
        ("support_arm_m", np.float64),
        ("specimen_mass_kg", np.float64),
        ("specimen_inertia_kgm2", np.float64),
        ("gains", np.float64, (3,)),  # k_pp, k_vp, k_vi of the servo (used while saturated)
        ("extra_delay_ticks", np.int64),
        ("force_limit_n", np.float64),
        ("n_faults", np.int64),
        ("fault_kind", np.int64, (MAX_FAULTS,)),
        ("fault_start", np.int64, (MAX_FAULTS,)),
        ("fault_end", np.int64, (MAX_FAULTS,)),
        ("fault_channel", np.int64, (MAX_FAULTS,)),
        ("fault_freeze", np.uint8, (MAX_FAULTS,)),
        ("fault_magnitude", np.float64, (MAX_FAULTS,)),
        ("fault_held", np.float64, (MAX_FAULTS,)),
        ("servo_start", np.float64, (ch.N_DOF, 3)),  # the servos at the start of the tick
        ("substeps", np.int64, (2,)),  # sub-steps of the two parts of a sub-stepped tick
        ("stop_face_m", np.float64),
        ("stop_frame_m", np.float64),
        ("encoder_end_m", np.float64),
        ("stop_stiffness_n_per_m", np.float64),
        ("stop_damping_ns_per_m", np.float64),
        ("work", np.float64, (8,)),  # scratch: no allocation per tick
    ])
)


@nb.njit(cache=True)
def _command(rig, j: int, d: int) -> float:
    """Set point sent at tick j (before tick 0: the initial position)."""
    return rig.commands[max(j, -1) % COMMAND_RING, d]


@nb.njit(cache=True)
def _reference_now(rig, d: int) -> float:
    """Interpolated, delayed reference u(t_i) seen by the driver of DOF d."""
    i = rig.tick
    n = rig.delay_ticks + rig.extra_delay_ticks
    if rig.delay_fraction_s > 0.0:
        j = i - n - 1
        share = (rig.dt_s - rig.delay_fraction_s) / rig.dt_s
    else:
        j = i - n
        share = 0.0
    before = _command(rig, j - 1, d)
    return before + (_command(rig, j, d) - before) * share


@nb.njit(cache=True)
def _delayed(rig, channel: int, delay_ticks: float) -> float:
    """A tick-averaged channel ``delay_ticks`` behind its newest value, interpolated between ticks."""
    whole = int(math.floor(delay_ticks))
    fraction = delay_ticks - whole
    newer = max(rig.tick - whole, 0)
    older = max(rig.tick - whole - 1, 0)
    return (1.0 - fraction) * rig.history[newer % SENSOR_RING, channel] + fraction * rig.history[older % SENSOR_RING, channel]


@nb.njit(cache=True)
def sense(rig_state, viv_state, noise, wind_load, measurement) -> None:
    """Fill ``measurement`` (``channels.MEAS_*``) for the current tick.

    The load cells' tick average holds the load that acted over the last tick. Then the load of
    the coming tick is set: ``wind_load`` (the tunnel's motion-independent drag, lift, moment) plus
    the self-excited VIV lift of the present motion, and the flat plate's self-excited lift and
    moment (``tunnel.self_excited``) of the motion extrapolated to the middle of the tick; it acts
    on the servos until the next tick (``send_and_advance``).
    """
    rig = rig_state[0]
    accel = rig.work[: ch.N_DOF]
    for d in range(ch.N_DOF):
        velocity = rig.servo[d, 1]
        accel[d] = (velocity - rig.velocity_previous[d]) / rig.dt_s  # mean over the last tick
        rig.velocity_previous[d] = velocity
    # the supports carried, over the last tick, the load that acted then (external_now, not yet updated)
    slot = rig.tick % SENSOR_RING
    rig.history[slot, TRUE_DRAG] = rig.external_now[0]
    rig.history[slot, TRUE_LIFT] = rig.external_now[1] - rig.specimen_mass_kg * accel[0]
    rig.history[slot, TRUE_MOMENT] = rig.external_now[2] - rig.specimen_inertia_kgm2 * accel[1]
    rig.history[slot, TRUE_ACCEL_HEAVE] = accel[0]
    rig.history[slot, TRUE_ACCEL_PITCH] = accel[1]
    if rig.tick == 0:
        for k in range(SENSOR_RING):
            for c in range(N_TRUE):
                rig.history[k, c] = rig.history[0, c]
    # the load of the coming tick: the tunnel's plus the self-excited lift of the present motion
    rig.external_now[0] = wind_load[0]
    rig.external_now[1] = wind_load[1] + viv_lift(viv_state, rig.wind_speed_m_s, rig.servo[0, 0], rig.servo[0, 1], rig.dt_s)
    rig.external_now[2] = wind_load[2]
    if viv_state[0].self_excited:  # self-excited forces at the middle of the coming tick, over which they are held
        half = 0.5 * rig.dt_s
        lift, moment = self_excited_load(viv_state, rig.wind_speed_m_s, rig.servo[0, 0] + half * rig.servo[0, 1],
                                         rig.servo[0, 1] + half * accel[0], rig.servo[1, 0] + half * rig.servo[1, 1],
                                         rig.servo[1, 1] + half * accel[1], accel[0], accel[1], rig.dt_s)
        rig.external_now[1] += lift
        rig.external_now[2] += moment
    rig.extra_delay_ticks = 0
    rig.force_limit_n = np.inf
    for f in range(rig.n_faults):
        if rig.fault_start[f] <= rig.tick < rig.fault_end[f]:
            kind = rig.fault_kind[f]
            if kind == OVERLOAD:  # a load growing steadily to its magnitude over the fault
                span = rig.fault_end[f] - rig.fault_start[f]
                rig.external_now[1] += rig.fault_magnitude[f] * (rig.tick - rig.fault_start[f] + 1) / span
            elif kind == DELAY_SPIKE:
                rig.extra_delay_ticks += int(round(rig.fault_magnitude[f] * 1e-3 / rig.dt_s))
            elif kind == SATURATION:
                rig.force_limit_n = min(rig.force_limit_n, rig.fault_magnitude[f])

    e = rig.support_arm_m
    q = rig.encoder_resolution_m
    z_front = rig.servo[0, 0] - e * rig.servo[1, 0]
    z_back = rig.servo[0, 0] + e * rig.servo[1, 0]
    if q > 0.0:
        z_front = q * round(z_front / q)
        z_back = q * round(z_back / q)
    for f in range(rig.n_faults):  # a spike of an encoder channel: a glitch of the two encoders' readings
        if rig.fault_kind[f] == SPIKE and rig.fault_start[f] <= rig.tick < rig.fault_end[f]:
            if rig.fault_channel[f] == ch.MEAS_HEAVE_M:
                z_front += rig.fault_magnitude[f]
                z_back += rig.fault_magnitude[f]
            elif rig.fault_channel[f] == ch.MEAS_PITCH_RAD:
                z_front -= e * rig.fault_magnitude[f]
                z_back += e * rig.fault_magnitude[f]
    end = rig.encoder_end_m  # an encoder reads a position on its scale, which ends at the frame
    z_front = min(max(z_front, -end), end)
    z_back = min(max(z_back, -end), end)
    measurement[ch.MEAS_HEAVE_M] = np.float32(0.5 * (z_front + z_back))
    measurement[ch.MEAS_PITCH_RAD] = np.float32((z_back - z_front) / (2.0 * e))
    reach = abs(measurement[ch.MEAS_HEAVE_M]) + e * abs(measurement[ch.MEAS_PITCH_RAD])
    measurement[ch.MEAS_MOTOR_ABS_MAX_M] = np.float32(max(np.float32(max(abs(z_front), abs(z_back))), reach))

    values = rig.work[ch.N_DOF : ch.N_DOF + N_TRUE]
    for c in range(N_TRUE):
        delay = rig.load_cell_delay_ticks if c <= TRUE_MOMENT else rig.accelerometer_delay_ticks
        values[c] = np.float32(_delayed(rig, c, delay) + rig.noise_std[c] * noise[c])
    measurement[ch.MEAS_DRAG_N] = values[TRUE_DRAG]
    measurement[ch.MEAS_LIFT_N] = values[TRUE_LIFT]
    measurement[ch.MEAS_MOMENT_NM] = values[TRUE_MOMENT]
    measurement[ch.MEAS_ACCEL_HEAVE_MS2] = values[TRUE_ACCEL_HEAVE]
    measurement[ch.MEAS_ACCEL_PITCH_RADS2] = values[TRUE_ACCEL_PITCH]
    for f in range(rig.n_faults):  # faulty sensors: dropouts of one channel, spikes of the other sensors
        active = rig.fault_start[f] <= rig.tick < rig.fault_end[f]
        c = rig.fault_channel[f]
        if active and rig.fault_kind[f] == DROPOUT:
            if rig.fault_freeze[f]:
                if rig.tick == rig.fault_start[f]:
                    rig.fault_held[f] = measurement[c]
                measurement[c] = rig.fault_held[f]
            else:
                measurement[c] = np.nan
        elif active and rig.fault_kind[f] == SPIKE and c > ch.MEAS_PITCH_RAD:
            measurement[c] = np.float32(measurement[c] + rig.fault_magnitude[f])
    cell_vertical = 0.25 * abs(measurement[ch.MEAS_LIFT_N]) + abs(measurement[ch.MEAS_MOMENT_NM]) / (4.0 * e)
    measurement[ch.MEAS_LOAD_CELL_ABS_MAX_N] = np.float32(max(cell_vertical, 0.25 * abs(measurement[ch.MEAS_DRAG_N])))


@nb.njit(cache=True)
def _integrate(rig, part, d: int, u_start: float, slope: float, force: float) -> None:
    x0, x1, x2 = rig.servo[d, 0], rig.servo[d, 1], rig.servo[d, 2]  # the state before the step
    for r in range(3):
        acc = part[r, 3] * u_start + part[r, 4] * slope + part[r, 5] * force * rig.inverse_mass[d]
        acc += part[r, 0] * x0
        acc += part[r, 1] * x1
        acc += part[r, 2] * x2
        rig.servo[d, r] = acc


@nb.njit(cache=True)
def _motor_force(rig, d: int, u: float, x) -> float:
    """Force one motor exerts for DOF d (the drive's demand): heave share, or pitch couple / (4 e)."""
    kpp, kvp, kvi = rig.gains[0], rig.gains[1], rig.gains[2]
    demand = (kvp * (kpp * (u - x[0]) - x[1]) + kvi * x[2]) / rig.inverse_mass[d]
    return 0.25 * demand if d == 0 else demand / (4.0 * rig.support_arm_m)


@nb.njit(cache=True)
def _near_stop(rig, servo) -> bool:
    """True when a motor is within one tick's travel at its present speed of its bumper (or in it)."""
    e = rig.support_arm_m
    for side in (-1.0, 1.0):  # front z = h - e theta, back z = h + e theta
        z = servo[0, 0] + side * e * servo[1, 0]
        v = servo[0, 1] + side * e * servo[1, 1]
        if abs(z) + abs(v) * rig.dt_s >= rig.stop_face_m:
            return True
    return False


@nb.njit(cache=True)
def _stop_forces(rig, out) -> None:
    """Heave force and pitch moment of the bumpers on the moving mass (``out``); none while clear.

    Each side's bumper pushes back k depth + c depth' (never pulls) once its motor passes the face.
    """
    e = rig.support_arm_m
    out[0] = 0.0
    out[1] = 0.0
    for side in (-1.0, 1.0):
        z = rig.servo[0, 0] + side * e * rig.servo[1, 0]
        depth = abs(z) - rig.stop_face_m
        if depth > 0.0:
            outward = math.copysign(1.0, z)
            rate = outward * (rig.servo[0, 1] + side * e * rig.servo[1, 1])
            push = max(0.0, rig.stop_stiffness_n_per_m * depth + rig.stop_damping_ns_per_m * rate)
            out[0] -= outward * push
            out[1] -= outward * push * side * e


@nb.njit(cache=True)
def _project_box(y0: float, y1: float, lo0: float, hi0: float, lo1: float, hi1: float, a: float, b: float):
    """The point of the box [lo0, hi0] x [lo1, hi1] nearest to (y0, y1) in the metric [[a, -b], [-b, a]].

    A constraint impulse at one motor moves the other by b/a as much ([[a, b], [b, a]]: the
    mobility of the motor coordinates, a = 1/M + e^2/I, b = 1/M - e^2/I), so this is the smallest
    change of kinetic energy that satisfies the bounds. The projection is unique; it lies inside,
    on one edge (the other coordinate follows by b/a) or at a corner: the cheapest feasible one of
    those candidates is it. Infinite bounds are never active.
    """
    best, out0, out1 = np.inf, y0, y1
    for m0 in range(3):
        bound0 = lo0 if m0 == 1 else hi0
        if m0 > 0 and not math.isfinite(bound0):
            continue
        for m1 in range(3):
            bound1 = lo1 if m1 == 1 else hi1
            if m1 > 0 and not math.isfinite(bound1):
                continue
            d0 = bound0 - y0 if m0 > 0 else 0.0
            d1 = bound1 - y1 if m1 > 0 else 0.0
            if m0 > 0 and m1 == 0:
                d1 = b / a * d0
            elif m1 > 0 and m0 == 0:
                d0 = b / a * d1
            if (m0 == 0 and not lo0 <= y0 + d0 <= hi0) or (m1 == 0 and not lo1 <= y1 + d1 <= hi1):
                continue
            cost = a * (d0 * d0 + d1 * d1) - 2.0 * b * d0 * d1
            if cost < best:
                best = cost
                out0 = bound0 if m0 > 0 else y0 + d0
                out1 = bound1 if m1 > 0 else y1 + d1
    return out0, out1


@nb.njit(cache=True)
def _hold_at_frame(rig) -> None:
    """The rigid frame behind a fully compressed bumper: a motor that reached it stays on it.

    Perfectly inelastic contact: the positions are projected onto |z| <= frame and the motors'
    velocities into the frame are removed, both by the smallest change of kinetic energy
    (``_project_box``), as an impulse of the frame would do.
    """
    e, frame = rig.support_arm_m, rig.stop_frame_m
    h, theta = rig.servo[0, 0], rig.servo[1, 0]
    z_front, z_back = h - e * theta, h + e * theta
    if abs(z_front) <= frame and abs(z_back) <= frame:
        return
    a = rig.inverse_mass[0] + e * e * rig.inverse_mass[1]
    b = rig.inverse_mass[0] - e * e * rig.inverse_mass[1]
    z_front, z_back = _project_box(z_front, z_back, -frame, frame, -frame, frame, a, b)
    rig.servo[0, 0] = 0.5 * (z_front + z_back)
    rig.servo[1, 0] = (z_back - z_front) / (2.0 * e)
    v_front = rig.servo[0, 1] - e * rig.servo[1, 1]
    v_back = rig.servo[0, 1] + e * rig.servo[1, 1]
    lo0 = 0.0 if z_front <= -frame else -np.inf  # at the frame: no velocity into it
    hi0 = 0.0 if z_front >= frame else np.inf
    lo1 = 0.0 if z_back <= -frame else -np.inf
    hi1 = 0.0 if z_back >= frame else np.inf
    v_front, v_back = _project_box(v_front, v_back, lo0, hi0, lo1, hi1, a, b)
    rig.servo[0, 1] = 0.5 * (v_front + v_back)
    rig.servo[1, 1] = (v_back - v_front) / (2.0 * e)


@nb.njit(cache=True)
def _advance_substepped(rig, j: int, offset_s: float, duration_s: float, n_substeps: int) -> None:
    """Both servos over ``duration_s`` in ``n_substeps`` explicit (symplectic Euler) sub-steps,
    with each motor's force clipped to ``force_limit_n`` (anti-windup integrator), the bumpers'
    forces and the frame. The reference is the set-point segment j - 1 -> j, ``offset_s`` into it.
    """
    if duration_s <= 0.0:
        return
    h = duration_s / n_substeps
    stops = rig.work[:ch.N_DOF]
    for k in range(n_substeps):
        _stop_forces(rig, stops)
        for d in range(ch.N_DOF):
            x = rig.servo[d]
            before = _command(rig, j - 1, d)
            u = before + (_command(rig, j, d) - before) / rig.dt_s * (offset_s + k * h)
            share = 4.0 if d == 0 else 4.0 * rig.support_arm_m
            demand = _motor_force(rig, d, u, x)
            motor = min(max(demand, -rig.force_limit_n), rig.force_limit_n)
            velocity_error = rig.gains[0] * (u - x[0]) - x[1]
            x[1] += (share * motor + rig.external_now[1 + d] + stops[d]) * rig.inverse_mass[d] * h
            x[0] += x[1] * h
            if motor == demand or demand * velocity_error < 0:  # anti-windup: no integration into the limit
                x[2] += velocity_error * h
        _hold_at_frame(rig)


@nb.njit(cache=True)
def _advance_exact(rig, i: int, n: int) -> None:
    """Both servos exactly (matrix exponentials) over the tick, in two parts for a fractional delay."""
    for d in range(ch.N_DOF):
        force = rig.external_now[1 + d]
        if rig.delay_fraction_s > 0.0:
            j = i - n - 1
            slope = (_command(rig, j, d) - _command(rig, j - 1, d)) / rig.dt_s
            _integrate(rig, rig.first_part, d, _reference_now(rig, d), slope, force)
        j = i - n
        slope = (_command(rig, j, d) - _command(rig, j - 1, d)) / rig.dt_s
        _integrate(rig, rig.second_part, d, _command(rig, j - 1, d), slope, force)


@nb.njit(cache=True)
def send_and_advance(rig_state, command) -> None:
    """Store this tick's set point, then integrate the servos to the next tick.

    Exactly, unless a motor force limit is in force or a motor is near its bumper at either end of
    the exact step: then the tick is done again from its start in sub-steps with the end stops.
    """
    rig = rig_state[0]
    i = rig.tick
    for d in range(ch.N_DOF):
        rig.commands[i % COMMAND_RING, d] = command[d]
    n = rig.delay_ticks + rig.extra_delay_ticks
    if rig.force_limit_n == np.inf:
        rig.servo_start[:, :] = rig.servo
        _advance_exact(rig, i, n)
        if not (_near_stop(rig, rig.servo_start) or _near_stop(rig, rig.servo)):
            rig.tick = i + 1
            return
        rig.servo[:, :] = rig.servo_start
    _advance_substepped(rig, i - n - 1, rig.dt_s - rig.delay_fraction_s, rig.delay_fraction_s, rig.substeps[0])
    _advance_substepped(rig, i - n, 0.0, rig.dt_s - rig.delay_fraction_s, rig.substeps[1])
    rig.tick = i + 1


def substep_limit_s(config: RigConfig) -> float:
    """Longest sub-step of a sub-stepped tick: ``SUBSTEPS_PER_PERIOD`` per period of the fastest
    mode, the end stops' or the servo's (position gain, velocity gain, velocity bandwidth)."""
    gains = ServoGains.from_config(config.motor)
    fastest = max(2 * math.pi * END_STOP_FREQUENCY_HZ, gains.position_gain_per_s, gains.velocity_gain_per_s,
                  math.sqrt(gains.velocity_integral_gain_per_s2))
    return 2 * math.pi / (SUBSTEPS_PER_PERIOD * fastest)


class SimulatedRig:
    """A virtual lab that behaves like the thesis's rig (DESIGN.md section 5)."""

    kind = "simulated"
    channels = ch.MEASUREMENT_CHANNELS

    def __init__(self, config: RigConfig, dt_s: float) -> None:
        self.config = config
        self.dt_s = dt_s
        noisy = ((ch.MEAS_DRAG_N, ch.MEAS_LIFT_N, ch.MEAS_MOMENT_NM) if config.load_cell.noise_n > 0 else ()) + \
                ((ch.MEAS_ACCEL_HEAVE_MS2, ch.MEAS_ACCEL_PITCH_RADS2) if config.accelerometer.noise_ms2 > 0 else ())
        self.limits = RigLimits.from_config(config, noisy)
        self.tunnel = Tunnel(config.tunnel, config.specimen)
        self.state = np.zeros(1, dtype=RIG_DTYPE)
        self.viv_state = self.tunnel.viv_state()
        self._noise = np.zeros((0, N_TRUE))
        self._wind_load = np.zeros((0, 3))
        self._block_start = 0
        self._measurement = np.zeros(ch.N_MEAS)

    def _configure(self) -> None:
        cfg, dt = self.config, self.dt_s
        s = self.state[0]
        delay_s = cfg.motor.transport_delay_ms * 1e-3
        delay_ticks = int(math.floor(delay_s / dt + 1e-9))
        check_rig(cfg, dt)
        fraction = max(0.0, delay_s - delay_ticks * dt)
        if fraction < 1e-12:
            fraction = 0.0
        gains = ServoGains.from_config(cfg.motor)
        spec, e = cfg.specimen, cfg.specimen.support_arm_m
        s["dt_s"] = dt
        s["delay_ticks"] = delay_ticks
        s["delay_fraction_s"] = fraction
        s["first_part"] = transition(gains, fraction)
        s["second_part"] = transition(gains, dt - fraction)
        mass, inertia = moving_inertia(cfg)
        s["inverse_mass"] = (1.0 / mass, 1.0 / inertia)
        stops = EndStops.from_config(cfg)
        s["stop_face_m"] = stops.face_m
        s["stop_frame_m"] = stops.frame_m
        s["encoder_end_m"] = stops.encoder_end_m
        s["stop_stiffness_n_per_m"] = stops.stiffness_n_per_m
        s["stop_damping_ns_per_m"] = stops.damping_ns_per_m
        longest = substep_limit_s(cfg)
        s["substeps"] = [max(1, math.ceil(part / longest - 1e-9)) for part in (fraction, dt - fraction)]
        # the tick average is centred half a tick back: the rest of a sensor's delay is interpolated
        lc_delay, acc_delay = cfg.load_cell.delay_ms * 1e-3 / dt - 0.5, cfg.accelerometer.delay_ms * 1e-3 / dt - 0.5
        lc_delay, acc_delay = max(lc_delay, 0.0), max(acc_delay, 0.0)
        s["load_cell_delay_ticks"] = lc_delay
        s["accelerometer_delay_ticks"] = acc_delay
        cell = cfg.load_cell.noise_n
        acc = cfg.accelerometer.noise_ms2
        # four cells summed: lift and drag 2 sigma, moment e * 2 sigma; two accelerometers at +-e:
        # heave their mean (sigma/sqrt 2), pitch their difference over 2e (sigma/(sqrt 2 e))
        s["noise_std"] = (2 * cell, 2 * cell, 2 * cell * e, acc / math.sqrt(2), acc / (math.sqrt(2) * e))
        s["encoder_resolution_m"] = cfg.motor.encoder_resolution_um * 1e-6
        s["support_arm_m"] = e
        s["specimen_mass_kg"] = spec.mass_kg
        s["specimen_inertia_kgm2"] = spec.inertia_kgm2
        s["wind_speed_m_s"] = cfg.tunnel.wind_speed_m_s
        s["gains"] = (gains.position_gain_per_s, gains.velocity_gain_per_s, gains.velocity_integral_gain_per_s2)
        s["force_limit_n"] = np.inf
        s["n_faults"] = len(cfg.faults)
        for f, fault in enumerate(cfg.faults):
            start = int(round(fault.at_s / dt))
            s["fault_kind"][f] = FAULT_CODES[fault.kind]
            s["fault_start"][f] = start
            s["fault_end"][f] = start + max(1, int(round(fault.duration_s / dt)))
            s["fault_channel"][f] = [c.name for c in ch.MEASUREMENT_CHANNELS].index(fault.channel)
            s["fault_freeze"][f] = fault.mode == "freeze"
            s["fault_magnitude"][f] = fault.magnitude

    def reset(self, *, seed: int, n_ticks: int, initial_position: np.ndarray) -> None:
        """Start a run of ``n_ticks`` from ``initial_position`` with the random numbers of ``seed``.

        Sensor noise and the tunnel's wind load are drawn block by block (``inputs``), at most
        ``BLOCK_TICKS`` ticks in memory: row-major draws, so the same numbers whatever the blocks."""
        self.state[0] = np.zeros((), dtype=RIG_DTYPE)
        self._configure()
        self.viv_state = self.tunnel.viv_state()
        s = self.state[0]
        position = np.asarray(initial_position, dtype=np.float64)
        for d in range(ch.N_DOF):
            s["servo"][d, 0] = position[d]
        s["commands"][:] = position
        self._sensor_rng, wind_rng = (np.random.default_rng(child) for child in np.random.SeedSequence(seed).spawn(2))
        self._wind = WindLoadStream(self.tunnel, n_ticks, self.dt_s, wind_rng)
        self._n_ticks = n_ticks
        self._draw_block(0)
        if n_ticks:
            s["external_now"] = self._wind_load[0]  # the wind blows before the run starts

    def _draw_block(self, first_tick: int) -> None:
        n = min(BLOCK_TICKS, self._n_ticks - first_tick)
        self._block_start = first_tick
        self._noise = self._sensor_rng.standard_normal((n, N_TRUE))
        self._wind_load = self._wind.next(n)

    def inputs(self, first_tick: int) -> tuple[np.ndarray, np.ndarray]:
        """Sensor noise (rows x N_TRUE) and wind load (rows x 3) of the block of ticks from
        ``first_tick`` (``BLOCK_TICKS`` rows, fewer at the end of the run, none after it).

        Blocks come in order: ``first_tick`` is the start of the present block or of the next one
        (the present block's end), which is then drawn."""
        if first_tick != self._block_start:
            if first_tick != self._block_start + len(self._noise):
                raise ValueError(f"block at tick {first_tick} asked for; the present block starts at tick {self._block_start}")
            self._draw_block(first_tick)
        return self._noise, self._wind_load

    @property
    def noise(self) -> np.ndarray:
        """The present block's sensor noise (see ``inputs``)."""
        return self._noise

    @property
    def wind_load(self) -> np.ndarray:
        """The present block's wind load (see ``inputs``)."""
        return self._wind_load

    @property
    def tick(self) -> int:
        return int(self.state["tick"][0])  # field first: ndarray indexing, not np.record's Python-level __getitem__ (per tick)

    def read(self) -> np.ndarray:
        i = self.tick
        if i == self._block_start + len(self._noise):
            self._draw_block(i)
        k = i - self._block_start
        sense(self.state, self.viv_state, self._noise[k], self._wind_load[k], self._measurement)
        return self._measurement.copy()

    def command(self, command: np.ndarray) -> None:
        send_and_advance(self.state, np.asarray(command, dtype=np.float64))
