"""``rtahs replay RUN_DIR [--check] [--compensation METHOD] [--set controller.x=y]`` (replay_command)."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest
import typer
from typer.testing import CliRunner

from rtahs.replay.command import replay_command

from .golden import CONVENTIONAL, GOLDEN

app = typer.Typer()
app.command("replay")(replay_command)


@app.callback()
def _group() -> None:
    """Makes ``replay`` a subcommand, as in the rtahs app."""


runner = CliRunner()


@pytest.fixture
def sweep_copy(tmp_path):
    """A copy of the golden sine sweep: comparisons are written inside the run folder."""
    return shutil.copytree(GOLDEN / "sine_sweep", tmp_path / "sine_sweep")


def test_check_on_a_run_recorded_here_exits_0_and_prints_a_largest_difference_of_0(fresh_sweep):
    result = runner.invoke(app, ["replay", str(fresh_sweep), "--check"])
    assert result.exit_code == 0, result.output
    assert "largest difference: 0\n" in result.stdout
    assert "replay identical to the recording" in result.stdout
    for channel in ("target_heave_m", "command_heave_m", "alpha_heave", "gain_heave", "status"):
        assert channel in result.stdout
    assert not (fresh_sweep / "replay").exists()  # a plain check writes nothing


def test_check_with_a_changed_gain_exits_1_naming_the_first_differing_channel(sweep_copy):
    result = runner.invoke(app, ["replay", str(sweep_copy), "--check", "--set", "controller.compensation.kp=0.404"])
    assert result.exit_code == 1, result.output
    assert "first at tick" in result.stdout and "in command_heave_m:" in result.stdout
    assert "largest difference: 0\n" not in result.stdout


def test_another_compensator_writes_an_open_loop_comparison(sweep_copy):
    result = runner.invoke(app, ["replay", str(sweep_copy), "--compensation", "none"])
    assert result.exit_code == 0, result.output
    folder = sweep_copy / "replay" / "compensation.method-none"
    assert str(folder) in result.stdout.replace("\n", "")
    table = pd.read_parquet(folder / "comparison.parquet")
    assert {"tick", "recorded_command_heave_m", "replayed_command_heave_m", "recorded_target_heave_m",
            "replayed_target_heave_m"} <= set(table.columns)
    assert len(table) == 2500
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["closed_loop"] is False and "does not respond" in summary["note"]
    assert summary["changed"] == {"compensation.method": {"recorded": "improved_aic", "replayed": "none"}}
    heave = summary["dof"]["heave"]
    # uncompensated, the pure-delay model of the rig predicts the ~18 ms delay's error (2 |sin(pi f tau)|: 22-34 % at 2-3 Hz)
    assert 17.0 < heave["rig_delay_ms"] < 19.0
    assert heave["rig_model_nrms_pct"] < 1.0
    assert 20.0 < heave["tracking_nrms_pct_predicted_replayed"] < 35.0
    assert heave["tracking_nrms_pct_predicted_recorded"] < 2.0
    assert heave["target_max_abs_difference"] == 0.0  # no force feedback: the target is the same
    assert summary["dof"]["pitch"]["command_nrms_pct"] is None  # pitch never moved


def test_a_bad_run_dir_exits_2_with_one_line(tmp_path):
    result = runner.invoke(app, ["replay", str(tmp_path / "nowhere"), "--check"])
    assert result.exit_code == 2
    assert result.stderr.strip().count("\n") == 0 and "no such run folder" in result.stderr
    assert result.stdout == ""


def test_a_conventional_run_exits_2_with_the_reason():
    result = runner.invoke(app, ["replay", str(CONVENTIONAL[0]), "--check"])
    assert result.exit_code == 2
    assert "no controller to replay" in result.stderr and result.stderr.strip().count("\n") == 0


def test_an_unknown_compensation_method_exits_2(sweep_copy):
    result = runner.invoke(app, ["replay", str(sweep_copy), "--compensation", "smith"])
    assert result.exit_code == 2
    assert "controller.compensation.method = 'smith': must be one of" in result.stderr
    assert not (sweep_copy / "replay").exists()
