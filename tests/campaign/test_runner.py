import os
import signal
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from rtahs.campaign import runner
from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.runner import run_campaign
from rtahs.results.journal import last_states, read_journal
from rtahs.results.store import read_json, read_timeseries
from rtahs.campaign.summaries import rebuild_from_store


@pytest.fixture
def planned(project, write_campaign, basic):
    campaign = load_campaign(write_campaign(basic))
    return campaign, plan_runs(campaign)


def test_results_folder(project, planned):
    campaign, runs = planned
    out = project / "results" / "basic"
    result = run_campaign(campaign, runs, out, progress=False)
    assert result.exit_code == 0 and set(result.statuses.values()) == {"finished"}
    assert yaml.safe_load((out / "campaign.yaml").read_text())["steps"][0]["params"]["duration_s"] == 0.4
    record = read_json(out / "runs" / runs[0].run_id / "run.json")
    assert record["status"] == "finished" and record["run_id"] == runs[0].run_id and record["seed"] == runs[0].seed
    assert record["params"]["mass_kg"] == 10.0 and record["rig"]["motor"]["stroke_mm"] == 35.0
    assert set(record["versions"]) == {"numpy", "scipy", "pandas", "pyarrow", "numba", "pydantic", "rtahs", "python"}
    assert all(record["versions"].values())
    assert set(record["git"]) == {"revision", "dirty"} and record["host"]
    assert record["started_at"] <= record["finished_at"] and record["finished_at"].endswith("Z")
    assert {"wall_s", "run_wall_s"} <= set(record["timing"]) and record["timing"]["pacing"] == "compiled"  # outcome.timing + the run's wall time
    assert record["simulated_s"] == pytest.approx(0.4) and record["timing"]["run_wall_s"] > 0
    assert read_timeseries(out / "runs" / runs[0].run_id / "timeseries.parquet").n_ticks == 200
    table = pd.read_parquet(out / "runs.parquet")
    assert list(table["run_id"]) == [r.run_id for r in runs]
    assert {"step", "procedure", "status", "reason", "rig.load_cell.noise_n", "params.mass_kg", "peak_mm", "label"} <= set(table.columns)
    assert table["peak_mm"].iloc[0] == pytest.approx(5.0, rel=1e-3)
    assert pd.read_csv(out / "summary" / "free.csv")["params.mass_kg"].tolist() == [10.0, 10.0, 20.0, 20.0]
    assert len(pd.read_csv(out / "summary" / "free_traces.csv")) == 4 * 5
    assert (out / "summary" / "other.csv").is_file()


def test_resume_skips_finished_runs_and_fresh_starts_over(project, planned):
    campaign, runs = planned
    out = project / "results" / "basic"
    run_campaign(campaign, runs, out, progress=False)
    marker = out / "runs" / runs[0].run_id / "run.json"
    stamp = marker.stat().st_mtime_ns
    again = run_campaign(campaign, runs, out, progress=False)
    assert again.skipped == len(runs) and again.exit_code == 0
    assert marker.stat().st_mtime_ns == stamp
    stale = out / "runs" / "0000000000000000"
    stale.mkdir()
    series = [(out / "runs" / r.run_id / "timeseries.parquet").read_bytes() for r in runs]
    fresh = run_campaign(campaign, runs, out, resume=False, progress=False)
    assert fresh.skipped == 0 and not stale.exists() and marker.stat().st_mtime_ns != stamp
    assert [(out / "runs" / r.run_id / "timeseries.parquet").read_bytes() for r in runs] == series  # same inputs, same bytes


def test_a_failing_analysis_marks_only_that_run(project, write_campaign, basic, capsys):
    campaign = load_campaign(write_campaign(basic), sets=["steps.other.params.fail_analysis=true"])
    runs = plan_runs(campaign)
    out = project / "results" / "basic"
    result = run_campaign(campaign, runs, out, progress=False)
    assert result.exit_code == 1
    assert list(result.statuses.values()) == ["finished"] * 4 + ["failed"]
    record = read_json(out / "runs" / runs[-1].run_id / "run.json")
    assert record["reason"] == "analysis failed: RuntimeError: analysis exploded [on purpose]"
    assert "Traceback" in record["error"]
    assert "other [0] " in capsys.readouterr().out
    assert run_campaign(campaign, runs, out, progress=False).skipped == 4  # the failed run is retried


def test_an_aborted_run_keeps_its_trip_reason(project, write_campaign, basic, capsys):
    campaign = load_campaign(write_campaign(basic), sets=["rig.load_cell.range_n=0.001"])
    result = run_campaign(campaign, plan_runs(campaign), project / "results" / "basic", progress=False)
    assert "aborted" in result.statuses.values() and result.exit_code == 1
    printed = capsys.readouterr().out
    assert "aborted: " in printed


def test_ctrl_c_during_a_free_run_completes_it_and_stops(project, planned, monkeypatch):
    """A real SIGINT to this process during the second (compiled, milliseconds) run: that run is
    completed and stored as finished, nothing further starts, the tables are rebuilt, exit 130."""
    campaign, runs = planned
    real = runner.execute_run
    calls = []

    def interrupted_second(run, directory, **kwargs):
        calls.append(run.run_id)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGINT)  # the runner's handler defers it
        return real(run, directory, **kwargs)

    monkeypatch.setattr(runner, "execute_run", interrupted_second)
    out = project / "results" / "basic"
    result = run_campaign(campaign, runs, out, progress=False)
    assert result.interrupted and result.exit_code == 130
    assert len(calls) == 2
    assert list(result.statuses.values()) == ["finished", "finished", "not run", "not run", "not run"]
    assert list(pd.read_parquet(out / "runs.parquet")["run_id"]) == [runs[0].run_id, runs[1].run_id]
    assert not (out / "runs" / runs[2].run_id).exists()
    assert rebuild_from_store(out, intact={runs[0].run_id, runs[1].run_id}) == []
    assert not (out / "lock").exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the handler is put back


def test_a_second_ctrl_c_stops_at_once(project, planned, monkeypatch):
    campaign, runs = planned
    real = runner.execute_run
    calls = []

    def twice(run, directory, **kwargs):
        calls.append(run.run_id)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)  # raises KeyboardInterrupt here
        return real(run, directory, **kwargs)

    monkeypatch.setattr(runner, "execute_run", twice)
    out = project / "results" / "basic"
    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign, runs, out, progress=False)
    assert read_json(out / "runs" / runs[0].run_id / "run.json")["status"] == "finished"
    assert not (out / "runs" / runs[1].run_id / "run.json").exists()
    last = last_states(read_journal(out / "journal.jsonl"))
    assert last[runs[0].run_id]["state"] == "finished"
    assert last[runs[1].run_id]["state"] == "interrupted" and "second Ctrl-C" in last[runs[1].run_id]["reason"]
    assert last[runs[2].run_id]["state"] == "planned"
    assert not (out / "lock").exists()
    monkeypatch.setattr(runner, "execute_run", real)
    again = run_campaign(campaign, runs, out, progress=False)
    assert again.exit_code == 0 and again.skipped == 1


def test_a_second_ctrl_c_between_the_runs_and_the_report_still_ends_the_journal(project, planned, monkeypatch):
    """The gap a review found: the plotting library's import, waited for before the report."""
    campaign, runs = planned
    out = project / "results" / "basic"

    def preload():  # in the runner's thread: once every run has finished, press Ctrl-C twice
        while sum(e.get("state") == "finished" for e in read_journal(out / "journal.jsonl")) < len(runs):
            time.sleep(0.01)
        time.sleep(0.2)  # the runs are over: the main thread waits for this thread
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(runner, "preload_report", preload)
    with pytest.raises(KeyboardInterrupt, match="^stopped at once by a second Ctrl-C$"):
        run_campaign(campaign, runs, out, progress=False, jobs=2)
    entries = read_journal(out / "journal.jsonl")
    assert entries[-1]["event"] == "end" and entries[-1]["outcome"] == "stopped at once by a second Ctrl-C"
    assert not (out / "lock").exists()


def test_a_first_ctrl_c_in_the_report_lets_it_finish_and_says_so(project, planned, monkeypatch, capfd):
    campaign, runs = planned
    real = runner._build_report

    def report(out_dir, jobs):
        os.kill(os.getpid(), signal.SIGINT)
        return real(out_dir, jobs)

    monkeypatch.setattr(runner, "_build_report", report)
    result = run_campaign(campaign, runs, project / "results" / "basic", progress=False)
    assert result.complete and result.exit_code == 0  # nothing was left to stop
    assert (project / "results" / "basic" / "report" / "index.html").is_file()
    assert "Ctrl-C: every run is stored; finishing the report" in capfd.readouterr().err


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_second_ctrl_c_in_the_report_ends_the_journal_and_names_itself(project, planned, monkeypatch, jobs):
    """Every run is stored when the report starts; a second stop signal there still closes the
    session's journal and says what stopped it (also through the CLI)."""
    campaign, runs = planned

    def report(out_dir, jobs):
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)  # raises KeyboardInterrupt here
        raise AssertionError("not reached")

    monkeypatch.setattr(runner, "_build_report", report)
    out = project / "results" / "basic"
    with pytest.raises(KeyboardInterrupt, match="^stopped at once by a second Ctrl-C$"):
        run_campaign(campaign, runs, out, progress=False, jobs=jobs)
    entries = read_journal(out / "journal.jsonl")
    assert entries[-1]["event"] == "end" and entries[-1]["outcome"] == "stopped at once by a second Ctrl-C"
    assert {e["state"] for e in last_states(entries).values()} == {"finished"}
    assert not (out / "lock").exists()
    from typer.testing import CliRunner

    from rtahs.cli import app

    result = CliRunner().invoke(app, ["campaign", "campaigns/test.yaml", "--out", "again", "--jobs", str(jobs)])
    assert result.exit_code == 130
    assert result.stderr.startswith("basic: stopped at once by a second Ctrl-C; finished runs are intact; resume with: rtahs campaign")


def test_progress_bar_runs(project, planned):
    campaign, runs = planned
    assert run_campaign(campaign, runs[:1], Path("results") / "basic", progress=True).exit_code == 0


_DOOMED: dict[str, object] = {}  # which run kills its worker, and the test's own process (forked workers inherit it)


def _dies_in_its_worker(run, directory, **kwargs):
    """``one_run.execute_run``, but the doomed run SIGKILLs its worker, as the OOM killer would (module level: pickled by name)."""
    from rtahs.campaign import one_run

    if os.getpid() != _DOOMED["parent"] and run.run_id == _DOOMED["run_id"]:
        os.kill(os.getpid(), signal.SIGKILL)
    return one_run.execute_run(run, directory, **kwargs)


def test_a_killed_local_worker_fails_the_runs_its_pool_held_and_runs_the_queued_ones_again(project, write_campaign, monkeypatch, capfd):
    """Two runs are out per worker (``executors.RUNS_OUT_PER_JOB``): when a worker dies, the pool
    breaks; only its first ``jobs`` runs out can have started, and those are failed. The runs queued
    behind them go out again to a new pool and finish."""
    from rtahs.campaign import executors

    text = """\
        name: many
        seed: 3
        steps:
          - name: free
            procedure: fake
            params: {frequency_hz: 2.0}
            grid:
              product:
                mass_kg: [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0, 17.0]
    """
    campaign = load_campaign(write_campaign(text))
    runs = plan_runs(campaign)
    doomed = runs[2].run_id  # the warm-up runs runs[0] in the parent; runs[1..4] go out first, two to each worker
    monkeypatch.setitem(_DOOMED, "run_id", doomed)
    monkeypatch.setitem(_DOOMED, "parent", os.getpid())
    monkeypatch.setattr(executors, "execute_run", _dies_in_its_worker)
    result = run_campaign(campaign, runs, project / "results" / "many", progress=False, jobs=2)
    failed = {i for i, status in result.statuses.items() if status == "failed"}
    assert doomed in failed and len(failed) <= 2  # the dead worker's run, and at most the other worker's
    assert all(result.reasons[i].startswith("worker process failed: BrokenProcessPool") for i in failed)
    assert set(result.statuses.values()) <= {"finished", "failed"}  # the queued runs ran again: none left out
    assert len(failed) + sum(status == "finished" for status in result.statuses.values()) == len(runs)
    assert "Traceback" not in capfd.readouterr().err  # one line per lost run, no traceback
