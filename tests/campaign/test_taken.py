"""Results passed between steps (``{from: step.metric}``): planned once the earlier run is stored,
shown by --dry-run and validate while pending, part of the dependent runs' identity."""

from __future__ import annotations

import json
import re

import pytest
from typer.testing import CliRunner

from rtahs.campaign.errors import CampaignError
from rtahs.campaign.plan import Result, load_campaign, plan_campaign
from rtahs.campaign.stages import plan_stored
from rtahs.cli import app
from rtahs.results.layout import RUN_JSON

from rtahs.procedures import registry

runner = CliRunner()

CHAIN = """\
    name: chain
    seed: 3
    steps:
      - name: first
        procedure: plain
        params: {initial_mm: 4.0}
      - name: second
        procedure: fake
        params:
          initial_mm: {from: first.peak_mm}
        grid:
          product:
            mass_kg: [10.0, 20.0]
"""


@pytest.fixture(autouse=True)
def peak_is_a_metric(fake_procedures: None, monkeypatch: pytest.MonkeyPatch) -> None:
    """The fake procedures give ``peak_mm`` (their initial displacement) to later steps."""
    monkeypatch.setattr(type(registry.PROCEDURES["plain"]), "METRICS", ("peak_mm",))


def stored_json(out, run_id: str) -> dict:
    return json.loads((out / "runs" / run_id / RUN_JSON).read_text())


def campaign(args: list[str]):
    result = runner.invoke(app, ["campaign", *args])
    return result, result.stdout


def test_a_later_step_waits_then_takes_the_stored_metric(write_campaign):
    path = write_campaign(CHAIN)
    dry, text = campaign([str(path), "--dry-run"])
    assert dry.exit_code == 0, dry.output
    first_id = plan_campaign(load_campaign(path)).runs[0].run_id
    assert f"waiting  second [2 runs]  params.initial_mm from first.peak_mm: waits for first [0] {first_id} (run (new inputs))" in text
    assert text.strip().endswith("1 run (new inputs), 2 waiting")
    ran, text = campaign([str(path)])
    assert ran.exit_code == 0, ran.output
    out = path.parent.parent / "results" / "chain"
    peak = stored_json(out, first_id)["metrics"]["peak_mm"]
    assert peak == pytest.approx(4.0, abs=1e-3)  # the fake's peak is its initial displacement (float32)
    again, text = campaign([str(path), "--dry-run"])
    seconds = [line for line in text.splitlines() if " second [" in line]
    assert len(seconds) == 2 and all(line.lstrip().startswith("keep") and f"initial_mm={peak!r} (from first.peak_mm)" in line for line in seconds)
    second_ids = [re.search(r"second \[\d\] ([0-9a-f]{16})", line)[1] for line in seconds]
    assert all(stored_json(out, run_id)["params"]["initial_mm"] == peak for run_id in second_ids)


def test_a_changed_result_changes_the_dependent_runs_and_they_run_again(write_campaign):
    path = write_campaign(CHAIN)
    assert campaign([str(path)])[0].exit_code == 0
    before = {run.run_id for run in plan_campaign(load_campaign(path), lambda run: Result({"peak_mm": 4.0})).runs}
    moved, text = campaign([str(path), "--set", "steps.0.params.initial_mm=6.0", "--dry-run"])
    assert moved.exit_code == 0 and "waiting  second [2 runs]" in text and "run (new inputs)  first [0]" in text
    ran, text = campaign([str(path), "--set", "steps.0.params.initial_mm=6.0"])
    assert ran.exit_code == 0, ran.output
    assert "chain: 3 finished (0 kept from before)" in text  # the first session's run is not counted as kept by the second
    out = path.parent.parent / "results" / "chain"
    after = load_campaign(path, sets=["steps.0.params.initial_mm=6.0"])
    planned = plan_stored(after, out)
    assert not planned.waiting
    seconds = [run for run in planned.runs if run.step == "second"]
    assert {run.run_id for run in seconds}.isdisjoint(before)
    assert all(run.params.initial_mm == pytest.approx(6.0, abs=1e-3) for run in seconds)


def test_identity_follows_the_value(write_campaign):
    spec = load_campaign(write_campaign(CHAIN))
    ids = {value: [run.run_id for run in plan_campaign(spec, lambda run, v=value: Result({"peak_mm": v})).runs[1:]] for value in (4.0, 4.5)}
    assert ids[4.0] != ids[4.5] and len(set(ids[4.0])) == 2
    assert ids[4.0] == [run.run_id for run in plan_campaign(spec, lambda run: Result({"peak_mm": 4.0})).runs[1:]]
    waiting = plan_campaign(spec)
    assert [run.step for run in waiting.runs] == ["first"] and [run.step for run in waiting.waiting] == ["second", "second"]


def test_a_value_beyond_its_bounds_is_refused_at_the_from_line(write_campaign):
    spec = load_campaign(write_campaign(CHAIN))
    with pytest.raises(CampaignError, match=r"test.yaml:10: steps.1.params.initial_mm.from = 40.0: must be inside the stroke"):
        plan_campaign(spec, lambda run: Result({"peak_mm": 40.0}))


def test_a_failed_source_leaves_the_later_steps_not_run(write_campaign):
    path = write_campaign(CHAIN.replace("params: {initial_mm: 4.0}", "params: {initial_mm: 4.0, fail_analysis: true}"))
    ran, text = campaign([str(path)])
    assert ran.exit_code == 1
    assert "not run, waiting  second [2 runs]  params.initial_mm from first.peak_mm: waits for first [0]" in text
    assert "(run (unfinished: failed))" in text
    assert "resume with:" in text


def test_validate_lists_what_waits(write_campaign):
    result = runner.invoke(app, ["validate", str(write_campaign(CHAIN))])
    assert result.exit_code == 0, result.output
    assert "waiting  second [2 runs]  params.initial_mm from first.peak_mm: waits for first [0]" in result.stdout
    assert "(not run yet)" in result.stdout


@pytest.mark.parametrize("step, expected", [
    ("{from: second.peak_mm}", "steps.1.params.initial_mm.from = 'second.peak_mm': 'second' is this step"),
    ("{from: third.peak_mm}", "'third' is step 2, after this one: a step takes results only from a step before it"),
    ("{from: first.peak_cm}", "procedure kind 'plain' (step 'first') has no metric 'peak_cm'; allowed: one of peak_mm"),
    ("{from: first}", "must be <step>.<metric>"),
    ("{from: first.peak_mm, factor: 2}", "steps.1.params.initial_mm.factor: a value taken from an earlier step is {from: <step>.<metric>}, "
                                         "with an optional scale: nothing else"),
    ("{from: first.peak_mm, scale: 0}", "steps.1.params.initial_mm.scale = 0: must be a finite number, not zero"),
    ("{from: first.peak_mm, scale: yes}", "steps.1.params.initial_mm.scale = True: must be a finite number, not zero"),
])
def test_bad_from_entries_are_one_line(write_campaign, step, expected):
    text = CHAIN.replace("{from: first.peak_mm}", step) + "      - {name: third, procedure: plain}\n"
    with pytest.raises(CampaignError) as error:
        load_campaign(write_campaign(text))
    assert expected in str(error.value) and "\n" not in str(error.value)


def test_a_source_step_of_several_runs_is_refused(write_campaign):
    text = CHAIN.replace("params: {initial_mm: 4.0}", "params: {initial_mm: 4.0}\n        grid: {product: {mass_kg: [1.0, 2.0]}}")
    with pytest.raises(CampaignError, match="step 'first' has 2 runs; a value is taken from a step of one run"):
        load_campaign(write_campaign(text))


def test_fresh_deletes_first_and_the_waiting_step_still_takes_the_new_result(write_campaign):
    path = write_campaign(CHAIN)
    assert campaign([str(path)])[0].exit_code == 0
    dry, text = campaign([str(path), "--fresh", "--dry-run"])
    assert dry.exit_code == 0 and "(not run yet)" in text  # what is stored is deleted first: nothing to take
    ran, text = campaign([str(path), "--fresh"])
    assert ran.exit_code == 0, ran.output
    assert "chain: 3 finished (0 kept from before)" in text


def test_a_scaled_value_is_the_metric_times_its_scale(write_campaign):
    """A unit conversion, e.g. the identified delay in ms into the compensator's alpha in ticks."""
    path = write_campaign(CHAIN.replace("{from: first.peak_mm}", "{from: first.peak_mm, scale: 0.5}"))
    ran, _ = campaign([str(path)])
    assert ran.exit_code == 0, ran.output
    out = path.parent.parent / "results" / "chain"
    first_id = plan_campaign(load_campaign(path)).runs[0].run_id
    peak = stored_json(out, first_id)["metrics"]["peak_mm"]
    _, text = campaign([str(path), "--dry-run"])
    seconds = [line for line in text.splitlines() if " second [" in line]
    assert len(seconds) == 2 and all(f"initial_mm={peak * 0.5!r} (from first.peak_mm x 0.5)" in line for line in seconds), text
