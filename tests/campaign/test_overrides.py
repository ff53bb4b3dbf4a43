import pytest

from rtahs.campaign.errors import CampaignError
from rtahs.campaign.loader import parse_document
from rtahs.campaign.overrides import apply_overrides
from rtahs.campaign.plan import load_campaign, plan_runs

DOC = """\
name: x
steps:
  - name: sweep
    params: {duration_s: 1.0}
    grid:
      product:
        rig.tunnel.wind_speed_m_s: [1.0]
  - name: other
"""


def applied(*entries):
    return apply_overrides(parse_document(DOC, "c.yaml"), entries)


def test_values_are_yaml_and_paths_reach_lists_by_index_or_name():
    doc = applied("steps.0.params.duration_s=20", "steps.sweep.params.mass_kg=1.5", "steps.other.params.on=true",
                  "steps.1.params.list=[1, 2]", "steps.1.params.method=none", "rig.motor.stroke_mm=30")
    assert doc.data["steps"][0]["params"] == {"duration_s": 20, "mass_kg": 1.5}
    assert doc.data["steps"][1]["params"] == {"on": True, "list": [1, 2], "method": "none"}
    assert doc.data["rig"] == {"motor": {"stroke_mm": 30}}
    assert doc.overrides["steps.0.params.mass_kg"] == "steps.sweep.params.mass_kg=1.5"
    assert parse_document(DOC, "c.yaml").data["steps"][0]["params"] == {"duration_s": 1.0}  # the original is untouched


def test_dotted_keys_that_exist_are_one_key():
    doc = applied("steps.0.grid.product.rig.tunnel.wind_speed_m_s=[1, 2]")
    assert doc.data["steps"][0]["grid"]["product"] == {"rig.tunnel.wind_speed_m_s": [1, 2]}


def test_a_later_set_replaces_an_earlier_one_below_it():
    doc = applied("rig.motor.stroke_mm=30", "rig.motor={bandwidth_hz: 20}")
    assert doc.data["rig"] == {"motor": {"bandwidth_hz": 20}}
    assert dict(doc.overrides) == {"rig.motor": "rig.motor={bandwidth_hz: 20}"}


@pytest.mark.parametrize("entry, expected", [
    ("steps.5.params.x=1", "--set steps.5.params.x=1: steps.5: index out of range (the list has 2 items)"),
    ("steps.nope.params.x=1", "--set steps.nope.params.x=1: steps.nope: no item named 'nope'; names: sweep, other"),
    ("name.first=1", "--set name.first=1: name: cannot set inside a string"),
    ("justakey", "--set justakey: expected KEY=VALUE"),
    ("a..b=1", "--set a..b=1: expected KEY=VALUE"),
    ("=1", "--set =1: expected KEY=VALUE"),
    ("seed=[1, 2", "--set seed=[1, 2: seed: invalid YAML value"),
])
def test_bad_paths(entry, expected):
    with pytest.raises(CampaignError) as caught:
        applied(entry)
    assert str(caught.value).startswith(expected)
    assert caught.value.file == "--set"


def test_unknown_fields_are_reported_at_the_set(project, write_campaign, basic):
    path = write_campaign(basic)
    with pytest.raises(CampaignError) as caught:
        plan_runs(load_campaign(path, sets=["rig.motr.x=1"]))
    assert str(caught.value).startswith("--set rig.motr.x=1: rig.motr: unknown field; allowed: kind, motor, load_cell,")
    with pytest.raises(CampaignError, match=r"^--set steps.free.params.damping_pct=-2: steps.0.params.damping_pct = -2: must be >= 0 %$"):
        plan_runs(load_campaign(path, sets=["steps.free.params.damping_pct=-2"]))
    with pytest.raises(CampaignError, match=r"^--set steps.0.params.mass_kg=-2: steps.0.params.mass_kg = -2: must be > 0 kg$"):
        plan_runs(load_campaign(path, sets=["steps.0.grid={}", "steps.0.params.mass_kg=-2"]))


def test_set_changes_the_runs(project, write_campaign, basic):
    path = write_campaign(basic)
    runs = plan_runs(load_campaign(path, sets=["steps.free.params.duration_s=0.2", "steps.0.grid.product.mass_kg=[5]"]))
    assert [r.params.mass_kg for r in runs[:2]] == [5.0, 5.0]
    assert runs[0].params.duration_s == 0.2
    assert len(runs) == 3
