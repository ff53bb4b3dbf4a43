"""The Dask executor: the same bytes as ``--jobs 1``, the client alone writes, a dead worker costs nothing,
Ctrl-C as with local jobs; and ``store: metrics`` (no time series kept), which resume, verify, the
report and the replay understand.

The campaign is eight short free vibrations of the real ``free_vibration`` procedure (Dask workers
are fresh processes: they know the built-in procedures, not the test doubles of conftest). A
LocalCluster of two worker processes is shared by the module (``cluster``); the runner reaches
it through its scheduler's address, as ``--scheduler`` does.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rtahs import channels as ch

from rtahs.campaign.actions import KEEP, NO_TIMESERIES, plan_actions
from rtahs.campaign.compare import differences
from rtahs.campaign.executors import DaskSettings
from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.runner import run_campaign
from rtahs.cli import app
from rtahs.results.journal import END_STATES, read_journal
from rtahs.results.layout import TIMESERIES
from rtahs.results.store import ROW_GROUP_TICKS, TimeseriesBuffer, TimeseriesWriter, partial_path, read_json
from rtahs.results.tables import TimeseriesNotStored, load_recording
from rtahs.results.verify import check_folder

distributed = pytest.importorskip("distributed")

FV = """\
    procedure: free_vibration
    params: {frequency_hz: 4.0, initial_displacement_mm: 5.0, duration_s: 1.5, lead_in_s: 0.3, hold_s: 0.1}
"""
SMALL = """\
    name: small
    seed: 5
    steps:
      - name: free
        procedure: fv{store}
        grid:
          product:
            mass_kg: [15.0, 20.0, 25.0, 30.0]
            damping_pct: [6.0, 8.0]
"""
cli = CliRunner()


@pytest.fixture(scope="module")
def cluster():
    """Two Dask worker processes, one thread each, and a client of the test's own (to watch and kill them)."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=50) as local, distributed.Client(local, set_as_default=False) as client:
        yield local, client


@pytest.fixture
def lab(project: Path) -> Path:
    (project / "procedures" / "fv.yaml").write_text(textwrap.dedent(FV))
    for name, store in (("small", ""), ("metrics", "\n    store: metrics")):
        (project / "campaigns" / f"{name}.yaml").write_text(textwrap.dedent(SMALL).replace("{store}", store))
    return project


def run(lab: Path, campaign: str, out: str, *, dask: DaskSettings | None = None, jobs: int = 1):
    plan = load_campaign(lab / "campaigns" / f"{campaign}.yaml")
    runs = plan_runs(plan)
    out_dir = lab / out / plan.spec.name
    return run_campaign(plan, runs, out_dir, progress=False, jobs=jobs, dask=dask), out_dir, runs


def on(cluster) -> DaskSettings:
    return DaskSettings(cluster[0].scheduler_address, workers=0)


@pytest.mark.parametrize("finished", [True, False], ids=["finished", "raised"])
def test_the_time_series_in_memory_is_the_bytes_of_the_file(tmp_path, finished):
    """What a Dask worker keeps (``TimeseriesBuffer``) is what a local run writes (``TimeseriesWriter``):
    the Parquet file of a finished run (two row groups here), or the Arrow stream a run that raised leaves."""
    chunks = [np.random.default_rng(k).normal(size=(n, ch.N_RECORD)) for k, n in enumerate((40_000, 30_000, 5))]
    files: dict[str, bytes] = {}
    writers = [TimeseriesWriter(tmp_path / TIMESERIES, 0.002, {"note": "x"}), TimeseriesBuffer(Path(TIMESERIES), 0.002, {"note": "x"}, files)]
    for writer in writers:
        for chunk in chunks:
            writer(chunk)
        writer.close()
    if finished:
        on_disk, in_memory = (writer.finish("finished", "") for writer in writers)
        assert files[TIMESERIES] == (tmp_path / TIMESERIES).read_bytes() and list(files) == [TIMESERIES]
        assert in_memory.n_ticks == on_disk.n_ticks == sum(len(c) for c in chunks) > ROW_GROUP_TICKS
        assert np.array_equal(in_memory["measured_heave_m"], on_disk["measured_heave_m"])
    else:
        partial = partial_path(Path(TIMESERIES)).name
        assert files == {partial: (tmp_path / partial).read_bytes()}


def test_dask_results_are_the_bytes_of_one_job(lab, cluster):
    reference, ref_dir, _ = run(lab, "small", "one")
    result, out_dir, runs = run(lab, "small", "dask", dask=on(cluster))
    assert reference.complete and result.complete
    assert differences(ref_dir, out_dir) == []
    begin = next(e for e in read_journal(out_dir / "journal.jsonl") if e.get("event") == "begin")
    assert begin["executor"] == "dask" and begin["workers"] == 2
    end = next(e for e in read_journal(out_dir / "journal.jsonl") if e.get("event") == "end")  # the cluster's own times, for make bench
    assert end["dask_start_s"] > 0 and end["dask_warm_up_s"] > 0 and end["dask_close_s"] > 0
    again, _, _ = run(lab, "small", "dask", dask=on(cluster))  # resumed: every run kept, nothing sent
    assert again.kept == {r.run_id for r in runs}


def test_a_killed_worker_loses_only_the_runs_of_its_task_which_run_again(lab, cluster):
    local, client = cluster
    pids = {nanny.worker_address: nanny.process.pid for nanny in local.workers.values()}
    killed: list[int] = []

    def kill_a_busy_worker() -> None:
        deadline = time.monotonic() + 60
        while not killed and time.monotonic() < deadline:
            for address, keys in client.processing().items():
                if any(str(key).startswith("runs-") for key in keys) and address in pids:
                    os.kill(pids[address], signal.SIGKILL)  # the worker holds a task of runs: it dies with it
                    killed.append(pids[address])
                    return
            time.sleep(0.001)

    killer = threading.Thread(target=kill_a_busy_worker)
    killer.start()
    result, out_dir, runs = run(lab, "small", "dask", dask=on(cluster))
    killer.join()
    assert killed, "no worker was seen holding a run"
    reference, ref_dir, _ = run(lab, "small", "one")
    assert result.complete and set(result.statuses.values()) == {"finished"}
    assert differences(ref_dir, out_dir) == []
    client.wait_for_workers(2, timeout=60)  # its nanny started another: the module's cluster has two again


def test_store_metrics_keeps_metrics_and_tables_only_and_resumes_verifies_and_reports(lab, cluster):
    kept_all, all_dir, _ = run(lab, "small", "all", dask=on(cluster))
    result, out_dir, runs = run(lab, "metrics", "dask", dask=on(cluster))
    local, local_dir, _ = run(lab, "metrics", "local", jobs=2)
    assert result.complete and local.complete
    assert differences(local_dir, out_dir) == []  # in memory (Dask) or written and dropped (local): the same folder
    for name in ("runs.parquet", "summary/free.csv"):  # analyzed from the time series as stored, as when it is kept
        assert (out_dir / name).read_bytes() == (all_dir / name).read_bytes()
    record = read_json(out_dir / "runs" / runs[0].run_id / "run.json")
    assert record["store"] == "metrics" and TIMESERIES not in record["files"]
    assert not (out_dir / "runs" / runs[0].run_id / TIMESERIES).exists()
    assert check_folder(out_dir).problems() == []  # the missing time series is what run.json says: no problem
    assert {a.kind for a in plan_actions(out_dir, runs)} == {KEEP}
    recording = load_recording(out_dir, runs[0].run_id)
    assert recording.metadata["release_time_s"] > 0 and recording.n_ticks == record["recording"]["n_ticks"]
    with pytest.raises(TimeseriesNotStored, match="store: metrics"):
        recording["measured_heave_m"]
    assert "No figures: run " in (out_dir / "report" / "report.md").read_text()
    wanted = plan_runs(load_campaign(lab / "campaigns" / "small.yaml"))  # the step now keeps time series
    assert [a.kind for a in plan_actions(out_dir, wanted)] == [NO_TIMESERIES] * len(wanted)
    replay = cli.invoke(app, ["replay", str(out_dir / "runs" / runs[0].run_id)])
    assert replay.exit_code == 2 and "kept metrics only" in replay.output


@pytest.mark.parametrize("args, message", [
    (["--scheduler", "tcp://127.0.0.1:1"], "only with --executor dask"),
    (["--executor", "dask", "--realtime"], "--realtime"),
    (["--executor", "dask", "--scheduler", "tcp://127.0.0.1:1", "--jobs", "2"], "leave --jobs out"),
    (["--executor", "spark"], "allowed: local, dask"),
])
def test_contradicting_executor_options_exit_2_writing_nothing(lab, args, message):
    result = cli.invoke(app, ["campaign", "campaigns/small.yaml", "--out", "out", *args])
    assert result.exit_code == 2 and message in result.output
    assert not (lab / "out").exists()


@pytest.mark.slow
def test_an_unreachable_scheduler_exits_2_writing_nothing(lab):
    result = cli.invoke(app, ["campaign", "campaigns/small.yaml", "--out", "out", "--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"])
    assert result.exit_code == 2 and "cannot reach the Dask scheduler" in result.output
    assert not (lab / "out").exists()


@pytest.mark.slow
def test_ctrl_c_to_the_group_lets_the_runs_out_finish_and_resumes_to_the_same_bytes(lab):
    """``--executor dask --jobs 2`` starts its own LocalCluster, whose workers ignore the terminal's Ctrl-C.
    40 runs of 60 s: the runs out when Ctrl-C comes (tasks of ~0.1 s of a worker each, two per
    worker, ``executors.TASK_TARGET_S``) are fewer than the campaign's."""
    many = textwrap.dedent(SMALL).replace("{store}", "").replace("name: small", "name: many").replace(
        "damping_pct: [6.0, 8.0]", "damping_pct: [4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 8.5]")
    (lab / "campaigns" / "many.yaml").write_text(many)
    (lab / "procedures" / "fv.yaml").write_text(textwrap.dedent(FV).replace("duration_s: 1.5", "duration_s: 60.0"))
    process = subprocess.Popen([sys.executable, "-m", "rtahs.cli", "campaign", "campaigns/many.yaml", "--out", "out", "--executor",
                                "dask", "--jobs", "2"], cwd=lab, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    journal = lab / "out" / "many" / "journal.jsonl"
    deadline = time.monotonic() + 120
    while sum(1 for e in read_journal(journal) if e.get("state") == "finished") < 3:
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.005)
    os.killpg(process.pid, signal.SIGINT)  # as a terminal does: the client and its workers
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, (stdout, stderr)
    entries = read_journal(journal)
    started = [e["run_id"] for e in entries if e.get("state") == "started"]
    ended = {e["run_id"]: e["state"] for e in entries if e.get("state") in END_STATES}
    assert set(ended) == set(started) and set(ended.values()) == {"finished"}  # the runs out came back and were stored
    assert 3 <= len(started) < 40
    assert sorted(p.name for p in (lab / "out" / "many" / "runs").iterdir()) == sorted(started)
    resumed = cli.invoke(app, ["campaign", "campaigns/many.yaml", "--out", "out", "--executor", "dask", "--jobs", "2"])
    assert resumed.exit_code == 0, resumed.output
    assert f"40 finished ({len(started)} kept from before)" in resumed.stdout
    reference = cli.invoke(app, ["campaign", "campaigns/many.yaml", "--out", "reference"])
    assert reference.exit_code == 0, reference.output
    assert differences(lab / "out" / "many", lab / "reference" / "many") == []
