"""Every safety event of a run, in order, and the frozen-encoder rule (``rtahs.control.safety``).

The controller is fed hand-made measurements (an ideal actuator: the encoder reads the target),
so each event's tick, value and limit is known exactly. An event is a rule that *starts* being
broken; the first is the trip and decides the status, the reason and the ramp to rest.
"""

from __future__ import annotations

import math

import numpy as np

from rtahs import channels as ch
from rtahs.config import ControllerConfig, SafetyConfig
from rtahs.control import safety
from rtahs.control.loop import STATUS_RAMPING, STATUS_STOPPED, Controller

from .helpers import DT, controller_config

LOAD_RANGE_N, ACCEL_RANGE_MS2, ARM_M = 890.0, 19.6, 0.1


def new_controller(config: ControllerConfig | None = None) -> Controller:
    controller = Controller(config or controller_config("none"), experimental_mass=(2.974, 0.0232), integrate_dof=(False, False),
                            force_feedback=False, stroke_m=0.04, load_cell_range_n=LOAD_RANGE_N,
                            accelerometer_range_ms2=ACCEL_RANGE_MS2, support_arm_m=ARM_M)
    controller.set_initial_target(np.zeros(ch.N_DOF), np.zeros(ch.N_DOF))
    return controller


def feed(controller: Controller, measurements: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Tick the controller through ``measurements`` (one row a tick) with the heave target ``target``
    (one more row); returns the recorded status of each tick."""
    status = np.empty(measurements.shape[0])
    for i, measurement in enumerate(measurements):
        out = controller.tick(measurement, np.array([target[i + 1], 0.0]), np.zeros(ch.N_DOF), False)
        status[i] = out[ch.OUT_STATUS]
    return status


def at_rest(n_ticks: int) -> np.ndarray:
    return np.zeros((n_ticks, ch.N_MEAS))


def test_every_event_is_logged_in_order_once_per_break():
    m = at_rest(1000)
    m[100:150, ch.MEAS_LOAD_CELL_ABS_MAX_N] = 1000.0  # broken for 50 ticks: one event (the trip)
    m[200, ch.MEAS_ACCEL_HEAVE_MS2] = 30.0
    m[300:302, ch.MEAS_LOAD_CELL_ABS_MAX_N] = 1000.0  # the same rule again, after it held: a new event
    m[400, ch.MEAS_LIFT_N] = math.nan
    m[500, ch.MEAS_LOAD_CELL_ABS_MAX_N] = 1000.0  # two rules at one tick: in the order they are checked
    m[500, ch.MEAS_ACCEL_PITCH_RADS2] = -300.0
    m[800, ch.MEAS_ACCEL_HEAVE_MS2] = 30.0  # after the ramp (ticks 100..599): the run is over, nothing is checked
    controller = new_controller()
    status = feed(controller, m, np.zeros(1001))
    events = controller.safety_events()
    assert [(e["rule"], round(e["time_s"] / DT)) for e in events] == [
        ("load_cell_range", 100), ("accelerometer_range", 200), ("load_cell_range", 300), ("sensor_nan", 400),
        ("load_cell_range", 500), ("accelerometer_range", 500)]
    assert [(e["value"], e["limit"]) for e in events] == [
        (1000.0, LOAD_RANGE_N), (30.0, ACCEL_RANGE_MS2), (1000.0, LOAD_RANGE_N), (float(ch.MEAS_LIFT_N), 0.0),
        (1000.0, LOAD_RANGE_N), (ARM_M * 300.0, ACCEL_RANGE_MS2)]
    assert events[3]["description"] == "sensor_nan: a sensor channel read NaN or infinity (force_lift_n) at t = 0.800 s (tick 400)"
    assert events[1]["description"] == "accelerometer_range: the accelerometer passed its range: 30 m/s^2 > limit 19.6 m/s^2 at t = 0.400 s (tick 200)"
    # the first event is the trip: reason, rule, values and the ramp from tick 100
    assert controller.trip_rule() == "load_cell_range" and controller.trip_reason() == events[0]["description"]
    assert controller.trip_values() == {"time_s": 100 * DT, "value": 1000.0, "limit": LOAD_RANGE_N}
    ramp_ticks = round(SafetyConfig().ramp_to_rest_s / DT)
    assert np.all(status[100 : 100 + ramp_ticks - 1] == STATUS_RAMPING) and np.all(status[100 + ramp_ticks - 1 :] == STATUS_STOPPED)
    assert controller.safety_events_dropped == 0


def test_events_beyond_the_capacity_are_counted():
    controller = new_controller(ControllerConfig(compensation={"method": "none"}, safety={"ramp_to_rest_s": 10.0}))
    m = at_rest(1000)
    m[100:400:2, ch.MEAS_LOAD_CELL_ABS_MAX_N] = 1000.0  # 150 breaks, each held for a tick
    feed(controller, m, np.zeros(1001))
    events = controller.safety_events()
    assert len(events) == safety.EVENT_CAPACITY == 64
    assert [round(e["time_s"] / DT) for e in events] == list(range(100, 100 + 2 * 64, 2))  # the first ones, in order
    assert controller.safety_events_dropped == 150 - 64


def sine_target(n_ticks: int, amplitude_m: float = 0.01, frequency_hz: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """x(t_k) = A sin(2 pi f t_k), k = 0..n, and its acceleration."""
    t = np.arange(n_ticks + 1) * DT
    omega = 2 * math.pi * frequency_hz
    return amplitude_m * np.sin(omega * t), -amplitude_m * omega**2 * np.sin(omega * t)


FREEZE_TICK = 1000  # t = 2 s: the sine passes 0 at full speed, 63 mm/s


def moving_measurements(target: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
    """An ideal actuator: the encoder reads the target, the accelerometer its acceleration."""
    n = target.size - 1
    m = at_rest(n)
    m[:, ch.MEAS_HEAVE_M] = target[:n]
    m[:, ch.MEAS_ACCEL_HEAVE_MS2] = acceleration[:n]
    return m


def test_a_frozen_encoder_trips_its_rule_when_both_witnesses_have_moved():
    target, acceleration = sine_target(1500)
    m = moving_measurements(target, acceleration)
    m[FREEZE_TICK:, ch.MEAS_HEAVE_M] = target[FREEZE_TICK - 1]  # the encoder stops counting
    controller = new_controller()
    feed(controller, m, target)
    assert controller.trip_rule() == "encoder_frozen", controller.trip_reason()
    trip = round(controller.trip_values()["time_s"] / DT)
    # the command the motors follow at tick i is x_t^i; it leaves the frozen reading by 1 mm at:
    expected = FREEZE_TICK + int(np.argmax(np.abs(target[FREEZE_TICK:] - target[FREEZE_TICK - 1]) > safety.FROZEN_ENCODER_M))
    assert expected - 1 <= trip <= expected + 1  # and the accelerometer's motion (integrated from 63 mm/s) with it
    value = controller.trip_values()["value"]
    assert safety.FROZEN_ENCODER_M < value < 1.2 * safety.FROZEN_ENCODER_M
    assert controller.trip_reason().startswith("encoder_frozen: a displacement encoder stood still while the command and the "
                                               "accelerometer moved (measured_heave_m): ")


def test_a_frozen_pitch_encoder_is_measured_at_the_motors():
    target, acceleration = sine_target(1500, amplitude_m=0.1)  # 0.1 rad: 10 mm at the motors
    m = at_rest(1500)
    m[:, ch.MEAS_PITCH_RAD] = target[:1500]
    m[:, ch.MEAS_ACCEL_PITCH_RADS2] = acceleration[:1500]
    m[FREEZE_TICK:, ch.MEAS_PITCH_RAD] = target[FREEZE_TICK - 1]
    controller = new_controller()
    for i in range(1500):
        controller.tick(m[i], np.array([0.0, target[i + 1]]), np.zeros(ch.N_DOF), False)
    assert controller.trip_rule() == "encoder_frozen"
    trip = round(controller.trip_values()["time_s"] / DT)
    expected = FREEZE_TICK + int(np.argmax(ARM_M * np.abs(target[FREEZE_TICK:] - target[FREEZE_TICK - 1]) > safety.FROZEN_ENCODER_M))
    assert expected - 1 <= trip <= expected + 1
    assert "(measured_pitch_rad)" in controller.trip_reason()


def test_a_stuck_motor_is_not_a_frozen_encoder():
    """The encoder stands still because the motor does: the accelerometer saw it stop (the velocity
    change of that tick, 16 mm/s to rest: 7.9 m/s^2) and is quiet since. The tracking rule's case
    (10 mm behind, 0.67 s later), not the encoder's."""
    stuck = 2000  # t = 4 s: 20 mm at 0.125 Hz passes 0 at 16 mm/s
    target, acceleration = sine_target(3000, amplitude_m=0.02, frequency_hz=0.125)
    m = moving_measurements(target, acceleration)
    m[stuck:, ch.MEAS_HEAVE_M] = target[stuck - 1]
    m[stuck:, ch.MEAS_ACCEL_HEAVE_MS2] = 0.0
    m[stuck, ch.MEAS_ACCEL_HEAVE_MS2] = -(target[stuck - 1] - target[stuck - 2]) / DT**2
    controller = new_controller()
    feed(controller, m, target)
    assert controller.trip_rule() == "tracking_error", controller.trip_reason()
    assert "encoder_frozen" not in [e["rule"] for e in controller.safety_events()]


def test_a_still_command_is_not_a_frozen_encoder():
    """Both witnesses must move: an accelerometer alone (the command at rest) does not trip the rule."""
    _, acceleration = sine_target(3000)
    m = at_rest(3000)
    m[:, ch.MEAS_ACCEL_HEAVE_MS2] = acceleration[:3000]
    controller = new_controller()
    feed(controller, m, np.zeros(3001))
    assert controller.safety_events() == []


def test_a_long_rest_in_accelerometer_noise_does_not_trip_a_motion_that_follows():
    """60 s at rest (the encoder still, the accelerometer noisy: twice integrated over 60 s its noise
    would drift ~40 mm), then a fast 5 mm move that the encoder follows 18 ms late. The window that
    restarts every ``ENCODER_WINDOW_S`` keeps the drift at ~0.03 mm: no trip."""
    rest, move = 30_000, 400
    n = rest + move
    target = np.zeros(n + 1)
    t = np.arange(move + 1) * DT
    target[rest:] = 0.005 * (1 - np.cos(np.pi * np.minimum(t / 0.05, 1.0))) / 2  # 5 mm in 50 ms
    lag = 9  # ticks: 18 ms
    encoder = np.concatenate([np.zeros(lag), target[: n - lag]])
    acceleration = np.gradient(np.gradient(encoder, DT), DT)
    rng = np.random.default_rng(3)
    m = at_rest(n)
    m[:, ch.MEAS_HEAVE_M] = np.round(encoder / 1e-6) * 1e-6  # a 1 um encoder
    m[:, ch.MEAS_ACCEL_HEAVE_MS2] = acceleration + 0.0035 * rng.standard_normal(n)
    controller = new_controller()
    feed(controller, m, target)
    assert controller.safety_events() == []
