"""One tick of the real-time loop: measurement in, command out. No I/O, no clock.

Each 2 ms tick (thesis Fig 2.5):

1. safety checks the measurement (NaN, stroke, load-cell and accelerometer ranges, a frozen
   encoder against the command and the accelerometer; tracking while the target is followed),
   and goes on logging the events of the measurement rules while ramping to rest;
2. inertial-force removal F_W = F_M + M_E a_M (Eq. 2.2), lift with M_E, moment with I_E; with
   ``controller.skew_correction`` enabled, the faster sensor delayed by the skew first and F_W
   low-passed after (``rtahs.control.skew``; disabled, the same float operations as without it);
3. the numerical substructure advances one central-difference step (Eq. 2.5) to the target
   x_t^{i+1}; before the plan's release tick, and for DOFs the structure does not integrate, the
   target is the prescribed one (signals, pre-positioning ramps);
4. delay compensation turns x_t^{i+1} into the command x_c^{i+1} (Eq. 2.10-2.15);
5. safety checks the command (stroke, jump); a trip ramps the command to rest instead.

Between ticks the caller may ask for an operator stop (``request_stop``): from the next tick on
the loop behaves as after a safety trip (structure frozen, ramp to rest, then stopped), with the
rule ``operator_stop``.

**Which displacement Eq. 2.5 feeds back** (DESIGN.md section 6). With ``feedback="target"``
(default) the recursion runs on its own targets x_t^i, x_t^{i-1}; the measured displacement only
feeds the compensator and the analysis. With ``feedback="measured"`` (Eq. 2.5 literally) any
residual tracking lag delta enters through M/dt^2 and adds damping ~ delta/(2 w dt^2), which
``tests/control/test_feedback.py`` demonstrates.

The state lives in numpy record arrays so that the same compiled functions serve the Python
``Controller`` (tick by tick, paced by a real rig) and the compiled free-running loop of
``rtahs.execution``.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from rtahs import channels as ch
from rtahs.config import ControllerConfig
from rtahs.control import safety, skew
from rtahs.control.compensation import compensate, new_compensators
from rtahs.control.integrator import cdm_matrices, cdm_step

STATUS_RUNNING, STATUS_RAMPING, STATUS_STOPPED = 0, 1, 2

# np.record elements: state[0].field works in plain Python (NUMBA_DISABLE_JIT=1) as it does compiled
CONTROLLER_DTYPE = np.dtype(
    (np.record, [
        ("dt_s", np.float64),
        ("feedback_measured", np.bool_),
        ("force_feedback", np.bool_),
        ("experimental_mass", np.float64, (ch.N_DOF,)),
        ("integrate_dof", np.uint8, (ch.N_DOF,)),  # numba has no nested bool arrays
        ("tick", np.int64),
        ("status", np.int64),
        ("x_current", np.float64, (ch.N_DOF,)),
        ("x_previous", np.float64, (ch.N_DOF,)),
        ("measured_previous", np.float64, (ch.N_DOF,)),
        ("lhs_inverse", np.float64, (ch.N_DOF, ch.N_DOF)),
        ("current_term", np.float64, (ch.N_DOF, ch.N_DOF)),
        ("previous_term", np.float64, (ch.N_DOF, ch.N_DOF)),
        ("command", np.float64, (ch.N_DOF,)),
        ("wind_force", np.float64, (ch.N_DOF,)),
        ("work", np.float64, (8, ch.N_DOF)),  # the tick's scratch vectors: no allocation per tick
    ])
)
W_TARGET_NOW, W_NEXT, W_FORCE, W_FED_NOW, W_FED_BEFORE, W_INTEGRATED, W_RHS, W_COMMAND = range(8)


@nb.njit(cache=True)
def apply_structure(controller_state, lhs_inverse, current_term, previous_term, velocity_scale: float) -> None:
    """Switch the target structure (Eq. 2.5 matrices) and scale its current velocity.

    Scaling the velocity by w_new/w_old when the stiffness changes keeps the amplitude of an
    undamped oscillation: a^2 = x^2 + (v/w)^2 is unchanged (the sine sweep's frequency steps).
    Only the target's own state is rescaled: with ``feedback="measured"`` the recursion runs on the
    measured displacements, which no rescaling can change (that option is for study).
    """
    ctrl = controller_state[0]
    for r in range(ch.N_DOF):
        for c in range(ch.N_DOF):
            ctrl.lhs_inverse[r, c] = lhs_inverse[r, c]
            ctrl.current_term[r, c] = current_term[r, c]
            ctrl.previous_term[r, c] = previous_term[r, c]
        step = ctrl.x_current[r] - ctrl.x_previous[r]
        ctrl.x_previous[r] = ctrl.x_current[r] - velocity_scale * step


@nb.njit(cache=True)
def tick(controller_state, compensators, guard_state, sensor_filter, measurement, prescribed_next, applied_force, integrate: bool,
         out) -> None:
    """Advance the controller one tick; ``out`` receives the recorded controller channels.

    ``prescribed_next`` is the plan's target for the next tick, used while ``integrate`` is false
    (before release) and for DOFs the structure does not integrate. ``applied_force`` is a
    numerical load on the target structure (e.g. the force that holds a free-vibration test at its
    initial displacement), added to the measured F_W. The state arguments are the one-element
    record arrays held by ``Controller`` (``sensor_filter``: the skew correction's).
    """
    ctrl = controller_state[0]
    guard = guard_state[0]
    i = ctrl.tick
    if ctrl.status != STATUS_STOPPED:  # every rule is checked (and its events logged) until the run is at rest
        broken = safety.check_measurement(guard, measurement, i)
        broken |= safety.check_encoders(guard, measurement, ctrl.command, i)
        if ctrl.status == STATUS_RUNNING:
            broken |= safety.check_tracking(guard, ctrl.x_current, measurement[: ch.N_DOF], i)
            if broken:
                ctrl.status = STATUS_RAMPING
                safety.start_ramp(guard, ctrl.command)

    if sensor_filter[0].enabled:
        skew.wind_force(sensor_filter, measurement, ctrl.experimental_mass, ctrl.wind_force)  # Eq. 2.2, sensors aligned
    else:
        ctrl.wind_force[0] = measurement[ch.MEAS_LIFT_N] + ctrl.experimental_mass[0] * measurement[ch.MEAS_ACCEL_HEAVE_MS2]  # Eq. 2.2
        ctrl.wind_force[1] = measurement[ch.MEAS_MOMENT_NM] + ctrl.experimental_mass[1] * measurement[ch.MEAS_ACCEL_PITCH_RADS2]  # Eq. 2.2

    work = ctrl.work
    target_now = work[W_TARGET_NOW]
    target_now[:] = ctrl.x_current
    if ctrl.status == STATUS_RUNNING:
        x_next = work[W_NEXT]
        x_next[:] = prescribed_next
        if integrate:
            force = work[W_FORCE]
            force[:] = applied_force
            if ctrl.force_feedback:
                force += ctrl.wind_force
            fed_now, fed_before = work[W_FED_NOW], work[W_FED_BEFORE]
            if ctrl.feedback_measured:
                fed_now[:] = measurement[: ch.N_DOF]
                fed_before[:] = ctrl.measured_previous
            else:
                fed_now[:] = ctrl.x_current
                fed_before[:] = ctrl.x_previous
            integrated = work[W_INTEGRATED]
            cdm_step(fed_now, fed_before, force, ctrl.dt_s, ctrl.lhs_inverse, ctrl.current_term, ctrl.previous_term, integrated, work[W_RHS])
            for d in range(ch.N_DOF):
                if ctrl.integrate_dof[d]:
                    x_next[d] = integrated[d]
        command = work[W_COMMAND]
        for d in range(ch.N_DOF):
            command[d] = compensate(compensators[d], x_next[d], ctrl.x_current[d], measurement[d])
        if safety.check_command(guard, command, ctrl.command, i):
            ctrl.status = STATUS_RAMPING
            safety.start_ramp(guard, ctrl.command)
        else:
            for d in range(ch.N_DOF):
                ctrl.x_previous[d] = ctrl.x_current[d]
                ctrl.x_current[d] = x_next[d]
                ctrl.command[d] = command[d]
    if ctrl.status == STATUS_RAMPING:
        if safety.ramp_command(guard, ctrl.command):
            ctrl.status = STATUS_STOPPED

    for d in range(ch.N_DOF):
        ctrl.measured_previous[d] = measurement[d]
        out[ch.OUT_TARGET + d] = target_now[d]
        out[ch.OUT_COMMAND + d] = ctrl.command[d]
        out[ch.OUT_WIND_FORCE + d] = ctrl.wind_force[d]
        out[ch.OUT_ALPHA + d] = compensators[d].alpha_es + compensators[d].d_alpha
        out[ch.OUT_GAIN + d] = compensators[d].k_est + compensators[d].d_k
    out[ch.OUT_STATUS] = ctrl.status
    ctrl.tick = i + 1


@nb.njit(cache=True)
def request_stop(controller_state, guard_state, rule: int, value: float, limit: float) -> bool:
    """Ask a running loop to stop: from the next tick the same ramp to rest as after a safety trip.

    Recorded as ``rule`` (``safety.RULE_OPERATOR_STOP`` and the other stops from outside the
    tick) at the next tick, with ``value`` and ``limit``. Does nothing (False) once a trip or a
    stop is under way.
    """
    ctrl = controller_state[0]
    if ctrl.status != STATUS_RUNNING:
        return False
    safety.stop_from_outside(guard_state[0], rule, ctrl.tick, value, limit, ctrl.command)
    ctrl.status = STATUS_RAMPING
    return True


class Controller:
    """The real-time controller of one run: state arrays plus the compiled ``tick``.

    ``tick`` is a pure state update (measurement in, command out); the caller paces it.
    """

    def __init__(
        self,
        config: ControllerConfig,
        *,
        experimental_mass: tuple[float, float],
        integrate_dof: tuple[bool, bool],
        force_feedback: bool,
        stroke_m: float,
        load_cell_range_n: float,
        accelerometer_range_ms2: float,
        support_arm_m: float,
        noisy_channels: tuple[int, ...] = (),
    ) -> None:
        self.config = config
        self.state = np.zeros(1, dtype=CONTROLLER_DTYPE)
        s = self.state[0]
        s["dt_s"] = config.dt_s
        s["feedback_measured"] = config.feedback == "measured"
        s["force_feedback"] = force_feedback
        s["experimental_mass"] = experimental_mass
        s["integrate_dof"] = integrate_dof
        self.compensators = new_compensators(config.compensation, config.dt_s, ch.N_DOF)
        self.sensor_filter = skew.new_sensor_filter(config.skew_correction, config.dt_s)
        self.guard = np.zeros(1, dtype=safety.SAFETY_DTYPE)
        g = self.guard[0]
        g["stroke_m"] = stroke_m
        g["load_cell_range_n"] = load_cell_range_n
        g["accelerometer_range_ms2"] = accelerometer_range_ms2
        g["command_jump_m"] = config.safety.command_jump_mm * 1e-3
        g["tracking_error_m"] = config.safety.tracking_error_mm * 1e-3
        g["frozen_ticks"] = config.safety.frozen_ticks
        g["dt_s"] = config.dt_s
        g["frozen_encoder_m"] = safety.FROZEN_ENCODER_M
        g["encoder_window_ticks"] = max(1, int(round(safety.ENCODER_WINDOW_S / config.dt_s)))
        for k in noisy_channels:
            g["noisy"][k] = 1
        g["support_arm_m"] = support_arm_m
        g["ramp_ticks"] = max(1, int(round(config.safety.ramp_to_rest_s / config.dt_s)))
        self._out = np.zeros(ch.N_OUT)

    def set_structure(self, mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, velocity_scale: float = 1.0) -> None:
        """Install target M, C, K (Eq. 2.5 matrices), scaling the current velocity."""
        apply_structure(self.state, *cdm_matrices(mass, damping, stiffness, self.config.dt_s), velocity_scale)

    def set_initial_target(self, x_previous: np.ndarray, x_current: np.ndarray) -> None:
        """The targets of the two ticks before the first one (the CDM's starting values)."""
        self.state[0]["x_previous"] = x_previous
        self.state[0]["x_current"] = x_current
        self.state[0]["command"] = x_current
        self.state[0]["measured_previous"] = x_current

    def tick(self, measurement: np.ndarray, prescribed_next: np.ndarray, applied_force: np.ndarray, integrate: bool) -> np.ndarray:
        """One tick; returns the recorded controller channels (layout ``channels.OUT_*``)."""
        tick(self.state, self.compensators, self.guard, self.sensor_filter, measurement, prescribed_next, applied_force, integrate, self._out)
        return self._out

    def request_stop(self, rule: int = safety.RULE_OPERATOR_STOP, value: float = 0.0, limit: float = 0.0) -> bool:
        """A stop from outside the tick, between ticks (``request_stop``; an operator stop unless
        ``rule`` says otherwise): True if it starts the ramp to rest."""
        return bool(request_stop(self.state, self.guard, rule, value, limit))

    @property
    def command(self) -> np.ndarray:
        return self.state["command"][0].copy()  # field first: ndarray indexing, not np.record's Python-level __getitem__ (per tick)

    @property
    def status(self) -> int:
        return int(self.state["status"][0])

    def safety_events(self) -> list[dict[str, object]]:
        """Every safety event so far, in order (the first is the trip): rule, time_s, value, limit, description."""
        return safety.safety_events(self.guard, self.config.dt_s)

    @property
    def safety_events_dropped(self) -> int:
        """Events beyond the log's capacity (counted, not kept)."""
        return max(0, int(self.guard[0]["n_events"]) - safety.EVENT_CAPACITY)

    def trip_reason(self) -> str:
        """The trip (the first event) in one sentence; empty if nothing tripped."""
        events = self.safety_events()
        return events[0]["description"] if events else ""

    def trip_rule(self) -> str:
        events = self.safety_events()
        return events[0]["rule"] if events else ""

    def trip_values(self) -> dict[str, float]:
        """When the trip happened and the value that tripped it against its limit (empty if none)."""
        events = self.safety_events()
        return {key: events[0][key] for key in ("time_s", "value", "limit")} if events else {}
