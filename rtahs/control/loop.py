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

**Structure DOFs and rig DOFs.** The numerical substructure has ``n_structure`` DOFs y (at most
``channels.N_STRUCTURE_MAX``: the thesis's section has two, heave and pitch; a frame has its
floors, a bridge its modes), the rig two (heave, pitch). A rig map Phi (2 x n) joins them: the
rig's target is Phi y and the fed-back force enters Eq. 2.5 as Phi^T F_W (the virtual work of
F_W on the rig's motion), so that

    M y'' + C y' + K y = Phi^T F_W + P(t)

with P the plan's per-tick numerical load (size n; a ground motion's -M iota x_g''). Without a
map (``identity_map``) y *is* the rig's target, n = 2, and the tick does exactly the float
operations it did before maps existed (the thesis's results are byte-identical). Prescribed
targets, the integrated DOFs, the numerical load and the velocity scaling are all in structure
space; compensation, the tracking rule and the recorded target in rig space.

**A held force** (``force_held``, ``RunPlan.force_held``; off for the thesis's runs). Eq. 2.5
takes F_W^i as the force at the instant t_i. A numerical substructure integrated in continuous
time from a sampled force (a zero-order hold between samples, as the vRTHS benchmark's Simulink
model does) sees over the step around t_i the mean of the held force, (F_W^i + F_W^{i-1})/2: half
a sample more delay in the force path. With ``force_held`` that mean is what Eq. 2.5 is given
(docs/rths_benchmark.md measures the difference: 3-4 % of J4-J9).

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
        ("n_structure", np.int64),  # DOFs of the numerical substructure (module docstring)
        ("identity_map", np.bool_),  # no rig map: the structure's DOFs are the rig's (n = 2)
        ("rig_map", np.float64, (ch.N_DOF, ch.N_STRUCTURE_MAX)),  # Phi: rig target = Phi y
        ("integrate_dof", np.uint8, (ch.N_STRUCTURE_MAX,)),  # numba has no nested bool arrays
        ("tick", np.int64),
        ("status", np.int64),
        ("x_current", np.float64, (ch.N_STRUCTURE_MAX,)),  # the structure's y^i
        ("x_previous", np.float64, (ch.N_STRUCTURE_MAX,)),  # and y^{i-1}
        ("target", np.float64, (ch.N_DOF,)),  # the rig's target x_t^i = Phi y^i
        ("measured_previous", np.float64, (ch.N_DOF,)),
        ("lhs_inverse", np.float64, (ch.N_STRUCTURE_MAX, ch.N_STRUCTURE_MAX)),
        ("current_term", np.float64, (ch.N_STRUCTURE_MAX, ch.N_STRUCTURE_MAX)),
        ("previous_term", np.float64, (ch.N_STRUCTURE_MAX, ch.N_STRUCTURE_MAX)),
        ("command", np.float64, (ch.N_DOF,)),
        ("wind_force", np.float64, (ch.N_DOF,)),
        ("force_held", np.bool_),  # Eq. 2.5 takes the mean of F_W held over its step (module docstring)
        ("held_force", np.float64, (ch.N_DOF,)),  # that mean, (F_W^i + F_W^{i-1})/2
        ("wind_force_previous", np.float64, (ch.N_DOF,)),
        ("work", np.float64, (8, ch.N_STRUCTURE_MAX)),  # the tick's scratch vectors: no allocation per tick
    ])
)
W_TARGET_NOW, W_NEXT, W_FORCE, W_FED_NOW, W_FED_BEFORE, W_INTEGRATED, W_RHS, W_COMMAND = range(8)


@nb.njit(cache=True)
def to_rig(ctrl, y, out) -> None:
    """The rig's DOFs of the structure's ``y``: Phi y into ``out`` (a copy without a map)."""
    if ctrl.identity_map:
        for d in range(ch.N_DOF):
            out[d] = y[d]
        return
    for d in range(ch.N_DOF):
        acc = 0.0
        for j in range(ctrl.n_structure):
            acc += ctrl.rig_map[d, j] * y[j]
        out[d] = acc


@nb.njit(cache=True)
def add_fed_back_force(ctrl, force) -> None:
    """Add the measured F_W (rig DOFs; held: its mean over the step) to the structure's load
    ``force``: Phi^T F_W."""
    fed = ctrl.held_force if ctrl.force_held else ctrl.wind_force
    if ctrl.identity_map:
        force[: ch.N_DOF] += fed
        return
    for j in range(ctrl.n_structure):
        acc = force[j]
        for d in range(ch.N_DOF):
            acc += ctrl.rig_map[d, j] * fed[d]
        force[j] = acc


@nb.njit(cache=True)
def apply_structure(controller_state, lhs_inverse, current_term, previous_term, velocity_scale: float) -> None:
    """Switch the target structure (Eq. 2.5 matrices) and scale its current velocity.

    Scaling the velocity by w_new/w_old when the stiffness changes keeps the amplitude of an
    undamped oscillation: a^2 = x^2 + (v/w)^2 is unchanged (the sine sweep's frequency steps).
    Only the target's own state is rescaled: with ``feedback="measured"`` the recursion runs on the
    measured displacements, which no rescaling can change (that option is for study).
    """
    ctrl = controller_state[0]
    n = ctrl.n_structure
    for r in range(n):
        for c in range(n):
            ctrl.lhs_inverse[r, c] = lhs_inverse[r, c]
            ctrl.current_term[r, c] = current_term[r, c]
            ctrl.previous_term[r, c] = previous_term[r, c]
        step = ctrl.x_current[r] - ctrl.x_previous[r]
        ctrl.x_previous[r] = ctrl.x_current[r] - velocity_scale * step


@nb.njit(cache=True)
def tick(controller_state, compensators, guard_state, sensor_filter, measurement, prescribed_next, applied_force, integrate: bool,
         out) -> None:
    """Advance the controller one tick; ``out`` receives the recorded controller channels.

    ``prescribed_next`` is the plan's target for the next tick (structure DOFs), used while
    ``integrate`` is false (before release) and for DOFs the structure does not integrate.
    ``applied_force`` is a numerical load on the target structure (structure DOFs: e.g. the force
    that holds a free-vibration test at its initial displacement, or a ground motion's
    -M iota x_g''), added to the measured Phi^T F_W. The state arguments are the one-element
    record arrays held by ``Controller`` (``sensor_filter``: the skew correction's).
    """
    ctrl = controller_state[0]
    guard = guard_state[0]
    i = ctrl.tick
    if ctrl.status != STATUS_STOPPED:  # every rule is checked (and its events logged) until the run is at rest
        broken = safety.check_measurement(guard, measurement, i)
        broken |= safety.check_encoders(guard, measurement, ctrl.command, i)
        if ctrl.status == STATUS_RUNNING:
            broken |= safety.check_tracking(guard, ctrl.target, measurement[: ch.N_DOF], i)
            if broken:
                ctrl.status = STATUS_RAMPING
                safety.start_ramp(guard, ctrl.command)

    if sensor_filter[0].enabled:
        skew.wind_force(sensor_filter, measurement, ctrl.experimental_mass, ctrl.wind_force)  # Eq. 2.2, sensors aligned
    else:
        ctrl.wind_force[0] = measurement[ch.MEAS_LIFT_N] + ctrl.experimental_mass[0] * measurement[ch.MEAS_ACCEL_HEAVE_MS2]  # Eq. 2.2
        ctrl.wind_force[1] = measurement[ch.MEAS_MOMENT_NM] + ctrl.experimental_mass[1] * measurement[ch.MEAS_ACCEL_PITCH_RADS2]  # Eq. 2.2

    if ctrl.force_held:
        for d in range(ch.N_DOF):
            ctrl.held_force[d] = 0.5 * (ctrl.wind_force[d] + ctrl.wind_force_previous[d])
            ctrl.wind_force_previous[d] = ctrl.wind_force[d]

    work = ctrl.work
    n = ctrl.n_structure
    target_now = work[W_TARGET_NOW]
    target_now[: ch.N_DOF] = ctrl.target
    if ctrl.status == STATUS_RUNNING:
        x_next = work[W_NEXT]
        x_next[:n] = prescribed_next[:n]
        if integrate:
            force = work[W_FORCE]
            force[:n] = applied_force[:n]
            if ctrl.force_feedback:
                add_fed_back_force(ctrl, force)
            fed_now, fed_before = work[W_FED_NOW], work[W_FED_BEFORE]
            if ctrl.feedback_measured:  # identity map only (Controller checks)
                fed_now[: ch.N_DOF] = measurement[: ch.N_DOF]
                fed_before[: ch.N_DOF] = ctrl.measured_previous
            else:
                fed_now[:n] = ctrl.x_current[:n]
                fed_before[:n] = ctrl.x_previous[:n]
            integrated = work[W_INTEGRATED]
            cdm_step(fed_now[:n], fed_before[:n], force[:n], ctrl.dt_s, ctrl.lhs_inverse[:n, :n], ctrl.current_term[:n, :n],
                     ctrl.previous_term[:n, :n], integrated[:n], work[W_RHS][:n])
            for d in range(n):
                if ctrl.integrate_dof[d]:
                    x_next[d] = integrated[d]
        target_next = work[W_RHS]  # free again after the step
        to_rig(ctrl, x_next, target_next)
        command = work[W_COMMAND]
        for d in range(ch.N_DOF):
            command[d] = compensate(compensators[d], target_next[d], ctrl.target[d], measurement[d])
        if safety.check_command(guard, command[: ch.N_DOF], ctrl.command, i):
            ctrl.status = STATUS_RAMPING
            safety.start_ramp(guard, ctrl.command)
        else:
            for d in range(n):
                ctrl.x_previous[d] = ctrl.x_current[d]
                ctrl.x_current[d] = x_next[d]
            for d in range(ch.N_DOF):
                ctrl.target[d] = target_next[d]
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
        integrate_dof: tuple[bool, ...],
        force_feedback: bool,
        stroke_m: float,
        load_cell_range_n: float,
        accelerometer_range_ms2: float,
        support_arm_m: float,
        noisy_channels: tuple[int, ...] = (),
        rig_map: np.ndarray | None = None,
        force_held: bool = False,
    ) -> None:
        """``rig_map``: Phi (2 x n, module docstring) of a structure with n DOFs (``integrate_dof``
        has n entries); None: the structure's DOFs are the rig's heave and pitch (n = 2).
        ``force_held``: Eq. 2.5 takes the measured force as held over each sample (module docstring)."""
        n = len(integrate_dof)
        if not 1 <= n <= ch.N_STRUCTURE_MAX:
            raise ValueError(f"a numerical substructure has 1 to {ch.N_STRUCTURE_MAX} DOFs, not {n}")
        if rig_map is None and n != ch.N_DOF:
            raise ValueError(f"a structure of {n} DOFs needs a rig map (2 x {n}) onto heave and pitch")
        if rig_map is not None and np.shape(rig_map) != (ch.N_DOF, n):
            raise ValueError(f"the rig map must be {ch.N_DOF} x {n} (rig DOFs x structure DOFs), got {np.shape(rig_map)}")
        if rig_map is not None and config.feedback == "measured":
            raise ValueError("controller.feedback = 'measured' needs the structure's DOFs to be the rig's (no rig map)")
        self.config = config
        self.state = np.zeros(1, dtype=CONTROLLER_DTYPE)
        s = self.state[0]
        s["dt_s"] = config.dt_s
        s["feedback_measured"] = config.feedback == "measured"
        s["force_feedback"] = force_feedback
        s["experimental_mass"] = experimental_mass
        s["force_held"] = force_held
        s["n_structure"] = n
        s["identity_map"] = rig_map is None
        if rig_map is not None:
            s["rig_map"][:, :n] = rig_map
        s["integrate_dof"][:n] = integrate_dof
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
        """The structure's targets of the two ticks before the first one (the CDM's starting
        values); the rig's target and command start at Phi x_current."""
        state = self.state
        n = int(state["n_structure"][0])
        state["x_previous"][0, :n] = x_previous
        state["x_current"][0, :n] = x_current
        target = x_current[: ch.N_DOF] if state["identity_map"][0] else state["rig_map"][0, :, :n] @ x_current[:n]
        for field in ("target", "command", "measured_previous"):
            state[field][0] = target

    def tick(self, measurement: np.ndarray, prescribed_next: np.ndarray, applied_force: np.ndarray, integrate: bool) -> np.ndarray:
        """One tick; returns the recorded controller channels (layout ``channels.OUT_*``)."""
        tick(self.state, self.compensators, self.guard, self.sensor_filter, measurement, prescribed_next, applied_force, integrate, self._out)
        return self._out

    def request_stop(self, rule: int = safety.RULE_OPERATOR_STOP, value: float = 0.0, limit: float = 0.0) -> bool:
        """A stop from outside the tick, between ticks (``request_stop``; an operator stop unless
        ``rule`` says otherwise): True if it starts the ramp to rest."""
        return bool(request_stop(self.state, self.guard, rule, value, limit))

    @property
    def n_structure(self) -> int:
        return int(self.state["n_structure"][0])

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
