"""The two pacings of the real-time loop give the same bytes; the seed fixes every random number.

``run_free`` runs every tick in one compiled loop, ``run_stepped`` steps the same compiled
functions through the Rig protocol from Python (``rtahs.execution`` docstring). Nothing but the
pacing differs, so their records must be identical bit for bit, trips included.
"""

from __future__ import annotations

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.execution import execute, run_free, run_stepped
from rtahs.rig.simulated import SimulatedRig

from control.helpers import DT, controller_config, free_vibration_plan, prescribed_plan, rig_config, step_plan

NOISE_CHANNELS = ("force_drag_n", "force_lift_n", "force_moment_nm", "accel_heave_ms2", "accel_pitch_rads2")


def windy_free_vibration():
    """Free vibration with force feedback in the tunnel's VIV range: noise, buffeting, shedding, VIV."""
    plan = free_vibration_plan(15.0, 3.0, 0.005, initial_m=0.005, ramp_s=1.0, free_s=3.0, force_feedback=True)
    rig = rig_config(tunnel=dict(wind_speed_m_s=1.8, turbulence_intensity=0.01))
    return plan, rig


def both(plan, rig, controller, seed):
    free = run_free(plan, SimulatedRig(rig, controller.dt_s), controller, seed)
    stepped = run_stepped(plan, SimulatedRig(rig, controller.dt_s), controller, seed)
    return free, stepped


@pytest.mark.parametrize("feedback", ["target", "measured"])
def test_free_and_stepped_runs_are_byte_identical(feedback):
    plan, rig = windy_free_vibration()
    controller = controller_config("improved_aic", feedback=feedback)
    free, stepped = both(plan, rig, controller, seed=11)
    assert free.record.shape == stepped.record.shape
    assert free.record.tobytes() == stepped.record.tobytes()
    assert (free.status, free.reason, free.trip_rule) == (stepped.status, stepped.reason, stepped.trip_rule)
    assert free.pacing == "compiled" and stepped.pacing == "stepped"
    if feedback == "target":
        assert free.status == "finished", free.reason
        # the run really exercised the force path: a wind force was fed back
        assert np.abs(free.channel("wind_force_lift_n")).max() > 0.0


def test_free_and_stepped_runs_agree_through_a_trip():
    controller = controller_config("none")
    free, stepped = both(step_plan(0.005), rig_config(), controller, seed=5)
    assert free.status == stepped.status == "aborted"
    assert free.reason == stepped.reason and free.trip_rule == stepped.trip_rule == "command_jump"
    assert free.record.tobytes() == stepped.record.tobytes()
    assert free.record.shape[0] < 2000  # ended after the ramp to rest


def test_execute_chooses_the_compiled_loop_for_a_simulated_rig():
    plan, rig = windy_free_vibration()
    controller = controller_config()
    outcome = execute(plan, SimulatedRig(rig, DT), controller, seed=1)
    assert outcome.pacing == "compiled"
    assert outcome.record.tobytes() == run_stepped(plan, SimulatedRig(rig, DT), controller, 1).record.tobytes()


def test_paced_run_gives_the_same_bytes():
    plan = prescribed_plan(0.002 * np.sin(2 * np.pi * 2.0 * np.arange(101) * DT))  # 0.2 s at the wall clock
    controller = controller_config()
    paced = execute(plan, SimulatedRig(rig_config(), DT), controller, seed=2, realtime=True)
    free = run_free(plan, SimulatedRig(rig_config(), DT), controller, seed=2)
    assert paced.pacing == "realtime"
    assert paced.record.tobytes() == free.record.tobytes()
    for key in ("compute_p50_us", "compute_p99_us", "late_p99_us", "missed_deadlines"):
        assert key in paced.timing


def test_same_seed_same_bytes_twice():
    plan, rig = windy_free_vibration()
    controller = controller_config()
    first = run_free(plan, SimulatedRig(rig, DT), controller, seed=7)
    second = run_free(plan, SimulatedRig(rig, DT), controller, seed=7)
    assert first.record.tobytes() == second.record.tobytes()
    # and the same rig object, reset by the next run, gives them again (no state carried over)
    reused = SimulatedRig(rig, DT)
    run_free(plan, reused, controller, seed=8)
    again = run_free(plan, reused, controller, seed=7)
    assert again.record.tobytes() == first.record.tobytes()


def test_a_different_seed_changes_the_noise_only():
    """Without wind and force feedback the seed only reaches the sensor noise."""
    plan = free_vibration_plan(15.0, 3.0, 0.005, initial_m=0.005, ramp_s=1.0, free_s=3.0, force_feedback=False)
    rig = rig_config()
    controller = controller_config()
    a = run_free(plan, SimulatedRig(rig, DT), controller, seed=1)
    b = run_free(plan, SimulatedRig(rig, DT), controller, seed=2)
    for name in NOISE_CHANNELS:
        assert not np.array_equal(a.channel(name), b.channel(name)), name
        # the difference is noise-sized: a few sigma of the configured noise, not a different motion
        sigma = 2 * rig.load_cell.noise_n if name.startswith("force") else rig.accelerometer.noise_ms2 / np.sqrt(2)
        if name.endswith("pitch_rads2"):
            sigma = rig.accelerometer.noise_ms2 / (np.sqrt(2) * rig.specimen.support_arm_m)
        if name == "force_moment_nm":
            sigma = 2 * rig.load_cell.noise_n * rig.specimen.support_arm_m
        assert np.std(a.channel(name) - b.channel(name)) == pytest.approx(np.sqrt(2) * sigma, rel=0.1), name
    for name in ("measured_heave_m", "target_heave_m", "command_heave_m", "alpha_heave", "gain_heave"):
        np.testing.assert_array_equal(a.channel(name), b.channel(name))


def test_a_different_seed_changes_the_wind():
    plan, rig = windy_free_vibration()
    controller = controller_config()
    first, second = SimulatedRig(rig, DT), SimulatedRig(rig, DT)
    a = run_free(plan, first, controller, seed=1)
    b = run_free(plan, second, controller, seed=2)
    assert not np.array_equal(first.wind_load, second.wind_load)
    assert not np.array_equal(a.channel("target_heave_m"), b.channel("target_heave_m"))  # fed back
    assert a.record.shape[1] == ch.N_RECORD
