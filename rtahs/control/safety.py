"""Limits and interlocks of the real-time loop, each trip with a human-readable reason.

Every rule is checked every tick, on the measurement before it is used and on the command before
it is sent. The first rule that trips freezes the numerical substructure and starts a smooth
(half-cosine) ramp of the command from its last safe value to rest over ``ramp_to_rest_s``; the run
ends when the ramp is done. The rule, the tick and the offending value with its limit are kept in
the controller state and reported by ``describe_trip``.

An operator stop (the first Ctrl-C of a stepped run, ``operator_stop``) is not a limit but takes
the same path: it is recorded as rule ``operator_stop`` at the tick it takes effect and starts the
same ramp to rest from the last command sent.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from rtahs import channels as ch

RULE_NONE = 0
RULE_SENSOR_NAN = 1
RULE_STROKE = 2
RULE_LOAD_CELL = 3
RULE_ACCELEROMETER = 4
RULE_COMMAND_STROKE = 5
RULE_COMMAND_JUMP = 6
RULE_TRACKING = 7
RULE_SENSOR_FROZEN = 8

RULES = {
    RULE_SENSOR_NAN: ("sensor_nan", "a sensor channel read NaN or infinity", ""),
    RULE_STROKE: ("stroke", "a motor passed its stroke", "m"),
    RULE_LOAD_CELL: ("load_cell_range", "a load cell passed its range", "N"),
    RULE_ACCELEROMETER: ("accelerometer_range", "the accelerometer passed its range", "m/s^2"),
    RULE_COMMAND_STROKE: ("command_stroke", "a command would drive a motor past its stroke", "m"),
    RULE_COMMAND_JUMP: ("command_jump", "a command jumped more than allowed in one tick", "m"),
    RULE_TRACKING: ("tracking_error", "the motors fell behind their target by more than allowed", "m"),
    RULE_SENSOR_FROZEN: ("sensor_frozen", "a noisy sensor channel repeated its reading", "ticks"),
}

# Not a limit: the operator's request to stop (``operator_stop`` below); numbered apart from the limits.
RULE_OPERATOR_STOP = 100
RULES[RULE_OPERATOR_STOP] = ("operator_stop", "interrupted by the operator", "")

SAFETY_DTYPE = np.dtype(
    [
        ("stroke_m", np.float64),
        ("load_cell_range_n", np.float64),
        ("accelerometer_range_ms2", np.float64),
        ("command_jump_m", np.float64),
        ("tracking_error_m", np.float64),
        ("frozen_ticks", np.int64),
        ("noisy", np.uint8, (ch.N_MEAS,)),
        ("last_reading", np.float64, (ch.N_MEAS,)),
        ("repeats", np.int64, (ch.N_MEAS,)),
        ("support_arm_m", np.float64),
        ("ramp_ticks", np.int64),
        ("rule", np.int64),
        ("trip_tick", np.int64),
        ("trip_value", np.float64),
        ("trip_limit", np.float64),
        ("ramp_tick", np.int64),
        ("ramp_from", np.float64, (ch.N_DOF,)),
    ]
)


@nb.njit(cache=True)
def motor_displacement_max(heave: float, pitch: float, support_arm_m: float) -> float:
    """Largest |z| of the motors for a heave and pitch: z = h -+ e theta at the supports."""
    return abs(heave) + support_arm_m * abs(pitch)


@nb.njit(cache=True)
def _trip(s, rule: int, tick: int, value: float, limit: float) -> None:
    s.rule = rule
    s.trip_tick = tick
    s.trip_value = value
    s.trip_limit = limit


@nb.njit(cache=True)
def check_measurement(s, measurement: np.ndarray, tick: int) -> bool:
    """True, and the trip recorded, when the measurement breaks a rule."""
    for k in range(measurement.shape[0]):
        if not math.isfinite(measurement[k]):
            _trip(s, RULE_SENSOR_NAN, tick, float(k), 0.0)
            return True
    if s.frozen_ticks > 0:
        for k in range(measurement.shape[0]):
            if s.noisy[k]:
                s.repeats[k] = s.repeats[k] + 1 if measurement[k] == s.last_reading[k] else 0
                s.last_reading[k] = measurement[k]
                if s.repeats[k] >= s.frozen_ticks:
                    _trip(s, RULE_SENSOR_FROZEN, tick, float(k), float(s.frozen_ticks))
                    return True
    stroke = measurement[ch.MEAS_MOTOR_ABS_MAX_M]
    if stroke > s.stroke_m:
        _trip(s, RULE_STROKE, tick, stroke, s.stroke_m)
        return True
    load = measurement[ch.MEAS_LOAD_CELL_ABS_MAX_N]
    if load > s.load_cell_range_n:
        _trip(s, RULE_LOAD_CELL, tick, load, s.load_cell_range_n)
        return True
    # the two accelerometers at +-e read a_h -+ e theta'': the larger one is checked
    accel = abs(measurement[ch.MEAS_ACCEL_HEAVE_MS2]) + s.support_arm_m * abs(measurement[ch.MEAS_ACCEL_PITCH_RADS2])
    if accel > s.accelerometer_range_ms2:
        _trip(s, RULE_ACCELEROMETER, tick, accel, s.accelerometer_range_ms2)
        return True
    return False


@nb.njit(cache=True)
def check_command(s, command: np.ndarray, previous: np.ndarray, tick: int) -> bool:
    """True, and the trip recorded, when sending ``command`` after ``previous`` breaks a rule."""
    reach = motor_displacement_max(command[0], command[1], s.support_arm_m)
    if not math.isfinite(reach) or reach > s.stroke_m:
        _trip(s, RULE_COMMAND_STROKE, tick, reach, s.stroke_m)
        return True
    jump = motor_displacement_max(command[0] - previous[0], command[1] - previous[1], s.support_arm_m)
    if jump > s.command_jump_m:
        _trip(s, RULE_COMMAND_JUMP, tick, jump, s.command_jump_m)
        return True
    return False


@nb.njit(cache=True)
def check_tracking(s, target: np.ndarray, measured: np.ndarray, tick: int) -> bool:
    """True, and the trip recorded, when the motors are further from the target than allowed."""
    error = motor_displacement_max(target[0] - measured[0], target[1] - measured[1], s.support_arm_m)
    if error > s.tracking_error_m:
        _trip(s, RULE_TRACKING, tick, error, s.tracking_error_m)
        return True
    return False


@nb.njit(cache=True)
def start_ramp(s, last_safe_command: np.ndarray) -> None:
    for d in range(last_safe_command.shape[0]):
        s.ramp_from[d] = last_safe_command[d]
    s.ramp_tick = 0


@nb.njit(cache=True)
def operator_stop(s, tick: int, last_safe_command: np.ndarray) -> None:
    """Record an operator stop taking effect at ``tick`` and start the ramp to rest from ``last_safe_command``."""
    _trip(s, RULE_OPERATOR_STOP, tick, 0.0, 0.0)
    start_ramp(s, last_safe_command)


@nb.njit(cache=True)
def ramp_command(s, command: np.ndarray) -> bool:
    """Next command of the ramp to rest; True when the ramp has reached rest."""
    s.ramp_tick += 1
    fraction = min(1.0, s.ramp_tick / s.ramp_ticks)
    shape = 0.5 * (1.0 + math.cos(math.pi * fraction))
    for d in range(command.shape[0]):
        command[d] = s.ramp_from[d] * shape
    return fraction >= 1.0


def describe_trip(rule: int, tick: int, value: float, limit: float, dt_s: float) -> str:
    """One sentence naming the rule, when it tripped and the values that tripped it."""
    if rule == RULE_NONE:
        return ""
    name, text, unit = RULES[rule]
    when = f"at t = {tick * dt_s:.3f} s (tick {tick})"
    if rule == RULE_OPERATOR_STOP:
        return f"{name}: {text} {when}"
    if rule == RULE_SENSOR_NAN:
        channel = ch.MEASUREMENT_CHANNELS[int(value)].name
        return f"{name}: {text} ({channel}) {when}"
    if rule == RULE_SENSOR_FROZEN:
        channel = ch.MEASUREMENT_CHANNELS[int(value)].name
        return f"{name}: {text} ({channel}) for {limit:.0f} ticks {when}"
    return f"{name}: {text}: {value:.6g} {unit} > limit {limit:.6g} {unit} {when}"
