"""The shipped campaigns end to end through the CLI (``rtahs.cli.app``), shortened where the physics allows.

Each campaign runs once per module into a temporary results root (``--out``); the tests read
its summary tables, rebuild its report from stored data, resume it, and validate every campaign.
Thesis oracles: ~18 ms delay and |H| ~ 1 (Eq. 3.1, Fig 3.2); NRMS 31 % without compensation
(2 |sin(pi f tau)| averaged over 1-4 Hz) and < 0.86 % with Improved AIC (Table 3.1); residual delay
within 1 ms and magnitude within 1.4 % (Fig 3.6).
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import re
import shutil
import time
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from rtahs.cli import app

REPO = Path(__file__).resolve().parents[1]
CAMPAIGNS = REPO / "campaigns"
DELAY_SHORT = ["--set", "steps.0.params.duration_s=20"]
SWEEP_SHORT = ["--set", "steps.0.params.segment_s=6", "--set", "steps.0.params.settle_s=2"]
# 40 s: 0.2 % at 3 Hz on 60 kg (apparent 0.25 %) decays from 90 % to 20 % in ~35 s; 30 s is too short
FREE_SHORT = ["--set", "steps.0.params.duration_s=40", "--set", "steps.0.replicates=1"]
FREE_GRID = {"mass_kg": [60.0, 30.0, 15.0], "damping_pct": [0.2, 0.4, 0.6, 0.8], "frequency_hz": [3.0, 4.0, 5.0]}

runner = CliRunner()


def invoke(*args: str):
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exit_code == 0, (result.exit_code, result.output, result.exception)
    return result


def campaign(root: Path, name: str, *sets: str) -> Path:
    invoke("campaign", CAMPAIGNS / f"{name}.yaml", "--out", root, *sets)
    return root / name


def files(directory: Path) -> dict[str, bytes]:
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def delay_dir(tmp_path_factory) -> Path:
    return campaign(tmp_path_factory.mktemp("delay"), "delay_identification", *DELAY_SHORT)


@pytest.fixture(scope="module")
def free_dir(tmp_path_factory) -> Path:
    return campaign(tmp_path_factory.mktemp("free"), "free_vibration", *FREE_SHORT)


def test_delay_identification_finds_18_ms_and_unit_magnitude(delay_dir):
    table = pd.read_csv(delay_dir / "summary" / "identification.csv")
    assert len(table) == 1
    row = table.iloc[0]
    assert row["delay_ms"] == pytest.approx(18.0, abs=0.5), row.to_dict()
    assert row["magnitude_mean"] == pytest.approx(1.0, abs=0.03), row.to_dict()
    # phase slope and delay are the same measurement: slope = -360 tau deg/Hz
    assert row["phase_slope_deg_per_hz"] == pytest.approx(-0.360 * row["delay_ms"], rel=1e-6)


def test_delay_identification_frf_table_and_report(delay_dir):
    frf = pd.read_csv(delay_dir / "summary" / "identification_frf.csv")
    assert {"frequency_hz", "magnitude", "phase_deg", "coherence"} <= set(frf.columns)
    band = frf[(frf["frequency_hz"] >= 0.5) & (frf["frequency_hz"] <= 10.0)]
    assert len(band) > 50
    assert band["coherence"].between(0.9, 1.0 + 1e-9).all()
    index = (delay_dir / "report" / "index.html").read_text(encoding="utf-8")
    assert "thesis" in index
    assert (delay_dir / "report" / "report.md").is_file()


def test_a_slower_motor_raises_the_identified_delay(delay_dir, tmp_path):
    """+6 ms of transport delay (14 -> 20 ms) is +6 ms of identified delay: measured, not assumed."""
    slower = campaign(tmp_path, "delay_identification", *DELAY_SHORT, "--set", "rig.motor.transport_delay_ms=20.0")
    before = pd.read_csv(delay_dir / "summary" / "identification.csv")["delay_ms"].iloc[0]
    after = pd.read_csv(slower / "summary" / "identification.csv")["delay_ms"].iloc[0]
    assert after - before == pytest.approx(6.0, abs=0.5), (before, after)
    assert "Rig and controller: the defaults" in (delay_dir / "report" / "report.md").read_text(encoding="utf-8")
    report = (slower / "report" / "report.md").read_text(encoding="utf-8")
    assert "| identification | rig.motor.transport_delay_ms | 20.0 | 14.0 |" in report  # the report says its rig is not the thesis's


def test_sine_sweep_with_and_without_improved_aic(tmp_path):
    out = campaign(tmp_path, "sine_sweep", *SWEEP_SHORT)
    summary = pd.read_csv(out / "summary" / "sweep.csv").set_index("compensation")
    assert set(summary.index) == {"none", "improved_aic"}
    assert 28.0 <= summary.loc["none", "nrms_pct"] <= 34.0, summary
    assert summary.loc["improved_aic", "nrms_pct"] <= 0.86, summary
    per_frequency = pd.read_csv(out / "summary" / "sweep_per_frequency.csv")
    assert {"frequency_hz", "delay_ms", "magnitude_ratio"} <= set(per_frequency.columns)
    compensated = per_frequency[per_frequency["compensation"] == "improved_aic"]
    assert sorted(compensated["frequency_hz"]) == [1.0, 2.0, 3.0, 4.0]
    assert (compensated["delay_ms"].abs() <= 1.0).all(), compensated
    assert ((compensated["magnitude_ratio"] - 1).abs() <= 0.014).all(), compensated
    uncompensated = per_frequency[per_frequency["compensation"] == "none"]
    assert uncompensated["delay_ms"].between(17.0, 19.0).all(), uncompensated


def test_free_vibration_summary_columns_and_rows(free_dir):
    table = pd.read_csv(free_dir / "summary" / "free_vibration.csv")
    design_columns = ["mass_kg", "frequency_target_hz", "damping_target_pct", "replicate", "frequency_measured_hz",
                      "damping_measured_pct", "damping_predicted_pct"]  # DESIGN.md section 4
    assert set(design_columns) <= set(table.columns), table.columns
    assert len(table) == 3 * 4 * 3
    cases = set(zip(table["mass_kg"], table["damping_target_pct"], table["frequency_target_hz"]))
    assert cases == set(itertools.product(*FREE_GRID.values()))
    assert (table["replicate"] == 0).all()
    assert ((table["frequency_measured_hz"] - table["frequency_target_hz"]).abs() <= 0.01).all()
    assert ((table["damping_measured_pct"] - table["damping_predicted_pct"]).abs() <= 0.03).all()
    assert len(pd.read_csv(free_dir / "summary" / "free_vibration_table_4_1.csv")) == 36
    assert len(pd.read_parquet(free_dir / "runs.parquet")) == 36


def test_report_rebuilds_byte_identically(delay_dir, tmp_path):
    copy = tmp_path / "delay_identification"
    shutil.copytree(delay_dir, copy)
    before = files(copy)
    shutil.rmtree(copy / "report")
    shutil.rmtree(copy / "summary")
    invoke("report", copy)
    after = files(copy)
    for name in ("report/report.md", "report/index.html", "summary/identification.csv", "summary/identification_frf.csv"):
        assert after[name] == before[name], name
    assert set(after) == set(before)


def test_report_figures_drawn_in_two_processes_are_the_same_bytes(free_dir, tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    for copy in (one, two):
        shutil.copytree(free_dir, copy)
        shutil.rmtree(copy / "report")
    invoke("report", one)
    invoke("report", two, "--jobs", "2")
    drawn = {name: data for name, data in files(two).items() if name.startswith("report/")}
    assert sum(name.endswith(".png") for name in drawn) == 3
    assert drawn == {name: data for name, data in files(one).items() if name.startswith("report/")}


def test_with_two_jobs_the_figures_are_drawn_in_other_processes(free_dir, tmp_path, monkeypatch):
    from rtahs import plots

    drawn_by = tmp_path / "pids"
    drawn_by.mkdir()
    original = plots._DRAWERS["line_panels"]

    def recording(path, *args, **kwargs):
        (drawn_by / str(os.getpid())).touch()
        return original(path, *args, **kwargs)

    monkeypatch.setitem(plots._DRAWERS, "line_panels", recording)  # the forked workers inherit it
    copy = tmp_path / "free_vibration"
    shutil.copytree(free_dir, copy)
    invoke("report", copy, "--jobs", "2")
    pids = {int(p.name) for p in drawn_by.iterdir()}
    assert pids and os.getpid() not in pids


def test_figures_a_dead_worker_left_are_drawn_here_the_same_bytes(free_dir, tmp_path, monkeypatch):
    import signal

    from rtahs import plots

    parent = os.getpid()
    original = plots._DRAWERS["line_panels"]

    def dies_in_a_worker(path, *args, **kwargs):
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer would: the pool breaks
        return original(path, *args, **kwargs)

    one, two = tmp_path / "one", tmp_path / "two"
    for copy in (one, two):
        shutil.copytree(free_dir, copy)
        shutil.rmtree(copy / "report")
    invoke("report", one)
    monkeypatch.setitem(plots._DRAWERS, "line_panels", dies_in_a_worker)  # the forked workers inherit it
    invoke("report", two, "--jobs", "2")
    drawn = {name: data for name, data in files(two).items() if name.startswith("report/")}
    assert "failed" not in drawn["report/report.md"].decode()
    assert drawn == {name: data for name, data in files(one).items() if name.startswith("report/")}


def test_ctrl_c_during_the_report_kills_its_figure_workers_at_once(free_dir, tmp_path, monkeypatch):
    import signal
    import threading

    from rtahs import plots
    from rtahs.report.document import build_report

    drawing = tmp_path / "drawing"

    def slow(*args, **kwargs):
        drawing.touch()
        time.sleep(60)

    def interrupt_once_drawing() -> None:  # not by the clock: a signal inside the pool's start-up tests something else
        deadline = time.monotonic() + 60
        while not drawing.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setitem(plots._DRAWERS, "line_panels", slow)  # the forked workers inherit it
    copy = tmp_path / "free_vibration"
    shutil.copytree(free_dir, copy)
    before = set(multiprocessing.active_children())
    threading.Thread(target=interrupt_once_drawing, daemon=True).start()
    started = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        build_report(copy, jobs=2)
    assert time.perf_counter() - started < 15  # not the 60 s a drawing takes
    assert set(multiprocessing.active_children()) <= before  # killed and reaped


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_figure_that_fails_unreturned_still_fails_its_step(free_dir, tmp_path, monkeypatch, jobs):
    """As drawn in this process (the exception leaves figures()), so drawn in a worker."""
    from rtahs.procedures.free_vibration import FreeVibration
    from rtahs import plots

    def broken(*args, **kwargs):
        raise RuntimeError("no ink")

    def figures(self, step, out):
        plots.line_panels(out / "unreturned.png", [("y", {"a": ([0, 1], [0, 1])})], "x", "t")
        return []

    monkeypatch.setitem(plots._DRAWERS, "line_panels", broken)
    monkeypatch.setattr(FreeVibration, "figures", figures)
    copy = tmp_path / "free_vibration"
    shutil.copytree(free_dir, copy)
    invoke("report", copy, "--jobs", jobs)
    assert "failed: RuntimeError: no ink" in (copy / "report" / "index.html").read_text(encoding="utf-8")


def test_a_figure_that_never_reached_the_disk_fails_its_step_only(free_dir, tmp_path, monkeypatch):
    from rtahs.procedures.base import Figure
    from rtahs.procedures.free_vibration import FreeVibration

    monkeypatch.setattr(FreeVibration, "figures", lambda self, step, out: [Figure(out / "nowhere.png", "lost")])
    copy = tmp_path / "free_vibration"
    shutil.copytree(free_dir, copy)
    invoke("report", copy)
    index = (copy / "report" / "index.html").read_text(encoding="utf-8")
    assert "the report of step &#x27;free_vibration&#x27; failed: FileNotFoundError" in index


def test_a_figure_that_fails_in_a_worker_fails_its_step_only(free_dir, tmp_path, monkeypatch):
    from rtahs import plots

    def broken(*args, **kwargs):
        raise RuntimeError("no ink")

    monkeypatch.setitem(plots._DRAWERS, "scatter_with_identity", broken)  # the forked workers inherit it
    copy = tmp_path / "free_vibration"
    shutil.copytree(free_dir, copy)
    invoke("report", copy, "--jobs", "2")
    index = (copy / "report" / "index.html").read_text(encoding="utf-8")
    assert "the report of step &#x27;free_vibration&#x27; failed: RuntimeError: no ink" in index
    assert "Runs: 36" in index


def test_report_on_a_folder_that_is_not_a_results_folder(tmp_path):
    result = runner.invoke(app, ["report", str(tmp_path)])
    assert result.exit_code == 2
    assert list(tmp_path.iterdir()) == []


def test_report_without_campaign_yaml_is_one_line_and_exit_2(free_dir, tmp_path):
    copy = tmp_path / "free_vibration"
    shutil.copytree(free_dir, copy)
    (copy / "campaign.yaml").unlink()
    before = files(copy)
    result = runner.invoke(app, ["report", str(copy)])
    assert result.exit_code == 2 and result.stderr == f"{copy}: not a campaign results folder (no campaign.yaml)\n"
    assert files(copy) == before


def test_report_refuses_a_folder_a_live_campaign_holds(free_dir, tmp_path):
    from rtahs.results.lock import CampaignLock

    copy = tmp_path / "free_vibration"
    shutil.copytree(free_dir, copy)
    shutil.rmtree(copy / "report")
    with CampaignLock(copy, "rtahs campaign free_vibration.yaml"):
        before = files(copy)
        result = runner.invoke(app, ["report", str(copy)])
        assert result.exit_code == 2 and "in use by another rtahs process (rtahs campaign free_vibration.yaml: pid" in result.stderr, result.output
        assert result.stderr.count("\n") == 1 and files(copy) == before
    invoke("report", copy)
    assert (copy / "report" / "index.html").is_file() and not (copy / "lock").exists()


@pytest.mark.parametrize("path", sorted(CAMPAIGNS.glob("*.yaml")), ids=lambda p: p.stem)
def test_validate_every_campaign_writes_nothing(path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = invoke("validate", path)
    assert re.search(r": \d+ runs? in \d+ steps?", result.stdout)
    assert list(tmp_path.iterdir()) == []


def test_second_run_resumes_and_keeps_the_summary(free_dir, tmp_path):
    copy = tmp_path / "free_vibration"
    shutil.copytree(free_dir, copy)
    before = files(copy)
    result = invoke("campaign", CAMPAIGNS / "free_vibration.yaml", "--out", tmp_path, *FREE_SHORT)
    assert "36 finished (36 kept from before)" in result.stdout, result.stdout
    after = files(copy)
    assert set(after) == set(before)
    run_files = [name for name in before if name.startswith("runs/")]
    assert len(run_files) >= 36 * 2
    for name in run_files:  # run.json holds the wall time: a rerun run would differ
        assert after[name] == before[name], name
    for name in ("summary/free_vibration.csv", "summary/free_vibration_table_4_1.csv"):
        assert after[name] == before[name], name


def test_force_balance_without_wind_is_invalid_input(tmp_path):
    """Zero wind has no coefficient: exit 2, one line naming the field, nothing written."""
    result = runner.invoke(app, ["campaign", str(CAMPAIGNS / "force_balance.yaml"), "--out", str(tmp_path / "out"),
                                 "--set", "steps.0.params.wind_speed_m_s=0.0"])
    assert result.exit_code == 2
    assert "steps.0.params.wind_speed_m_s = 0.0: must be > 0" in result.stderr
    assert not (tmp_path / "out").exists()
