"""Bounded input: YAML 1.2 floats and merge keys load; the loader's limits (file size, nesting,
alias expansion, runs) refuse quickly with one line; a real ``rtahs`` process prints no traceback."""

from __future__ import annotations

import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rtahs.campaign.errors import CampaignError
from rtahs.campaign.loader import MAX_FILE_BYTES, parse_document
from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.schema import MAX_RUNS, validate_campaign
from rtahs.cli import app

BAD = Path(__file__).parent.parent / "data" / "bad_campaigns"
runner = CliRunner()


def test_yaml_1_2_floats_are_numbers():
    data = parse_document("a: 1e9\nb: 1.0e-9\nc: -2.5E+3\nd: .5\ne: 1.\nf: .inf\ng: 12\nh: 1e\ni: 0x10\n", "f.yaml").data
    assert data == {"a": 1e9, "b": 1e-9, "c": -2500.0, "d": 0.5, "e": 1.0, "f": float("inf"), "g": 12, "h": "1e", "i": 16}
    assert all(isinstance(data[key], float) for key in "abcdef") and isinstance(data["g"], int)


def test_1e9_is_accepted_where_it_is_in_bounds(write_campaign):
    path = write_campaign("""\
        name: big
        rig:
          load_cell: {range_n: 2e3}
        controller: {dt_s: 2.0e-3}
        steps:
          - name: s
            procedure: fake
            params: {mass_kg: 1e9}
    """)
    [run] = plan_runs(load_campaign(path))
    assert run.params.mass_kg == 1e9  # the fake procedure bounds the mass below only
    assert run.rig.load_cell.range_n == 2000.0 and run.controller.dt_s == 0.002
    [again] = plan_runs(load_campaign(path, sets=["steps.0.params.mass_kg=1e9"]))
    assert again.run_id == run.run_id


def test_merge_keys_merge_and_the_mapping_s_own_keys_win(write_campaign):
    path = write_campaign("""\
        name: merged
        steps:
          - name: a
            procedure: fake
            params: &defaults
              mass_kg: 20.0
              frequency_hz: 2.0
          - name: b
            procedure: fake
            params:
              <<: *defaults
              mass_kg: 30.0
    """)
    a, b = plan_runs(load_campaign(path))
    assert (a.params.mass_kg, a.params.frequency_hz) == (20.0, 2.0)
    assert (b.params.mass_kg, b.params.frequency_hz) == (30.0, 2.0)


def test_an_error_in_a_merged_value_names_the_anchor_s_line():
    document = parse_document("base: &b {mass_kg: -1.0}\nsteps:\n  - name: s\n    procedure: fake\n    params:\n      <<: *b\n", "m.yaml")
    assert document.data["steps"][0]["params"] == {"mass_kg": -1.0}
    assert document.lines["steps.0.params.mass_kg"] == 1
    override = parse_document("base: &b {x: 1, y: 2}\nm:\n  <<: *b\n  y: 3\n", "m.yaml")
    assert override.data["m"] == {"x": 1, "y": 3} and override.lines["m.y"] == 4 and override.lines["m.x"] == 1


def test_a_key_twice_in_one_mapping_is_still_refused_beside_a_merge():
    with pytest.raises(CampaignError, match=r"^m.yaml:5: m.y: duplicate key$"):
        parse_document("base: &b {x: 1}\nm:\n  <<: *b\n  y: 3\n  y: 4\n", "m.yaml")


def test_an_alias_bomb_is_refused_quickly_and_small():
    text = (BAD / "alias_bomb.yaml").read_text()
    tracemalloc.start()
    start = time.perf_counter()
    with pytest.raises(CampaignError, match="more than 100000 values once aliases are expanded"):
        parse_document(text, "bomb.yaml")
    elapsed_s = time.perf_counter() - start
    _, peak_bytes = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert elapsed_s < 5.0  # a safety guard, not a benchmark (about 0.3 s here; the full expansion is 9^9 values)
    assert peak_bytes < 100e6


def test_many_merge_keys_overriding_what_they_merge_parse_in_linear_time():
    """500 mappings, each merging a 40-key anchor and overriding all 40 (220 kB, within the limits):
    each override forgets only the lines of the value it replaces (32 s when it scanned every line)."""
    keys = "".join(f"  k{i}: {i}\n" for i in range(40))
    over = "".join(f"    k{i}: {i + 1}\n" for i in range(40))
    text = "base: &b\n" + keys + "items:\n" + "".join(f"  m{j}:\n    <<: *b\n{over}" for j in range(500))
    start = time.perf_counter()
    document = parse_document(text, "merges.yaml")
    assert time.perf_counter() - start < 10.0  # a safety guard, not a benchmark (about 1.5 s here)
    assert document.data["items"]["m499"]["k39"] == 40
    assert document.lines["items.m0.k0"] == 45  # the override's own line, not the anchor's


def test_nesting_deeper_than_python_s_stack_is_refused_not_a_crash():
    with pytest.raises(CampaignError, match="nested more than 20 levels deep"):
        parse_document("a: " + "[" * 5000 + "]" * 5000 + "\n", "deep.yaml")


def test_a_file_too_large_is_refused_before_it_is_read_whole(project, write_campaign):
    path = write_campaign("name: big\nsteps:\n  - {name: s, procedure: fake}\n" + "# padding\n" * (MAX_FILE_BYTES // 10))
    result = runner.invoke(app, ["campaign", str(path), "--out", "results"])
    assert result.exit_code == 2
    assert result.stderr == f"{path}: too large: a campaign file is at most {MAX_FILE_BYTES} bytes\n"
    assert not (project / "results").exists()


def test_a_campaign_of_exactly_max_runs_is_allowed_one_more_is_not():
    def campaign(replicates: int) -> str:
        return f"name: n\nsteps:\n  - {{name: s, procedure: fake, replicates: {replicates}}}\n"

    assert validate_campaign(parse_document(campaign(MAX_RUNS), "n.yaml")).steps[0].replicates == MAX_RUNS
    with pytest.raises(CampaignError, match=f"expands to {MAX_RUNS + 1} runs; a campaign may have at most {MAX_RUNS} runs"):
        validate_campaign(parse_document(campaign(MAX_RUNS + 1), "n.yaml"))


def test_a_huge_grid_is_refused_before_any_grid_point_exists(monkeypatch):
    from rtahs.campaign import schema

    def never(self):
        raise AssertionError("the grid was expanded")

    monkeypatch.setattr(schema.GridSpec, "points", never)
    with pytest.raises(CampaignError, match="= 10000000000 runs"):
        validate_campaign(parse_document((BAD / "huge_grid.yaml").read_text(), "huge.yaml"))


def test_an_error_in_an_included_reference_names_that_file_and_line(write_campaign):
    write_campaign("name: inner\nsteps:\n  - {name: a, procedure: fake}\nreference:\n  a:\n    value: -5.0\n", "inner.yaml")
    path = write_campaign("name: outer\ninclude: [inner.yaml]\n", "outer.yaml")
    with pytest.raises(CampaignError) as error:
        load_campaign(path)
    assert str(error.value) == f"{path.parent / 'inner.yaml'}:6: reference.a.value = -5.0: must be >= 0; allowed: [0, 100]"


def test_the_including_campaign_s_reference_wins_and_is_located_in_it(write_campaign):
    write_campaign("name: inner\nsteps:\n  - {name: a, procedure: fake}\nreference:\n  a: {value: 1.0}\n", "inner.yaml")
    path = write_campaign("name: outer\ninclude: [inner.yaml]\nreference:\n  a: {value: 200.0}\n", "outer.yaml")
    with pytest.raises(CampaignError, match=r"^campaigns/outer.yaml:4: reference.a.value = 200.0: must be <= 100"):
        load_campaign(path)
    path.write_text("name: outer\ninclude: [inner.yaml]\nreference:\n  a: {value: 2.0}\n")
    assert load_campaign(path).spec.reference == {"a": {"value": 2.0}}


@pytest.mark.parametrize("name", ["alias_bomb", "deep_nesting", "huge_grid", "include_etc_passwd", "jobs_huge"])
def test_a_real_process_prints_one_line_and_no_traceback(tmp_path, name):
    """The same refusals from a fresh ``rtahs`` process (CliRunner would hide a traceback)."""
    path = BAD / f"{name}.yaml"
    extra = ["--jobs", "100000000000000000000"] if name == "jobs_huge" else []
    result = subprocess.run([sys.executable, "-m", "rtahs.cli", "campaign", str(path), "--out", str(tmp_path / "out"), *extra],
                            capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stderr.count("\n") == 1 and result.stdout == ""
    assert "root:" not in result.stderr
    assert not (tmp_path / "out").exists()


REPO_PROCEDURES = Path(__file__).resolve().parents[2] / "rtahs" / "procedures" / "builtin"


def test_every_default_is_inside_its_own_bounds():
    """pydantic does not validate defaults: each model's defaults are validated here, as a campaign's values are."""
    from rtahs.config import ControllerConfig, FaultConfig, RigConfig
    from rtahs.procedures import registry

    for model in (RigConfig, ControllerConfig, *(procedure.Params for procedure in registry.PROCEDURES.values())):
        assert model.model_validate(model().model_dump()) == model()
    for kind in ("sensor_dropout", "sensor_spike", "delay_spike", "motor_saturation", "load_cell_overload"):
        FaultConfig.model_validate({"kind": kind})


def test_every_procedure_definition_s_defaults_are_inside_the_bounds():
    from rtahs.campaign.definitions import load_all

    definitions = load_all(REPO_PROCEDURES)
    assert len(definitions) == 10
    for definition in definitions:
        definition.procedure.Params.model_validate(definition.spec.params)


def test_names_too_long_for_the_file_system_are_one_line(project, write_campaign, basic):
    too_long = "a" * 300
    path = write_campaign(f"name: x\ninclude: [{too_long}.yaml]\n")
    cases = [
        (["validate", str(path)], f"{path}:2: include.0 = 'aaa"),
        (["validate", f"{too_long}.yaml"], f"{too_long}.yaml: cannot read: File name too long"),
        (["validate", str(write_campaign(basic, "basic.yaml")), "--procedures", too_long],
         f"{too_long}: cannot read the procedures directory: File name too long"),
        (["procedures", "--procedures", too_long], f"{too_long}: cannot read the procedures directory: File name too long"),
    ]
    for args, start in cases:
        result = runner.invoke(app, args)
        assert result.exit_code == 2
        assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
        assert result.stderr.startswith(start) and result.stderr.count("\n") == 1, result.stderr
    assert runner.invoke(app, ["validate", str(path)]).stderr.endswith(": cannot read: File name too long\n")


@pytest.mark.parametrize("content", ["password: hunter2\n", "hunter2: [unclosed\n", "- hunter2\n", "hunter2\n"])
def test_an_included_file_that_is_not_a_campaign_is_never_shown(project, write_campaign, tmp_path, content):
    secret = tmp_path / "secret.txt"
    secret.write_text(content)
    (project / "campaigns" / "link.yaml").symlink_to(secret)  # a campaign's name, another file's contents
    path = write_campaign("name: x\ninclude: [link.yaml]\n")
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2 and result.stderr.count("\n") == 1
    assert "hunter2" not in result.stderr, result.stderr
