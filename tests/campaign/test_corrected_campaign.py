"""campaigns/free_vibration_corrected.yaml, cut to its lightest cell: the calibration finds a
skew and a mass the campaign never states, and the corrected case meets its target damping."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from rtahs.cli import app

PROJECT = Path(__file__).resolve().parents[2]
CAMPAIGN = PROJECT / "campaigns" / "free_vibration_corrected.yaml"
ONE_CELL = ["--set", "steps.1.grid.product.mass_kg=[15.0]", "--set", "steps.1.grid.product.damping_pct=[0.2]",
            "--set", "steps.1.grid.zip.frequency_hz=[3.0]", "--set", "steps.1.grid.zip.initial_displacement_mm=[10.0]",
            "--set", "steps.1.replicates=1"]


@pytest.mark.slow
def test_a_two_millisecond_skew_and_a_heavier_specimen_are_found_and_corrected(tmp_path):
    """Load cell 3 ms (skew 2 ms, twice the thesis's) and the specimen 5 % heavier: uncorrected,
    Eq. 4.7 would add ~0.4 points at 15 kg and 3 Hz; corrected, the case is within 0.02 of 0.2 %."""
    args = ["campaign", str(CAMPAIGN), "--out", str(tmp_path), "--procedures", str(PROJECT / "procedures"), *ONE_CELL,
            "--set", "rig.load_cell.delay_ms=3.0", "--set", "rig.specimen.mass_kg=3.1227"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "pass     free_vibration/damping" in result.stdout
    out = tmp_path / "free_vibration_corrected"
    calibration = pd.read_csv(out / "summary" / "calibration.csv").iloc[0]
    assert abs(calibration["skew_ms"] - 2.0) <= 0.05 and abs(calibration["mass_kg"] / 3.1227 - 1) <= 0.005
    case = pd.read_csv(out / "summary" / "free_vibration.csv").iloc[0]
    assert abs(case["damping_measured_pct"] - 0.2) <= 0.02, case
    report = (out / "report" / "report.md").read_text()
    assert "Table 4.1 corrected" in report and "0.36 uncorrected" in report  # the thesis's 15 kg, 3 Hz, 0.2 % cell beside ours
