"""Safety rules: each trips with its reason, then the command ramps to rest and the run ends.

After a trip the numerical substructure freezes and the command follows the half cosine
c0 (1 + cos(pi k / N)) / 2, k = 1..N, from the last safe command c0 (the one sent on the tick
before the trip) with N = ramp_to_rest_s / dt; the run ends on the tick the ramp reaches 0, so the
record is trip tick + N long. Those are the exact oracles below.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.config import SafetyConfig
from rtahs.control.loop import STATUS_RAMPING, STATUS_RUNNING, STATUS_STOPPED, Controller
from rtahs.runplan import RunPlan
from rtahs.signals import smooth_ramp

from .helpers import DT, controller_config, prescribed_plan, rig_config, run, step_plan

RAMP_TICKS = int(round(SafetyConfig().ramp_to_rest_s / DT))  # 500
STROKE_M = rig_config().motor.stroke_mm * 1e-3


def reason_pattern(rule: str, unit: str) -> re.Pattern:
    number = r"([-+0-9.e]+)"
    return re.compile(rf"^{rule}: .+: {number} {re.escape(unit)} > limit {number} {re.escape(unit)} at t = {number} s \(tick (\d+)\)$")


def trip_tick(outcome) -> int:
    status = outcome.channel("status")
    return int(np.argmax(status != STATUS_RUNNING))


def assert_ramped_to_rest(outcome, trip: int, dof: str = "heave", unit: str = "m") -> None:
    """The command after ``trip`` is the half-cosine ramp from the last safe command to 0."""
    command = outcome.channel(f"command_{dof}_{unit}")
    status = outcome.channel("status")
    assert outcome.record.shape[0] == trip + RAMP_TICKS  # the run ends when the ramp is done
    assert np.all(status[:trip] == STATUS_RUNNING)
    assert np.all(status[trip:-1] == STATUS_RAMPING) and status[-1] == STATUS_STOPPED
    c0 = command[trip - 1]
    k = np.arange(1, RAMP_TICKS + 1)
    np.testing.assert_allclose(command[trip:], c0 * 0.5 * (1 + np.cos(np.pi * k / RAMP_TICKS)), rtol=0, atol=1e-15)
    assert command[-1] == 0.0
    # smooth: no step larger than the ramp's steepest, pi c0 / (2 N)
    assert np.abs(np.diff(command[trip - 1 :])).max() <= math.pi * abs(c0) / (2 * RAMP_TICKS) * (1 + 1e-9)
    # the numerical substructure froze: the target no longer moves
    target = outcome.channel(f"target_{dof}_{unit}")
    assert np.all(target[trip:] == target[trip])
    # and no recorded displacement passed the stroke
    assert outcome.channel("motor_abs_max_m").max() <= STROKE_M


def test_command_beyond_the_stroke():
    outcome = run(prescribed_plan(smooth_ramp(3001, 0.0, 0.045)), rig_config(), controller_config("improved_aic"))
    assert outcome.status == "aborted" and outcome.trip_rule == "command_stroke"
    match = reason_pattern("command_stroke", "m").match(outcome.reason)
    assert match, outcome.reason
    value, limit, time_s, tick = float(match[1]), float(match[2]), float(match[3]), int(match[4])
    assert limit == STROKE_M
    assert STROKE_M < value < STROKE_M + 2e-5  # the ramp's step is ~24 um per tick near 40 mm
    trip = trip_tick(outcome)
    assert tick == trip and time_s == pytest.approx(trip * DT, abs=1e-9)
    assert "stroke" in outcome.reason
    assert np.abs(outcome.channel("command_heave_m")).max() <= STROKE_M
    assert_ramped_to_rest(outcome, trip)
    assert outcome.channel("command_heave_m")[trip - 1] > 0.039  # the ramp starts where the motors were sent


def test_command_jump():
    # without compensation: with alpha = 9 the 5 mm step would be a 45 mm command (the stroke rule first)
    outcome = run(step_plan(0.005), rig_config(), controller_config("none"))
    assert outcome.status == "aborted" and outcome.trip_rule == "command_jump"
    match = reason_pattern("command_jump", "m").match(outcome.reason)
    assert match, outcome.reason
    assert float(match[1]) == pytest.approx(0.005, rel=1e-5)
    assert float(match[2]) == SafetyConfig().command_jump_mm * 1e-3
    trip = trip_tick(outcome)
    assert trip == 1499  # the tick whose command is x_t^1500
    assert int(match[4]) == trip and "t = 2.998 s" in outcome.reason
    assert_ramped_to_rest(outcome, trip)
    assert outcome.channel("command_heave_m")[trip - 1] == pytest.approx(0.01, abs=1e-12)


def test_command_jump_through_the_compensator():
    """A 1 mm target step becomes a k alpha x 1 mm command step with Improved AIC (Eq. 2.11)."""
    outcome = run(step_plan(0.001), rig_config(), controller_config("improved_aic"))
    assert outcome.trip_rule == "command_jump", outcome.reason
    trip = trip_tick(outcome)
    assert trip == 1499
    match = reason_pattern("command_jump", "m").match(outcome.reason)
    alpha, gain = outcome.channel("alpha_heave")[trip], outcome.channel("gain_heave")[trip]
    assert float(match[1]) == pytest.approx(gain * alpha * 0.001, rel=1e-4)
    assert_ramped_to_rest(outcome, trip)


def test_accelerometer_over_range():
    t = np.arange(3001) * DT
    heave = 0.01 * np.sin(2 * np.pi * 8.0 * t) * (0.5 - 0.5 * np.cos(np.pi * np.minimum(t / 2.0, 1.0)))
    rig = rig_config()
    outcome = run(prescribed_plan(heave), rig, controller_config("none"))  # (2 pi 8)^2 10 mm = 25 m/s^2
    assert outcome.status == "aborted" and outcome.trip_rule == "accelerometer_range"
    match = reason_pattern("accelerometer_range", "m/s^2").match(outcome.reason)
    assert match, outcome.reason
    trip = trip_tick(outcome)
    # the larger of the two accelerometers at +-e: |a_h| + e |theta''| (pitch carries only noise here)
    accel = np.abs(outcome.channel("accel_heave_ms2")) + rig.specimen.support_arm_m * np.abs(outcome.channel("accel_pitch_rads2"))
    limit = rig.accelerometer.range_ms2
    assert float(match[2]) == limit
    assert float(match[1]) == pytest.approx(accel[trip], rel=1e-5)  # the reading of the trip tick
    assert accel[:trip].max() <= limit < accel[trip]  # the first reading beyond the range
    assert np.abs(outcome.channel("accel_heave_ms2")[trip]) > 0.99 * limit  # and it is the heave that did it
    assert int(match[4]) == trip
    assert_ramped_to_rest(outcome, trip)


def test_load_cell_over_range():
    """With a 5 N range the inertia of the specimen alone (M_E a / 4 per cell) trips it."""
    t = np.arange(3001) * DT
    heave = 0.01 * np.sin(2 * np.pi * 4.0 * t) * (0.5 - 0.5 * np.cos(np.pi * np.minimum(t / 2.0, 1.0)))
    rig = rig_config(load_cell=dict(range_n=1.5), quiet=True)  # 4 Hz, 10 mm: M_E a / 4 = 4.7 N at full amplitude
    outcome = run(prescribed_plan(heave), rig, controller_config("none"))
    assert outcome.trip_rule == "load_cell_range", outcome.reason
    match = reason_pattern("load_cell_range", "N").match(outcome.reason)
    assert match, outcome.reason
    trip = trip_tick(outcome)
    cell = outcome.channel("load_cell_abs_max_n")
    assert float(match[1]) == pytest.approx(cell[trip], rel=1e-5) and float(match[2]) == 1.5
    assert cell[:trip].max() <= 1.5 < cell[trip]
    # the largest cell reading is a quarter of the lift through the supports (pure heave)
    assert cell[trip] == pytest.approx(0.25 * abs(outcome.channel("force_lift_n")[trip]), rel=1e-6)
    assert_ramped_to_rest(outcome, trip)


def new_controller() -> Controller:
    controller = Controller(controller_config("none"), experimental_mass=(2.974, 0.0232), integrate_dof=(False, False),
                            force_feedback=False, stroke_m=STROKE_M, load_cell_range_n=890.0,
                            accelerometer_range_ms2=19.6, support_arm_m=0.1)
    controller.set_initial_target(np.zeros(ch.N_DOF), np.zeros(ch.N_DOF))
    return controller


@pytest.mark.parametrize(("channel", "bad"), [(ch.MEAS_ACCEL_HEAVE_MS2, math.nan), (ch.MEAS_LIFT_N, math.inf),
                                              (ch.MEAS_HEAVE_M, math.nan)])
def test_non_finite_measurement(channel, bad):
    controller = new_controller()
    n, bad_tick = 1200, 300
    target = 0.005 * np.sin(2 * np.pi * np.arange(n + 1) * DT)  # 5 mm at 1 Hz
    commands, statuses = np.empty(n), np.empty(n)
    for i in range(n):
        measurement = np.zeros(ch.N_MEAS)
        measurement[ch.MEAS_HEAVE_M] = target[i]  # an ideal actuator
        measurement[ch.MEAS_MOTOR_ABS_MAX_M] = abs(target[i])
        if i == bad_tick:
            measurement[channel] = bad
        out = controller.tick(measurement, np.array([target[i + 1], 0.0]), np.zeros(ch.N_DOF), False)
        commands[i], statuses[i] = out[ch.OUT_COMMAND], out[ch.OUT_STATUS]
    name = ch.MEASUREMENT_CHANNELS[channel].name
    assert controller.trip_rule() == "sensor_nan"
    assert controller.trip_reason() == f"sensor_nan: a sensor channel read NaN or infinity ({name}) at t = 0.600 s (tick 300)"
    assert np.all(statuses[:bad_tick] == STATUS_RUNNING)
    assert np.all(statuses[bad_tick : bad_tick + RAMP_TICKS - 1] == STATUS_RAMPING)
    assert np.all(statuses[bad_tick + RAMP_TICKS - 1 :] == STATUS_STOPPED)  # and it stays stopped
    np.testing.assert_allclose(commands[:bad_tick], target[1 : bad_tick + 1], rtol=0, atol=0)
    c0 = target[bad_tick]  # the command sent on the tick before the bad reading
    k = np.arange(1, RAMP_TICKS + 1)
    np.testing.assert_allclose(commands[bad_tick : bad_tick + RAMP_TICKS], c0 * 0.5 * (1 + np.cos(np.pi * k / RAMP_TICKS)), atol=1e-15)
    assert np.all(commands[bad_tick + RAMP_TICKS - 1 :] == 0.0)
    assert np.abs(np.diff(commands)).max() <= max(np.abs(np.diff(target)).max(), math.pi * abs(c0) / (2 * RAMP_TICKS))


def test_accelerometer_range_covers_pitch():
    """Pitch at 8 Hz, 0.1 rad: e theta'' = 0.1 m x (2 pi 8)^2 x 0.1 = 25 m/s^2 at the accelerometers (2 g range).

    The simulated rig derives the pitch acceleration from two accelerometers at +-e
    (rtahs/rig/simulated.py, the noise of ``accel_pitch_rads2``); each reads a_h -+ e theta''.
    (An earlier safety layer checked only the heave channel and let this run finish.)
    """
    t = np.arange(3001) * DT
    pitch = 0.1 * np.sin(2 * np.pi * 8.0 * t) * (0.5 - 0.5 * np.cos(np.pi * np.minimum(t / 2.0, 1.0)))
    target = np.zeros((3001, ch.N_DOF))
    target[:, ch.PITCH] = pitch
    plan = RunPlan(n_ticks=3000, dt_s=DT, prescribed_target=target, release_tick=3001, integrate_dof=(False, False),
                   segments=(), force_feedback=False)
    outcome = run(plan, rig_config(), controller_config("none"))
    arm = rig_config().specimen.support_arm_m
    assert arm * np.abs(outcome.channel("accel_pitch_rads2")).max() > 19.6  # the accelerometers saturated...
    assert outcome.trip_rule == "accelerometer_range"  # ...and the run must stop
    trip = trip_tick(outcome)
    reach = np.abs(outcome.channel("accel_heave_ms2")) + arm * np.abs(outcome.channel("accel_pitch_rads2"))
    assert reach[:trip].max() <= 19.6 < reach[trip]
    assert_ramped_to_rest(outcome, trip, dof="pitch", unit="rad")
