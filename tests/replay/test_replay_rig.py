"""The replay rig honours the Rig protocol and plays exactly the recorded measurement vector."""

from __future__ import annotations

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.results.store import read_timeseries
from rtahs.config import RigConfig
from rtahs.rig.base import Rig
from rtahs.rig.registry import rig_limits
from rtahs.rig.replay import ReplayRig
from rtahs.rig.simulated import SimulatedRig

from .golden import GOLDEN, RECORDS


def test_replay_rig_plays_the_recording_tick_by_tick_and_rewinds():
    recording = read_timeseries(GOLDEN / "force_balance" / "timeseries.parquet")
    rig = ReplayRig(recording, RigConfig.model_validate(RECORDS["force_balance"]["rig"]))
    assert isinstance(rig, Rig)
    assert (rig.kind, rig.dt_s, rig.channels, rig.n_ticks) == ("replay", recording.dt_s, ch.MEASUREMENT_CHANNELS, recording.n_ticks)
    rig.reset(seed=0, n_ticks=rig.n_ticks, initial_position=np.zeros(ch.N_DOF))
    first = rig.read()
    assert first.dtype == np.float64
    assert first.tolist() == [float(recording[c.name][0]) for c in ch.MEASUREMENT_CHANNELS]
    rig.command(np.array([1e-3, 0.0]))
    assert rig.tick == 1
    assert rig.read()[ch.MEAS_LIFT_N] == float(recording["force_lift_n"][1])
    assert rig.commands.tolist() == [[1e-3, 0.0]]
    rig.reset(seed=0, n_ticks=10, initial_position=np.zeros(ch.N_DOF))
    assert rig.tick == 0 and rig.read().tolist() == first.tolist()
    with pytest.raises(ValueError, match="cannot outlast its recording"):
        rig.reset(seed=0, n_ticks=rig.n_ticks + 1, initial_position=np.zeros(ch.N_DOF))


def test_replay_rig_refuses_to_read_past_the_end():
    recording = read_timeseries(GOLDEN / "force_balance" / "timeseries.parquet")
    rig = ReplayRig(recording, RigConfig())
    rig.reset(seed=0, n_ticks=rig.n_ticks, initial_position=np.zeros(ch.N_DOF))
    for _ in range(rig.n_ticks):
        rig.read()
        rig.command(np.zeros(ch.N_DOF))
    with pytest.raises(IndexError, match="recording ends after"):
        rig.read()


def test_replay_rig_limits_are_those_the_simulated_rig_gives_its_controller():
    config = RigConfig.model_validate({"motor": {"stroke_mm": 33.0}, "accelerometer": {"range_ms2": 9.0, "noise_ms2": 0.0},
                                       "specimen": {"mass_kg": 3.5}})
    assert rig_limits(config, 0.002) == SimulatedRig(config, 0.002).limits
    recording = read_timeseries(GOLDEN / "force_balance" / "timeseries.parquet")
    assert ReplayRig(recording, config).limits == SimulatedRig(config, recording.dt_s).limits
