"""The flutter procedure against the frequency-domain analysis it is checked by (rtahs.analysis.flutter).

Oracle: the p-k analysis with Theodorsen's function of the same section, computed without any
simulation; the issue's criteria: the identified flutter speed within 3 % of it on the conventional
rig and within 5 % on the hybrid rig, and every run well above it ending in a recorded trip with
the model at rest inside the stroke.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from rtahs.cli import app
from rtahs.config import RigConfig
from rtahs.procedures.base import PlanError
from rtahs.results.store import read_timeseries

from .runs import prepare

CAMPAIGN = Path(__file__).parents[2] / "campaigns" / "flutter.yaml"


def test_the_plan_releases_both_degrees_of_freedom_from_rest_at_the_initial_position():
    params, rig, controller, plan = prepare("flutter", RigConfig(), initial_heave_mm=4.0, initial_pitch_deg=1.0)
    release = plan.release_tick
    assert plan.integrate_dof == (True, True)
    assert plan.prescribed_target[0] == pytest.approx([0.0, 0.0])
    assert plan.prescribed_target[release - 1] == pytest.approx([4e-3, np.radians(1.0)])
    holding = plan.applied_force_array()
    stiffness = plan.segments[0].stiffness
    assert holding[release - 2] == pytest.approx(stiffness @ [4e-3, np.radians(1.0)])  # K x_0 holds it there
    assert np.all(holding[release - 1 + round(params.release_s / controller.dt_s):] == 0.0)  # then let go


def test_an_initial_position_beyond_the_stroke_is_refused():
    with pytest.raises(PlanError, match="stroke"):
        prepare("flutter", RigConfig(), initial_heave_mm=39.0, initial_pitch_deg=10.0)


@pytest.mark.slow
def test_flutter_speed_on_both_rigs_and_trips_above_it(tmp_path):
    """A shortened sweep around the flutter speed: the campaign's own gates (3 % conventional,
    5 % hybrid) and the trips above it."""
    speeds = "[12.0, 15.0, 16.0, 16.5, 17.0, 18.0]"
    result = CliRunner().invoke(app, ["campaign", str(CAMPAIGN), "--out", str(tmp_path), "--jobs", "2", "--strict",
                                      "--set", f"steps.0.grid.product.wind_speed_m_s={speeds}"])
    assert result.exit_code == 0, result.output  # --strict: both flutter-speed gates pass; a trip above flutter is a result
    again = CliRunner().invoke(app, ["campaign", str(CAMPAIGN), "--out", str(tmp_path), "--jobs", "2",
                                     "--set", f"steps.0.grid.product.wind_speed_m_s={speeds}"])
    assert again.exit_code == 0 and "(12 kept from before" in again.output, again.output  # resume keeps the tripped runs too
    assert f"{sum(1 for p in (tmp_path / 'flutter' / 'runs').glob('*/run.json') if json.loads(p.read_text())['status'] == 'aborted')} aborted" \
        in again.output  # and counts them as they ended, not as finished
    folder = tmp_path / "flutter"
    table = pd.read_csv(folder / "summary" / "flutter_flutter.csv").set_index("rig")
    analytic = table["flutter_speed_analytic_m_s"].iloc[0]
    assert 15.5 < analytic < 16.5
    assert abs(table.loc["conventional", "flutter_speed_m_s"] / analytic - 1) <= 0.03
    assert abs(table.loc["hybrid", "flutter_speed_m_s"] / table.loc["conventional", "flutter_speed_m_s"] - 1) <= 0.05
    stroke_m = RigConfig().motor.stroke_mm * 1e-3
    for run_json in (folder / "runs").glob("*/run.json"):
        run = json.loads(run_json.read_text())
        assert run["status"] in ("finished", "aborted"), run["reason"]  # never failed
        series = read_timeseries(run_json.parent / "timeseries.parquet")
        reach = np.abs(series["measured_heave_m"]) + RigConfig().specimen.support_arm_m * np.abs(series["measured_pitch_rad"])
        assert np.nanmax(reach) <= stroke_m
        if run["params"]["wind_speed_m_s"] >= 1.03 * analytic:  # growing fast enough to reach a limit within the record
            assert run["status"] == "aborted" and run["safety_events"], run["params"]
            assert abs(series["measured_heave_m"][-1]) < 1e-3 and abs(series["measured_pitch_rad"][-1]) < 1e-2  # at rest
