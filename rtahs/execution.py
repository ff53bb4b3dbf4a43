"""The two ways to pace the real-time loop over a run: compiled free run and tick by tick.

Both run the same compiled functions in the same order each tick:
``rig.read() -> controller.tick() -> rig.command()`` (the structure switches first when a plan
segment starts). On a simulated rig, when nobody needs the wall clock, the whole run happens in
one compiled loop (``_free_run``): thousands of simulated seconds per wall second. Otherwise
(``realtime=True``, or any other rig) a Python loop steps the Rig protocol, optionally paced at
the wall clock, and records each tick's compute time and lateness. The two give identical bytes
on the same inputs (``tests/test_execution.py``).

An operator stop (``stop_requested``, polled once per tick by the stepped loop) lets the current
tick finish and asks the controller for the ramp to rest (``Controller.request_stop``); the run
ends at rest with status ``interrupted``. The compiled free run cannot be stopped inside: it is
over in milliseconds, so the caller honours a stop when it returns.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numba as nb
import numpy as np

from rtahs import channels as ch
from rtahs.config import ControllerConfig, RigConfig
from rtahs.control.integrator import cdm_matrices
from rtahs.control.loop import STATUS_STOPPED, Controller, apply_structure, tick
from rtahs.control.safety import RULE_OPERATOR_STOP, RULES
from rtahs.outcome import RunOutcome
from rtahs.rig.base import Rig
from rtahs.rig.conventional import ConventionalRig, check_conventional
from rtahs.rig.simulated import SimulatedRig, check_rig, send_and_advance, sense
from rtahs.runplan import RunPlan


RIGS: dict[str, Callable[[RigConfig, float], Rig]] = {"simulated": SimulatedRig, "conventional": ConventionalRig}
RIG_CHECKS: dict[str, Callable[[RigConfig, float, RunPlan], None]] = {"simulated": check_rig, "conventional": check_conventional}


def build_rig(config: RigConfig, dt_s: float) -> Rig:
    """The rig backend of ``config.kind``, ticking every ``dt_s``."""
    return RIGS[config.kind](config, dt_s)


def check_rig_config(config: RigConfig, dt_s: float, plan: RunPlan) -> None:
    """``ConfigError`` for a rig configuration its backend cannot run, or a run plan it cannot
    carry out (validation time, no rig built)."""
    check = RIG_CHECKS.get(config.kind)
    if check is not None:
        check(config, dt_s, plan)


def build_controller(config: ControllerConfig, rig: Rig, plan: RunPlan) -> Controller:
    limits = rig.limits
    controller = Controller(
        config,
        experimental_mass=(limits.experimental_mass_kg, limits.experimental_inertia_kgm2),
        integrate_dof=plan.integrate_dof,
        force_feedback=plan.force_feedback,
        stroke_m=limits.stroke_m,
        load_cell_range_n=limits.load_cell_range_n,
        accelerometer_range_ms2=limits.accelerometer_range_ms2,
        support_arm_m=limits.support_arm_m,
        noisy_channels=limits.noisy_channels,
    )
    controller.set_initial_target(plan.previous_target, plan.prescribed_target[0])
    return controller


def _segment_arrays(plan: RunPlan, dt_s: float) -> tuple[np.ndarray, ...]:
    n = len(plan.segments)
    ticks = np.array([s.start_tick for s in plan.segments], dtype=np.int64)
    lhs = np.zeros((n, ch.N_DOF, ch.N_DOF))
    current = np.zeros_like(lhs)
    previous = np.zeros_like(lhs)
    scale = np.array([s.velocity_scale for s in plan.segments], dtype=np.float64)
    for k, s in enumerate(plan.segments):
        lhs[k], current[k], previous[k] = cdm_matrices(s.mass, s.damping, s.stiffness, dt_s)
    return ticks, lhs, current, previous, scale


@nb.njit(cache=True)
def _free_run(controller_state, compensators, guard_state, rig_state, viv_state, noise, wind_load, prescribed, applied, release_tick,
              segment_ticks, segment_lhs, segment_current, segment_previous, segment_scale, record) -> int:
    """Every tick of a run in compiled code; returns the number of ticks done."""
    n_ticks = record.shape[0]
    measurement = np.empty(ch.N_MEAS)
    out = np.empty(ch.N_OUT)
    k = 0
    for i in range(n_ticks):
        while k < segment_ticks.shape[0] and segment_ticks[k] <= i:
            apply_structure(controller_state, segment_lhs[k], segment_current[k], segment_previous[k], segment_scale[k])
            k += 1
        sense(rig_state, viv_state, noise[i], wind_load[i], measurement)
        tick(controller_state, compensators, guard_state, measurement, prescribed[i + 1], applied[i], i + 1 >= release_tick, out)
        record[i, : ch.N_MEAS] = measurement
        record[i, ch.N_MEAS :] = out
        send_and_advance(rig_state, controller_state[0].command)
        if controller_state[0].status == STATUS_STOPPED:
            return i + 1
    return n_ticks


OPERATOR_STOP = RULES[RULE_OPERATOR_STOP][0]


def _outcome(controller: Controller, record: np.ndarray, n_done: int, dt_s: float, timing: dict[str, float], pacing: str,
             compute_us: np.ndarray | None = None, late_us: np.ndarray | None = None) -> RunOutcome:
    reason, rule = controller.trip_reason(), controller.trip_rule()
    status = "interrupted" if rule == OPERATOR_STOP else "aborted" if reason else "finished"
    return RunOutcome(record[:n_done], dt_s, status, reason, rule, timing, pacing, controller.trip_values(), compute_us, late_us,
                      controller.safety_events(), controller.safety_events_dropped)


def run_free(plan: RunPlan, rig: SimulatedRig, config: ControllerConfig, seed: int) -> RunOutcome:
    """The whole run in one compiled loop on a simulated rig (no wall clock)."""
    rig.reset(seed=seed, n_ticks=plan.n_ticks, initial_position=plan.initial_position)
    controller = build_controller(config, rig, plan)
    record = np.zeros((plan.n_ticks, ch.N_RECORD))
    started = time.perf_counter()
    n_done = _free_run(controller.state, controller.compensators, controller.guard, rig.state, rig.viv_state, rig.noise, rig.wind_load,
                       plan.prescribed_target, plan.applied_force_array(), plan.release_tick, *_segment_arrays(plan, config.dt_s), record)
    wall_s = time.perf_counter() - started
    return _outcome(controller, record, n_done, config.dt_s, {"wall_s": wall_s}, "compiled")


def run_stepped(plan: RunPlan, rig: Rig, config: ControllerConfig, seed: int, *, realtime: bool = False,
                stop_requested: Callable[[], bool] | None = None) -> RunOutcome:
    """Tick by tick through the Rig protocol; paced at the wall clock when ``realtime``.

    Records each tick's compute time (read to command) and, when paced, its lateness against the
    2 ms schedule; ``timing`` holds their p50/p99/max (microseconds) and the missed deadlines.
    ``stop_requested`` is asked before each tick; once it says True the controller ramps to rest
    and the run ends ``interrupted`` (if the plan ends first, the run ends with it).
    """
    rig.reset(seed=seed, n_ticks=plan.n_ticks, initial_position=plan.initial_position)
    controller = build_controller(config, rig, plan)
    ticks, lhs, current, previous, scale = _segment_arrays(plan, config.dt_s)
    record = np.zeros((plan.n_ticks, ch.N_RECORD))
    applied = plan.applied_force_array()
    compute_ns = np.zeros(plan.n_ticks, dtype=np.int64)
    late_ns = np.zeros(plan.n_ticks, dtype=np.int64)
    dt_ns = int(round(config.dt_s * 1e9))
    k = 0
    n_done = plan.n_ticks
    stopping = stop_requested is None
    start = time.perf_counter_ns()
    for i in range(plan.n_ticks):
        if not stopping and stop_requested():
            stopping = True
            controller.request_stop()
        if realtime:
            deadline = start + i * dt_ns
            while (now := time.perf_counter_ns()) < deadline:
                pass
            late_ns[i] = now - deadline
        began = time.perf_counter_ns()
        while k < len(ticks) and ticks[k] <= i:
            apply_structure(controller.state, lhs[k], current[k], previous[k], scale[k])
            k += 1
        measurement = rig.read()
        out = controller.tick(measurement, plan.prescribed_target[i + 1], applied[i], i + 1 >= plan.release_tick)
        rig.command(controller.command)
        compute_ns[i] = time.perf_counter_ns() - began
        record[i, : ch.N_MEAS] = measurement
        record[i, ch.N_MEAS :] = out
        if controller.status == STATUS_STOPPED:
            n_done = i + 1
            break
    timing = tick_statistics(compute_ns[:n_done], late_ns[:n_done] if realtime else None, dt_ns)
    return _outcome(controller, record, n_done, config.dt_s, timing, "realtime" if realtime else "stepped",
                    compute_ns[:n_done] / 1e3, late_ns[:n_done] / 1e3 if realtime else None)


def tick_statistics(compute_ns: np.ndarray, late_ns: np.ndarray | None, dt_ns: int) -> dict[str, float]:
    """p50/p99/max of the compute time (and lateness) in microseconds, and missed deadlines."""
    stats: dict[str, float] = {}
    if compute_ns.size:
        stats.update(
            compute_p50_us=float(np.percentile(compute_ns, 50) / 1e3),
            compute_p99_us=float(np.percentile(compute_ns, 99) / 1e3),
            compute_max_us=float(compute_ns.max() / 1e3),
        )
        if late_ns is not None:
            stats.update(
                late_p50_us=float(np.percentile(late_ns, 50) / 1e3),
                late_p99_us=float(np.percentile(late_ns, 99) / 1e3),
                late_max_us=float(late_ns.max() / 1e3),
                missed_deadlines=float(np.count_nonzero(late_ns + compute_ns > dt_ns)),
            )
    return stats


def execute(plan: RunPlan, rig: Rig, config: ControllerConfig, seed: int, *, realtime: bool = False,
            stop_requested: Callable[[], bool] | None = None) -> RunOutcome:
    """Run ``plan`` on ``rig``: compiled free run where possible, stepped otherwise.

    A rig without a loop (the conventional spring-supported model) solves the plan itself.
    ``stop_requested`` reaches only the stepped loop (see the module docstring).
    """
    if rig.kind == "conventional":
        return rig.run(plan, seed)
    if isinstance(rig, SimulatedRig) and not realtime:
        return run_free(plan, rig, config, seed)
    return run_stepped(plan, rig, config, seed, realtime=realtime, stop_requested=stop_requested)
