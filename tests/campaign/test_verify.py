"""Verified results: a tampered run is not kept, ``rtahs verify`` names it, ``rtahs report`` leaves it out.

In process, on the fake procedures of conftest (the ``basic`` campaign: five runs of a few hundred
ticks). For each way a stored run can go wrong (its time series deleted or truncated, its run.json
edited, two run.json files swapped, a run.json naming another run, its inputs edited) a resumed
campaign re-runs exactly the affected runs and ends with the same bytes as a folder nobody
touched; ``rtahs verify`` exits 1 naming each affected run before, 0 after.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from rtahs.campaign.compare import differences
from rtahs.results.journal import read_journal
from rtahs.results.layout import JOURNAL
from rtahs.results.lock import CampaignLock
from rtahs.campaign.plan import Run, load_campaign, plan_runs
from rtahs.campaign.runner import run_campaign
from rtahs.campaign.actions import plan_actions
from rtahs.results.store import read_json, sha256_file, write_json
from rtahs.results.verify import check_folder, file_hashes
from rtahs.cli import app

cli = CliRunner()
Tamper = Callable[[Path, list[Run]], dict[int, str]]  # folder, runs -> {index of an affected run: why}


@pytest.fixture
def finished(project, write_campaign, basic):
    """The basic campaign run once into results/basic and once, untouched, into reference/basic."""
    campaign = load_campaign(write_campaign(basic))
    runs = plan_runs(campaign)
    out, reference = project / "results" / "basic", project / "reference" / "basic"
    for folder in (out, reference):
        assert run_campaign(campaign, runs, folder, progress=False).exit_code == 0
    return campaign, runs, out, reference


def _run_json(out: Path, run: Run) -> Path:
    return out / "runs" / run.run_id / "run.json"


def deleted_timeseries(out: Path, runs: list[Run]) -> dict[int, str]:
    (out / "runs" / runs[0].run_id / "timeseries.parquet").unlink()
    return {0: "timeseries.parquet: missing"}


def truncated_timeseries(out: Path, runs: list[Run]) -> dict[int, str]:
    path = out / "runs" / runs[1].run_id / "timeseries.parquet"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    return {1: "timeseries.parquet: sha256 differs from run.json"}


def corrupt_table(out: Path, runs: list[Run]) -> dict[int, str]:
    path = out / "runs" / runs[4].run_id / "trace.csv"
    path.write_text(path.read_text().replace("0", "1", 1))
    return {4: "trace.csv: sha256 differs from run.json"}


def edited_outputs(out: Path, runs: list[Run]) -> dict[int, str]:
    record = read_json(_run_json(out, runs[2]))
    record["metrics"]["peak_mm"] += 1.0
    write_json(_run_json(out, runs[2]), record)
    return {2: f"run.json: sha256 differs from {JOURNAL}'s"}


def edited_inputs(out: Path, runs: list[Run]) -> dict[int, str]:
    record = read_json(_run_json(out, runs[3]))
    record["params"]["damping_pct"] = 2.0
    write_json(_run_json(out, runs[3]), record)
    return {3: "run.json: its inputs hash to run "}


def swapped(out: Path, runs: list[Run]) -> dict[int, str]:
    first, second = _run_json(out, runs[0]), _run_json(out, runs[3])
    data = first.read_bytes()
    first.write_bytes(second.read_bytes())
    second.write_bytes(data)
    return {0: f"run.json: names run {runs[3].run_id}, not this folder's", 3: f"run.json: names run {runs[0].run_id}, not this folder's"}


def names_another_run(out: Path, runs: list[Run]) -> dict[int, str]:
    record = read_json(_run_json(out, runs[4]))
    record["run_id"] = runs[1].run_id
    write_json(_run_json(out, runs[4]), record)
    return {4: f"run.json: names run {runs[1].run_id}, not this folder's"}


@pytest.mark.parametrize("tamper", [deleted_timeseries, truncated_timeseries, corrupt_table, edited_outputs, edited_inputs, swapped,
                                    names_another_run])
def test_a_tampered_run_is_named_rerun_alone_and_the_results_end_identical(project, finished, tamper: Tamper):
    campaign, runs, out, reference = finished
    affected = tamper(out, runs)
    ids = {runs[i].run_id for i in affected}

    before = cli.invoke(app, ["verify", str(out)])
    assert before.exit_code == 1, before.output
    problems = before.stdout.splitlines()[:-1]
    for i, why in affected.items():
        assert any(line.startswith(f"runs/{runs[i].run_id}: {why}") for line in problems), (why, problems)
    assert {line.split(":")[0].removeprefix("runs/") for line in problems} == ids  # only the affected runs
    assert len(problems) == len(affected)  # one line per problem, not its consequences
    assert before.stdout.splitlines()[-1] == f"{out}: {5 - len(ids)} of 5 runs intact"

    dry = cli.invoke(app, ["campaign", "campaigns/test.yaml", "--out", "results", "--dry-run"])
    assert dry.exit_code == 0, dry.output
    for i, run in enumerate(runs):
        line = next(line for line in dry.stdout.splitlines() if f"] {run.run_id}" in line)
        assert line.strip().startswith(f"run ({affected[i]}" if i in affected else "keep (finished, verified)"), line

    result = run_campaign(campaign, runs, out, progress=False)
    assert result.exit_code == 0 and result.kept == {run.run_id for run in runs} - ids
    second = [e for e in read_journal(out / JOURNAL) if e.get("session") == 2 and e.get("state") == "started"]
    assert {e["run_id"] for e in second} == ids
    for name in ["runs.parquet", *(f"summary/{p.name}" for p in (reference / "summary").iterdir())]:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name
    assert differences(out, reference) == []

    after = cli.invoke(app, ["verify", str(out)])
    assert after.exit_code == 0 and after.stdout == f"{out}: 5 of 5 runs intact\n", after.output


def test_run_json_records_every_file_and_the_journal_its_hash(finished):
    _, runs, out, _ = finished
    entries = read_journal(out / JOURNAL)
    for run in runs:
        record = read_json(_run_json(out, run))
        assert record["files"] == file_hashes(out / "runs" / run.run_id) and set(record["files"]) == {"timeseries.parquet", "trace.csv"}
        assert record["code"].keys() == {"simulation", "analysis"}
        end = [e for e in entries if e.get("run_id") == run.run_id and e.get("state") == "finished"]
        assert [e["run_json_sha256"] for e in end] == [sha256_file(_run_json(out, run))]
    assert all(run.intact for run in check_folder(out).runs)


def test_without_the_journal_no_run_is_kept_and_verify_says_so_once(project, finished):
    campaign, runs, out, reference = finished
    (out / JOURNAL).unlink()  # a folder copied without it
    verify = cli.invoke(app, ["verify", str(out)])
    assert verify.exit_code == 1
    assert verify.stdout.splitlines() == [f"{JOURNAL}: missing, so no run.json can be checked (5 run(s) not verified)",
                                          f"{out}: 0 of 5 runs intact"]
    assert [str(a) for a in plan_actions(out, runs)] == [f"run (run.json cannot be checked: {JOURNAL} is missing)"] * 5
    result = run_campaign(campaign, runs, out, progress=False)
    assert result.exit_code == 0 and not result.kept
    assert differences(out, reference) == []
    assert cli.invoke(app, ["verify", str(out)]).exit_code == 0


def test_a_run_the_journal_does_not_record_is_not_kept(finished):
    """A run.json written but whose end line a kill lost (or an older rtahs's): not kept, re-run."""
    _, runs, out, _ = finished
    lines = (out / JOURNAL).read_text().splitlines(keepends=True)
    (out / JOURNAL).write_text("".join(line for line in lines if not (runs[2].run_id in line and '"finished"' in line)))
    actions = plan_actions(out, runs)
    assert [a.kind for a in actions] == ["keep", "keep", "not intact", "keep", "keep"]
    assert str(actions[2]) == f"run (run.json: {JOURNAL} records no sha256 of it)"


def test_report_leaves_out_a_run_that_is_not_intact_and_never_shrinks_runs_parquet(project, finished):
    _, runs, out, _ = finished
    table = (out / "runs.parquet").read_bytes()
    (out / "runs" / runs[1].run_id / "timeseries.parquet").rename(out / "elsewhere.parquet")  # gone for a moment
    report = cli.invoke(app, ["report", str(out)])
    assert report.exit_code == 1 and isinstance(report.exception, SystemExit), report.exception  # not a crash
    assert f"runs/{runs[1].run_id}: timeseries.parquet: missing" in report.stderr.splitlines()
    assert (out / "runs.parquet").read_bytes() == table
    summary = pd.read_csv(out / "summary" / "free.csv")
    assert runs[1].run_id not in set(summary["run_id"]) and len(summary) == 3  # rebuilt from the intact runs only
    markdown = (out / "report" / "report.md").read_text()
    assert "## Runs missing from this report" in markdown and f"| free | 1 | {runs[1].run_id} | timeseries.parquet: missing |" in markdown
    (out / "elsewhere.parquet").rename(out / "runs" / runs[1].run_id / "timeseries.parquet")  # back
    again = cli.invoke(app, ["report", str(out)])
    assert again.exit_code == 0, again.output
    assert len(pd.read_csv(out / "summary" / "free.csv")) == 4 and "missing from this report" not in (out / "report" / "report.md").read_text()


def test_report_leaves_no_summary_of_a_step_none_of_whose_runs_is_intact(project, finished):
    _, runs, out, _ = finished
    assert (out / "summary" / "free.csv").exists()
    for run in runs:
        (out / "runs" / run.run_id / "timeseries.parquet").unlink()
    report = cli.invoke(app, ["report", str(out)])
    assert report.exit_code == 1 and isinstance(report.exception, SystemExit), report.exception
    assert not list((out / "summary").glob("*.csv"))  # nothing left over from the runs the report excluded
    markdown = (out / "report" / "report.md").read_text()
    assert all(f"| {run.run_id} | timeseries.parquet: missing |" in markdown for run in runs), markdown


def test_a_time_series_replaced_by_a_link_to_an_identical_copy_is_not_intact(finished):
    _, runs, out, _ = finished
    folder = out / "runs" / runs[0].run_id
    (folder / "timeseries.parquet").rename(out / "copy.parquet")
    (folder / "timeseries.parquet").symlink_to(out / "copy.parquet")
    result = cli.invoke(app, ["verify", str(out)])
    assert result.exit_code == 1
    assert f"runs/{runs[0].run_id}: timeseries.parquet: a symbolic link, not the file the run wrote" in result.stdout.splitlines()


def test_verify_refuses_a_folder_that_holds_no_results(project):
    result = cli.invoke(app, ["verify", str(project)])
    assert result.exit_code == 2 and "not a campaign results folder (no campaign.yaml)" in result.stderr


def test_verify_names_a_run_whose_folder_and_table_row_are_both_gone(finished):
    """The journal says which runs were stored: runs.parquet is not the only list verify trusts."""
    _, runs, out, _ = finished
    shutil.rmtree(out / "runs" / runs[2].run_id)
    table = pd.read_parquet(out / "runs.parquet")
    table[table["run_id"] != runs[2].run_id].to_parquet(out / "runs.parquet")
    result = cli.invoke(app, ["verify", str(out)])
    assert result.exit_code == 1
    assert f"runs/{runs[2].run_id}: folder missing" in result.stdout.splitlines()
    (out / "runs.parquet").unlink()
    result = cli.invoke(app, ["verify", str(out)])
    assert result.exit_code == 1 and "runs.parquet: missing" in result.stdout.splitlines()


def test_verify_names_a_tabled_run_whose_folder_is_gone_and_an_unlisted_file(finished):
    _, runs, out, _ = finished
    folder = out / "runs" / runs[0].run_id
    for path in folder.iterdir():
        path.unlink()
    folder.rmdir()
    record = read_json(_run_json(out, runs[1]))
    record["files"]["../../campaign.yaml"] = "0" * 64
    _run_json(out, runs[1]).write_text(json.dumps(record))
    problems = check_folder(out).problems()
    assert f"runs/{runs[0].run_id}: folder missing" in problems
    assert f"runs/{runs[1].run_id}: run.json: lists a file '../../campaign.yaml' that is not in the run's folder" in problems


REAL = """\
    name: real
    seed: 5
    steps:
      - name: free
        procedure: fv
        grid:
          product:
            mass_kg: [15.0, 20.0, 25.0]
            damping_pct: [6.0, 8.0]
"""
FREE_VIBRATION = """\
    procedure: free_vibration
    params: {mass_kg: 15.0, frequency_hz: 4.0, damping_pct: 6.0, initial_displacement_mm: 5.0,
             duration_s: 1.5, lead_in_s: 0.3, hold_s: 0.1}
"""


def _rtahs(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rtahs.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=300, check=False)


@pytest.mark.slow
def test_every_tampering_at_once_through_the_command_line(project):
    """The real free-vibration procedure, six runs, ``rtahs`` in subprocesses: each of the five tamperings on
    its own runs at once; verify names each (exit 1), the campaign re-runs exactly those, verify exits 0."""
    (project / "procedures" / "fv.yaml").write_text(textwrap.dedent(FREE_VIBRATION))
    (project / "campaigns" / "real.yaml").write_text(textwrap.dedent(REAL))
    for out in ("results", "reference"):
        done = _rtahs(project, "campaign", "campaigns/real.yaml", "--out", out, "--jobs", "2")
        assert done.returncode == 0, done.stderr
    out, reference = project / "results" / "real", project / "reference" / "real"
    runs = plan_runs(load_campaign(project / "campaigns" / "real.yaml"))
    (out / "runs" / runs[0].run_id / "timeseries.parquet").unlink()
    series = out / "runs" / runs[1].run_id / "timeseries.parquet"
    series.write_bytes(series.read_bytes()[:-100])
    record = read_json(_run_json(out, runs[2]))
    record["metrics"]["damping_measured_pct"] = 5.0
    write_json(_run_json(out, runs[2]), record)
    third, fourth = _run_json(out, runs[3]).read_bytes(), _run_json(out, runs[4]).read_bytes()
    _run_json(out, runs[3]).write_bytes(fourth)
    _run_json(out, runs[4]).write_bytes(third)
    record = read_json(_run_json(out, runs[5]))
    write_json(_run_json(out, runs[5]), record | {"run_id": runs[0].run_id})
    ids = {run.run_id for run in runs}

    before = _rtahs(project, "verify", str(out))
    assert before.returncode == 1 and before.stderr == ""
    named = {line.split(":")[0].removeprefix("runs/") for line in before.stdout.splitlines()[:-1]}
    assert named == ids, before.stdout
    rerun = _rtahs(project, "campaign", "campaigns/real.yaml", "--out", "results")
    assert rerun.returncode == 0, rerun.stderr
    assert "6 finished (0 kept from before)" in rerun.stdout
    started = {e["run_id"] for e in read_journal(out / JOURNAL) if e.get("session") == 2 and e.get("state") == "started"}
    assert started == ids
    assert differences(out, reference) == []
    after = _rtahs(project, "verify", str(out))
    assert after.returncode == 0 and after.stdout.splitlines() == [f"{out}: 6 of 6 runs intact"]


def test_verify_of_a_folder_in_use_says_so_and_writes_nothing(finished):
    _, _, out, _ = finished
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    lock = CampaignLock(out, "rtahs campaign x").acquire()
    try:
        result = cli.invoke(app, ["verify", str(out)])
    finally:
        lock.release()
    assert result.exit_code == 0 and result.stdout.startswith(f"note: {out} is in use (lock: pid ")
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_a_journal_that_is_a_link_or_a_fifo_is_refused_as_a_campaign_refuses_it(finished):
    """verify reads the journal as a campaign does: never through a link, never a fifo (exit 3, one line)."""
    _, _, out, _ = finished
    (out / "journal.jsonl").rename(out / "kept.jsonl")
    for make in (lambda p: p.symlink_to(out / "kept.jsonl"), lambda p: os.mkfifo(p)):
        make(out / "journal.jsonl")
        result = subprocess.run([sys.executable, "-m", "rtahs.cli", "verify", str(out)], capture_output=True, text=True, timeout=120)
        assert result.returncode == 3 and "Traceback" not in result.stderr, result.stderr
        lines = result.stderr.splitlines()
        assert len(lines) == 1 and "journal.jsonl: not a regular file" in lines[0], lines
        (out / "journal.jsonl").unlink()
