"""Whatever a user writes, the front end answers with a CampaignError or a valid plan, never a crash."""

import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from rtahs.campaign.errors import CampaignError
from rtahs.campaign.loader import parse_document
from rtahs.campaign.overrides import apply_overrides
from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.schema import validate_campaign

WORDS = ["name", "seed", "steps", "rig", "controller", "params", "grid", "product", "zip", "procedure", "replicates",
         "reference", "motor", "stroke_mm", "specimen", "mass_kg", "frequency_hz", "initial_mm", "duration_s",
         "compensation", "method", "rig.motor.stroke_mm", "params.mass_kg", "fake", "s", ""]
keys = st.sampled_from(WORDS) | st.text(max_size=6)
scalars = (st.none() | st.booleans() | st.integers(-10, 300) | st.floats(allow_nan=True, allow_infinity=True)
           | st.sampled_from(WORDS) | st.text(max_size=8))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=4), max_leaves=12)
mappings = st.dictionaries(keys, values, max_size=4)
set_entries = st.lists(st.from_regex(r"[a-z0-9_.]{0,16}=[a-z0-9_\[\], .-]{0,8}", fullmatch=True), max_size=3)
FIELDS = ["mass_kg", "frequency_hz", "initial_mm", "duration_s", "replicate", "params.damping_pct", "rig.motor.stroke_mm",
          "controller.compensation.method", "controller.dt_s", "motor", "x"]
inputs = st.dictionaries(st.sampled_from(FIELDS) | keys, scalars | values, max_size=3)
grids = st.dictionaries(st.sampled_from(FIELDS), st.lists(scalars, min_size=1, max_size=3), max_size=2)
steps = st.fixed_dictionaries(
    {"name": st.sampled_from(["s", "t"]), "procedure": st.sampled_from(["fake"] * 4 + ["plain", "nope"])},
    optional={"params": inputs, "rig": inputs, "controller": inputs, "replicates": st.sampled_from([1, 1, 2, 3, 0]),
              "grid": st.fixed_dictionaries({}, optional={"product": grids, "zip": grids})},
)
campaigns = st.fixed_dictionaries(
    {"name": st.sampled_from(["h"] * 9 + ["h h"]), "steps": st.lists(steps, min_size=1, max_size=2)},
    optional={"seed": st.integers(0, 2**40) | values, "rig": inputs, "controller": inputs, "reference": values, "extra": values},
)
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(st.one_of(values.map(lambda v: yaml.safe_dump(v)), st.text(max_size=60)), set_entries)
def test_any_document_gives_a_campaign_or_a_campaign_error(text, entries):
    try:
        validate_campaign(apply_overrides(parse_document(text, "fuzz.yaml"), entries))
    except CampaignError as error:
        assert "\n" not in str(error)


@FUZZ
@given(campaigns, set_entries)
@example({"name": "h", "steps": [{"name": "s", "procedure": "fake", "params": {"\n": None}}]}, [])  # a newline in a key
def test_near_valid_campaigns_plan_or_fail_with_a_campaign_error(procedures_dir, campaign, entries):
    with tempfile.TemporaryDirectory() as root:
        path = Path(root) / "c.yaml"
        path.write_text(yaml.safe_dump(campaign))
        try:
            plan_runs(load_campaign(path, sets=entries, procedures_dir=procedures_dir))
        except CampaignError as error:
            assert "\n" not in str(error)
