"""Ctrl-C and a second process, for real: ``python -m rtahs.cli campaign ...`` in a subprocess, sent SIGINT.

The campaign is three short free vibrations of the real ``free_vibration`` procedure (a tiny
procedures file in the test's project), paced at the wall clock (``--realtime``, 1.9, 3.4 and
1.9 s) so that a signal sent 0.5 s into the second run lands inside it. What DESIGN.md section 4 and issue 4 promise:

* first Ctrl-C during a stepped run: the tick finishes, the controller ramps to rest (rule
  ``operator_stop``), the partial run is stored ``interrupted`` with readable Parquet, earlier runs
  are intact, nothing further starts, exit 130; re-running completes the campaign with the same
  bytes as an uninterrupted one;
* a second Ctrl-C: out at once (exit 130), finished runs intact, the lock released;
* ``--jobs 2``: a terminal's Ctrl-C reaches the whole process group; the workers ignore it, the
  parent submits nothing more and lets the runs in flight finish; exit 130; resumed with
  ``--jobs 2`` the results are byte-identical to ``--jobs 1``;
* SIGTERM (a scheduler, ``kill``, a CI cancel) does what Ctrl-C does, alone or to the group;
* a second process on the same results folder stops at once with one line and exit 2.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from rtahs.campaign.compare import differences
from rtahs.results.journal import last_states, read_journal
from rtahs.results.store import read_json, read_timeseries
from rtahs.cli import app
from rtahs.execution import run_free, run_stepped
from rtahs.rig.simulated import SimulatedRig

RAMP_S = 0.5
FREE_VIBRATION = """\
    procedure: free_vibration
    params: {mass_kg: 15.0, frequency_hz: 4.0, damping_pct: 6.0, initial_displacement_mm: 5.0,
             duration_s: 1.5, lead_in_s: 0.3, hold_s: 0.1}
"""
TINY = f"""\
    name: tiny
    seed: 3
    controller:
      safety: {{ramp_to_rest_s: {RAMP_S}, overrun_ms: 1000.0}}  # a shared machine's stalls must not trip deadline_overrun here
    steps:
      - name: free
        procedure: fv
        grid:
          zip:  # the second run is the long one: the signal lands well inside it even on a busy machine
            mass_kg: [15.0, 20.0, 25.0]
            duration_s: [1.5, 3.0, 1.5]
"""
MANY = """\
    name: many
    seed: 4
    steps:
      - name: free
        procedure: fv
        params: {duration_s: 10.0}
        grid:
          product:
            mass_kg: [15.0, 20.0, 25.0, 30.0]
            damping_pct: [4.0, 5.0, 6.0]
"""
cli = CliRunner()


@pytest.fixture
def lab(project: Path) -> Path:
    """The test project with procedures/fv.yaml (kind free_vibration) and campaigns tiny.yaml and many.yaml."""
    (project / "procedures" / "fv.yaml").write_text(textwrap.dedent(FREE_VIBRATION))
    (project / "campaigns" / "tiny.yaml").write_text(textwrap.dedent(TINY))
    (project / "campaigns" / "many.yaml").write_text(textwrap.dedent(MANY))
    return project


def start(lab: Path, *args: str, new_session: bool = False) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "rtahs.cli", "campaign", *args], cwd=lab, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=new_session)


def wait_for(journal: Path, state: str, count: int, process: subprocess.Popen, timeout_s: float = 60.0) -> float:
    """Poll the journal until ``count`` run lines have ``state``; returns when (perf_counter)."""
    deadline = time.perf_counter() + timeout_s
    while time.perf_counter() < deadline:
        if sum(1 for e in read_journal(journal) if e.get("state") == state) >= count:
            return time.perf_counter()
        assert process.poll() is None, process.communicate()
        time.sleep(0.005)
    raise AssertionError(f"no {count} x {state} in {journal} after {timeout_s} s")


def differing(out: Path, reference: Path) -> list[str]:
    """``compare.differences`` (the wall clock's files and fields aside) without the report: the report of a
    campaign with a paced run also shows that run's tick timing."""
    return [name for name in differences(out, reference) if not name.startswith("report/")]


def test_first_ctrl_c_ramps_the_stepped_run_to_rest_and_keeps_what_finished(lab):
    out = lab / "out" / "tiny"
    process = start(lab, "campaigns/tiny.yaml", "--out", "out", "--realtime")
    wait_for(out / "journal.jsonl", "started", 1, process)
    # meanwhile a second process on the same folder stops at once: one line, exit 2, nothing touched
    second = subprocess.run([sys.executable, "-m", "rtahs.cli", "campaign", "campaigns/tiny.yaml", "--out", "out"], cwd=lab,
                            capture_output=True, text=True, check=False)
    assert second.returncode == 2, second
    assert second.stdout == "" and second.stderr.count("\n") == 1
    assert second.stderr.startswith(f"out/tiny: in use by another rtahs process (rtahs campaign campaigns/tiny.yaml --out out --realtime: pid {process.pid} on host ")
    assert second.stderr.endswith("); wait for it to finish\n")  # the kernel's lock: held while that process lives
    wait_for(out / "journal.jsonl", "started", 2, process)
    time.sleep(0.5)
    sent = time.perf_counter()
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=30)
    after_s = time.perf_counter() - sent
    assert process.returncode == 130, (stdout, stderr)
    assert "Ctrl-C: finishing the run in flight safely" in stderr
    assert after_s < 2.5, after_s  # the ramp (0.5 s), storing, tables; not the rest of the run (~2.9 s)
    runs = [e for e in read_journal(out / "journal.jsonl") if e.get("state") == "planned"]
    first, second_run, third = (run["run_id"] for run in runs)
    assert read_json(out / "runs" / first / "run.json")["status"] == "finished"
    record = read_json(out / "runs" / second_run / "run.json")
    assert record["status"] == "interrupted" and record["trip_rule"] == "operator_stop"
    assert record["reason"].startswith("operator_stop: interrupted by the operator at t = ")
    assert record["metrics"] == {} and record["timing"]["pacing"] == "realtime"
    partial = read_timeseries(out / "runs" / second_run / "timeseries.parquet")
    assert partial.status == "interrupted"
    ramp_ticks = int(RAMP_S / 0.002)
    status = partial["status"]
    assert 0.4 / 0.002 < partial.n_ticks < 3.3 / 0.002  # the plan is 3.44 s: stopped before its end
    assert np.all(status[:-ramp_ticks] == 0) and np.all(status[-ramp_ticks:-1] == 1) and status[-1] == 2
    assert partial["command_heave_m"][-1] == 0.0  # at rest
    assert not (out / "runs" / third).exists()
    last = last_states(read_journal(out / "journal.jsonl"))
    assert [last[r]["state"] for r in (first, second_run, third)] == ["finished", "interrupted", "planned"]
    assert "interrupted" in stdout and "resume with: rtahs campaign campaigns/tiny.yaml --out out --realtime" in stdout
    table = pd.read_parquet(out / "runs.parquet")
    assert list(table["status"]) == ["finished", "interrupted"]
    assert not (out / "lock").exists()

    # re-running completes it (unpaced: the same bytes, the same run ids) ...
    resumed = cli.invoke(app, ["campaign", "campaigns/tiny.yaml", "--out", "out"])
    assert resumed.exit_code == 0, resumed.output
    assert "3 finished (1 kept from before)" in resumed.stdout
    # ... with the results of a campaign nobody interrupted
    reference = cli.invoke(app, ["campaign", "campaigns/tiny.yaml", "--out", "reference"])
    assert reference.exit_code == 0, reference.output
    assert differing(out, lab / "reference" / "tiny") == []


def test_second_ctrl_c_stops_at_once(lab):
    out = lab / "out" / "tiny"
    process = start(lab, "campaigns/tiny.yaml", "--out", "out", "--realtime")
    wait_for(out / "journal.jsonl", "started", 2, process)
    time.sleep(0.3)
    process.send_signal(signal.SIGINT)
    time.sleep(0.1)
    sent = time.perf_counter()
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=30)
    assert process.returncode == 130, (stdout, stderr)
    assert time.perf_counter() - sent < 2.0  # ~0.3 s of it is the interpreter's exit; the run had ~2.5 s to go
    assert "tiny: stopped at once by a second Ctrl-C; finished runs are intact; resume with: rtahs campaign campaigns/tiny.yaml" in stderr
    last = last_states(read_journal(out / "journal.jsonl"))
    first, second_run, third = last
    assert read_json(out / "runs" / first / "run.json")["status"] == "finished"
    assert read_timeseries(out / "runs" / first / "timeseries.parquet").n_ticks > 0
    assert not (out / "runs" / second_run / "run.json").exists()
    assert last[second_run]["state"] == "interrupted" and last[second_run]["reason"] == "stopped at once by a second Ctrl-C"
    assert last[third]["state"] == "planned"
    assert not (out / "lock").exists()
    assert not list(out.rglob("*.tmp"))
    dry = cli.invoke(app, ["campaign", "campaigns/tiny.yaml", "--out", "out", "--dry-run"])
    assert f"run (unfinished: interrupted)  free [1] {second_run}" in dry.stdout
    resumed = cli.invoke(app, ["campaign", "campaigns/tiny.yaml", "--out", "out"])
    assert resumed.exit_code == 0 and "3 finished (1 kept from before)" in resumed.stdout, resumed.output


def test_sigterm_stops_like_the_first_ctrl_c_and_a_second_stops_at_once(lab):
    """A scheduler's or CI's SIGTERM: the stepped run ramps to rest and is stored ``interrupted``, exit
    130; a second SIGTERM (in the next session) cuts the run in flight short."""
    out = lab / "out" / "tiny"
    process = start(lab, "campaigns/tiny.yaml", "--out", "out", "--realtime")
    wait_for(out / "journal.jsonl", "started", 2, process)
    time.sleep(0.5)
    process.send_signal(signal.SIGTERM)
    stdout, stderr = process.communicate(timeout=30)
    assert process.returncode == 130, (stdout, stderr)
    assert "SIGTERM: finishing the run in flight safely" in stderr
    assert "stopped by SIGTERM" in stdout
    first, second_run, third = (e["run_id"] for e in read_journal(out / "journal.jsonl") if e.get("state") == "planned")
    record = read_json(out / "runs" / second_run / "run.json")
    assert record["status"] == "interrupted" and record["trip_rule"] == "operator_stop"
    assert read_timeseries(out / "runs" / second_run / "timeseries.parquet")["command_heave_m"][-1] == 0.0  # at rest
    assert not (out / "runs" / third).exists() and not (out / "lock").exists()

    again = start(lab, "campaigns/tiny.yaml", "--out", "out", "--realtime")  # re-runs the interrupted run first
    wait_for(out / "journal.jsonl", "started", 3, again)
    time.sleep(0.3)
    again.send_signal(signal.SIGTERM)
    time.sleep(0.1)
    again.send_signal(signal.SIGTERM)
    stdout, stderr = again.communicate(timeout=30)
    assert again.returncode == 130, (stdout, stderr)
    assert "tiny: stopped at once by a second SIGTERM; finished runs are intact" in stderr
    last = last_states(read_journal(out / "journal.jsonl"))
    assert last[second_run] == {**last[second_run], "state": "interrupted", "reason": "stopped at once by a second SIGTERM"}
    assert read_json(out / "runs" / first / "run.json")["status"] == "finished"
    assert not (out / "lock").exists()


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["ctrl_c", "sigterm"])
def test_a_stop_signal_with_two_jobs_lets_the_runs_in_flight_finish(lab, stop):
    out = lab / "out" / "many"
    process = start(lab, "campaigns/many.yaml", "--out", "out", "--jobs", "2", new_session=True)
    wait_for(out / "journal.jsonl", "finished", 3, process)
    os.killpg(process.pid, stop)  # as a terminal (or a SIGTERM to the group) does: the parent and its workers
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, (stdout, stderr)
    entries = read_journal(out / "journal.jsonl")
    started = [e["run_id"] for e in entries if e.get("state") == "started"]
    ended = {e["run_id"]: e["state"] for e in entries if e.get("state") in ("finished", "failed", "aborted", "interrupted")}
    assert set(ended) == set(started) and set(ended.values()) == {"finished"}  # the workers survived the signal
    assert 3 <= len(started) < 12
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(started)
    resumed = cli.invoke(app, ["campaign", "campaigns/many.yaml", "--out", "out", "--jobs", "2"])
    assert resumed.exit_code == 0, resumed.output
    assert f"12 finished ({len(started)} kept from before)" in resumed.stdout
    reference = cli.invoke(app, ["campaign", "campaigns/many.yaml", "--out", "reference", "--jobs", "1"])
    assert reference.exit_code == 0, reference.output
    assert differing(out, lab / "reference" / "many") == []


@pytest.mark.parametrize("finished", [2, 7])
def test_sigkill_of_parent_and_workers_leaves_no_half_written_file_and_resumes_to_the_same_bytes(lab, finished):
    """What ``make crash-test`` does ten times on the 108-case campaign, once here on a small one:
    SIGKILL to the process group (a power cut) once ``finished`` runs have finished."""
    from rtahs.campaign.compare import unreadable

    out = lab / "out" / "many"
    process = start(lab, "campaigns/many.yaml", "--out", "out", "--jobs", "2", new_session=True)
    wait_for(out / "journal.jsonl", "finished", finished, process)
    os.killpg(process.pid, signal.SIGKILL)
    process.communicate(timeout=30)
    assert process.returncode == -signal.SIGKILL
    assert unreadable(out) == []
    assert (out / "lock").exists()  # left by the killed process: stale, taken over below
    resumed = cli.invoke(app, ["campaign", "campaigns/many.yaml", "--out", "out", "--jobs", "2"])
    assert resumed.exit_code == 0, resumed.output
    kept = int(re.search(r"12 finished \((\d+) kept from before\)", resumed.stdout).group(1))
    assert finished <= kept < 12  # a run may have finished between the look at the journal and the kill
    assert not list(out.rglob("*.tmp"))
    reference = cli.invoke(app, ["campaign", "campaigns/many.yaml", "--out", "reference", "--jobs", "1"])
    assert reference.exit_code == 0, reference.output
    assert differences(out, lab / "reference" / "many") == []


def _children(pid: int) -> list[int]:
    kids = []
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            fields = dict(line.split(":\t", 1) for line in status.read_text().splitlines() if ":\t" in line)
        except OSError:
            continue
        if fields.get("PPid", "").strip() == str(pid):
            kids.append(int(status.parent.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = next(line for line in Path(f"/proc/{pid}/status").read_text().splitlines() if line.startswith("State:"))
    except (OSError, StopIteration):
        return False
    return "Z" not in state.split()[1]  # a zombie has died: only its exit status is left to collect


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers die with their parent through Linux's PR_SET_PDEATHSIG")
def test_workers_die_with_a_parent_killed_alone(lab):
    """The OOM killer takes the parent only: its workers, which ignore SIGINT and SIGTERM, must not
    stay behind blocked on their queue."""
    out = lab / "out" / "many"
    with open(lab / "output.txt", "w") as output:  # not pipes: orphans would hold them open
        process = subprocess.Popen([sys.executable, "-m", "rtahs.cli", "campaign", "campaigns/many.yaml", "--out", "out", "--jobs", "2"],
                                   cwd=lab, stdout=output, stderr=output)
    workers: list[int] = []
    try:
        wait_for(out / "journal.jsonl", "finished", 2, process)
        workers = _children(process.pid)
        assert len(workers) >= 2, workers
        process.kill()
        process.wait(timeout=30)
        deadline = time.perf_counter() + 10
        while any(_alive(pid) for pid in workers) and time.perf_counter() < deadline:
            time.sleep(0.05)
        assert not any(_alive(pid) for pid in workers)
    finally:
        for pid in [process.pid, *workers]:
            try:
                os.kill(pid, signal.SIGKILL)  # whatever the outcome, leave nothing behind
            except ProcessLookupError:
                pass


def test_operator_stop_is_the_safety_ramp_with_its_own_rule():
    """In-process oracle: the stepped loop asked to stop before tick k ramps exactly like a trip at k."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from control.helpers import DT, controller_config, free_vibration_plan, rig_config

    plan = free_vibration_plan(15.0, 3.0, 0.005, initial_m=0.005, ramp_s=0.5, free_s=3.0, force_feedback=True)
    controller = controller_config()
    asked = iter(range(10**6))
    stop_at = 600
    outcome = run_stepped(plan, SimulatedRig(rig_config(), DT), controller, 5, stop_requested=lambda: next(asked) >= stop_at)
    free = run_free(plan, SimulatedRig(rig_config(), DT), controller, 5)
    n_ramp = int(round(controller.safety.ramp_to_rest_s / DT))
    assert outcome.status == "interrupted" and outcome.trip_rule == "operator_stop"
    assert outcome.reason == f"operator_stop: interrupted by the operator at t = {stop_at * DT:.3f} s (tick {stop_at})"
    assert outcome.record.shape[0] == stop_at + n_ramp
    assert outcome.record[:stop_at].tobytes() == free.record[:stop_at].tobytes()  # untouched until the stop
    command = outcome.channel("command_heave_m")
    k = np.arange(1, n_ramp + 1)
    np.testing.assert_allclose(command[stop_at:], command[stop_at - 1] * 0.5 * (1 + np.cos(np.pi * k / n_ramp)), rtol=0, atol=1e-15)
    target = outcome.channel("target_heave_m")
    assert np.all(target[stop_at:] == target[stop_at])  # the numerical substructure froze
    assert free.status == "finished"
