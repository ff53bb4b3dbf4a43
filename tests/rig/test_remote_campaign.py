"""A free-vibration campaign against ``rtahs rig-server`` in another process, through the CLI.

* lock-step, with 1 % of the tick datagrams dropped by the server: the campaign on
  ``rig.kind: remote`` gives the same data as on the local simulated rig, bit for bit (each loss
  made up by a resend, counted in run.json): every channel of every tick, every metric, every summary value. What differs
  is what says which rig it was: the run ids (a hash of the inputs, ``rig.kind`` among them), the
  time series' ``rig_kind`` metadata and run.json's ``rig`` block;
* killing the server mid-run (SIGKILL) trips ``communication_lost`` within the timeout; the run is
  stored ``aborted`` and the campaign goes on as its failure policy says (``--keep-going``: the
  later runs fail, each in one line saying the server did not answer; exit 1).
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
CAMPAIGN = """\
name: fv_remote
description: two short free vibrations, for the remote-rig tests
seed: 12
steps:
  - name: free_vibration
    procedure: free_vibration
    params: {lead_in_s: 1.0, hold_s: 0.5, duration_s: DURATION, frequency_hz: 3.0, damping_pct: 0.8, end_fraction: 0.6,
             initial_displacement_mm: 10.0}
    grid:
      product: {mass_kg: MASSES}
"""


def campaign_file(tmp_path: Path, duration_s: float, masses: list[float]) -> Path:
    path = tmp_path / "fv_remote.yaml"
    path.write_text(CAMPAIGN.replace("DURATION", str(duration_s)).replace("MASSES", str(masses)), encoding="utf-8")
    return path


def rtahs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rtahs.cli", *args], capture_output=True, text=True, cwd=REPO, timeout=300)


def start_server(*args: str) -> tuple[subprocess.Popen, int]:
    server = subprocess.Popen([sys.executable, "-m", "rtahs.cli", "rig-server", "--port", "0", *args], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, cwd=REPO)
    line = server.stdout.readline()
    match = re.search(r"on udp 127\.0\.0\.1:(\d+) ", line)
    assert match, line + server.stderr.read()
    return server, int(match.group(1))


def remote(port: int, timeout_ms: float) -> list[str]:
    return ["--set", "rig.kind=remote", "--set", f"rig.remote.port={port}", "--set", f"rig.remote.timeout_ms={timeout_ms}"]


def runs_of(folder: Path) -> pd.DataFrame:
    return pd.read_parquet(folder / "runs.parquet").sort_values("index").reset_index(drop=True)


def test_lock_step_over_lossy_udp_gives_the_local_campaign_s_data(tmp_path):
    path = campaign_file(tmp_path, 4.0, [60.0, 15.0])
    local = rtahs("campaign", str(path), "--out", str(tmp_path / "local"), "--procedures", str(REPO / "procedures"))
    assert local.returncode == 0, local.stdout + local.stderr
    server, port = start_server("--lockstep", "--drop-fraction", "0.01", "--seed", "7")
    try:
        served = rtahs("campaign", str(path), "--out", str(tmp_path / "remote"), "--procedures", str(REPO / "procedures"), *remote(port, 5000))
    finally:
        server.send_signal(signal.SIGINT)
        server.wait(timeout=10)
    assert served.returncode == 0, served.stdout + served.stderr
    a, b = tmp_path / "local" / "fv_remote", tmp_path / "remote" / "fv_remote"
    runs_a, runs_b = runs_of(a), runs_of(b)
    assert list(runs_a["status"]) == list(runs_b["status"]) == ["finished", "finished"]
    same = ["run_id", "rig_kind"]  # every other column: parameters, status, every metric
    assert runs_a.drop(columns=same).equals(runs_b.drop(columns=same)) and "damping_measured_pct" in runs_a
    assert set(runs_b["rig_kind"]) == {"remote"}
    for id_a, id_b in zip(runs_a["run_id"], runs_b["run_id"]):
        series_a, series_b = (pq.read_table(folder / "runs" / run_id / "timeseries.parquet") for folder, run_id in ((a, id_a), (b, id_b)))
        assert series_a.num_rows == 2750 and series_a.equals(series_b)  # values and column types; the schema metadata apart
        record_b = json.loads((b / "runs" / id_b / "run.json").read_text())
        timing = record_b["timing"]
        assert timing["pacing"] == "stepped" and timing["remote_server_commands"] == 2750
        assert timing["remote_server_dropped"] > 0 and timing["remote_resends"] >= timing["remote_server_dropped"]
        assert record_b["rig"]["remote"]["port"] == port
    for table in sorted((a / "summary").glob("*.csv")):
        left, right = (pd.read_csv(folder / "summary" / table.name) for folder in (a, b))
        assert left.drop(columns=["run_id"], errors="ignore").equals(right.drop(columns=["run_id"], errors="ignore")), table.name


def test_a_server_killed_mid_run_trips_communication_lost_and_the_campaign_goes_on(tmp_path):
    path = campaign_file(tmp_path, 4.0, [60.0, 30.0, 15.0])
    server, port = start_server("--realtime")
    # the loop's own lateness is not what this test is about: no deadline_overrun on a shared machine
    campaign = subprocess.Popen([sys.executable, "-m", "rtahs.cli", "campaign", str(path), "--out", str(tmp_path / "out"),
                                 "--procedures", str(REPO / "procedures"), "--realtime", *remote(port, 50),
                                 "--set", "controller.safety.overrun_ms=500"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    runs = tmp_path / "out" / "fv_remote" / "runs"
    while "rig-server: run 1: the first command came" not in server.stderr.readline():
        pass
    time.sleep(1.5)  # into the first run's 5.5 s
    server.kill()
    server.wait()
    stdout, stderr = campaign.communicate(timeout=120)
    assert campaign.returncode == 1, stdout + stderr
    table = runs_of(tmp_path / "out" / "fv_remote")
    assert list(table["status"]) == ["aborted", "failed", "failed"], table[["status", "reason"]]
    first = json.loads((runs / table["run_id"][0] / "run.json").read_text())
    lost = first["safety_events"][0]
    assert first["trip_rule"] == "communication_lost" and lost["limit"] == 50.0
    assert 50.0 < lost["value"] < 50.0 + 30.0  # ms waited: tripped within the timeout and a tick or so
    assert 1.0 < lost["time_s"] < 5.5
    for reason in table["reason"][1:]:
        assert re.fullmatch(rf"run failed: RigUnavailable: rig server at udp 127\.0\.0\.1:{port} did not answer the handshake within 5 s",
                            reason), reason
