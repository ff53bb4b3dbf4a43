from pathlib import Path

import pytest

from rtahs.campaign.errors import NO_VALUE, CampaignError
from rtahs.campaign.loader import Document, find_campaign, load_document, parse_document

TEXT = """\
# a comment
name: x
steps:
  - name: a
    params:
      mass_kg: -3.0
      list: [1, 2]
  - name: b
    grid:
      product:
        rig.tunnel.wind_speed_m_s:
          - 1.0
          - 2.0
"""


def test_lines_of_every_path():
    doc = parse_document(TEXT, "c.yaml")
    assert doc.data["steps"][0]["params"]["mass_kg"] == -3.0
    assert doc.lines["name"] == 2
    assert doc.lines["steps"] == 3
    assert doc.lines["steps.0"] == 4
    assert doc.lines["steps.0.params.mass_kg"] == 6
    assert doc.lines["steps.0.params.list.1"] == 7
    assert doc.lines["steps.1.grid.product.rig.tunnel.wind_speed_m_s.1"] == 13


def test_locate_falls_back_to_nearest_parent():
    doc = parse_document(TEXT, "c.yaml")
    location = doc.locate("steps.0.params.duration_s")
    assert (location.file, location.line, location.field) == ("c.yaml", 5, "steps.0.params.duration_s")


def test_locate_prefers_set_overrides():
    doc = Document("c.yaml", {}, {"": 1, "rig": 2}, {"rig.motr.x": "rig.motr.x=1", "seed": "seed=3"})
    assert doc.locate("rig.motr").entry == "rig.motr.x=1"
    assert doc.locate("rig.motr.x.y").file == "--set"
    assert doc.locate("rig").line == 2
    assert doc.locate("seed").entry == "seed=3"


def test_error_format():
    error = CampaignError("campaigns/x.yaml", 12, "steps.0.params.mass_kg", -3.0, "must be > 0")
    assert str(error) == "campaigns/x.yaml:12: steps.0.params.mass_kg = -3.0: must be > 0"
    error = CampaignError("--set", None, "rig.motr", NO_VALUE, "unknown field; allowed: kind", entry="rig.motr.x=1")
    assert str(error) == "--set rig.motr.x=1: rig.motr: unknown field; allowed: kind"
    assert "\n" not in str(CampaignError("f", None, "a", "x\ny" * 100, "bad"))


@pytest.mark.parametrize("text, line, message", [
    ("name: x\n  bad: indent\n", 2, "invalid YAML"),
    ("a: [1, 2\nb: 3\n", 2, "invalid YAML"),
    ("a: 1\na: 2\n", 2, "a: duplicate key"),
    ("a: &x [*x]\n", 1, "a.0: recursive alias"),
    ("a: !!python/object:os.system x\n", 1, "invalid YAML"),
    ("? [1, 2]\n: 3\n", 1, "mapping keys must be plain scalars"),
])
def test_broken_yaml_names_the_line(text, line, message):
    with pytest.raises(CampaignError) as caught:
        parse_document(text, "b.yaml")
    assert caught.value.line == line
    assert message in str(caught.value)
    assert str(caught.value).startswith(f"b.yaml:{line}: ")


def test_merge_keys_and_empty_document():
    doc = parse_document("base: &b {x: 1}\nc:\n  <<: *b\n  y: 2\n", "m.yaml")
    assert doc.data["c"] == {"x": 1, "y": 2}
    assert parse_document("", "e.yaml").data is None


def test_find_campaign_looks_in_campaigns(project):
    (project / "campaigns" / "sweep.yaml").write_text("name: s\n")
    assert find_campaign("sweep.yaml") == Path("campaigns/sweep.yaml")
    assert find_campaign("sweep") == Path("campaigns/sweep.yaml")
    assert find_campaign("campaigns/sweep.yaml") == Path("campaigns/sweep.yaml")
    with pytest.raises(CampaignError, match="no such campaign file"):
        find_campaign("missing.yaml")


def test_unreadable_file(project):
    (project / "bin.yaml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(CampaignError, match="not UTF-8"):
        load_document(Path("bin.yaml"))
