import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from rtahs.cli import app

BAD = Path(__file__).parent.parent / "data" / "bad_campaigns"
REPO_PROCEDURES = Path(__file__).resolve().parents[2] / "rtahs" / "procedures" / "builtin"
runner = CliRunner()


@dataclass(frozen=True)
class Expected:
    """What a bad campaign's header says it must give (``# expect:``, and ``# line:`` or ``# args:``/``# starts:``)."""

    text: str  # ``# expect:`` a part of the message
    prefix: str  # the message starts with this: ``<file>:<line>:`` (``# line: N``) or ``# starts:``
    args: list[str]  # ``# args:`` more command-line arguments (shell words), e.g. a --set
    absent: list[str]  # ``# absent:`` text the message must not hold (what an included file holds)


def expectations(path: Path) -> Expected:
    text = path.read_text()

    def header(key: str) -> list[str]:
        return re.findall(rf"^# {key}: (.+)$", text, re.M)

    lines, starts = header("line"), header("starts")
    prefix = f"{path}:{int(lines[0])}:" if lines else starts[0]
    return Expected(header("expect")[0], prefix, shlex.split(" ".join(header("args"))), header("absent"))


def procedures_for(path: Path) -> str:
    """``# procedures: project`` uses the project's real procedures/, otherwise the test's fake ones."""
    return str(REPO_PROCEDURES) if re.search(r"^# procedures: project$", path.read_text(), re.M) else "procedures"


def listing(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize("path", sorted(BAD.glob("*.yaml")), ids=lambda p: p.stem)
def test_bad_campaign_exits_2_with_one_line_and_writes_nothing(project, path):
    expected = expectations(path)
    before = listing(project)
    result = runner.invoke(app, ["campaign", str(path), "--out", "results", "--procedures", procedures_for(path), *expected.args])
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception  # no crash behind the exit
    message = result.stderr.strip()
    assert "\n" not in message
    assert "Traceback" not in result.stderr
    assert message.startswith(expected.prefix + " "), message
    assert expected.text in message
    assert not any(text in result.stderr for text in expected.absent), message
    assert result.stdout == ""
    assert not (project / "results").exists()
    assert listing(project) == before


def test_bad_campaigns_cover_every_error_class():
    names = {p.stem for p in BAD.glob("*.yaml")}
    assert len(names) >= 100
    assert {"unknown_procedure", "misspelled_field", "negative_mass", "wrong_type", "broken_yaml", "empty_grid",
            "duplicate_steps", "missing_include", "unknown_top_key", "unknown_grid_key", "unknown_param", "zero_frequency",
            "negative_target_mass", "cdm_unstable_dt", "initial_beyond_stroke", "wind_beyond_tunnel",
            "fault_negative_saturation", "fault_negative_delay_spike", "nan_mass", "inf_stroke", "float_1e9_beyond_bounds",
            "alias_bomb", "deep_nesting", "huge_grid", "campaign_name_too_long", "include_etc_passwd", "include_not_a_campaign",
            "reference_unknown_key", "reference_value_beyond_bounds", "set_nan", "jobs_zero", "jobs_negative", "jobs_huge"} <= names
    for path in BAD.glob("*.yaml"):
        expectations(path)  # every file says what it must give


@pytest.mark.parametrize("args, expected", [
    (["--set", "steps.3.params.mass_kg=1"], "--set steps.3.params.mass_kg=1: steps.3: index out of range (the list has 2 items)"),
    (["--set", "rig.motr.x=1"], "--set rig.motr.x=1: rig.motr: unknown field; allowed: kind, motor, load_cell,"),
    (["--set", "steps.free.params.initial_mm=38"], "--set steps.free.params.initial_mm=38: steps.0.params.initial_mm = 38.0: must be inside the stroke"),
    (["--set", "novalue"], "--set novalue: expected KEY=VALUE"),
    (["--set", "=3"], "--set =3: expected KEY=VALUE with a dotted KEY"),
    (["--set", "a..b=1"], "--set a..b=1: expected KEY=VALUE with a dotted KEY"),
    (["--set", "steps.nope.params.mass_kg=1"], "--set steps.nope.params.mass_kg=1: steps.nope: no item named 'nope'; names: free, other"),
    (["--set", "name.x=1"], "--set name.x=1: name: cannot set inside a string"),
    (["--set", "rig.motor.stroke_mm=[1"], "--set rig.motor.stroke_mm=[1: rig.motor.stroke_mm: invalid YAML value"),
    (["--set", "steps.0.paramz.x=1"], "--set steps.0.paramz.x=1: steps.0.paramz: unknown field; allowed: name, procedure, params,"),
    (["--set", "rig.motor.stroke_mm=-5"], "--set rig.motor.stroke_mm=-5: rig.motor.stroke_mm = -5: must be > 0"),
    (["--set", "rig.tunnel.wind_speed_m_s=40"], "--set rig.tunnel.wind_speed_m_s=40: rig.tunnel.wind_speed_m_s = 40: must be <= 23"),
    (["--set", "steps.0.grid.product.mass_kg=[]"], "--set steps.0.grid.product.mass_kg=[]: steps.0.grid.product.mass_kg = []: must not be empty"),
    (["--set", "steps.free.params.frequency_hz=0"], "--set steps.free.params.frequency_hz=0: steps.0.params.frequency_hz = 0: must be > 0"),
    (["--set", "seed=abc"], "--set seed=abc: seed = 'abc': expected an integer, got a string"),
    (["--set", "steps.free.params.mass_kg=30"], "--set steps.free.params.mass_kg=30: steps.0.params.mass_kg = 30: is also varied by steps.0.grid.product.mass_kg"),
    (["--set", "rig.load_cell.noise_n=0.5"],
     "--set rig.load_cell.noise_n=0.5: rig.load_cell.noise_n: would not reach the runs of step 'free', which varies rig.load_cell.noise_n itself"),
    (["--set", "rig.load_cell={delay_ms: 3.0, noise_n: 0.5}"],
     "--set rig.load_cell={delay_ms: 3.0, noise_n: 0.5}: rig.load_cell: its rig.load_cell.noise_n would not reach the runs of step 'free'"),
    (["--set", "steps.free.grid.product.replicate=[1, 2]", "--set", "steps.free.replicates=2"],
     "--set steps.free.grid.product.replicate=[1, 2]: steps.0.grid.product.replicate: varies params.replicate, which steps.0.replicates = 2"),
    (["--set", "steps.free.grid.product.frequency_hz=[1, 3]"],
     "--set steps.free.grid.product.frequency_hz=[1, 3]: steps.0.grid.product.frequency_hz: varies params.frequency_hz, which "
     "steps.0.params.frequency_hz sets too"),
    (["--set", "steps.1.procedure=nope"], "--set steps.1.procedure=nope: steps.1.procedure = 'nope': no procedures/nope.yaml; allowed: fake, plain"),
])
def test_bad_set_exits_2(project, write_campaign, basic, args, expected):
    path = write_campaign(basic)
    before = listing(project)
    for command in ("campaign", "validate"):
        result = runner.invoke(app, [command, str(path), *args])
        assert result.exit_code == 2
        assert result.stderr.startswith(expected), result.stderr
        assert result.stderr.count("\n") == 1 and result.stdout == ""
        assert listing(project) == before


def test_missing_campaign(project):
    result = runner.invoke(app, ["validate", "nonesuch.yaml"])
    assert result.exit_code == 2 and result.stderr.startswith("nonesuch.yaml: no such campaign file")


def test_validate_and_dry_run_print_the_runs_and_write_nothing(project, write_campaign, basic):
    write_campaign(basic)
    before = listing(project)
    for args in (["validate", "test.yaml"], ["campaign", "test", "--dry-run", "--jobs", "4"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 0, result.output
        assert "basic: 5 runs in 2 steps" in result.stdout
        assert "mass_kg=20.0" in result.stdout and "rig.load_cell.noise_n=0.01" in result.stdout
    assert listing(project) == before


def test_campaign_runs_and_resumes(project, write_campaign, basic):
    write_campaign(basic)
    result = runner.invoke(app, ["campaign", "test.yaml", "--out", "out", "--set", "steps.free.grid.product.mass_kg=[10]"])
    assert result.exit_code == 0, result.output
    assert "3 finished (0 kept from before)" in result.stdout
    out = project / "out" / "basic"
    assert len(pd.read_parquet(out / "runs.parquet")) == 3
    assert (out / "campaign.yaml").is_file() and (out / "summary" / "free.csv").is_file()
    again = runner.invoke(app, ["campaign", "test.yaml", "--out", "out", "--set", "steps.free.grid.product.mass_kg=[10]"])
    assert again.exit_code == 0 and "3 finished (3 kept from before)" in again.stdout
    failed = runner.invoke(app, ["campaign", "test.yaml", "--out", "out", "--fresh", "--set", "steps.other.params.fail_analysis=true",
                                 "--set", "steps.free.grid.product.mass_kg=[10]"])
    assert failed.exit_code == 1 and "1 failed" in failed.stdout


def test_a_grid_key_a_set_makes_twice_is_blamed_on_the_set(project, write_campaign):
    path = write_campaign("""\
        name: z
        steps:
          - name: s
            procedure: fake
            grid:
              zip: {mass_kg: [10, 20]}
    """)
    entry = "steps.0.grid.product.mass_kg=[30]"  # iterated before the file's zip, which would otherwise take the blame
    result = runner.invoke(app, ["validate", str(path), "--set", entry])
    assert result.exit_code == 2
    assert result.stderr == f"--set {entry}: steps.0.grid.product.mass_kg: varies params.mass_kg again (already varied by zip.mass_kg)\n"


def test_a_mapping_set_reaches_the_runs_a_step_block_merges_it_with(project, write_campaign):
    path = write_campaign("""\
        name: m
        steps:
          - name: s
            procedure: fake
            rig: {motor: {stroke_mm: 60.0}}
    """)
    result = runner.invoke(app, ["validate", str(path), "--set", "rig.motor={transport_delay_ms: 12.0}"])
    assert result.exit_code == 0, result.stderr  # merged key by key: the step keeps its stroke, the delay reaches it
    refused = runner.invoke(app, ["validate", str(path), "--set", "rig.motor={stroke_mm: 50.0}"])
    assert refused.exit_code == 2
    assert "its rig.motor.stroke_mm would not reach the runs of step 's', which sets rig.motor.stroke_mm itself" in refused.stderr


def test_report_needs_a_results_folder(project):
    result = runner.invoke(app, ["report", "results/nothing"])
    assert result.exit_code == 2 and "not a campaign results folder" in result.stderr


def test_procedures_lists_parameters_with_units_and_defaults(project):
    result = runner.invoke(app, ["procedures"])
    assert result.exit_code == 0, result.output
    assert "fake (kind fake): fake free vibration" in result.stdout
    row = next(line for line in result.stdout.splitlines() if "duration_s" in line)
    assert " s " in row and "0.4" in row
    assert re.search(r"mass_kg\s+.\s+kg\s+.\s+15\.0", result.stdout)


def test_console_script_flushes_its_output_and_keeps_the_exit_code(tmp_path):
    """``rtahs.cli.main`` leaves by ``os._exit``: what a command printed must still reach a pipe."""
    import os
    import subprocess
    import sys

    script = [sys.executable, "-c", "from rtahs.cli import main; main()"]
    listed = subprocess.run([*script, "procedures"], cwd=Path(__file__).resolve().parents[2], capture_output=True, text=True)
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.count("(kind ") == 10  # every procedure, down to the last table's bottom line
    assert listed.stdout.rstrip().splitlines()[-1].startswith("└")
    # a bare print() to a pipe sits in Python's buffer until main() flushes it
    printing = [sys.executable, "-c", "from rtahs.cli import app, main\n"
                "app.command('hello')(lambda: print('hello, lab', end=''))\n"
                "main()", "hello"]
    buffered = {key: value for key, value in os.environ.items() if key != "PYTHONUNBUFFERED"}
    hello = subprocess.run(printing, cwd=tmp_path, capture_output=True, text=True, env=buffered)
    assert (hello.returncode, hello.stdout) == (0, "hello, lab"), hello.stderr
    missing = subprocess.run([*script, "validate", "nothing.yaml"], cwd=tmp_path, capture_output=True, text=True)
    assert missing.returncode == 2
    assert missing.stderr.strip().splitlines() == ["nothing.yaml: no such campaign file (looked in ./ and campaigns/)"]
