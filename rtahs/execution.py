"""The two ways to pace the real-time loop over a run: compiled free run and tick by tick.

Both run the same compiled functions in the same order each tick:
``rig.read() -> controller.tick() -> rig.command()`` (the structure switches first when a plan
segment starts). On a simulated rig, when nobody needs the wall clock, the run happens in
compiled loops of ``BLOCK_TICKS`` ticks (``_free_run``, its state carried from one to the next):
thousands of simulated seconds per wall second. Otherwise
(``realtime=True``, or any other rig) a Python loop steps the Rig protocol, optionally paced at
the wall clock, and records each tick's compute time and lateness. The two give identical bytes
on the same inputs (``tests/test_execution.py``). Both hand the record over in chunks to a sink
(``execute``), which the campaign streams to disk (``results.store.TimeseriesWriter``).

An operator stop (``stop_requested``, polled once per tick by the stepped loop) lets the current
tick finish and asks the controller for the ramp to rest (``Controller.request_stop``); the run
ends at rest with status ``interrupted``. The compiled free run cannot be stopped inside: it is
over in milliseconds, so the caller honours a stop when it returns.

A paced (``realtime``) run first does, before the clock starts, everything the loop would
otherwise do for the first time: it ticks copies of the controller (and of a simulated rig) once,
so that every compiled path is loaded (a cold one took 434 ms at tick 0), hands its sink an empty
chunk (the process's first Arrow conversion and write: 3 ms, measured, at the first hand-over 4 s
in) and writes every page of the loop's arrays (untouched, they cost a page fault every 26 ticks
of the first chunk). Then it runs inside
``rtahs.realtime.realtime_means`` (SCHED_FIFO, mlockall, a frozen garbage collector, one CPU:
what the OS grants, reported in ``timing``). A tick that starts more than
``controller.safety.overrun_ms`` behind its schedule trips ``deadline_overrun``; a remote rig
whose reply does not come in time (``CommunicationLost``) trips ``communication_lost``: both ramp
to rest like any trip.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import replace

import numba as nb
import numpy as np

from rtahs import channels as ch
from rtahs.config import ControllerConfig
from rtahs.control.integrator import cdm_matrices
from rtahs.control.loop import STATUS_STOPPED, Controller, apply_structure, tick
from rtahs.control.loop import request_stop
from rtahs.control.safety import RULE_ACTUATOR_VELOCITY, RULE_COMMUNICATION_LOST, RULE_DEADLINE_OVERRUN, RULE_OPERATOR_STOP, RULES
from rtahs.outcome import RunOutcome
from rtahs.realtime import last_cpu, realtime_means, wait_until_ns
from rtahs.rig.base import PlanRig, Rig
from rtahs.rig.registry import backend
from rtahs.rig.remote import CommunicationLost, RemoteRig
from rtahs.rig.simulated import BLOCK_TICKS, SimulatedRig, send_and_advance, sense
from rtahs.rig import vrths
from rtahs.runplan import RunPlan


RecordSink = Callable[[np.ndarray], None]  # takes a chunk of a run's record: ticks x channels.N_RECORD
CHUNK_TICKS = BLOCK_TICKS  # ticks a stepped run records between two hand-overs to its sink (4 s at 2 ms)


def build_controller(config: ControllerConfig, rig: Rig, plan: RunPlan) -> Controller:
    """The run's controller: M_E and I_E of Eq. 2.2 from the controller's config where it sets them,
    else the rig's specimen; the rig's limits for the safety layer; the plan's starting targets."""
    limits = rig.limits
    mass = limits.experimental_mass_kg if config.experimental_mass_kg is None else config.experimental_mass_kg
    inertia = limits.experimental_inertia_kgm2 if config.experimental_inertia_kgm2 is None else config.experimental_inertia_kgm2
    controller = Controller(
        config,
        experimental_mass=(mass, inertia),
        integrate_dof=plan.integrate_dof,
        force_feedback=plan.force_feedback,
        stroke_m=limits.stroke_m,
        load_cell_range_n=limits.load_cell_range_n,
        accelerometer_range_ms2=limits.accelerometer_range_ms2,
        support_arm_m=limits.support_arm_m,
        noisy_channels=limits.noisy_channels,
        rig_map=plan.rig_map,
        force_held=plan.force_held,
    )
    controller.set_initial_target(plan.previous_target, plan.prescribed_target[0])
    return controller


def _segment_arrays(plan: RunPlan, dt_s: float) -> tuple[np.ndarray, ...]:
    n = len(plan.segments)
    ticks = np.array([s.start_tick for s in plan.segments], dtype=np.int64)
    lhs = np.zeros((n, plan.n_structure, plan.n_structure))
    current = np.zeros_like(lhs)
    previous = np.zeros_like(lhs)
    scale = np.array([s.velocity_scale for s in plan.segments], dtype=np.float64)
    for k, s in enumerate(plan.segments):
        lhs[k], current[k], previous[k] = cdm_matrices(s.mass, s.damping, s.stiffness, dt_s)
    return ticks, lhs, current, previous, scale


@nb.njit(cache=True)
def _free_run(controller_state, compensators, guard_state, sensor_filter, rig_state, viv_state, noise, wind_load, prescribed, applied, release_tick,
              segment_ticks, segment_lhs, segment_current, segment_previous, segment_scale, first_tick, next_segment, record):
    """Ticks ``first_tick`` .. ``first_tick + len(record) - 1`` of a run in compiled code, into ``record``.

    ``noise``, ``wind_load`` and ``applied`` hold those ticks' rows, ``prescribed`` the targets
    from ``first_tick`` on (one row more); ``next_segment`` is the first structure segment not yet
    applied. Returns the ticks done (fewer when the controller stopped) and the next segment, to
    carry into the following chunk: chunks in a row are the same arithmetic as one loop.
    """
    n_ticks = record.shape[0]
    measurement = np.empty(ch.N_MEAS)
    out = np.empty(ch.N_OUT)
    k = next_segment
    for j in range(n_ticks):
        i = first_tick + j
        while k < segment_ticks.shape[0] and segment_ticks[k] <= i:
            apply_structure(controller_state, segment_lhs[k], segment_current[k], segment_previous[k], segment_scale[k])
            k += 1
        sense(rig_state, viv_state, noise[j], wind_load[j], measurement)
        tick(controller_state, compensators, guard_state, sensor_filter, measurement, prescribed[j + 1], applied[j], i + 1 >= release_tick, out)
        record[j, : ch.N_MEAS] = measurement
        record[j, ch.N_MEAS :] = out
        send_and_advance(rig_state, controller_state[0].command)
        if controller_state[0].status == STATUS_STOPPED:
            return j + 1, k
    return n_ticks, k


@nb.njit(cache=True)
def _free_run_vrths(controller_state, compensators, guard_state, sensor_filter, rig_state, noise, prescribed, applied, release_tick,
                    segment_ticks, segment_lhs, segment_current, segment_previous, segment_scale, first_tick, next_segment, record):
    """``_free_run`` on the vRTHS benchmark's plant (``rtahs.rig.vrths``), whose interlock may
    stop the run. A second loop, not one generic over the rig: numba does not cache a function
    that takes or closes over another compiled function, and the thesis's runs would recompile."""
    n_ticks = record.shape[0]
    measurement = np.empty(ch.N_MEAS)
    out = np.empty(ch.N_OUT)
    k = next_segment
    for j in range(n_ticks):
        i = first_tick + j
        while k < segment_ticks.shape[0] and segment_ticks[k] <= i:
            apply_structure(controller_state, segment_lhs[k], segment_current[k], segment_previous[k], segment_scale[k])
            k += 1
        vrths.sense(rig_state, noise[j], measurement)
        tick(controller_state, compensators, guard_state, sensor_filter, measurement, prescribed[j + 1], applied[j], i + 1 >= release_tick, out)
        record[j, : ch.N_MEAS] = measurement
        record[j, ch.N_MEAS :] = out
        vrths.send_and_advance(rig_state, controller_state[0].command)
        broken, value, limit = vrths.velocity_interlock(rig_state)
        if broken:
            request_stop(controller_state, guard_state, RULE_ACTUATOR_VELOCITY, value, limit)
        if controller_state[0].status == STATUS_STOPPED:
            return j + 1, k
    return n_ticks, k


class _Kept:
    """The record sink of a run nobody streams: every chunk kept, joined into one record at the end."""

    def __init__(self) -> None:
        self._chunks: list[np.ndarray] = []

    def __call__(self, chunk: np.ndarray) -> None:
        self._chunks.append(chunk.copy())

    def record(self) -> np.ndarray:
        return np.concatenate(self._chunks) if self._chunks else np.zeros((0, ch.N_RECORD))


def _sink_and_record(sink: RecordSink | None) -> tuple[RecordSink, Callable[[], np.ndarray]]:
    """The sink the loop feeds, and what the outcome's ``record`` is then: every tick when the run
    keeps its record itself (``sink`` None), none when ``sink`` takes the chunks."""
    if sink is None:
        kept = _Kept()
        return kept, kept.record
    return sink, lambda: np.zeros((0, ch.N_RECORD))


OPERATOR_STOP = RULES[RULE_OPERATOR_STOP][0]


def _outcome(controller: Controller, record: np.ndarray, n_done: int, dt_s: float, timing: dict[str, float], pacing: str,
             compute_us: np.ndarray | None = None, late_us: np.ndarray | None = None) -> RunOutcome:
    reason, rule = controller.trip_reason(), controller.trip_rule()
    status = "interrupted" if rule == OPERATOR_STOP else "aborted" if reason else "finished"
    return RunOutcome(record[:n_done], dt_s, status, reason, rule, timing, pacing, controller.trip_values(), compute_us, late_us,
                      controller.safety_events(), controller.safety_events_dropped)


def run_free(plan: RunPlan, rig: SimulatedRig | vrths.VrthsRig, config: ControllerConfig, seed: int, sink: RecordSink | None = None) -> RunOutcome:
    """The whole run in compiled code on a simulated rig (no wall clock), one block of the rig's
    inputs (``inputs``: ``BLOCK_TICKS`` ticks of the rig's) at a time: each chunk goes to ``sink``
    (see ``execute``) as soon as it is done."""
    rig.reset(seed=seed, n_ticks=plan.n_ticks, initial_position=plan.initial_position)
    controller = build_controller(config, rig, plan)
    sink, record = _sink_and_record(sink)
    segments = _segment_arrays(plan, config.dt_s)
    applied = plan.applied_force_array()
    n_done, next_segment = 0, 0
    started = time.perf_counter()
    kernel_s = 0.0  # in the compiled kernel alone (the rig's inputs and the sink apart), for make bench
    while n_done < plan.n_ticks:
        prescribed, applied_now = plan.prescribed_target[n_done:], applied[n_done:]
        if isinstance(rig, SimulatedRig):
            noise, wind_load = rig.inputs(n_done)
            n = noise.shape[0]
            chunk = np.zeros((n, ch.N_RECORD))
            entered = time.perf_counter()
            done, next_segment = _free_run(controller.state, controller.compensators, controller.guard, controller.sensor_filter, rig.state,
                                           rig.viv_state, noise, wind_load, prescribed[: n + 1], applied_now[:n],
                                           plan.release_tick, *segments, n_done, next_segment, chunk)
        else:
            noise = rig.inputs(n_done)
            n = noise.shape[0]
            chunk = np.zeros((n, ch.N_RECORD))
            entered = time.perf_counter()
            done, next_segment = _free_run_vrths(controller.state, controller.compensators, controller.guard, controller.sensor_filter,
                                                 rig.state, noise, prescribed[: n + 1], applied_now[:n], plan.release_tick, *segments, n_done,
                                                 next_segment, chunk)
        kernel_s += time.perf_counter() - entered
        sink(chunk[:done])
        n_done += done
        if done < n:
            break
    wall_s = time.perf_counter() - started
    return _outcome(controller, record(), n_done, config.dt_s, {"wall_s": wall_s, "kernel_s": kernel_s}, "compiled")


def run_stepped(plan: RunPlan, rig: Rig, config: ControllerConfig, seed: int, *, realtime: bool = False,
                stop_requested: Callable[[], bool] | None = None, sink: RecordSink | None = None,
                before_tick: Callable[[int], None] | None = None) -> RunOutcome:
    """Tick by tick through the Rig protocol; paced at the wall clock when ``realtime``.

    Records each tick's compute time (read to command) and, when paced, its lateness against the
    2 ms schedule; ``timing`` holds their p50/p99/max (microseconds) and the missed deadlines,
    what the OS granted the paced loop (``rt_*``) and a remote rig's link statistics
    (``remote_*``). ``stop_requested`` is asked before each tick; once it says True the
    controller ramps to rest and the run ends ``interrupted`` (if the plan ends first, the run
    ends with it). Every ``CHUNK_TICKS`` ticks, and at the end, the ticks since the last chunk go
    to ``sink`` (see ``execute``), between two ticks. ``before_tick`` exists for tests only: it
    is called with the tick's index before the tick waits for its deadline (a test stalls the
    loop there).
    """
    rig.reset(seed=seed, n_ticks=plan.n_ticks, initial_position=plan.initial_position)
    controller = build_controller(config, rig, plan)
    sink, record = _sink_and_record(sink)
    applied = plan.applied_force_array()
    if realtime:
        _warm_up(rig, controller, plan, applied)
        sink(np.zeros((0, ch.N_RECORD)))  # the sink's first-time work (module docstring), before the clock
    with realtime_means(last_cpu()) if realtime else nullcontext({}) as granted:
        n_done, compute_ns, late_ns = _stepped_loop(plan, rig, controller, applied, realtime, stop_requested, sink, before_tick)
    dt_ns = int(round(config.dt_s * 1e9))
    timing = tick_statistics(compute_ns[:n_done], late_ns[:n_done] if realtime else None, dt_ns) | granted
    if isinstance(rig, RemoteRig):
        timing |= rig.end_run()
    return _outcome(controller, record(), n_done, config.dt_s, timing, "realtime" if realtime else "stepped",
                    compute_ns[:n_done] / 1e3, late_ns[:n_done] / 1e3 if realtime else None)


def _warm_up(rig: Rig, controller: Controller, plan: RunPlan, applied: np.ndarray) -> None:
    """One throwaway tick on copies of the controller and (a simulated) rig: every compiled
    function of the tick is loaded (a cold one took 434 ms at tick 0) before the clock starts.
    A remote rig's ``read`` is its last reply (no traffic), and its ``command`` is not called."""
    spare = copy.deepcopy(controller)
    spare_rig = copy.deepcopy(rig) if isinstance(rig, SimulatedRig) else None
    measurement = spare_rig.read() if spare_rig is not None else rig.read()
    n = spare.n_structure
    spare.set_structure(np.eye(n), np.zeros((n, n)), np.eye(n))
    spare.tick(measurement, plan.prescribed_target[1], applied[0], False)
    spare.request_stop()
    if spare_rig is not None:
        spare_rig.command(spare.command)


def _stepped_loop(plan: RunPlan, rig: Rig, controller: Controller, applied: np.ndarray, realtime: bool,
                  stop_requested: Callable[[], bool] | None, sink: RecordSink,
                  before_tick: Callable[[int], None] | None) -> tuple[int, np.ndarray, np.ndarray]:
    """The ticks of ``run_stepped``: ticks done, and each tick's compute time and lateness (ns)."""
    config = controller.config
    ticks, lhs, current, previous, scale = _segment_arrays(plan, config.dt_s)
    # np.full writes every page now (np.zeros maps pages the loop would fault in one by one)
    chunk = np.full((CHUNK_TICKS, ch.N_RECORD), 0.0)
    compute_ns = np.full(plan.n_ticks, 0, dtype=np.int64)
    late_ns = np.full(plan.n_ticks, 0, dtype=np.int64)
    dt_ns = int(round(config.dt_s * 1e9))
    overrun_ns = int(round(config.safety.overrun_ms * 1e6))
    k = filled = 0
    n_done = plan.n_ticks
    stopping = stop_requested is None
    interlock = rig.interlock if backend(rig.kind).interlock else None  # a rig's own abort (rtahs.rig.vrths)
    start = time.perf_counter_ns()
    for i in range(plan.n_ticks):
        if not stopping and stop_requested():
            stopping = True
            controller.request_stop()
        if before_tick is not None:
            before_tick(i)
        if realtime:
            deadline = start + i * dt_ns
            late_ns[i] = wait_until_ns(deadline) - deadline
            if late_ns[i] > overrun_ns:
                controller.request_stop(RULE_DEADLINE_OVERRUN, late_ns[i] / 1e6, config.safety.overrun_ms)
        began = time.perf_counter_ns()
        while k < len(ticks) and ticks[k] <= i:
            apply_structure(controller.state, lhs[k], current[k], previous[k], scale[k])
            k += 1
        measurement = rig.read()
        out = controller.tick(measurement, plan.prescribed_target[i + 1], applied[i], i + 1 >= plan.release_tick)
        try:
            rig.command(controller.command)
        except CommunicationLost as lost:
            controller.request_stop(RULE_COMMUNICATION_LOST, lost.waited_ms, lost.timeout_ms)
        if interlock is not None:
            broken, value, limit = interlock()
            if broken:
                controller.request_stop(RULE_ACTUATOR_VELOCITY, value, limit)
        compute_ns[i] = time.perf_counter_ns() - began
        chunk[filled, : ch.N_MEAS] = measurement
        chunk[filled, ch.N_MEAS :] = out
        filled += 1
        if filled == CHUNK_TICKS:
            sink(chunk)
            filled = 0
        if controller.status == STATUS_STOPPED:
            n_done = i + 1
            break
    if filled:
        sink(chunk[:filled])
    return n_done, compute_ns, late_ns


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


def execute(plan: RunPlan, rig: Rig | PlanRig, config: ControllerConfig, seed: int, *, realtime: bool = False,
            stop_requested: Callable[[], bool] | None = None, sink: RecordSink | None = None,
            before_tick: Callable[[int], None] | None = None) -> RunOutcome:
    """Run ``plan`` on ``rig`` as its backend's capabilities say (``rtahs.rig.registry``): a rig
    that steps by plan (the conventional spring-supported model) solves the plan itself; a rig
    with a compiled kernel runs in the compiled free run unless paced (``realtime``); any other
    is stepped tick by tick.
    ``stop_requested`` and ``before_tick`` (tests only) reach only the stepped loop (see the
    module docstring and ``run_stepped``).

    ``sink`` takes the record as the run goes, in chunks of consecutive ticks (ticks x
    ``channels.N_RECORD``, float64; the array is valid only during the call; a paced run's first
    chunk, before its clock starts, has no tick), and the outcome's
    ``record`` is then empty: a long run's memory does not grow with its length. Without a sink
    the outcome holds every tick's record.
    """
    capabilities = backend(rig.kind)
    if capabilities.stepping == "plan":
        assert isinstance(rig, PlanRig)
        outcome = rig.run(plan, seed)
        if sink is None:
            return outcome
        sink(outcome.record)
        return replace(outcome, record=outcome.record[:0])
    assert isinstance(rig, Rig)
    if capabilities.compiled and not realtime:
        assert isinstance(rig, (SimulatedRig, vrths.VrthsRig))  # the compiled kernels the free run knows
        return run_free(plan, rig, config, seed, sink)
    return run_stepped(plan, rig, config, seed, realtime=realtime, stop_requested=stop_requested, sink=sink, before_tick=before_tick)
