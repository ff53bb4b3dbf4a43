"""Injected faults (issue 4): each trips the safety layer with the right rule, within a tick of
the first unsafe reading, and the model comes to rest without passing the stroke."""

from __future__ import annotations

import numpy as np
import pytest

from rtahs.config import ControllerConfig, RigConfig
from rtahs.execution import execute, run_stepped
from rtahs.procedures.registry import get_procedure
from rtahs.rig.simulated import SimulatedRig

STROKE_M = 0.040
FAULT_AT_S = 3.0


def _run(kind: str, params: dict, rig: dict, controller: dict | None = None):
    procedure = get_procedure(kind)
    p = procedure.Params(**params)
    rig_config = procedure.rig_for_run(p, RigConfig.model_validate(rig))
    control = procedure.controller_for_run(p, ControllerConfig.model_validate(controller or {}))
    plan = procedure.prepare(p, rig_config, control)
    return execute(plan, SimulatedRig(rig_config, control.dt_s), control, seed=7)


FREE = {"mass_kg": 15.0, "frequency_hz": 3.0, "damping_pct": 0.4, "duration_s": 10.0}
CASES = {
    "dropout_nan": ("free_vibration", FREE, {"kind": "sensor_dropout", "channel": "force_lift_n"}, "sensor_nan"),
    "dropout_freeze": ("free_vibration", FREE, {"kind": "sensor_dropout", "channel": "accel_heave_ms2", "mode": "freeze"}, "sensor_frozen"),
    "encoder_freeze": ("free_vibration", FREE, {"kind": "sensor_dropout", "channel": "measured_heave_m", "mode": "freeze"}, "encoder_frozen"),
    "spike_accelerometer": ("free_vibration", FREE, {"kind": "sensor_spike", "channel": "accel_heave_ms2", "magnitude": 30.0, "duration_s": 0.002},
                            "accelerometer_range"),
    "spike_load_cell": ("force_balance", {"duration_s": 6.0}, {"kind": "sensor_spike", "channel": "force_lift_n", "magnitude": 4000.0, "duration_s": 0.002},
                        "load_cell_range"),
    "delay_spike": ("free_vibration", FREE, {"kind": "delay_spike", "magnitude": 100.0}, "accelerometer_range"),
    "motor_saturation": ("free_vibration", FREE, {"kind": "motor_saturation", "magnitude": 3.0}, "tracking_error"),
    "load_cell_overload": ("force_balance", {"duration_s": 6.0}, {"kind": "load_cell_overload", "magnitude": 8000.0}, "load_cell_range"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_fault_trips_the_right_rule_and_rests_inside_the_stroke(case: str) -> None:
    kind, params, fault, rule = CASES[case]
    outcome = _run(kind, params, {"faults": [{"at_s": FAULT_AT_S, **fault}]})
    assert outcome.status == "aborted", outcome.reason
    assert outcome.trip_rule == rule, outcome.reason
    trip_s = float(outcome.reason.split("at t = ")[1].split(" s")[0])
    assert FAULT_AT_S <= trip_s  # nothing trips before the fault
    if fault["kind"] in ("sensor_dropout", "sensor_spike"):
        assert trip_s <= FAULT_AT_S + 0.002 * 26  # within a tick of the bad reading (a freeze needs frozen_ticks)
    motors = outcome.channel("motor_abs_max_m")
    assert np.nanmax(motors) <= STROKE_M
    first = outcome.safety_events[0]  # the trip is the first event; the others follow in time order
    assert (first["rule"], first["description"]) == (outcome.trip_rule, outcome.reason)
    assert {key: first[key] for key in ("time_s", "value", "limit")} == outcome.trip
    times = [event["time_s"] for event in outcome.safety_events]
    assert times == sorted(times) and outcome.safety_events_dropped == 0
    command = outcome.channel("command_heave_m")
    assert abs(command[-1]) < 1e-9  # ramped to rest
    assert np.max(np.abs(np.diff(command[-500:]))) < 1e-4  # smoothly: no step on the way down


def test_an_unstable_compensator_is_stopped() -> None:
    """alpha = 30 over-extrapolates an 18 ms plant: the oscillation grows until a rule stops it."""
    outcome = _run("free_vibration", FREE, {}, {"compensation": {"alpha": 30.0}})
    assert outcome.status == "aborted"
    assert outcome.trip_rule in {"accelerometer_range", "tracking_error", "command_jump", "command_stroke"}
    assert np.nanmax(outcome.channel("motor_abs_max_m")) <= STROKE_M


def test_a_healthy_run_does_not_trip() -> None:
    outcome = _run("free_vibration", FREE, {})
    assert outcome.status == "finished" and outcome.reason == "" and outcome.safety_events == []


def test_the_stepped_loop_logs_the_same_events_as_the_compiled_one():
    """Saturated motors under a 100 kN overload: the accelerometer trips, then the load cells break
    their range twice while the command ramps to rest; both loops log the same three events."""
    faults = [{"kind": "motor_saturation", "at_s": FAULT_AT_S, "duration_s": 3.0, "magnitude": 3.0},
              {"kind": "load_cell_overload", "at_s": FAULT_AT_S, "duration_s": 3.0, "magnitude": 1e5}]
    procedure = get_procedure("force_balance")
    p = procedure.Params(duration_s=6.0)
    rig_config = procedure.rig_for_run(p, RigConfig.model_validate({"faults": faults}))
    control = procedure.controller_for_run(p, ControllerConfig())
    plan = procedure.prepare(p, rig_config, control)
    compiled = execute(plan, SimulatedRig(rig_config, control.dt_s), control, seed=7)
    stepped = run_stepped(plan, SimulatedRig(rig_config, control.dt_s), control, seed=7)
    assert [e["rule"] for e in compiled.safety_events] == ["accelerometer_range", "load_cell_range", "load_cell_range"]
    assert stepped.safety_events == compiled.safety_events
    assert np.nanmax(compiled.channel("motor_abs_max_m")) <= STROKE_M
