"""The command line as a newcomer meets it: quick to start, self-describing, usable from anywhere."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jsonschema
import pytest
from rich.console import Console
from typer.testing import CliRunner

from rtahs.campaign import display, result as campaign_result
from rtahs.campaign.definitions import BUILTIN_PROCEDURES
from rtahs.campaign.loader import load_document
from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.settings import setting_rows
from rtahs.cli import _Commands, app
from rtahs.config import ControllerConfig, RigConfig
from rtahs.results.journal import ABORTED, FAILED, FINISHED, INTERRUPTED
from rtahs.replay.command import replay_command

PROJECT = Path(__file__).resolve().parents[2]
CAMPAIGNS = sorted((PROJECT / "campaigns").glob("*.yaml"))
HEAVY = ("numba", "pandas", "scipy", "matplotlib")
runner = CliRunner()


def heavy_modules_imported(*args: str, cwd: Path = PROJECT) -> list[str]:
    """Which of ``HEAVY`` a fresh ``rtahs ARGS`` process has imported when its command is done."""
    script = ("import sys\nsys.argv = ['rtahs', *sys.argv[1:]]\nfrom rtahs.cli import app\ntry:\n    app()\nexcept SystemExit:\n    pass\n"
              f"print('imported:', *(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", script, *args], cwd=cwd, capture_output=True, text=True, timeout=120)
    last = done.stderr.splitlines()[-1].split()
    assert last[0] == "imported:", done.stderr
    return last[1:]


@pytest.mark.parametrize("args", [["--help"], ["procedures"], ["settings"], ["schema"]], ids=" ".join)
def test_quick_commands_import_no_heavy_library(args):
    assert heavy_modules_imported(*args) == []


def test_validate_imports_neither_pandas_nor_matplotlib():
    assert not {"pandas", "matplotlib"} & set(heavy_modules_imported("validate", "campaigns/free_vibration.yaml"))


def test_validate_imports_no_compiled_kernels():
    """The backends' validation checks live apart from their kernels (``rtahs.rig.checks``)."""
    assert heavy_modules_imported("validate", "campaigns/free_vibration.yaml") == []


def test_importing_rtahs_imports_no_numba_but_seals_its_cache_when_numba_comes():
    script = ("import sys, rtahs\nassert 'numba' not in sys.modules\nimport numba.core.caching as caching\n"
              "print(caching.IndexDataCacheFile.rtahs_sealed)")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"


def test_a_lazy_command_is_listed_with_its_own_help():
    """``rtahs --help`` lists replay without importing it: its line there is replay's own docstring."""
    listed = _Commands.lazy["replay"][2]
    assert listed == " ".join(replay_command.__doc__.split("\n\n")[0].split())
    result = runner.invoke(app, ["replay", "--help"])
    assert result.exit_code == 0 and "--compensation" in result.stdout


def schema_validator(tmp_path: Path) -> jsonschema.Draft202012Validator:
    out = tmp_path / "campaign.schema.json"
    result = runner.invoke(app, ["schema", "--out", str(out)])
    assert result.exit_code == 0, result.output
    schema = json.loads(out.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.mark.parametrize("path", CAMPAIGNS, ids=lambda p: p.name)
def test_the_schema_accepts_every_campaign_file(tmp_path, path):
    errors = [error.message for error in schema_validator(tmp_path).iter_errors(load_document(path).data)]
    assert errors == []


def test_the_schema_rejects_what_the_loader_rejects(tmp_path):
    validator = schema_validator(tmp_path)
    good = load_document(PROJECT / "campaigns" / "free_vibration.yaml").data

    def errors(change) -> list[str]:
        document = json.loads(json.dumps(good))
        change(document)
        return [error.message for error in validator.iter_errors(document)]

    assert errors(lambda d: None) == []
    assert errors(lambda d: d.update(rig={"motor": {"transport_delay_msec": 20}}))  # a misspelt rig field
    assert errors(lambda d: d.update(rig={"motor": {"transport_delay_ms": -1}}))  # beyond its bounds
    assert errors(lambda d: d["steps"][0].update(params={"mass_kgg": 20}))  # not a free_vibration parameter
    assert errors(lambda d: d["steps"][0].update(params={"mass_kg": -20}))
    assert errors(lambda d: d["steps"][0].update(controller={"compensation": {"method": "magic"}}))
    assert errors(lambda d: d.pop("steps"))  # neither steps nor include
    assert errors(lambda d: d.update(colour="red"))


def test_settings_lists_every_rig_and_controller_field_with_unit_default_bounds_and_meaning():
    rows = {row.path: row for row in setting_rows()}
    assert all(row.description for row in rows.values()), [path for path, row in rows.items() if not row.description]
    delay = rows["rig.motor.transport_delay_ms"]
    assert (delay.unit, delay.default, delay.allowed) == ("ms", "14.0", "[0, 1000] ms")
    assert rows["rig.tunnel.air_density"].unit == "kg/m^3"
    assert rows["controller.compensation.method"].allowed == "none, inverse, aic, improved_aic, ats, pi_lead"
    assert rows["rig.faults[].kind"].default == "(required)"
    assert {"rig.tunnel.viv.epsilon", "controller.safety.ramp_to_rest_s", "controller.dt_s"} <= set(rows)
    assert len(rows) >= len(RigConfig.model_fields) + len(ControllerConfig.model_fields)
    printed = runner.invoke(app, ["settings"])
    assert printed.exit_code == 0
    assert "rig.motor.transport_delay_ms = 14.0 ms   allowed: [0, 1000] ms" in printed.stdout


def test_the_old_procedures_option_is_refused_with_a_hint(tmp_path):
    result = runner.invoke(app, ["procedures", "--dir", str(tmp_path)])
    assert result.exit_code == 2
    assert result.stderr == f"--dir {tmp_path}: renamed --procedures, as on every command (rtahs procedures --procedures {tmp_path})\n"


def test_procedures_without_a_procedures_folder_lists_the_built_in_ones(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["procedures"])
    assert result.exit_code == 0, result.output
    assert result.stdout.count("(kind ") == len(list(BUILTIN_PROCEDURES.glob("*.yaml"))) == 10


@pytest.mark.slow
def test_a_campaign_outside_the_repository_uses_the_built_in_procedures(tmp_path):
    (tmp_path / "study.yaml").write_text(textwrap.dedent("""\
        name: study
        steps:
          - name: decay
            procedure: free_vibration
            params: {mass_kg: 15.0, frequency_hz: 3.0, damping_pct: 5.0, duration_s: 6.0}
    """))
    rtahs = Path(sys.executable).with_name("rtahs")
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    done = subprocess.run([str(rtahs), "campaign", "study.yaml", "--out", "out"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600, env=env)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (tmp_path / "out" / "study" / "summary" / "decay.csv").is_file()


def test_the_status_table_fits_80_columns(project, write_campaign):
    write_campaign("""\
        name: wide
        steps:
          - name: a_step_with_a_long_name_like_this
            procedure: fake
            grid: {product: {mass_kg: [10.0, 20.0, 30.0, 40.0, 50.0]}}
    """)
    campaign = load_campaign("campaigns/test.yaml")
    runs = plan_runs(campaign)
    result = campaign_result.CampaignResult(Path("results/wide"), runs)
    for run, status in zip(runs, (FINISHED, ABORTED, FAILED, INTERRUPTED, campaign_result.NOT_RUN)):
        result.statuses[run.run_id] = status
        result.reasons[run.run_id] = "a reason that goes on for quite a while to see that it wraps inside its column " * 2
    result.stopped = campaign_result.STOPPED_INTERRUPTED
    console = Console(width=80, record=True)
    for table in display.status_tables(result, "wide"):
        console.print(table)
    text = console.export_text()
    assert max(len(line) for line in text.splitlines()) <= 80
    header = next(line for line in text.splitlines() if " runs " in line)
    assert all(f" {word}" in header for word in ("finished", "aborted", "failed", "interrupted", "not run", "kept")), header


def test_progress_names_a_run_by_what_its_step_varies(project, write_campaign, basic):
    write_campaign(basic)
    runs = plan_runs(load_campaign("campaigns/test.yaml"))
    assert display.run_label(runs[1]) == "free mass_kg=10.0 rig.load_cell.noise_n=0.01"
    assert runs[1].run_id not in display.run_label(runs[1])
    assert display.run_label(runs[-1]) == "other"


def test_the_first_run_with_an_empty_compile_cache_says_it_compiles(project, write_campaign, basic, tmp_path, monkeypatch):
    write_campaign(basic)
    cache = tmp_path / "empty-cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))  # read by the message's check; numba itself keeps its cache
    cold = runner.invoke(app, ["campaign", "test", "--out", "out", "--set", "steps.free.grid.product.mass_kg=[10]"])
    assert cold.exit_code == 0, cold.output
    assert display.COMPILING in cold.stdout
    (cache / "x").mkdir(parents=True)
    (cache / "x" / "kernel.nbi").write_bytes(b"")
    warm = runner.invoke(app, ["campaign", "test", "--out", "out", "--fresh", "--set", "steps.free.grid.product.mass_kg=[10]"])
    assert warm.exit_code == 0 and display.COMPILING not in warm.stdout
