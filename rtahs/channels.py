"""The two vectors every part agrees on: what a rig measures each tick, and what a run records.

A rig delivers one ``Measurement`` vector per tick (float64, values exactly representable in
float32, as a 32-bit acquisition delivers them), already mapped from motors and load cells to the
section's degrees of freedom (DOF 0 = heave [m, up], DOF 1 = pitch [rad, nose up]). The controller
reads it, the recording stores it, the replay rig plays it back: the channel tables here are the
single definition of that layout, and the index constants are read from them.
"""

from __future__ import annotations

from typing import NamedTuple

N_DOF = 2
HEAVE, PITCH = 0, 1
DOF_NAMES = ("heave", "pitch")
# The numerical substructure may have more DOFs than the rig (a frame's floors, a bridge's modes),
# mapped onto the rig's two (``rtahs.runplan.RunPlan.rig_map``); the controller's compiled state
# is fixed-size, so this is the largest structure it holds.
N_STRUCTURE_MAX = 8


class Channel(NamedTuple):
    name: str
    unit: str
    description: str


def _index(channels: tuple[Channel, ...], name: str) -> int:
    """The position of channel ``name`` in ``channels``: the tables below are the one definition
    of each vector's layout, the index constants are read from them."""
    return [c.name for c in channels].index(name)


# --- measurement vector (rig -> controller) -------------------------------------------------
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

MEAS_HEAVE_M = _index(MEASUREMENT_CHANNELS, "measured_heave_m")
MEAS_PITCH_RAD = _index(MEASUREMENT_CHANNELS, "measured_pitch_rad")
MEAS_DRAG_N = _index(MEASUREMENT_CHANNELS, "force_drag_n")
MEAS_LIFT_N = _index(MEASUREMENT_CHANNELS, "force_lift_n")
MEAS_MOMENT_NM = _index(MEASUREMENT_CHANNELS, "force_moment_nm")
MEAS_ACCEL_HEAVE_MS2 = _index(MEASUREMENT_CHANNELS, "accel_heave_ms2")
MEAS_ACCEL_PITCH_RADS2 = _index(MEASUREMENT_CHANNELS, "accel_pitch_rads2")
MEAS_MOTOR_ABS_MAX_M = _index(MEASUREMENT_CHANNELS, "motor_abs_max_m")
MEAS_LOAD_CELL_ABS_MAX_N = _index(MEASUREMENT_CHANNELS, "load_cell_abs_max_n")
N_MEAS = len(MEASUREMENT_CHANNELS)

# --- controller outputs recorded each tick ------------------------------------------------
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

OUT_TARGET = _index(CONTROLLER_CHANNELS, "target_heave_m")  # 2 values (heave, pitch), as the next three
OUT_COMMAND = _index(CONTROLLER_CHANNELS, "command_heave_m")
OUT_WIND_FORCE = _index(CONTROLLER_CHANNELS, "wind_force_lift_n")  # lift and moment
OUT_ALPHA = _index(CONTROLLER_CHANNELS, "alpha_heave")
OUT_GAIN = _index(CONTROLLER_CHANNELS, "gain_heave")
OUT_STATUS = _index(CONTROLLER_CHANNELS, "status")
N_OUT = len(CONTROLLER_CHANNELS)

RECORD_CHANNELS = MEASUREMENT_CHANNELS + CONTROLLER_CHANNELS
N_RECORD = len(RECORD_CHANNELS)
RECORD_INDEX = {c.name: i for i, c in enumerate(RECORD_CHANNELS)}
