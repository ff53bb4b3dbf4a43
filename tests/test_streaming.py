"""A run's record streamed in chunks: the same bytes as one piece, a readable partial file when killed.

``rtahs.execution`` runs a simulated rig in blocks of ``BLOCK_TICKS`` ticks (the rig draws its
noise and wind block by block) and hands each chunk to a sink; the campaign's sink,
``results.store.TimeseriesWriter``, appends it to an Arrow IPC stream and turns the stream into
Parquet at the end. The block size must change nothing but memory: every test below compares
bytes against the record made in one piece (a block as long as the run: the old layout).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from rtahs import channels as ch
from rtahs.results import store
from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.one_run import execute_run
from rtahs.config import FaultConfig
from rtahs.execution import CHUNK_TICKS, run_free, run_stepped
from rtahs.procedures import registry
from rtahs.recording import Recording
from rtahs.rig import simulated
from rtahs.rig.simulated import SimulatedRig
from rtahs.rig.tunnel import Tunnel, WindLoadStream
from rtahs.runplan import StructureSegment, sdof_structure

from control.helpers import DT, controller_config, free_vibration_plan, rig_config

PROJECT = Path(__file__).resolve().parent.parent
ONE_PIECE = 10**9  # a block longer than any run here: everything drawn and run at once


def windy_rig(**extra):
    return rig_config(tunnel=dict(wind_speed_m_s=1.8, turbulence_intensity=0.02)).model_copy(update=extra)


def switching_plan():
    """11 s of free vibration whose stiffness steps in the middle of a block (tick 3001)."""
    plan = free_vibration_plan(15.0, 3.0, 0.005, initial_m=0.005, ramp_s=1.0, free_s=10.0, force_feedback=True)
    stiffer = StructureSegment(3001, *sdof_structure(15.0, 4.0, 0.005), velocity_scale=4.0 / 3.0)
    return replace(plan, segments=(plan.segments[0], stiffer))


def collected(run, *args, **kwargs) -> np.ndarray:
    chunks: list[np.ndarray] = []
    outcome = run(*args, sink=lambda chunk: chunks.append(chunk.copy()), **kwargs)
    assert outcome.record.shape[0] == 0  # with a sink the outcome keeps no record
    return np.concatenate(chunks), outcome, [len(c) for c in chunks]


def test_wind_load_in_blocks_of_any_size_is_one_draw():
    config = windy_rig().tunnel
    tunnel = Tunnel(config, rig_config().specimen)
    whole = tunnel.motion_independent_load(10_000, DT, np.random.default_rng(7))
    stream = WindLoadStream(tunnel, 10_000, DT, np.random.default_rng(7))
    pieces = np.concatenate([stream.next(n) for n in (1, 2047, 3000, 0, 4952)])
    assert np.std(whole[:, 0]) > 0 and np.std(np.diff(whole[:, 1])) > 0  # gusts and shedding really drawn
    assert pieces.tobytes() == whole.tobytes()
    with pytest.raises(ValueError, match="1 ticks asked for, 0 left"):
        stream.next(1)


def test_sensor_noise_drawn_row_block_by_row_block_is_one_draw():
    """What ``SimulatedRig`` relies on: row-major normal draws in blocks of rows are one draw."""
    whole = np.random.default_rng(3).standard_normal((10_007, simulated.N_TRUE))
    rng = np.random.default_rng(3)
    assert np.concatenate([rng.standard_normal((n, simulated.N_TRUE)) for n in (2048, 1, 7000, 958)]).tobytes() == whole.tobytes()


@pytest.mark.parametrize("block", [777, simulated.BLOCK_TICKS])
def test_free_run_in_blocks_is_the_run_in_one_piece(monkeypatch, block):
    plan, rig, controller = switching_plan(), windy_rig(), controller_config("improved_aic")
    monkeypatch.setattr(simulated, "BLOCK_TICKS", ONE_PIECE)
    reference = run_free(plan, SimulatedRig(rig, DT), controller, seed=4)
    monkeypatch.setattr(simulated, "BLOCK_TICKS", block)
    record, outcome, sizes = collected(run_free, plan, SimulatedRig(rig, DT), controller, 4)
    assert reference.status == outcome.status == "finished", reference.reason
    assert sizes[0] == block and len(sizes) == -(-plan.n_ticks // block)
    assert record.tobytes() == reference.record.tobytes()
    stepped, _, stepped_sizes = collected(run_stepped, plan, SimulatedRig(rig, DT), controller, 4)
    assert stepped_sizes[0] == CHUNK_TICKS and stepped.tobytes() == reference.record.tobytes()


def test_a_trip_in_a_later_block_ends_the_streamed_run_where_the_whole_run_ends(monkeypatch):
    rig = windy_rig(faults=[FaultConfig(kind="sensor_dropout", at_s=6.1, duration_s=1.0, channel="force_lift_n")])
    plan, controller = switching_plan(), controller_config("improved_aic")
    monkeypatch.setattr(simulated, "BLOCK_TICKS", ONE_PIECE)
    reference = run_free(plan, SimulatedRig(rig, DT), controller, seed=4)
    monkeypatch.undo()
    record, outcome, sizes = collected(run_free, plan, SimulatedRig(rig, DT), controller, 4)
    assert reference.status == outcome.status == "aborted" and outcome.trip_rule == reference.trip_rule
    assert simulated.BLOCK_TICKS < record.shape[0] < plan.n_ticks and sizes[-1] < simulated.BLOCK_TICKS
    assert record.tobytes() == reference.record.tobytes()


@pytest.mark.parametrize("row_group_ticks", [3000, store.ROW_GROUP_TICKS])
def test_streamed_file_is_the_file_written_whole(tmp_path, monkeypatch, row_group_ticks):
    """Several row groups (made small here: the stream read back) or one (the batches kept in
    memory), one file: the same bytes as ``write_timeseries``."""
    monkeypatch.setattr(store, "ROW_GROUP_TICKS", row_group_ticks)
    plan, rig, controller = switching_plan(), windy_rig(), controller_config("improved_aic")
    metadata = dict(plan.metadata, note=np.float64(1.5))
    writer = store.TimeseriesWriter(tmp_path / "streamed" / "timeseries.parquet", DT, metadata)
    outcome = run_free(plan, SimulatedRig(rig, DT), controller, 4, sink=writer)
    assert writer.partial.exists() and not writer.path.exists()  # being written: the stream only
    streamed = writer.finish(outcome.status, outcome.reason)
    assert not writer.partial.exists()
    whole = run_free(plan, SimulatedRig(rig, DT), controller, 4)
    store.write_timeseries(tmp_path / "whole.parquet", Recording.from_outcome(whole, metadata))
    assert writer.path.read_bytes() == (tmp_path / "whole.parquet").read_bytes()
    assert pq.ParquetFile(writer.path).num_row_groups == -(-plan.n_ticks // row_group_ticks)
    assert streamed.n_ticks == plan.n_ticks and streamed.metadata["note"] == 1.5 and streamed.status == "finished"
    for k, c in enumerate(ch.RECORD_CHANNELS):
        assert streamed[c.name].tobytes() == whole.record[:, k].astype(np.float32).tobytes()


def test_a_torn_last_chunk_is_left_out_of_the_partial_time_series(tmp_path):
    writer = store.TimeseriesWriter(tmp_path / "timeseries.parquet", DT, {"release_time_s": 1.0})
    chunk = np.arange(100 * ch.N_RECORD, dtype=float).reshape(100, ch.N_RECORD)
    writer(chunk)
    writer(chunk + 1)
    size_after_two = writer.partial.stat().st_size
    writer(chunk + 2)  # the process dies while this one is being written: the file ends inside it
    with open(writer.partial, "r+b") as file:
        file.truncate(size_after_two + 100)
    partial = store.read_partial_timeseries(writer.partial)
    assert (partial.status, partial.n_ticks, partial.metadata) == ("partial", 200, {"release_time_s": 1.0})
    np.testing.assert_array_equal(partial.time_s, np.arange(200) * DT)
    assert partial["measured_heave_m"].tobytes() == np.concatenate([chunk, chunk + 1])[:, 0].astype(np.float32).tobytes()


KILLER = textwrap.dedent("""
    import os, signal, sys
    from pathlib import Path
    from rtahs.results import store
    from rtahs.campaign.plan import load_campaign, plan_runs
    from rtahs.campaign.runner import execute_run

    kill_at_tick = int(sys.argv[2])
    write = store.TimeseriesWriter.__call__
    def write_or_die(self, chunk):
        if self.n_ticks + len(chunk) > kill_at_tick:  # the run has reached the kill time
            os.kill(os.getpid(), signal.SIGKILL)
        write(self, chunk)
    store.TimeseriesWriter.__call__ = write_or_die
    run = plan_runs(load_campaign(Path("campaigns/free_vibration.yaml")))[0]
    execute_run(run, Path(sys.argv[1]), realtime=False, provenance={})
""")


def test_a_run_killed_at_30_s_leaves_a_readable_partial_time_series_which_a_re_run_replaces(tmp_path):
    folder = tmp_path / "run"
    kill_at_tick = int(round(30.0 / DT))
    done = subprocess.run([sys.executable, "-c", KILLER, str(folder), str(kill_at_tick)], cwd=PROJECT, capture_output=True, text=True)
    assert done.returncode == -signal.SIGKILL, done.stderr
    assert sorted(p.name for p in folder.iterdir()) == ["timeseries.partial.arrows"]  # no Parquet, no run.json
    partial = store.read_partial_timeseries(folder / "timeseries.partial.arrows")
    assert partial.status == "partial" and partial.n_ticks * partial.dt_s >= 25.0
    run = plan_runs(load_campaign(PROJECT / "campaigns" / "free_vibration.yaml"))[0]
    record = execute_run(run, folder, realtime=False, provenance={})  # the next session re-runs it
    assert record["status"] == "finished" and sorted(p.name for p in folder.iterdir()) == ["run.json", "timeseries.parquet"]
    finished = store.read_timeseries(folder / "timeseries.parquet")
    for name in ("time_s", "measured_heave_m", "force_lift_n", "command_heave_m"):
        assert partial[name].tobytes() == finished[name][: partial.n_ticks].tobytes()  # the same ticks, up to the kill


def test_stored_channels_are_read_only_when_used(tmp_path):
    path = tmp_path / "timeseries.parquet"
    channels = {"time_s": np.arange(10) * DT} | {c.name: np.full(10, k, dtype=np.float32) for k, c in enumerate(ch.RECORD_CHANNELS)}
    store.write_timeseries(path, Recording(DT, channels))
    recording = store.read_timeseries(path)
    assert list(recording.channels) == list(channels) and len(recording.channels) == len(channels)
    os.replace(path, tmp_path / "moved.parquet")  # nothing was read yet: a channel now cannot be
    assert recording.n_ticks == 10  # from the footer read at opening
    with pytest.raises(FileNotFoundError):
        recording["force_lift_n"]
    assert "no_such_channel" not in recording.channels


def test_the_free_vibration_analysis_reads_only_the_two_heave_channels(tmp_path):
    # its times come from the tick index: the stored time axis must be tick x dt_s to the bit
    run = plan_runs(load_campaign(PROJECT / "campaigns" / "free_vibration.yaml"))[0]
    record = execute_run(run, tmp_path / "run", realtime=False, provenance={})
    path = tmp_path / "run" / "timeseries.parquet"
    recording = store.read_timeseries(path)
    assert registry.PROCEDURES[run.procedure].analyze(recording, run.params).metrics == record["metrics"]
    os.replace(path, tmp_path / "moved.parquet")
    with pytest.raises(FileNotFoundError):
        recording.time_s  # never read
    assert recording["measured_heave_m"].size == recording["target_heave_m"].size == recording.n_ticks  # read and kept
    stored_time_s = store.read_timeseries(tmp_path / "moved.parquet").time_s
    assert stored_time_s.tobytes() == (np.arange(recording.n_ticks) * recording.dt_s).tobytes()


@pytest.mark.slow
def test_a_3600_s_run_peaks_at_most_1_2_times_a_60_s_run():
    """Run, stream and store (VmHWM of fresh processes, ``rtahs.memory``): the record never grows
    in memory with the run's length."""
    from rtahs.memory import growth

    measured = growth(3600.0, 60.0, analyse=False)
    assert measured["ratio_long_over_short"] <= 1.2, measured


@pytest.mark.slow
@pytest.mark.parametrize("procedure", ["free_vibration", "delay_identification", "force_balance", "sine_sweep"])
def test_a_3600_s_run_with_its_analysis_peaks_at_most_1_2_times_a_60_s_run(procedure):
    """With the analysis: the spectrum of a long free record by blocks, its decay on a prefix,
    Welch spectra by pieces, sine fits and NRMS by chunks, a long random signal on a fast FFT
    length (``rtahs.memory``; the VIV sweep's 3600 s run trips before its end, see there)."""
    from rtahs.memory import growth

    measured = growth(3600.0, 60.0, analyse=True, procedure=procedure)
    assert measured["long_status"] == "finished", measured
    assert measured["ratio_long_over_short"] <= 1.2, measured


def test_a_run_that_raises_keeps_its_partial_time_series(tmp_path, monkeypatch):
    from rtahs.campaign import one_run

    def raising(plan, rig, controller, seed, *, sink, **_):
        sink(np.zeros((10, ch.N_RECORD)))
        raise RuntimeError("the rig's driver fell over")

    monkeypatch.setattr(one_run, "execute", raising)
    run = plan_runs(load_campaign(PROJECT / "campaigns" / "free_vibration.yaml"))[0]
    record = execute_run(run, tmp_path / "run", realtime=False, provenance={})
    assert record["status"] == "failed" and "the rig's driver fell over" in record["reason"]
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["run.json", "timeseries.partial.arrows"]
    partial = store.read_partial_timeseries(tmp_path / "run" / "timeseries.partial.arrows")
    assert (partial.status, partial.n_ticks) == ("partial", 10)
