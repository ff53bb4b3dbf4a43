"""The thesis campaigns' gates on the simulated rig (shortened runs where the physics allows):
``--strict`` exits 0 where the rig is the thesis's and 1 where a slower motor breaks Fig 3.6."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from rtahs.acceptance import FAIL, PASS
from rtahs.cli import app
from rtahs.report.gates import folder_gates

REPO = Path(__file__).resolve().parents[2]
SWEEP_SHORT = ["--set", "steps.0.params.segment_s=6", "--set", "steps.0.params.settle_s=2"]
runner = CliRunner()


def strict(name: str, out: Path, *sets: str) -> int:
    result = runner.invoke(app, ["campaign", str(REPO / "campaigns" / f"{name}.yaml"), "--out", str(out), "--strict", *sets])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    return result.exit_code


def test_the_sine_sweeps_gates_pass_on_the_thesiss_rig(tmp_path):
    assert strict("sine_sweep", tmp_path, *SWEEP_SHORT) == 0
    assert {g.gate.name: g.verdict for g in folder_gates(tmp_path / "sine_sweep")} == {
        "nrms_compensated": PASS, "delay_compensated": PASS, "magnitude_compensated": PASS, "delay_uncompensated": PASS}


def test_a_30_ms_motor_without_compensation_fails_fig_3_6_and_strict_says_so(tmp_path):
    uncompensated = [*SWEEP_SHORT, "--set", "rig.motor.transport_delay_ms=30", "--set", "steps.0.grid.product.compensation=[none]"]
    assert strict("sine_sweep", tmp_path, *uncompensated) == 1
    gate = next(g for g in folder_gates(tmp_path / "sine_sweep") if g.gate.name == "delay_uncompensated")
    assert gate.verdict == FAIL and gate.checks[0].value > 30.0  # 30 ms of transport delay and the drivers' lag
    result = runner.invoke(app, ["report", str(tmp_path / "sine_sweep")])
    assert result.exit_code == 0 and "fail     sweep/delay_uncompensated" in result.stdout  # no --strict: exit codes unchanged
