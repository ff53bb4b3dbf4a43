"""Limits and interlocks of the real-time loop, each trip with a human-readable reason.

Every rule is checked every tick, on the measurement before it is used and on the command before
it is sent. The first rule that trips freezes the numerical substructure and starts a smooth
(half-cosine) ramp of the command from its last safe value to rest over ``ramp_to_rest_s``; the run
ends when the ramp is done.

**Events.** Every rule that *starts* being broken is an event: the rule, the tick, the offending
value and its limit (and the channel, where one is named), logged in order in a fixed-capacity log
in the safety state (``EVENT_CAPACITY``; later events are counted, not kept). A rule that stays
broken tick after tick is one event; once it holds again, a new break is a new event. The first
event is the trip: it decides the run's status, its reason (``describe_event``) and the ramp. The
measurement rules and the encoder rule go on being checked while the command ramps to rest (so
what happened after the trip is on record too); the tracking rule (the target is frozen then)
and the command rules (no new command is made) only while the loop runs. Events of the same tick
are logged in the order the rules are checked: NaN, frozen noisy channel, stroke, load cell,
accelerometer, frozen encoder, tracking, then the command's stroke and jump.

**Frozen encoder.** An encoder that stops counting reads a perfectly still motor. Its DOF's
reading is watched from the last tick it changed (the anchor): the accelerometer is integrated
twice from the encoder's velocity at the anchor, and the command sent to the motors is compared
with the command at the anchor. When both the accelerometer's motion and the command's travel
exceed ``FROZEN_ENCODER_M`` (1 mm at the motors: pitch times e) while the reading has not
changed, the encoder disagrees with both witnesses and the rule trips (value: the
accelerometer's motion). A motor that really stopped decelerated, which its accelerometer saw,
and is quiet since (the tracking rule catches it); a still command means the motor should be
still. The watch restarts after ``ENCODER_WINDOW_S`` without a change (from rest: no trip in a
whole window means the motor was still), which keeps the double integral's noise drift far
below the threshold (~0.03 mm over 0.5 s with the default noise).

Four stops come from outside the tick and are not limits on a reading, but take the same path
(``stop_from_outside``): logged as an event at the tick they take effect, they start the same
ramp to rest from the last command sent. ``operator_stop``: the first Ctrl-C of a stepped run.
``communication_lost``: a remote rig's reply did not arrive within ``rig.remote.timeout_ms``
(value: the milliseconds waited). ``deadline_overrun``: a paced tick started later than
``controller.safety.overrun_ms`` behind its schedule (value: its lateness in ms).
``actuator_velocity``: a rig's own interlock (the vRTHS benchmark's plant, ``rtahs.rig.vrths``)
saw its actuator pass its velocity limit (value: the velocity in m/s).
"""

from __future__ import annotations

import math

from typing import NamedTuple

import numba as nb
import numpy as np

from rtahs import channels as ch

class Rule(NamedTuple):
    """A safety rule as events and run.json name it."""

    name: str
    description: str
    unit: str  # of its value and limit


# The limits, numbered 1, 2, ... in this order (the codes the compiled state logs); the one table
# the rule constants below are read from.
LIMITS = (
    Rule("sensor_nan", "a sensor channel read NaN or infinity", ""),
    Rule("stroke", "a motor passed its stroke", "m"),
    Rule("load_cell_range", "a load cell passed its range", "N"),
    Rule("accelerometer_range", "the accelerometer passed its range", "m/s^2"),
    Rule("command_stroke", "a command would drive a motor past its stroke", "m"),
    Rule("command_jump", "a command jumped more than allowed in one tick", "m"),
    Rule("tracking_error", "the motors fell behind their target by more than allowed", "m"),
    Rule("sensor_frozen", "a noisy sensor channel repeated its reading", "ticks"),
    Rule("encoder_frozen", "a displacement encoder stood still while the command and the accelerometer moved", "m"),
)
# Not limits on a reading: stops from outside the tick (``stop_from_outside``), numbered apart from the limits.
OUTSIDE_STOPS = {
    100: Rule("operator_stop", "interrupted by the operator", ""),
    101: Rule("communication_lost", "the remote rig's reply did not arrive in time", "ms"),
    102: Rule("deadline_overrun", "a tick started late behind its real-time schedule", "ms"),
    103: Rule("actuator_velocity", "the rig's interlock: the actuator passed its velocity limit", "m/s"),
}
RULES = {code: rule for code, rule in enumerate(LIMITS, 1)} | OUTSIDE_STOPS
_CODES = {rule.name: code for code, rule in RULES.items()}
RULE_OPERATOR_STOP = _CODES["operator_stop"]
RULE_COMMUNICATION_LOST = _CODES["communication_lost"]
RULE_DEADLINE_OVERRUN = _CODES["deadline_overrun"]
RULE_ACTUATOR_VELOCITY = _CODES["actuator_velocity"]
RULE_SENSOR_NAN = _CODES["sensor_nan"]
RULE_STROKE = _CODES["stroke"]
RULE_LOAD_CELL = _CODES["load_cell_range"]
RULE_ACCELEROMETER = _CODES["accelerometer_range"]
RULE_COMMAND_STROKE = _CODES["command_stroke"]
RULE_COMMAND_JUMP = _CODES["command_jump"]
RULE_TRACKING = _CODES["tracking_error"]
RULE_SENSOR_FROZEN = _CODES["sensor_frozen"]
RULE_ENCODER_FROZEN = _CODES["encoder_frozen"]
N_RULES = len(LIMITS) + 1  # limit numbers 1 .. N_RULES - 1 (the outside stops apart)
EVENT_CAPACITY = 64  # events kept per run; later ones are counted
ENCODER_WINDOW_S = 0.5  # longest stretch the frozen-encoder rule watches an unchanged reading
FROZEN_ENCODER_M = 1e-3  # how far both witnesses must move (at the motors) while the reading stands still

# np.record elements: state[0].field works in plain Python (NUMBA_DISABLE_JIT=1) as it does compiled
SAFETY_DTYPE = np.dtype(
    (np.record, [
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
        ("ramp_tick", np.int64),
        ("ramp_from", np.float64, (ch.N_DOF,)),
        ("dt_s", np.float64),
        ("frozen_encoder_m", np.float64),
        ("encoder_window_ticks", np.int64),
        ("encoder_reading", np.float64, (ch.N_DOF,)),  # the reading at the anchor (the last change)
        ("encoder_still_ticks", np.int64, (ch.N_DOF,)),
        ("encoder_velocity", np.float64, (ch.N_DOF,)),  # the accelerometer's velocity since the anchor
        ("encoder_motion", np.float64, (ch.N_DOF,)),  # and its displacement
        ("encoder_command", np.float64, (ch.N_DOF,)),  # the command at the anchor
        ("broken", np.uint8, (N_RULES,)),  # each rule's state at its last check: an event is an edge
        ("n_events", np.int64),  # every event, also those beyond the log's capacity
        ("event_rule", np.int64, (EVENT_CAPACITY,)),
        ("event_tick", np.int64, (EVENT_CAPACITY,)),
        ("event_value", np.float64, (EVENT_CAPACITY,)),
        ("event_limit", np.float64, (EVENT_CAPACITY,)),
        ("event_channel", np.int64, (EVENT_CAPACITY,)),  # measurement channel, -1 if none
    ])
)


@nb.njit(cache=True)
def motor_displacement_max(heave: float, pitch: float, support_arm_m: float) -> float:
    """Largest |z| of the motors for a heave and pitch: z = h -+ e theta at the supports."""
    return abs(heave) + support_arm_m * abs(pitch)


@nb.njit(cache=True)
def _log(s, rule: int, tick: int, value: float, limit: float, channel: int) -> None:
    """Append an event to the log (counted only, once it is full)."""
    k = s.n_events
    if k < EVENT_CAPACITY:
        s.event_rule[k] = rule
        s.event_tick[k] = tick
        s.event_value[k] = value
        s.event_limit[k] = limit
        s.event_channel[k] = channel
    s.n_events = k + 1


@nb.njit(cache=True)
def _observe(s, rule: int, broken: bool, tick: int, value: float, limit: float, channel: int = -1) -> bool:
    """Note whether ``rule`` is broken at ``tick``; log an event when it starts being broken. Returns ``broken``."""
    if broken and not s.broken[rule]:
        _log(s, rule, tick, value, limit, channel)
    s.broken[rule] = broken
    return broken


@nb.njit(cache=True)
def _first_non_finite(measurement: np.ndarray) -> int:
    for k in range(measurement.shape[0]):
        if not math.isfinite(measurement[k]):
            return k
    return -1


@nb.njit(cache=True)
def _first_frozen(s, measurement: np.ndarray) -> int:
    """Count each noisy channel's exact repeats; the first that repeated ``frozen_ticks`` times (or -1)."""
    frozen = -1
    if s.frozen_ticks > 0:
        for k in range(measurement.shape[0]):
            if s.noisy[k]:
                s.repeats[k] = s.repeats[k] + 1 if measurement[k] == s.last_reading[k] else 0
                s.last_reading[k] = measurement[k]
                if s.repeats[k] >= s.frozen_ticks and frozen < 0:
                    frozen = k
    return frozen


@nb.njit(cache=True)
def check_measurement(s, measurement: np.ndarray, tick: int) -> bool:
    """True when the measurement breaks a rule; each rule that starts being broken is logged."""
    bad = _first_non_finite(measurement)
    broken = _observe(s, RULE_SENSOR_NAN, bad >= 0, tick, float(bad), 0.0, bad)
    frozen = _first_frozen(s, measurement)
    broken |= _observe(s, RULE_SENSOR_FROZEN, frozen >= 0, tick, float(frozen), float(s.frozen_ticks), frozen)
    stroke = measurement[ch.MEAS_MOTOR_ABS_MAX_M]
    broken |= _observe(s, RULE_STROKE, stroke > s.stroke_m, tick, stroke, s.stroke_m)
    load = measurement[ch.MEAS_LOAD_CELL_ABS_MAX_N]
    broken |= _observe(s, RULE_LOAD_CELL, load > s.load_cell_range_n, tick, load, s.load_cell_range_n)
    # the two accelerometers at +-e read a_h -+ e theta'': the larger one is checked
    accel = abs(measurement[ch.MEAS_ACCEL_HEAVE_MS2]) + s.support_arm_m * abs(measurement[ch.MEAS_ACCEL_PITCH_RADS2])
    broken |= _observe(s, RULE_ACCELEROMETER, accel > s.accelerometer_range_ms2, tick, accel, s.accelerometer_range_ms2)
    return broken


@nb.njit(cache=True)
def _encoder_motion(s, d: int, reading: float, acceleration: float, command: float, tick: int) -> float:
    """The accelerometer's motion of DOF d (at the motors, m) while its encoder reading stands
    still and the command has travelled as far; 0 while either witness is short of the threshold
    or the reading moves (the module docstring)."""
    scale = 1.0 if d == 0 else s.support_arm_m
    last = s.encoder_reading[d]
    if tick == 0 or reading != last or s.encoder_still_ticks[d] >= s.encoder_window_ticks:
        moved = tick > 0 and reading != last and math.isfinite(reading - last)
        s.encoder_velocity[d] = (reading - last) / s.dt_s if moved else 0.0
        s.encoder_motion[d] = 0.0
        s.encoder_still_ticks[d] = 0
        s.encoder_command[d] = command
        s.encoder_reading[d] = reading
        return 0.0
    s.encoder_still_ticks[d] += 1
    s.encoder_velocity[d] += acceleration * s.dt_s
    s.encoder_motion[d] += s.encoder_velocity[d] * s.dt_s
    motion = scale * abs(s.encoder_motion[d])
    travel = scale * abs(command - s.encoder_command[d])
    return motion if motion > s.frozen_encoder_m and travel > s.frozen_encoder_m else 0.0


@nb.njit(cache=True)
def check_encoders(s, measurement: np.ndarray, command: np.ndarray, tick: int) -> bool:
    """True when a displacement encoder stands still while ``command`` (the set point the motors
    follow) and the accelerometer move (the module docstring); logged as one event per break."""
    worst, channel = 0.0, -1
    for d in range(ch.N_DOF):
        motion = _encoder_motion(s, d, measurement[d], measurement[ch.MEAS_ACCEL_HEAVE_MS2 + d], command[d], tick)
        if motion > worst:
            worst, channel = motion, d
    return _observe(s, RULE_ENCODER_FROZEN, channel >= 0, tick, worst, s.frozen_encoder_m, channel)


@nb.njit(cache=True)
def check_command(s, command: np.ndarray, previous: np.ndarray, tick: int) -> bool:
    """True when sending ``command`` after ``previous`` breaks a rule (logged when it starts)."""
    reach = motor_displacement_max(command[0], command[1], s.support_arm_m)
    broken = _observe(s, RULE_COMMAND_STROKE, not math.isfinite(reach) or reach > s.stroke_m, tick, reach, s.stroke_m)
    jump = motor_displacement_max(command[0] - previous[0], command[1] - previous[1], s.support_arm_m)
    broken |= _observe(s, RULE_COMMAND_JUMP, jump > s.command_jump_m, tick, jump, s.command_jump_m)
    return broken


@nb.njit(cache=True)
def check_tracking(s, target: np.ndarray, measured: np.ndarray, tick: int) -> bool:
    """True when the motors are further from the target than allowed (logged when it starts)."""
    error = motor_displacement_max(target[0] - measured[0], target[1] - measured[1], s.support_arm_m)
    return _observe(s, RULE_TRACKING, error > s.tracking_error_m, tick, error, s.tracking_error_m)


@nb.njit(cache=True)
def start_ramp(s, last_safe_command: np.ndarray) -> None:
    for d in range(last_safe_command.shape[0]):
        s.ramp_from[d] = last_safe_command[d]
    s.ramp_tick = 0


@nb.njit(cache=True)
def stop_from_outside(s, rule: int, tick: int, value: float, limit: float, last_safe_command: np.ndarray) -> None:
    """Log a stop from outside the tick (``rule``: operator stop, communication lost, deadline
    overrun) taking effect at ``tick`` and start the ramp to rest from ``last_safe_command``."""
    _log(s, rule, tick, value, limit, -1)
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


def describe_event(rule: int, tick: int, value: float, limit: float, channel: int, dt_s: float) -> str:
    """One sentence naming the rule, when it was broken, the values that broke it and the channel."""
    name, text, unit = RULES[rule]
    when = f"at t = {tick * dt_s:.3f} s (tick {tick})"
    if rule == RULE_OPERATOR_STOP:
        return f"{name}: {text} {when}"
    if rule == RULE_SENSOR_NAN:
        return f"{name}: {text} ({ch.MEASUREMENT_CHANNELS[channel].name}) {when}"
    if rule == RULE_SENSOR_FROZEN:
        return f"{name}: {text} ({ch.MEASUREMENT_CHANNELS[channel].name}) for {limit:.0f} ticks {when}"
    named = f" ({ch.MEASUREMENT_CHANNELS[channel].name})" if channel >= 0 else ""
    return f"{name}: {text}{named}: {value:.6g} {unit} > limit {limit:.6g} {unit} {when}"


def safety_events(state: np.ndarray, dt_s: float) -> list[dict[str, object]]:
    """The logged events of a safety state, in order: rule, time_s, value, limit, description."""
    s = state[0]
    events = []
    for k in range(min(int(s["n_events"]), EVENT_CAPACITY)):
        rule, tick = int(s["event_rule"][k]), int(s["event_tick"][k])
        value, limit, channel = float(s["event_value"][k]), float(s["event_limit"][k]), int(s["event_channel"][k])
        events.append({"rule": RULES[rule][0], "time_s": tick * dt_s, "value": value, "limit": limit,
                       "description": describe_event(rule, tick, value, limit, channel, dt_s)})
    return events
