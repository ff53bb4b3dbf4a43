"""The two vectors every part agrees on: what a rig measures each tick, and what a run records.

A rig delivers one ``Measurement`` vector per tick (float64, values exactly representable in
float32, as a 32-bit acquisition delivers them), already mapped from motors and load cells to the
section's degrees of freedom (DOF 0 = heave [m, up], DOF 1 = pitch [rad, nose up]). The controller
reads it, the recording stores it, the replay rig plays it back: index constants here are the
single definition of that layout.
"""

from __future__ import annotations

from typing import NamedTuple

N_DOF = 2
HEAVE, PITCH = 0, 1
DOF_NAMES = ("heave", "pitch")


class Channel(NamedTuple):
    name: str
    unit: str
    description: str


# --- measurement vector (rig -> controller) -------------------------------------------------
MEAS_HEAVE_M = 0
MEAS_PITCH_RAD = 1
MEAS_DRAG_N = 2
MEAS_LIFT_N = 3
MEAS_MOMENT_NM = 4
MEAS_ACCEL_HEAVE_MS2 = 5
MEAS_ACCEL_PITCH_RADS2 = 6
MEAS_MOTOR_ABS_MAX_M = 7
MEAS_LOAD_CELL_ABS_MAX_N = 8
N_MEAS = 9

MEASUREMENT_CHANNELS = (
    Channel("measured_heave_m", "m", "heave from the motor encoders"),
    Channel("measured_pitch_rad", "rad", "pitch from the motor encoders"),
    Channel("force_drag_n", "N", "drag through the load cells"),
    Channel("force_lift_n", "N", "lift through the load cells, F_M (Eq. 2.2)"),
    Channel("force_moment_nm", "N m", "moment through the load cells about the centre"),
    Channel("accel_heave_ms2", "m/s^2", "accelerometer, heave"),
    Channel("accel_pitch_rads2", "rad/s^2", "accelerometer, pitch"),
    Channel("motor_abs_max_m", "m", "largest motor displacement (stroke check)"),
    Channel("load_cell_abs_max_n", "N", "largest load-cell axis reading (range check)"),
)

# --- controller outputs recorded each tick ------------------------------------------------
OUT_TARGET = 0  # 2 values: target displacement x_t for this tick's time
OUT_COMMAND = 2  # 2 values: command x_c sent this tick
OUT_WIND_FORCE = 4  # 2 values: F_W = F_M + M_E a_M (Eq. 2.2), lift and moment
OUT_ALPHA = 6  # 2 values: alpha_es + d_alpha (Eq. 2.11)
OUT_GAIN = 8  # 2 values: k_est + d_k (Eq. 2.11)
OUT_STATUS = 10
N_OUT = 11

CONTROLLER_CHANNELS = (
    Channel("target_heave_m", "m", "target displacement x_t at this tick's time"),
    Channel("target_pitch_rad", "rad", "target rotation at this tick's time"),
    Channel("command_heave_m", "m", "compensated command x_c sent at this tick"),
    Channel("command_pitch_rad", "rad", "compensated command sent at this tick"),
    Channel("wind_force_lift_n", "N", "net wind-induced lift F_W (Eq. 2.2)"),
    Channel("wind_force_moment_nm", "N m", "net wind-induced moment (Eq. 2.2)"),
    Channel("alpha_heave", "1", "compensator alpha (Eq. 2.11)"),
    Channel("alpha_pitch", "1", "compensator alpha (Eq. 2.11)"),
    Channel("gain_heave", "1", "compensator amplitude gain k (Eq. 2.11)"),
    Channel("gain_pitch", "1", "compensator amplitude gain k (Eq. 2.11)"),
    Channel("status", "1", "0 running, 1 ramping to rest after a trip, 2 stopped"),
)

RECORD_CHANNELS = MEASUREMENT_CHANNELS + CONTROLLER_CHANNELS
N_RECORD = len(RECORD_CHANNELS)
RECORD_INDEX = {c.name: i for i, c in enumerate(RECORD_CHANNELS)}
