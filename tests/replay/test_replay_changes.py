"""A change in the controller's behaviour fails the replay with a message that says what changed;
runs without a controller, and overrides that cannot apply, are refused with one clear line."""

from __future__ import annotations

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.results.store import read_timeseries
from rtahs.replay.command import parse_sets
from rtahs.replay.recorded import ReplayError, ReplayMismatch
from rtahs.replay.run import replay_run

from .golden import CONVENTIONAL, GOLDEN, RECORDS
from .tolerance import series_change

SWEEP = GOLDEN / "sine_sweep"  # Improved AIC: every compensator gain is in play


def first_differences(recording, outcome) -> dict[str, int]:
    """Channel -> first tick where the replayed (float32) value differs from the recorded one."""
    firsts = {}
    for k, channel in enumerate(ch.CONTROLLER_CHANNELS):
        replayed = outcome.record[:, ch.N_MEAS + k].astype(np.float32)
        ticks = np.flatnonzero(recording[channel.name][: replayed.size] != replayed)
        if ticks.size:
            firsts[channel.name] = int(ticks[0])
    return firsts


def test_a_one_percent_change_of_a_compensator_gain_fails_naming_the_channel_tick_and_values():
    assert RECORDS["sine_sweep"]["controller"]["compensation"]["kp"] == 0.4
    result = replay_run(SWEEP, controller_overrides={"compensation": {"kp": 0.404}})
    assert not result.identical
    assert result.controller.compensation.kp == 0.404
    recording = read_timeseries(SWEEP / "timeseries.parquet")
    firsts = first_differences(recording, result.outcome)
    order = [c.name for c in ch.CONTROLLER_CHANNELS]
    channel = min(firsts, key=lambda n: (firsts[n], order.index(n)))
    tick = firsts[channel]
    with pytest.raises(ReplayMismatch) as caught:
        result.check()
    message = str(caught.value)
    assert f"first at tick {tick} " in message
    assert f" in {channel}: " in message
    recorded, replayed = float(recording[channel][tick]), float(result.replayed[channel][tick])
    assert f"recorded {recorded:.9g}" in message and f"replayed {replayed:.9g}" in message
    assert set(firsts) <= {"command_heave_m", "alpha_heave"}  # the gain acts on the heave compensator only
    assert result.first_difference.channel == channel
    assert result.largest_difference > 0.0
    beyond = {name for name in firsts if series_change(name, recording[name], result.replayed[name])}
    assert "command_heave_m" in beyond  # beyond the golden tests' cross-machine tolerance too


def test_the_same_gain_change_does_not_affect_a_run_without_adaptive_compensation():
    result = replay_run(GOLDEN / "delay_identification", controller_overrides={"compensation": {"kp": 0.404}})
    result.check()  # compensation none: kp is not used


@pytest.mark.parametrize("run_dir", CONVENTIONAL, ids=lambda p: p.name)
def test_a_conventional_rig_run_has_no_controller_to_replay(run_dir):
    with pytest.raises(ReplayError, match=r"conventional-rig run .* no controller to replay") as caught:
        replay_run(run_dir)
    assert "\n" not in str(caught.value)


def test_a_folder_that_is_not_a_run_is_refused(tmp_path):
    with pytest.raises(ReplayError, match="no such run folder"):
        replay_run(tmp_path / "missing")
    with pytest.raises(ReplayError, match=r"not a run folder \(no run.json\)"):
        replay_run(tmp_path)


@pytest.mark.parametrize(("overrides", "expected"), [
    ({"compensation": {"method": "smith"}}, "controller.compensation.method = 'smith': must be one of"),
    ({"compensation": {"kpp": 1.0}}, "controller.compensation.kpp: unknown field; allowed: method, alpha"),
    ({"dt_s": 0.001}, "a replay cannot change the tick"),
])
def test_overrides_that_cannot_apply_are_refused_in_one_line(overrides, expected):
    with pytest.raises(ReplayError) as caught:
        replay_run(SWEEP, controller_overrides=overrides)
    assert expected in str(caught.value)
    assert "\n" not in str(caught.value)


def test_set_entries_become_nested_controller_overrides():
    assert parse_sets(["controller.compensation.kp=0.5", "controller.feedback=measured"]) == {
        "compensation": {"kp": 0.5}, "feedback": "measured"}
    assert parse_sets(["controller.compensation.kp=4e-1"]) == {"compensation": {"kp": 0.4}}  # YAML 1.2: a number
    with pytest.raises(ReplayError, match="invalid YAML value"):
        parse_sets(["controller.compensation.kp=[1, 2"])
    with pytest.raises(ReplayError, match="only controller"):
        parse_sets(["rig.motor.transport_delay_ms=12"])
    with pytest.raises(ReplayError, match="expected KEY=VALUE.*a replay takes controller.FIELD=VALUE"):
        parse_sets(["controller.compensation.kp"])
