"""Every golden recording replays through the controller (tests/data/recordings).

The simulated rig rounds every reading to float32 and the recording stores float32, so the replay
rig feeds the controller exactly what it saw; the same controller must then send the same
commands: exactly, for a run recorded on this machine (the promise of ``rtahs replay --check``),
and within ``SERIES_FLOAT32_ULPS`` float32 spacings of each channel's peak for the checked-in
recordings, which another CPU made (``tolerance.py``; measured: exactly equal on two CPUs). A
failure here means the controller's behaviour (or the plan a procedure prepares) changed: the
message names the channel, the tick and both values. If the change is intended, regenerate the
recordings (``make recordings``).
"""

from __future__ import annotations

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.results.store import read_timeseries
from rtahs.procedures.registry import PROCEDURES
from rtahs.recordings import EXPECTED_STATUS, MAX_TOTAL_BYTES, total_bytes
from rtahs.replay.run import replay_run

from .golden import ABORTED, CONVENTIONAL, GOLDEN, HYBRID, RECORDS, RUNS, name
from .tolerance import series_change


def changes_beyond_tolerance(result) -> list[str]:
    """Each controller channel of a replay that is not within tolerance of the recording."""
    recording = result.run.recording
    changes = [series_change(name, recording[name], replayed) for name, replayed in result.replayed.items()]
    return [change for change in changes if change] + list(result.problems)


def test_the_golden_recordings_cover_every_procedure_within_the_size_budget():
    assert {r["procedure"] for r in RECORDS.values()} == set(PROCEDURES)
    hybrid_kinds = {RECORDS[p.name]["procedure"] for p in HYBRID}
    assert hybrid_kinds == set(PROCEDURES), "every procedure needs a hybrid recording to replay"
    assert ABORTED and CONVENTIONAL
    assert total_bytes(GOLDEN) <= MAX_TOTAL_BYTES
    for run_dir in RUNS:
        assert RECORDS[run_dir.name]["status"] == EXPECTED_STATUS.get(run_dir.name, "finished"), run_dir.name


def test_a_run_recorded_on_this_machine_replays_exactly(fresh_sweep):
    result = replay_run(fresh_sweep)
    result.check()  # raises with what changed: channel, tick, recorded and replayed values
    assert result.largest_difference == 0.0
    assert all(d.largest == 0.0 and d.first_tick is None for d in result.differences.values())
    assert result.n_replayed == result.n_recorded


@pytest.mark.parametrize("run_dir", HYBRID, ids=name)
def test_replayed_controller_channels_match_the_recorded_ones(run_dir):
    result = replay_run(run_dir)
    assert not changes_beyond_tolerance(result), f"{run_dir.name}: " + "; ".join(changes_beyond_tolerance(result))
    assert result.n_replayed == result.n_recorded
    # the replay rig fed the controller the recorded measurement vector, bit for bit
    recording = read_timeseries(run_dir / "timeseries.parquet")
    fed = np.column_stack([recording[c.name].astype(np.float64) for c in ch.MEASUREMENT_CHANNELS])
    assert result.outcome.record[:, : ch.N_MEAS].tobytes() == fed.tobytes()


@pytest.mark.parametrize("run_dir", ABORTED, ids=name)
def test_an_aborted_run_replays_to_the_same_trip_and_the_same_length(run_dir):
    record = RECORDS[run_dir.name]
    result = replay_run(run_dir)
    assert result.n_recorded < result.plan_ticks  # the recording did end early
    assert result.n_replayed == result.n_recorded
    assert result.outcome.status == "aborted"
    assert result.outcome.reason == record["reason"]
    assert result.outcome.trip_rule == record["trip_rule"]
    assert not changes_beyond_tolerance(result), result.describe()


def test_an_interrupted_run_replays_with_the_operator_stop_at_the_same_tick(tmp_path):
    """An operator stop is not in the measurements: the replay requests it where the status shows it."""
    from rtahs.results.store import read_json, write_json, write_timeseries
    from rtahs.execution import run_stepped
    from rtahs.recording import Recording
    from rtahs.replay.recorded import load_run
    from rtahs.rig.simulated import SimulatedRig

    folder = tmp_path / "interrupted"
    folder.mkdir()
    run = load_run(GOLDEN / "sine_sweep")
    plan = run.procedure.prepare(run.params, run.rig, run.controller)
    rig = SimulatedRig(run.rig, run.controller.dt_s)
    outcome = run_stepped(plan, rig, run.controller, run.seed, stop_requested=lambda: rig.tick >= 1200)
    assert outcome.status == "interrupted" and outcome.trip_rule == "operator_stop"
    assert outcome.record.shape[0] < plan.n_ticks
    write_timeseries(folder / "timeseries.parquet", Recording.from_outcome(outcome, plan.metadata))
    record = read_json(GOLDEN / "sine_sweep" / "run.json") | {"status": outcome.status, "reason": outcome.reason,
                                                              "trip_rule": outcome.trip_rule}
    write_json(folder / "run.json", record)

    result = replay_run(folder)
    result.check()
    assert result.n_replayed == outcome.record.shape[0]
    assert (result.outcome.status, result.outcome.reason) == (outcome.status, outcome.reason)
    changed = replay_run(folder, controller_overrides={"compensation": {"kp": 0.404}})
    assert changed.n_replayed == result.n_replayed  # the operator stopped at the same moment
    assert not changed.identical
