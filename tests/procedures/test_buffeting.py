"""The buffeting procedure against the frequency-domain prediction it is checked by
(rtahs.analysis.buffeting).

Oracle: the RMS heave and pitch of the same section, wind and turbulence computed from spectra
alone (Theodorsen's self-excited forces, Sears's admittance, von Karman's spectrum); the issue's
criteria: within 10 %, from records whose RMS has a statistical uncertainty under 3 %, and that
uncertainty's formula borne out by the scatter over repeated seeds.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from rtahs.cli import app
from rtahs.config import RigConfig
from rtahs.procedures.base import PlanError

from .runs import prepare

CAMPAIGN = Path(__file__).parents[2] / "campaigns" / "buffeting.yaml"
GUSTY = RigConfig.model_validate({"tunnel": {"vertical_turbulence": {"intensity": 0.01}}})


def test_the_plan_lets_the_structure_go_at_once_from_rest():
    params, rig, controller, plan = prepare("buffeting", GUSTY, duration_s=100.0, transient_s=10.0)
    assert plan.integrate_dof == (True, True)
    assert not plan.prescribed_target.any() and not plan.applied_force_array().any()
    assert plan.n_ticks * controller.dt_s == pytest.approx(110.0, abs=0.2)
    assert plan.metadata["turbulence_intensity"] == 0.01 and rig.tunnel.wind_speed_m_s == params.wind_speed_m_s


def test_a_tunnel_without_vertical_turbulence_is_refused():
    with pytest.raises(PlanError, match="vertical_turbulence.intensity"):
        prepare("buffeting", RigConfig())


@pytest.mark.slow
def test_rms_response_on_both_rigs_within_10_percent_of_the_prediction(tmp_path):
    """The campaign under --strict: its gates are the issue's (10 %, uncertainty under 3 %, the
    seeds' scatter within three standard errors of the formula)."""
    result = CliRunner().invoke(app, ["campaign", str(CAMPAIGN), "--out", str(tmp_path), "--jobs", "2", "--strict"])
    assert result.exit_code == 0, result.output
    table = pd.read_csv(tmp_path / "buffeting" / "summary" / "buffeting.csv")
    assert set(table["rig"]) == {"conventional", "hybrid"} and len(set(table["wind_speed_m_s"])) >= 2
    for mode in ("heave", "pitch"):
        assert (abs(table[f"rms_{mode}_ratio"] - 1) <= 0.1).all()
        assert (table[f"rms_{mode}_uncertainty_pct"] < 3).all()
    seeds = pd.read_csv(tmp_path / "buffeting" / "summary" / "seeds_seeds.csv")
    assert (seeds["replicates"] >= 20).all() and (seeds[["rms_heave_scatter_z", "rms_pitch_scatter_z"]].abs() <= 3).all().all()
