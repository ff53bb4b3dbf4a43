"""A golden run made again on this machine: the replay's exactness is a promise within one machine."""

from __future__ import annotations

import pytest

from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.one_run import execute_run
from rtahs.recordings import CAMPAIGN_FILE, provenance

from .golden import GOLDEN


@pytest.fixture(scope="module")
def fresh_sweep(tmp_path_factory):
    """The golden ``sine_sweep`` run (Improved AIC) executed and stored here, in a fresh folder."""
    (run,) = [r for r in plan_runs(load_campaign(GOLDEN / CAMPAIGN_FILE)) if r.step == "sine_sweep"]
    folder = tmp_path_factory.mktemp("fresh") / "sine_sweep"
    execute_run(run, folder, realtime=False, provenance=provenance())
    return folder
