"""The golden runs' stored inputs are what their campaign plans today.

A replay uses the controller configuration stored in run.json, so a changed default (a
compensator gain in ``rtahs.config``, a protocol default in ``procedures/*.yaml``) does not show
in the replay itself: it shows here, naming the field, the stored value and today's.
"""

from __future__ import annotations

from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.definitions import BUILTIN_PROCEDURES
from rtahs.recordings import CAMPAIGN, CAMPAIGN_FILE

from .golden import GOLDEN, RECORDS, flat


def test_the_stored_inputs_are_those_the_golden_campaign_plans_today():
    assert (GOLDEN / CAMPAIGN_FILE).read_text() == CAMPAIGN, "campaign.yaml is stale: run `make recordings`"
    runs = plan_runs(load_campaign(GOLDEN / CAMPAIGN_FILE, procedures_dir=BUILTIN_PROCEDURES))
    assert sorted(run.step for run in runs) == sorted(RECORDS)
    changed = []
    for run in runs:
        today = {"procedure": run.procedure, "seed": run.seed, "params": run.params.model_dump(mode="json"),
                 "rig": run.rig.model_dump(mode="json"), "controller": run.controller.model_dump(mode="json")}
        stored = {key: RECORDS[run.step][key] for key in today}
        now, then = flat(today), flat(stored)
        changed += [f"{run.step}: {key}: recorded {then.get(key, '<absent>')!r}, today {now.get(key, '<absent>')!r}"
                    for key in dict.fromkeys([*then, *now]) if then.get(key, "<absent>") != now.get(key, "<absent>")]
    assert not changed, ("the golden runs were made with other inputs than the campaign gives today "
                         "(regenerate with `make recordings` if intended):\n  " + "\n  ".join(changed))
