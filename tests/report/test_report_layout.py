"""The report of a campaign that varies the motor's delay (campaigns/examples/motor_delay.yaml:
three delays x two compensations, a short sweep): the delay is a column of the summary and the
report, a label in every figure's legend and a grouping of the comparison; its gates fail where
the uncompensated delay is not the thesis's, and ``--strict`` says so. Then the page in headless
Chromium at 1280 and 390 px: every image loaded, nothing wider than the viewport outside a
scrolling box, every contents link lands on an element.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from rtahs.acceptance import FAIL, PASS
from rtahs.procedures.steps import step_results
from rtahs.cli import app
from rtahs.procedures.registry import get_procedure
from rtahs import plots
from rtahs.report.gates import folder_gates

from tests.report.browser import Chromium, chromium_path, page_problems

REPO = Path(__file__).resolve().parents[2]
CAMPAIGN = REPO / "campaigns" / "examples" / "motor_delay.yaml"
DELAY = "rig.motor.transport_delay_ms"
DELAYS = [10.0, 14.0, 20.0]
WIDTHS_PX = (1280, 390)
runner = CliRunner()


def run(*args: str) -> int:
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    return result.exit_code


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("motor_delay")
    run("campaign", CAMPAIGN, "--out", root, "--procedures", REPO / "procedures")
    return root / "motor_delay"


def test_the_delay_is_a_column_of_every_summary_and_of_the_report(results):
    for name in ("sweep.csv", "sweep_per_frequency.csv"):
        table = pd.read_csv(results / "summary" / name)
        assert sorted(table[DELAY].unique()) == DELAYS, name
    summary = pd.read_csv(results / "summary" / "sweep.csv")
    assert len(summary.groupby([DELAY, "compensation"])) == 6
    assert f"<th>{DELAY}</th>" in (results / "report" / "index.html").read_text(encoding="utf-8")


def test_the_comparison_has_one_row_per_delay(results):
    runs = pd.read_parquet(results / "runs.parquet")
    step = step_results(results, "sweep", runs, {"sweep": {"nrms_pct": {"none": 31.16, "improved_aic": 0.86},
                                                            "max_abs_delay_ms": {"none": 18.0, "improved_aic": 1.0}}})
    comparison = get_procedure("sine_sweep").compare(step)
    for compensation in ("none", "improved_aic"):
        rows = comparison[(comparison["column"] == compensation) & (comparison["row"] == "NRMS (%)")]
        assert sorted(rows["inputs"]) == [f"transport_delay_ms {d:g}" for d in sorted(DELAYS)], rows
    delay = comparison[comparison["row"] == "max |delay| (ms)"].set_index(["inputs", "column"])["verdict"]
    assert delay[("transport_delay_ms 14", "none")] == PASS  # the default motor is the thesis's: ~18 ms
    assert delay[("transport_delay_ms 10", "none")] == FAIL  # 14 ms of uncompensated delay is not ~18


def test_the_delay_labels_every_figure_legend(results, monkeypatch, tmp_path):
    labels: list[list[str]] = []
    monkeypatch.setattr(plots, "timeseries_with_zooms", lambda path, t, series, *a, **k: labels.append(list(series)) or path)
    monkeypatch.setattr(plots, "line_panels", lambda path, panels, *a, **k: labels.extend(list(lines) for _, lines in panels) or path)
    runs = pd.read_parquet(results / "runs.parquet")
    figures = get_procedure("sine_sweep").figures(step_results(results, "sweep", runs, {}), tmp_path)
    assert len(figures) == 7 and len(labels) == 8  # six time series, two panels per frequency
    for legend in labels:
        shown = [d for d in DELAYS if any(f"transport_delay_ms {d:g}" in label for label in legend)]
        assert shown, legend
    per_frequency = labels[-1]
    assert len(set(per_frequency)) == 6  # one line per delay and compensation, none merged


def test_gates_fail_where_the_delay_is_not_the_thesiss_and_strict_exits_1(results):
    gates = {g.gate.name: g for g in folder_gates(results)}
    uncompensated = gates["delay_uncompensated"]
    assert {c.condition: c.verdict for c in uncompensated.checks} == {
        f"{DELAY} 10": FAIL, f"{DELAY} 14": PASS, f"{DELAY} 20": FAIL}
    assert uncompensated.verdict == FAIL
    assert run("report", results) == 0  # gates report, exit codes unchanged
    assert run("report", results, "--strict") == 1


def test_thesis_criteria_pass_at_the_thesiss_delay(results, tmp_path):
    only_default = ["--set", f"steps.0.grid.product.{DELAY}=[14.0]", "--procedures", REPO / "procedures"]
    assert run("campaign", CAMPAIGN, "--out", tmp_path, "--strict", *only_default) == 0
    assert {g.verdict for g in folder_gates(tmp_path / "motor_delay")} == {PASS}


def test_report_in_a_real_browser(results, tmp_path):
    executable = chromium_path()
    if executable is None:
        pytest.skip("chromium is not installed (apt-get install chromium; .ci/run installs it where it can)")
    browser = Chromium(executable)
    try:
        for width in WIDTHS_PX:
            screenshot = tmp_path / f"report_{width}px.png"
            found = page_problems(browser, results / "report" / "index.html", width, screenshot)
            print(f"screenshot at {width} px: {screenshot}")
            assert found["viewport"] == width, found
            assert found["images"] >= 7 and found["unloaded"] == [], found
            assert found["wide"] == [] and found["page_width"] <= width, found
            assert found["links"] >= 3 and found["broken_links"] == [], found
    finally:
        browser.close()
