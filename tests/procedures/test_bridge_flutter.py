"""The bridge-flutter procedure: N bridge modes through the section on the hybrid rig, against the
modal p-k analysis (rtahs.analysis.modal_flutter).

Oracle: the modal p-k analysis with Theodorsen's function of the same modes, computed without any
simulation; the criteria of issue 16 part 2: the identified flutter speed within 5 % of it, each
mode's identified damping within 0.2 points of it at three speeds below flutter, and every run
above flutter ending in a recorded safety trip with the model at rest inside the stroke.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

from rtahs import channels as ch
from rtahs.analysis.modal import IdentifiedMode
from rtahs.analysis.flutter import ModalEstimate
from rtahs.cli import app
from rtahs.config import RigConfig
from rtahs.procedures.base import PlanError
from rtahs.procedures.bridge_flutter import DEFAULT_MODES, MODE_COLORS, BridgeFlutterParams, assigned, identified_modes
from rtahs.results.store import read_timeseries

from .runs import prepare

CAMPAIGN = Path(__file__).parents[2] / "campaigns" / "flutter_bridge.yaml"
MODES = [mode.model_dump() for mode in DEFAULT_MODES]


def test_the_plan_maps_the_modes_onto_the_section_and_releases_them_from_their_initial_displacements():
    params, rig, controller, plan = prepare("bridge_flutter", RigConfig())
    phi = np.array([[0.866, 0.0, 0.866], [0.0, 0.866, 0.0]])
    np.testing.assert_array_equal(plan.rig_map, phi)
    assert plan.n_structure == 3 and plan.integrate_dof == (True, True, True)
    segment = plan.segments[0]
    omega = 2 * np.pi * np.array([0.6, 1.5, 1.1])
    mass = np.array([30.0, 0.3, 30.0])
    np.testing.assert_allclose(segment.mass, np.diag(mass), rtol=1e-15)
    np.testing.assert_allclose(segment.stiffness, np.diag(mass * omega**2), rtol=1e-15)
    np.testing.assert_allclose(segment.damping, np.diag(2 * 0.005 * mass * omega), rtol=1e-15)
    q0 = np.array([5e-3, 10e-3, 3e-3])
    release = plan.release_tick
    np.testing.assert_array_equal(plan.initial_position, [0.0, 0.0])
    np.testing.assert_allclose(plan.prescribed_target[release - 1], q0, rtol=1e-15)
    holding = plan.applied_force_array()
    np.testing.assert_allclose(holding[release - 2], segment.stiffness @ q0, rtol=1e-15)  # K q_0 holds the modes there
    assert np.all(holding[release - 1 + round(params.release_s / controller.dt_s):] == 0.0)  # then let go


def test_the_conventional_rig_is_refused_at_validation_in_one_line():
    result = CliRunner().invoke(app, ["validate", str(CAMPAIGN), "--set", "rig.kind=conventional"])
    assert result.exit_code == 2
    assert result.stderr.count("\n") == 1 and "cannot be a structure of 3 modes mapped onto the section" in result.stderr, result.stderr


def test_initial_modal_displacements_beyond_the_stroke_are_refused():
    modes = [dict(mode, initial_mm=30.0) for mode in MODES]  # heave 0.866 (30 + 30) mm: past the 40 mm stroke
    with pytest.raises(PlanError, match="params.modes.*stroke"):
        prepare("bridge_flutter", RigConfig(), modes=modes)


@pytest.mark.parametrize("modes, message", [
    ([dict(MODES[0], heave_m_per_m=0.0)], "heave_m_per_m and pitch_rad_per_m are both 0"),
    ([dict(MODES[0], mass_kg=0.0)], "mass_kg"),
    ([dict(MODES[0], frequency_hz=-1.0)], "frequency_hz"),
    ([MODES[0]] * 2, "each mode needs its own name"),
    ([dict(MODES[0], name=f"m{k}") for k in range(ch.N_STRUCTURE_MAX + 1)], f"at most {ch.N_STRUCTURE_MAX} items"),
    ([], "at least 1 item"),
])
def test_modes_that_cannot_be_are_refused(modes, message):
    with pytest.raises(ValidationError, match=message):
        BridgeFlutterParams.model_validate({"modes": modes})


def test_every_mode_the_controller_can_hold_has_its_colour():
    assert len(MODE_COLORS) == len(set(MODE_COLORS)) == ch.N_STRUCTURE_MAX


def _decay(modes: list[tuple[float, float, tuple[float, float]]], dt_s: float, n: int) -> np.ndarray:
    """Heave and pitch of free modes (frequency Hz, damping ratio, (heave, pitch) shape)."""
    t = np.arange(n) * dt_s
    out = np.zeros((n, 2))
    for k, (f, zeta, shape) in enumerate(modes):
        w = 2 * np.pi * f
        out += np.outer(np.exp(-zeta * w * t) * np.cos(w * np.sqrt(1 - zeta**2) * t + k), shape)
    return out


def test_era_finds_three_modes_in_heave_and_pitch_and_assigns_them_to_their_branches():
    truth = [(0.6, 0.02, (0.9, 0.0)), (1.3, 0.01, (0.0, 0.01)), (1.1, 0.03, (0.6, 0.0))]  # two vertical modes, both in heave
    branches = [ModalEstimate(10.0, 0.61, 0.02), ModalEstimate(10.0, 1.28, 0.01), ModalEstimate(10.0, 1.09, 0.03)]
    found = identified_modes(_decay(truth, 0.01, 1500), 0.01, branches)
    for mode, (f, zeta, _) in zip(found, truth):
        assert mode.frequency_hz == pytest.approx(f, rel=1e-6)
        assert mode.damping_ratio == pytest.approx(zeta, rel=1e-5)


def test_a_mode_missing_from_the_record_leaves_its_branch_empty():
    branches = [ModalEstimate(16.0, 0.61, 0.5), ModalEstimate(16.0, 1.19, -0.02), ModalEstimate(16.0, 1.04, 0.3)]
    found = identified_modes(_decay([(1.19, -0.02, (0.0, 0.01)), (0.6, 0.02, (1.0, 0.0))], 0.01, 1500), 0.01, branches)
    assert found[0].frequency_hz == pytest.approx(0.6, rel=1e-6) and found[1].frequency_hz == pytest.approx(1.19, rel=1e-6)
    assert found[2] is None


def test_the_assignment_is_the_least_total_frequency_difference():
    def mode(f: float) -> IdentifiedMode:
        return IdentifiedMode(f, 0.01, (1.0,))
    branches = [ModalEstimate(1.0, f, 0.01) for f in (1.0, 1.2)]
    assert [m.frequency_hz for m in assigned([mode(1.15), mode(1.25)], branches)] == [1.15, 1.25]  # not both to the nearer 1.2
    assert [m and m.frequency_hz for m in assigned([mode(1.19)], branches)] == [None, 1.19]


@pytest.mark.slow
def test_three_bridge_modes_flutter_where_the_modal_analysis_says_and_trip_above_it(tmp_path):
    """A shortened sweep: the campaign's gates under --strict (flutter speed within 5 %, every
    mode's damping within 0.2 points at 4, 6 and 8 m/s), then the trips above flutter."""
    speeds = "[4.0, 6.0, 8.0, 13.0, 14.0, 14.5, 15.0, 16.0, 17.0]"
    result = CliRunner().invoke(app, ["campaign", str(CAMPAIGN), "--out", str(tmp_path), "--jobs", "2", "--strict",
                                      "--set", f"steps.0.grid.product.wind_speed_m_s={speeds}"])
    assert result.exit_code == 0, result.output
    folder = tmp_path / "flutter_bridge"
    flutter = pd.read_csv(folder / "summary" / "flutter_bridge_flutter.csv").iloc[0]
    analytic = flutter["flutter_speed_analytic_m_s"]
    assert 14.0 < analytic < 14.6 and flutter["flutter_mode_analytic"] == "torsion_1"
    assert abs(flutter["flutter_speed_m_s"] / analytic - 1) <= 0.05 and flutter["flutter_mode"] == "torsion_1"
    runs = pd.read_csv(folder / "summary" / "flutter_bridge.csv").set_index("wind_speed_m_s")
    for speed in (4.0, 6.0, 8.0):
        for mode in DEFAULT_MODES:
            assert abs(runs.loc[speed, f"damping_{mode.name}_mode_pct"] - runs.loc[speed, f"damping_{mode.name}_analytic_pct"]) <= 0.2
    stroke_m = RigConfig().motor.stroke_mm * 1e-3
    arm_m = RigConfig().specimen.support_arm_m
    for run_json in (folder / "runs").glob("*/run.json"):
        run = json.loads(run_json.read_text())
        assert run["status"] in ("finished", "aborted"), run["reason"]  # never failed
        series = read_timeseries(run_json.parent / "timeseries.parquet")
        assert np.nanmax(np.abs(series["measured_heave_m"]) + arm_m * np.abs(series["measured_pitch_rad"])) <= stroke_m
        if run["params"]["wind_speed_m_s"] >= 1.03 * analytic:  # growing fast enough to reach a limit within the record
            assert run["status"] == "aborted" and run["safety_events"], run["params"]
            assert abs(series["measured_heave_m"][-1]) < 1e-3 and abs(series["measured_pitch_rad"][-1]) < 1e-2  # at rest
        else:
            assert run["status"] == "finished", run["params"]
