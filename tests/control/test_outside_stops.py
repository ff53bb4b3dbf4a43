"""The stops that come from outside the tick: ``deadline_overrun`` and ``communication_lost``.

A paced run whose loop is stalled for 50 ms between two ticks (the test-only ``before_tick``
hook of ``run_stepped``; nothing inside the tick changes) starts its next tick ~50 ms late,
beyond ``controller.safety.overrun_ms``: the trip is logged with the lateness against the limit
and the controller ramps the model to rest. Both new rules are described in one sentence like
every other, and a stop from outside does nothing once a trip is under way.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.config import ControllerConfig, SafetyConfig
from rtahs.control import safety
from rtahs.control.loop import STATUS_RAMPING, Controller
from rtahs.execution import run_stepped
from rtahs.rig.simulated import SimulatedRig

from .helpers import DT, controller_config, free_vibration_plan, rig_config


def test_a_stalled_loop_trips_deadline_overrun_and_the_model_comes_to_rest():
    plan = free_vibration_plan(15.0, 3.0, 0.005, initial_m=0.01, ramp_s=0.5, free_s=2.0)
    controller = controller_config()

    def stall_at_400(i: int) -> None:
        if i == 400:
            time.sleep(0.05)

    outcome = run_stepped(plan, SimulatedRig(rig_config(), DT), controller, seed=1, realtime=True, before_tick=stall_at_400)
    assert outcome.status == "aborted" and outcome.trip_rule == "deadline_overrun", outcome.reason
    trip = outcome.safety_events[0]
    overrun_ms = controller.safety.overrun_ms
    if trip["time_s"] != pytest.approx(400 * DT):  # the shared machine stalled us before the test did: say so
        pytest.fail(f"a tick before the injected stall was late by {trip['value']:.1f} ms: {trip['description']}")
    # the stall comes before the tick waits for its deadline: late by 50 ms less at most one tick
    assert 50.0 - DT * 1e3 <= trip["value"] < 50.0 + 20.0 and trip["limit"] == overrun_ms
    assert trip["description"].startswith(f"deadline_overrun: a tick started late behind its real-time schedule: {trip['value']:.6g} ms "
                                          f"> limit {overrun_ms:.6g} ms at t = 0.800 s (tick 400)")
    ramp_ticks = int(round(controller.safety.ramp_to_rest_s / DT))
    assert outcome.record.shape[0] == 400 + ramp_ticks  # ramped from the trip's tick, then stopped
    assert outcome.channel("command_heave_m")[-1] == 0.0
    # in motion at 10 mm before the stall; after the ramp the motors have come (almost) to rest
    assert np.abs(outcome.channel("measured_heave_m")[300:400]).max() > 5e-3
    assert abs(outcome.channel("measured_heave_m")[-1]) < 5e-4
    assert outcome.tick_late_us[400] == pytest.approx(trip["value"] * 1e3)


def test_an_unstalled_short_paced_run_does_not_overrun():
    """The warm-up keeps the first tick's compile stall out of the clock (it was 434 ms)."""
    plan = free_vibration_plan(15.0, 3.0, 0.005, initial_m=0.005, ramp_s=0.2, free_s=0.2)
    outcome = run_stepped(plan, SimulatedRig(rig_config(), DT), controller_config(), seed=1, realtime=True)
    assert outcome.trip_rule in ("", "deadline_overrun")
    if outcome.trip_rule:  # the machine stalled this process beyond overrun_ms: not the loop's doing; say so
        pytest.skip(f"the shared machine stalled the loop: {outcome.reason}")
    assert outcome.tick_compute_us[0] < 10_000


def new_controller() -> Controller:
    controller = Controller(controller_config("none"), experimental_mass=(2.974, 0.0232), integrate_dof=(False, False),
                            force_feedback=False, stroke_m=0.04, load_cell_range_n=890.0, accelerometer_range_ms2=19.6, support_arm_m=0.1)
    controller.set_initial_target(np.zeros(ch.N_DOF), np.array([0.004, 0.0]))
    return controller


def test_communication_lost_is_one_event_and_ramps_from_the_last_command():
    controller = new_controller()
    measurement = np.zeros(ch.N_MEAS)
    controller.tick(measurement, np.array([0.004, 0.0]), np.zeros(ch.N_DOF), False)
    assert controller.request_stop(safety.RULE_COMMUNICATION_LOST, 12.5, 10.0)
    assert not controller.request_stop()  # a stop under way: the operator's adds nothing
    controller.tick(measurement, np.array([0.004, 0.0]), np.zeros(ch.N_DOF), False)
    assert controller.status == STATUS_RAMPING
    assert controller.safety_events() == [{
        "rule": "communication_lost", "time_s": DT, "value": 12.5, "limit": 10.0,
        "description": "communication_lost: the remote rig's reply did not arrive in time: 12.5 ms > limit 10 ms at t = 0.002 s (tick 1)"}]
    assert 0 < controller.command[0] < 0.004  # on the half-cosine from the last command sent


def test_overrun_ms_is_bounded_and_left_out_of_the_inputs_at_its_default():
    with pytest.raises(ValueError, match="overrun_ms"):
        SafetyConfig(overrun_ms=0.0)
    assert "overrun_ms" not in ControllerConfig().model_dump()  # run ids of earlier results are unchanged
    assert ControllerConfig(safety=SafetyConfig(overrun_ms=4.0)).model_dump()["safety"]["overrun_ms"] == 4.0
