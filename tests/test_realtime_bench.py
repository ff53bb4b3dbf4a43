"""The real-time figures' arithmetic (``rtahs.realtime_bench``) and what a paced run does before
its clock starts (``rtahs.execution``). No wall-clock figure is asserted: they are the bench's."""

from __future__ import annotations

import numpy as np

from rtahs.execution import run_free, run_stepped
from rtahs.realtime_bench import lateness_figures, others_load
from rtahs.rig.simulated import SimulatedRig

from control.helpers import DT, controller_config, free_vibration_plan, rig_config


def test_lateness_figures_count_the_seconds_with_a_tick_over_2_ms():
    late_us = np.zeros(5 * 500 + 100)  # five whole seconds and a part
    late_us[[10, 1700, 1701, 2550]] = [2500.0, 3000.0, 2100.0, 9000.0]  # seconds 0, 3, 3 and the part
    figures = lateness_figures(late_us, 500)
    assert figures["first_second_late_max_us"] == 2500.0 and figures["late_max_us"] == 9000.0
    assert (figures["seconds_late_over_2ms"], figures["seconds"]) == (2.0, 5.0)  # the part second is not counted
    assert figures["late_p50_us"] == 0.0


def test_the_load_of_others_is_a_share_of_the_cpus():
    with others_load() as load:
        assert load == {}  # filled in when the block ends
        sum(range(10**6))  # this process's own time is not the others'
    assert set(load) == {"others_cpus", "steal_cpus"}
    assert 0.0 <= load["others_cpus"] and 0.0 <= load["steal_cpus"]


def test_a_paced_run_hands_its_sink_an_empty_chunk_before_the_clock_and_the_same_ticks_after():
    plan = free_vibration_plan(15.0, 3.0, 0.005, initial_m=0.005, ramp_s=0.2, free_s=0.3)
    rig, controller = rig_config(), controller_config()
    chunks: list[np.ndarray] = []
    paced = run_stepped(plan, SimulatedRig(rig, DT), controller, seed=5, realtime=True, sink=lambda chunk: chunks.append(chunk.copy()))
    assert chunks[0].shape[0] == 0 and all(chunk.shape[0] for chunk in chunks[1:])
    if paced.status == "finished":  # a loaded machine may trip deadline_overrun; the bytes then differ by design
        assert np.concatenate(chunks).tobytes() == run_free(plan, SimulatedRig(rig, DT), controller, seed=5).record.tobytes()
