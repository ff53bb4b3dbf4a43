"""Random draws in a step's grid (``grid.random``): a Monte-Carlo set of runs, deterministic by seed."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from rtahs.campaign.errors import CampaignError
from rtahs.campaign.plan import load_campaign, plan_runs, resolved_document, varied_text

RANDOM = """\
    name: mc
    seed: 11
    steps:
      - name: s
        procedure: fake
        grid:
          product: {mass_kg: [10.0, 20.0]}
          random:
            rig.motor.transport_delay_ms: {normal: [14.0, 1.0]}
            frequency_hz: {uniform: [2.0, 4.0]}
            n: 3
            seed: 7
"""


@pytest.fixture
def plan(write_campaign):
    return lambda text, sets=(): plan_runs(load_campaign(write_campaign(text), sets=sets))


def test_draws_are_numpys_in_the_stated_order(plan):
    """default_rng(seed), key by key in the file's order, each key's n values at once."""
    runs = plan(RANDOM)
    rng = np.random.default_rng(7)
    delays, frequencies = rng.normal(14.0, 1.0, 3), rng.uniform(2.0, 4.0, 3)
    assert len(runs) == 2 * 3
    # the draws are the innermost axis: each mass gets the same three draws
    assert [r.params.mass_kg for r in runs] == [10.0] * 3 + [20.0] * 3
    assert [r.rig.motor.transport_delay_ms for r in runs] == list(delays) * 2
    assert [r.params.frequency_hz for r in runs] == list(frequencies) * 2
    assert runs[1].grid == {"params.mass_kg": 10.0, "rig.motor.transport_delay_ms": delays[1], "params.frequency_hz": frequencies[1]}
    assert f"rig.motor.transport_delay_ms={float(delays[0])!r}" in varied_text(runs[0])  # what validate and --dry-run show


def test_same_seed_same_runs_another_seed_other_values(plan):
    runs = plan(RANDOM)
    assert [r.run_id for r in plan(RANDOM)] == [r.run_id for r in runs]  # resume recognises them
    other = plan(RANDOM.replace("seed: 7", "seed: 8"))
    assert not {r.run_id for r in other} & {r.run_id for r in runs}


def test_a_key_added_after_the_others_leaves_their_values(plan):
    runs = plan(RANDOM)
    more = plan(RANDOM.replace("            n: 3", "            rig.load_cell.noise_n: {uniform: [0.01, 0.03]}\n            n: 3"))
    assert [r.rig.motor.transport_delay_ms for r in more] == [r.rig.motor.transport_delay_ms for r in runs]
    assert [r.params.frequency_hz for r in more] == [r.params.frequency_hz for r in runs]


def test_without_a_seed_the_campaign_seed_draws(plan):
    unseeded = plan(RANDOM.replace("            seed: 7\n", ""))
    assert unseeded[0].rig.motor.transport_delay_ms == np.random.default_rng(11).normal(14.0, 1.0, 3)[0]


def test_a_zero_std_draws_the_mean(plan):
    runs = plan(RANDOM.replace("{normal: [14.0, 1.0]}", "{normal: [14.0, 0]}"))
    assert {r.rig.motor.transport_delay_ms for r in runs} == {14.0}


def test_resolved_document_replans_to_the_same_runs(plan, write_campaign):
    campaign = load_campaign(write_campaign(RANDOM.replace("            seed: 7\n", "")))
    resolved = resolved_document(campaign)
    assert resolved["steps"][0]["grid"]["random"] == {"rig.motor.transport_delay_ms": {"normal": [14.0, 1.0]},
                                                      "params.frequency_hz": {"uniform": [2.0, 4.0]}, "n": 3, "seed": 11}
    assert "frequency_hz" not in resolved["steps"][0]["params"]  # the grid's
    again = plan(yaml.safe_dump(resolved, sort_keys=False))
    assert [r.run_id for r in again] == [r.run_id for r in plan_runs(campaign)]


def test_a_grid_without_random_keeps_its_resolved_document(write_campaign):
    campaign = load_campaign(write_campaign(RANDOM.replace(RANDOM[RANDOM.index("          random:"):], "")))
    assert "random" not in resolved_document(campaign)["steps"][0]["grid"]  # the stored campaign.yaml of older folders


def test_the_draws_count_against_the_run_limit(write_campaign):
    with pytest.raises(CampaignError, match="expands to 2 x 6000 = 12000 runs; a campaign may have at most 10000 runs"):
        load_campaign(write_campaign(RANDOM.replace("n: 3", "n: 6000")))


@pytest.mark.parametrize("entry, location, message", [
    ("{poisson: [1, 2]}", "grid.random.rig.motor.transport_delay_ms.poisson", "unknown distribution 'poisson'; allowed: normal, uniform"),
    ("{normal: [14.0, -1.0]}", "grid.random.rig.motor.transport_delay_ms.normal.1 = -1.0", "the standard deviation must be >= 0"),
    ("{uniform: [3.0, 3.0]}", "grid.random.rig.motor.transport_delay_ms.uniform = [3.0, 3.0]", "[low, high] with low < high"),
    ("{normal: [14.0]}", "grid.random.rig.motor.transport_delay_ms.normal = [14.0]", "two finite numbers [mean, std]"),
    ("[14.0, 1.0]", "grid.random.rig.motor.transport_delay_ms = [14.0, 1.0]", "one distribution: {normal: [mean, std]}, {uniform: [low, high]}"),
    ("{normal: [-50.0, 1.0]}", "grid.random.rig.motor.transport_delay_ms = -49.", "must be >= 0; allowed: [0, 1000] ms"),
])
def test_bad_distributions_are_one_line_at_their_line(write_campaign, entry, location, message):
    text = RANDOM.replace("{normal: [14.0, 1.0]}", entry)
    with pytest.raises(CampaignError) as caught:
        plan_runs(load_campaign(write_campaign(text)))
    line = str(caught.value)
    assert "\n" not in line
    assert f":9: steps.0.{location}" in line, line
    assert line.endswith(message), line


@pytest.mark.parametrize("change, expected", [
    (("n: 3", "n: 0"), ":11: steps.0.grid.random.n = 0: the number of draws: an integer from 1 to 10000"),
    (("            n: 3\n", ""), ":8: steps.0.grid.random: needs n: the number of draws (an integer >= 1)"),
    (("seed: 7", "seed: -1"), ":12: steps.0.grid.random.seed = -1: an integer from 0 to"),
    (("rig.motor.transport_delay_ms", "rig.nothing.k_e"), ":9: steps.0.grid.random.rig.nothing.k_e: unknown field; allowed: kind,"),
    (("frequency_hz: {uniform", "no_such: {uniform"), ":10: steps.0.grid.random.no_such: unknown field; allowed:"),
    (("product: {mass_kg: [10.0, 20.0]}", "product: {frequency_hz: [1.0]}"),
     ":10: steps.0.grid.random.frequency_hz: varies params.frequency_hz again (already varied by product.frequency_hz)"),
])
def test_bad_random_grids_are_refused(write_campaign, change, expected):
    with pytest.raises(CampaignError) as caught:
        plan_runs(load_campaign(write_campaign(RANDOM.replace(*change))))
    assert expected in str(caught.value) and "\n" not in str(caught.value)
