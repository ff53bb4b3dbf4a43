"""Resume, journal, lock, failure policy and provenance, in process on the fake procedures of conftest.

The journal (``journal.jsonl``) records every run's transitions; ``run.json`` (status finished)
decides what is kept; a changed campaign re-runs only the runs whose inputs changed; the results
are byte-identical whatever ``jobs`` and however many sessions (wall-clock fields aside).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from rtahs.campaign import provenance
from rtahs.results.journal import last_states, read_journal, Journal
from rtahs.results.layout import JOURNAL
from rtahs.results.lock import CampaignLock, LockHeld, is_held, read_lock
from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.runner import run_campaign
from rtahs.campaign.actions import plan_actions, stale_runs
from rtahs.results.store import read_json
from rtahs.cli import app

cli = CliRunner()
WALL_CLOCK = ("timing", "started_at", "finished_at")


def results(out: Path) -> dict[str, bytes]:
    """Every stored file but journal, lock and manifest; run.json without its wall-clock fields."""
    files = {}
    for path in sorted(p for p in out.rglob("*") if p.is_file()):
        name = str(path.relative_to(out))
        if name in (JOURNAL, "lock", "manifest.jsonl"):
            continue
        if path.name == "run.json":
            record = {k: v for k, v in json.loads(path.read_text()).items() if k not in WALL_CLOCK}
            files[name] = json.dumps(record, sort_keys=True).encode()
        else:
            files[name] = path.read_bytes()
    return files


@pytest.fixture
def planned(project, write_campaign, basic):
    def plan(*sets: str):
        campaign = load_campaign(write_campaign(basic), sets=list(sets))
        return campaign, plan_runs(campaign)

    return plan


# --- journal ------------------------------------------------------------------------------------

def test_journal_lines_states_and_sessions(project, planned):
    campaign, runs = planned("steps.other.params.fail_analysis=true")
    out = project / "results" / "basic"
    run_campaign(campaign, runs, out, progress=False, command="rtahs campaign x")
    entries = read_journal(out / JOURNAL)
    begin, end = entries[0], entries[-1]
    assert begin["event"] == "begin" and begin["session"] == 1 and begin["pid"] == os.getpid()
    assert begin["command"] == "rtahs campaign x" and (begin["runs"], begin["keep"], begin["to_run"]) == (5, 0, 5)
    assert end["event"] == "end" and end["exit_code"] == 1 and end["failed"] == 1 and end["finished"] == 4
    for run in runs:
        states = [e["state"] for e in entries if e.get("run_id") == run.run_id]
        assert states[0] == "planned" and states[1] == "started" and len(states) == 3
    failed = [e for e in entries if e.get("state") == "failed"]
    assert len(failed) == 1 and failed[0]["reason"].startswith("analysis failed: RuntimeError") and failed[0]["step"] == "other"
    assert all(e["time"].endswith("Z") for e in entries)
    # a second session only journals what it re-runs
    run_campaign(campaign, runs, out, progress=False)
    second = [e for e in read_journal(out / JOURNAL) if e["session"] == 2]
    assert {e.get("run_id") for e in second if "run_id" in e} == {runs[-1].run_id}
    assert second[0]["keep"] == 4


def test_a_torn_journal_line_is_skipped_and_closed(tmp_path):
    path = tmp_path / JOURNAL
    path.write_bytes(b'{"session": 1, "event": "begin"}\n{"session": 1, "run_id": "a", "st')  # killed mid-write
    assert read_journal(path) == [{"session": 1, "event": "begin"}]
    with Journal(tmp_path) as journal:
        assert journal.session == 2
        journal.transition(type("R", (), {"run_id": "b", "step": "s", "index": 0})(), "started")
    entries = read_journal(path)
    assert [e.get("run_id") for e in entries] == [None, "b"] and last_states(entries)["b"]["state"] == "started"
    assert path.read_bytes().endswith(b"\n")
    with pytest.raises(ValueError, match="unknown run state"):
        Journal(tmp_path).transition(type("R", (), {"run_id": "b", "step": "s", "index": 0})(), "done")


# --- resume and changed campaigns ----------------------------------------------------------------

def test_changed_campaign_reruns_only_changed_inputs_and_dry_run_says_why(project, write_campaign, basic, planned):
    campaign, runs = planned()
    out = project / "results" / "basic"
    run_campaign(campaign, runs, out, progress=False)
    changed = basic.replace("[10.0, 20.0]", "[10.0, 25.0]")
    write_campaign(changed)
    (out / "runs" / runs[4].run_id / "run.json").unlink()  # as if killed before run.json
    dry = cli.invoke(app, ["campaign", "campaigns/test.yaml", "--out", "results", "--dry-run"])
    assert dry.exit_code == 0, dry.output
    lines = dry.stdout.splitlines()
    assert lines[0] == "basic: 5 runs in 2 steps -> results/basic"
    actions = [line.split("  ")[1].strip() for line in lines[1:6]]
    assert actions == ["keep (finished, verified)", "keep (finished, verified)", "run (new inputs)", "run (new inputs)", "run (unfinished: finished, but its run.json is missing)"]
    stale = [line for line in lines if line.lstrip().startswith("stale")]
    assert len(stale) == 2 and all("free [" in line and "(finished)" in line for line in stale)
    assert "kept, not in the tables" in stale[0]
    assert lines[-1] == "2 keep, 2 run (new inputs), 1 run (unfinished), 2 stale"
    assert not list((project / "results").rglob("lock"))
    new_campaign = load_campaign("campaigns/test.yaml")
    new_runs = plan_runs(new_campaign)
    result = run_campaign(new_campaign, new_runs, out, progress=False)
    assert result.exit_code == 0 and result.skipped == 2
    assert {s.run_id for s in result.stale} == {runs[2].run_id, runs[3].run_id}
    assert (out / "runs" / runs[2].run_id / "run.json").is_file()  # stale runs are not deleted ...
    assert list(pd.read_parquet(out / "runs.parquet")["run_id"]) == [r.run_id for r in new_runs]  # ... nor tabled
    assert [a.kind for a in plan_actions(out, new_runs)] == ["keep"] * 5
    fresh = cli.invoke(app, ["campaign", "campaigns/test.yaml", "--out", "results", "--dry-run", "--fresh"])
    assert "5 run (fresh start), 2 stale" in fresh.stdout and "(deleted by --fresh)" in fresh.stdout


def test_resumed_and_parallel_results_are_byte_identical(project, planned):
    campaign, runs = planned()
    one, two, resumed = (project / "results" / name for name in ("one", "two", "resumed"))
    assert run_campaign(campaign, runs, one, progress=False, jobs=1).exit_code == 0
    assert run_campaign(campaign, runs, two, progress=False, jobs=2).exit_code == 0
    assert run_campaign(campaign, runs[:2], resumed, progress=False).exit_code == 0  # a first session did two runs
    again = run_campaign(campaign, runs, resumed, progress=False, jobs=2)
    assert again.exit_code == 0 and again.skipped == 2
    reference = results(one)
    assert "runs.parquet" in reference and "summary/free.csv" in reference and len(reference) > 15
    assert results(two) == reference
    assert results(resumed) == reference


def test_unfinished_run_is_rerun_from_an_empty_folder_and_temporaries_are_removed(project, planned):
    campaign, runs = planned()
    out = project / "results" / "basic"
    run_campaign(campaign, runs, out, progress=False)
    folder = out / "runs" / runs[1].run_id
    (folder / "run.json").unlink()
    (folder / "leftover.csv").write_text("x\n")
    (out / "summary" / ".free.csv.abc123.tmp").write_text("half")  # a temporary of a killed writer
    result = run_campaign(campaign, runs, out, progress=False)
    assert result.skipped == 4 and result.exit_code == 0
    assert not (folder / "leftover.csv").exists() and read_json(folder / "run.json")["status"] == "finished"
    assert not list(out.rglob("*.tmp"))


def test_fresh_starts_over(project, planned):
    campaign, runs = planned()
    out = project / "results" / "basic"
    run_campaign(campaign, runs, out, progress=False)
    result = run_campaign(campaign, runs, out, progress=False, resume=False)
    assert result.skipped == 0
    assert [e["session"] for e in read_journal(out / JOURNAL)][0] == 1  # a new journal


# --- failure policy ------------------------------------------------------------------------------

FAILING = ["--set", "steps.free.params.fail_analysis=true"]


def test_keep_going_is_the_default_and_ends_with_a_status_table(project, write_campaign, basic):
    write_campaign(basic)
    result = cli.invoke(app, ["campaign", "test.yaml", "--out", "out", *FAILING])
    assert result.exit_code == 1
    out = result.stdout
    assert out.count("failed: analysis failed: RuntimeError: analysis exploded [on purpose]") == 4  # shown as it happens
    assert "basic status" in out and "runs that did not finish" in out
    assert "basic: 1 finished (0 kept from before), 0 aborted, 4 failed -> out/basic" in out
    assert "resume with: rtahs campaign test.yaml --out out --set steps.free.params.fail_analysis=true" in out
    assert (Path("out") / "basic" / "report").is_dir()  # every run was attempted: the report is built


def test_fail_fast_stops_after_the_first_failure(project, write_campaign, basic):
    write_campaign(basic)
    result = cli.invoke(app, ["campaign", "test.yaml", "--out", "out", "--fail-fast", *FAILING])
    assert result.exit_code == 1, result.output
    assert "stopping: 1 run(s) failed or aborted (--fail-fast); no further run starts" in result.stdout
    assert "basic: 0 finished (0 kept from before), 0 aborted, 1 failed, 4 not run; stopped at the failure limit" in result.stdout
    assert "the failure limit stopped" in result.stdout
    assert "analysis exploded [on purpose]" in " ".join(result.stdout.replace("│", " ").split())  # table text is not markup
    assert "resume with: rtahs campaign test.yaml --out out --set steps.free.params.fail_analysis=true --fail-fast" in result.stdout
    assert len(pd.read_parquet(Path("out") / "basic" / "runs.parquet")) == 1
    assert not (Path("out") / "basic" / "report").exists()


def test_max_failures(project, write_campaign, basic):
    write_campaign(basic)
    result = cli.invoke(app, ["campaign", "test.yaml", "--out", "out", "--max-failures", "3", *FAILING])
    assert result.exit_code == 1
    assert "3 failed, 2 not run; stopped at the failure limit" in result.stdout
    assert "(--max-failures 3)" in result.stdout
    contradiction = cli.invoke(app, ["campaign", "test.yaml", "--fail-fast", "--max-failures", "2"])
    assert contradiction.exit_code == 2 and contradiction.stderr.startswith("--fail-fast stops at the first failed or aborted run")
    assert cli.invoke(app, ["campaign", "test.yaml", "--max-failures", "0"]).exit_code == 2


def test_aborted_runs_count_as_failures(project, write_campaign, basic):
    write_campaign(basic)
    result = cli.invoke(app, ["campaign", "test.yaml", "--out", "out", "--fail-fast", "--set", "rig.load_cell.range_n=0.001"])
    assert result.exit_code == 1
    assert "aborted: load_cell_range" in result.stdout and "4 not run" in result.stdout


# --- the lock ------------------------------------------------------------------------------------

HOLDER = """
import sys
from pathlib import Path
from rtahs.results.lock import CampaignLock
lock = CampaignLock(Path(sys.argv[1]), sys.argv[2]).acquire()
print("held", flush=True)
sys.stdin.read()
"""


@contextmanager
def held_elsewhere(out: Path, command: str = "x") -> Iterator[subprocess.Popen]:
    """Another process holding ``out``'s lock until the block ends."""
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out), command], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        yield holder
    finally:
        holder.kill()
        holder.wait()


def killed_holder(out: Path) -> int:
    """The pid of a process that took ``out``'s lock and was SIGKILLed holding it (its lock file left)."""
    with held_elsewhere(out) as holder:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    return holder.pid


def test_a_live_lock_stops_a_second_process_with_one_line(project, write_campaign, basic):
    write_campaign(basic)
    out = Path("out") / "basic"
    with held_elsewhere(out) as holder:
        started = read_lock(out)["started"]
        result = cli.invoke(app, ["campaign", "test.yaml", "--out", "out"])
        assert result.exit_code == 2 and result.stdout == ""
        assert result.stderr == (f"out/basic: in use by another rtahs process (x: pid {holder.pid} on host {socket.gethostname()}, started "
                                 f"{started}); wait for it to finish\n")
        assert sorted(p.name for p in out.iterdir()) == ["lock"]  # nothing written


def test_a_sigkilled_holder_leaves_a_lock_the_next_process_takes_without_a_warning(project):
    out = project / "out"
    pid = killed_holder(out)
    assert read_lock(out)["pid"] == pid and not is_held(out / "lock")  # the file stays, the kernel released the lock
    with CampaignLock(out, "me"):
        assert is_held(out / "lock")
        assert json.loads((out / "lock").read_text())["pid"] == os.getpid()
    assert not (out / "lock").exists()


@pytest.mark.parametrize("text", ["", "{not json", json.dumps({"pid": 1, "host": "elsewhere", "started": "2025-01-01T00:00:00.000Z"})])
def test_a_lock_file_nobody_holds_is_taken_whatever_it_says(project, text):
    out = project / "out"
    out.mkdir()
    (out / "lock").write_text(text)  # torn by a crash, or naming a live pid on another host: no guess either way
    with CampaignLock(out, "me"):
        assert read_lock(out)["command"] == "me"


def test_dry_run_tells_a_left_over_lock_from_a_held_one(project, write_campaign, basic):
    path = write_campaign(basic)
    out = project / "results" / "basic"
    pid = killed_holder(out)
    dry = cli.invoke(app, ["campaign", str(path), "--out", str(project / "results"), "--dry-run"])
    assert dry.exit_code == 0 and f"has a lock left by pid {pid} " in dry.stdout and "which has ended: the campaign takes it" in dry.stdout
    with held_elsewhere(out) as holder:
        dry = cli.invoke(app, ["campaign", str(path), "--out", str(project / "results"), "--dry-run"])
        assert dry.exit_code == 0 and f"note: {out} is in use (lock: pid {holder.pid}" in dry.stdout
        with pytest.raises(LockHeld):  # the dry run's look at the lock left it held
            CampaignLock(out).acquire()


def test_a_forked_child_shares_the_lock_and_does_not_release_it(project):
    out = project / "out"
    with CampaignLock(out, "parent") as lock:
        child = os.fork()
        if child == 0:
            lock.release()  # a worker's stray release: nothing happens
            os._exit(0)
        os.waitpid(child, 0)
        assert (out / "lock").exists() and is_held(out / "lock")
        with pytest.raises(LockHeld, match=r"\(parent: pid "):
            CampaignLock(out, "other").acquire()


def test_one_lock_per_folder(project):
    out = project / "out"
    with CampaignLock(out, "first"):
        with pytest.raises(LockHeld):
            CampaignLock(out, "second").acquire()  # this very process: not taken over while held
    with CampaignLock(out, "third"):
        assert is_held(out / "lock")


# --- provenance ----------------------------------------------------------------------------------

def test_provenance_in_run_json(project, planned):
    campaign, runs = planned()
    out = project / "results" / "basic"
    run_campaign(campaign, runs[:1], out, progress=False)
    record = read_json(out / "runs" / runs[0].run_id / "run.json")
    versions = record["versions"]
    assert set(versions) == {"numpy", "scipy", "pandas", "pyarrow", "numba", "pydantic", "rtahs", "python"}
    import numpy
    import pyarrow
    assert versions["numpy"] == numpy.__version__ and versions["pyarrow"] == pyarrow.__version__
    assert versions["python"] == ".".join(map(str, sys.version_info[:3]))
    git = record["git"]
    assert git["revision"] is None or len(git["revision"]) == 40
    assert git["dirty"] in (True, False, None) and (git["dirty"] is None) == (git["revision"] is None)
    assert record["host"] == socket.gethostname() and record["seed"] == runs[0].seed
    assert record["started_at"] <= record["finished_at"]
    assert {"wall_s", "run_wall_s"} <= set(record["timing"]) and record["timing"]["pacing"] == "compiled"


def test_git_state_outside_a_work_tree(tmp_path):
    assert provenance.git_state(tmp_path) == {"revision": None, "dirty": None}


def test_stale_runs_of_an_empty_folder(tmp_path):
    assert stale_runs(tmp_path, []) == []
