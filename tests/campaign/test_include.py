"""``include:`` composes campaigns (campaigns/thesis.yaml): steps spliced in order, each carrying
its campaign's rig/controller blocks, references merged, errors naming the included file and line."""

from __future__ import annotations

import pytest

from rtahs.campaign.errors import CampaignError
from rtahs.campaign.plan import load_campaign, plan_runs

FIRST = """\
name: first
rig:
  load_cell: {delay_ms: 2.5}
steps:
  - name: a
    procedure: fake
    params: {mass_kg: 20.0}
reference:
  a: {value: 1}
"""
SECOND = """\
name: second
steps:
  - name: b
    procedure: fake
    grid:
      product: {mass_kg: [10.0, 30.0]}
reference:
  b: {value: 2}
"""


def test_included_steps_come_in_order_with_their_rig_and_references(write_campaign) -> None:
    write_campaign(FIRST, "first.yaml")
    write_campaign(SECOND, "second.yaml")
    path = write_campaign("name: both\ninclude: [first.yaml, second.yaml]\n", "both.yaml")
    campaign = load_campaign(path)
    assert [step.name for step in campaign.spec.steps] == ["a", "b"]
    assert campaign.spec.reference == {"a": {"value": 1}, "b": {"value": 2}}
    runs = plan_runs(campaign)
    assert [(r.step, r.params.mass_kg) for r in runs] == [("a", 20.0), ("b", 10.0), ("b", 30.0)]
    assert runs[0].rig.load_cell.delay_ms == 2.5  # the first campaign's rig block travels with its step
    assert runs[1].rig.load_cell.delay_ms == 2.0  # ...and only with it


def test_an_error_in_an_included_campaign_names_that_file_and_line(write_campaign) -> None:
    write_campaign(FIRST, "first.yaml")
    write_campaign(SECOND.replace("[10.0, 30.0]", "[10.0, -30.0]"), "second.yaml")
    path = write_campaign("name: both\ninclude: [first.yaml, second.yaml]\n", "both.yaml")
    with pytest.raises(CampaignError) as error:
        plan_runs(load_campaign(path))
    message = str(error.value)
    assert message.startswith(f"{path.parent / 'second.yaml'}:6:") or "second.yaml:6:" in message, message
    assert "steps.1.grid.product.mass_kg.1" in message and "-30.0" in message


def test_includes_do_not_nest_and_must_exist(write_campaign) -> None:
    write_campaign(FIRST, "first.yaml")
    write_campaign("name: inner\ninclude: [first.yaml]\n", "inner.yaml")
    outer = write_campaign("name: outer\ninclude: [inner.yaml]\n", "outer.yaml")
    with pytest.raises(CampaignError, match="includes do not nest"):
        load_campaign(outer)
    missing = write_campaign("name: gone\ninclude: [nowhere.yaml]\n", "gone.yaml")
    with pytest.raises(CampaignError, match="no such campaign file"):
        load_campaign(missing)


def test_duplicate_step_names_across_included_campaigns_are_refused(write_campaign) -> None:
    write_campaign(FIRST, "first.yaml")
    write_campaign(FIRST.replace("name: first", "name: again"), "again.yaml")
    path = write_campaign("name: both\ninclude: [first.yaml, again.yaml]\n", "both.yaml")
    with pytest.raises(CampaignError, match="duplicate step name"):
        load_campaign(path)
