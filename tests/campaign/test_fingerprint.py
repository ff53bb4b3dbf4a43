"""Code in a run's identity: a changed simulation re-runs, a changed analysis re-analyses the stored time series.

``fingerprint.of_procedure`` hashes source read from disk: a temporary procedure module shows
which edits change which fingerprint. The campaign tests change the fingerprint (and, for the
analysis, the fake procedure's ``analyze``) with monkeypatch and check what a resumed campaign does.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rtahs.campaign import fingerprint, one_run
from rtahs.campaign.compare import differences
from rtahs.results.journal import read_journal
from rtahs.results.layout import JOURNAL
from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.runner import run_campaign
from rtahs.campaign.actions import plan_actions
from rtahs.results.store import read_json
from rtahs.cli import app
from rtahs.procedures import registry
from rtahs.procedures.base import RunAnalysis

cli = CliRunner()
PROBE = '''\
"""A procedure for the fingerprint tests."""
from rtahs.analysis.sine_fit import fit_sine
from rtahs.procedures.base import Procedure
from rtahs.signals import smooth_ramp


class Probe(Procedure):
    name = "probe"
    description = "probe"

    def prepare(self, params, rig, controller):
        return smooth_ramp(1.0, 0.5)

    def analyze(self, recording, params):
        return fit_sine(recording, 1.0)

    def summarize(self, step):
        return {}
'''


def _probe(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, source: str) -> fingerprint.CodeFingerprint:
    """The fingerprints of procedure ``probe`` defined by ``source`` (a fresh module, a fresh cache)."""
    path = tmp_path / "probe_procedure.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("probe_procedure", path)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "probe_procedure", module)
    spec.loader.exec_module(module)
    monkeypatch.setitem(registry.PROCEDURES, "probe", module.Probe())
    fingerprint.of_procedure.cache_clear()
    try:
        return fingerprint.of_procedure("probe")
    finally:
        fingerprint.of_procedure.cache_clear()


@pytest.mark.parametrize(("edit", "simulation", "analysis"), [
    (("return smooth_ramp(1.0, 0.5)", "return smooth_ramp(1.0, 0.6)"), True, True),  # the planning side
    (("return fit_sine(recording, 1.0)", "return fit_sine(recording, 2.0)"), False, True),  # the analysis
    (("        return {}", "        return {'': None}"), False, False),  # a step's summary: rebuilt from stored data anyway
    (("class Probe", "# a comment\nclass Probe"), False, False),  # comments and layout are not code
])
def test_an_edit_changes_the_fingerprint_of_its_side(tmp_path, monkeypatch, edit, simulation, analysis):
    before = _probe(tmp_path, monkeypatch, PROBE)
    after = _probe(tmp_path, monkeypatch, PROBE.replace(*edit))
    assert (after.simulation != before.simulation, after.analysis != before.analysis) == (simulation, analysis)


def test_imports_only_the_analysis_uses_are_not_simulation_code(tmp_path, monkeypatch):
    """The simulation side follows what the planning side uses, module by module: here rtahs.signals, not rtahs.analysis."""
    trees = []
    real = fingerprint._whole

    def spy(name):
        trees.append(name)
        return real(name)

    monkeypatch.setattr(fingerprint, "_whole", spy)
    path = tmp_path / "probe_procedure.py"
    path.write_text(PROBE)
    fingerprint._closure((), [(path, (*fingerprint.ANALYSIS_METHODS, *fingerprint.STEP_METHODS))])
    simulation, trees = set(trees), []
    fingerprint._closure((), [(path, fingerprint.STEP_METHODS)])
    assert "rtahs.signals" in simulation and "rtahs.analysis.sine_fit" not in simulation and "rtahs.procedures.base" in simulation
    assert "rtahs.analysis.sine_fit" in set(trees)


def test_the_real_procedures_fingerprints_are_stable_and_distinct():
    kinds = ("delay_identification", "sine_sweep", "force_balance", "free_vibration", "viv")
    first = {kind: fingerprint.of_procedure(kind) for kind in kinds}
    fingerprint.of_procedure.cache_clear()
    assert {kind: fingerprint.of_procedure(kind) for kind in kinds} == first  # from the files alone, the same again
    assert len({f.simulation for f in first.values()}) == len(kinds) == len({f.analysis for f in first.values()})


# --- what a resumed campaign does --------------------------------------------------------------

@pytest.fixture
def finished(project, write_campaign, basic):
    campaign = load_campaign(write_campaign(basic))
    runs = plan_runs(campaign)
    out = project / "results" / "basic"
    assert run_campaign(campaign, runs, out, progress=False).exit_code == 0
    return campaign, runs, out


def _changed(monkeypatch: pytest.MonkeyPatch, kind: str, *, simulation: bool = False, analysis: bool = False) -> None:
    """Make ``of_procedure(kind)`` answer as if that side of its code had been edited."""
    real = fingerprint.of_procedure

    def edited(name: str) -> fingerprint.CodeFingerprint:
        code = real(name)
        if name != kind:
            return code
        return fingerprint.CodeFingerprint(code.simulation + "-edited" if simulation else code.simulation,
                                           code.analysis + "-edited" if analysis else code.analysis)

    monkeypatch.setattr(fingerprint, "of_procedure", edited)


def _session_lines(out: Path, session: int) -> list[dict]:
    return [e for e in read_journal(out / JOURNAL) if e.get("session") == session and "run_id" in e]


def test_changed_simulation_code_reruns_that_procedures_runs(project, finished, monkeypatch):
    campaign, runs, out = finished
    _changed(monkeypatch, "fake", simulation=True)
    fake = {run.run_id for run in runs if run.procedure == "fake"}
    assert len(fake) == 4
    dry = cli.invoke(app, ["campaign", "campaigns/test.yaml", "--out", "results", "--dry-run"])
    assert dry.stdout.splitlines()[-1] == "4 run (simulation code changed), 1 keep", dry.output
    result = run_campaign(campaign, runs, out, progress=False)
    assert result.exit_code == 0 and result.kept == {runs[4].run_id}
    started = [e for e in _session_lines(out, 2) if e["state"] == "started"]
    assert {e["run_id"] for e in started} == fake and not any(e.get("analysis_only") for e in started)
    assert all(read_json(out / "runs" / i / "run.json")["code"]["simulation"].endswith("-edited") for i in fake)
    assert [a.kind for a in plan_actions(out, runs)] == ["keep"] * 5


@pytest.mark.parametrize("jobs", [1, 2])
def test_changed_analysis_code_reanalyses_the_stored_time_series_only(project, finished, monkeypatch, jobs):
    campaign, runs, out = finished
    fake = [run for run in runs if run.procedure == "fake"]
    series = {run.run_id: out / "runs" / run.run_id / "timeseries.parquet" for run in fake}
    stamps = {i: (path.read_bytes(), path.stat().st_ino, path.stat().st_mtime_ns) for i, path in series.items()}
    peaks = {run.run_id: read_json(out / "runs" / run.run_id / "run.json")["metrics"]["peak_mm"] for run in fake}
    _changed(monkeypatch, "fake", analysis=True)
    analyze = type(registry.PROCEDURES["fake"]).analyze

    def doubled(self, recording, params) -> RunAnalysis:
        analysis = analyze(self, recording, params)
        return RunAnalysis(analysis.metrics | {"peak_mm": 2 * analysis.metrics["peak_mm"]}, analysis.tables)

    monkeypatch.setattr(type(registry.PROCEDURES["fake"]), "analyze", doubled)
    simulated = []
    execute = one_run.execute
    monkeypatch.setattr(one_run, "execute", lambda *a, **k: simulated.append(a) or pytest.fail("re-simulated"))

    dry = cli.invoke(app, ["campaign", "campaigns/test.yaml", "--out", "results", "--dry-run"])
    assert dry.stdout.splitlines()[-1] == "4 re-analyse (analysis code changed), 1 keep", dry.output
    assert f"re-analyse (analysis code changed)  free [0] {fake[0].run_id}" in dry.stdout
    result = run_campaign(campaign, runs, out, progress=False, jobs=jobs)  # a worker that simulated would fail its run
    assert result.exit_code == 0 and result.kept == {runs[4].run_id} and not simulated
    assert result.reanalysed == {run.run_id for run in fake}
    for run in fake:
        record = read_json(out / "runs" / run.run_id / "run.json")
        assert record["metrics"]["peak_mm"] == 2 * peaks[run.run_id]  # recomputed by the new analysis
        assert record["code"]["analysis"].endswith("-edited") and "reanalyzed_at" in record["timing"]
        path = series[run.run_id]
        assert (path.read_bytes(), path.stat().st_ino, path.stat().st_mtime_ns) == stamps[run.run_id]  # untouched
    lines = _session_lines(out, 2)
    assert {e["run_id"] for e in lines if e["state"] == "finished" and e.get("analysis_only")} == set(series)
    assert cli.invoke(app, ["verify", str(out)]).exit_code == 0
    assert [a.kind for a in plan_actions(out, runs)] == ["keep"] * 5

    # the same bytes as a campaign run from scratch with the new analysis (run.json's reanalysis time aside)
    reference = project / "reference" / "basic"
    monkeypatch.setattr(one_run, "execute", execute)
    assert run_campaign(campaign, runs, reference, progress=False).exit_code == 0
    assert differences(out, reference) == []


def test_a_failing_reanalysis_marks_the_run_failed_and_keeps_its_time_series(project, finished, monkeypatch):
    campaign, runs, out = finished
    _changed(monkeypatch, "fake", analysis=True)

    def broken(self, recording, params):
        raise RuntimeError("new analysis bug")

    monkeypatch.setattr(type(registry.PROCEDURES["fake"]), "analyze", broken)
    result = run_campaign(campaign, runs, out, progress=False)
    assert result.exit_code == 1 and result.count("failed") == 4
    record = read_json(out / "runs" / runs[0].run_id / "run.json")
    assert record["status"] == "failed" and record["reason"] == "analysis failed: RuntimeError: new analysis bug"
    assert (out / "runs" / runs[0].run_id / "timeseries.parquet").is_file()
    assert [a.kind for a in plan_actions(out, runs)] == ["unfinished"] * 4 + ["keep"]


@pytest.fixture
def package_copy(tmp_path, monkeypatch):
    """A copy of the rtahs sources the fingerprints are read from (edit it freely); caches cleared around."""
    copy = tmp_path / "rtahs"
    shutil.copytree(Path(fingerprint.__file__).parents[1], copy, ignore=shutil.ignore_patterns("__pycache__"))
    caches = (fingerprint.of_procedure, fingerprint._whole, fingerprint._is_module, fingerprint._root)
    for cache in caches:
        cache.cache_clear()
    monkeypatch.setattr(fingerprint, "_root", lambda: copy)
    yield copy
    for cache in caches:
        cache.cache_clear()


@pytest.mark.parametrize(("path", "simulation", "analysis"), [
    ("control/loop.py", True, False),  # the controller
    ("rig/simulated.py", True, False),  # the rig
    ("analysis/sine_fit.py", False, True),  # used by free_vibration.analyze only
    ("analysis/damping.py", True, True),  # used by analyze, and by release.py to plan
    ("rig/conventional.py", True, False),  # a backend the registry names by string: counted all the same
    ("plots.py", False, False),  # figures: rebuilt from stored data
    ("results/tables.py", False, False),  # the results folder's machinery is in neither
    ("campaign/summaries.py", False, False),  # nor the campaign's
])
def test_editing_a_real_module_changes_the_free_vibration_fingerprints_it_should(package_copy, path, simulation, analysis):
    before = fingerprint.of_procedure("free_vibration")
    with open(package_copy / path, "a") as source:
        source.write("\n\ndef _an_edit() -> int:\n    return 1\n")
    for cache in (fingerprint.of_procedure, fingerprint._whole):
        cache.cache_clear()
    after = fingerprint.of_procedure("free_vibration")
    assert (after.simulation != before.simulation, after.analysis != before.analysis) == (simulation, analysis)


def test_the_closing_line_counts_the_re_analysed_runs(tmp_path):
    from rtahs.campaign.result import CampaignResult
    from rtahs.cli import _summary

    result = CampaignResult(out_dir=tmp_path, statuses={"a": "finished", "b": "finished", "c": "finished"}, kept={"c"},
                            reanalysed={"a", "b"})
    assert _summary("basic", result).startswith("basic: 3 finished (1 kept from before, 2 re-analysed), 0 aborted, 0 failed")
    assert "re-analysed" not in _summary("basic", CampaignResult(out_dir=tmp_path, statuses={"a": "finished"}))


# --- the cache of parsed sources, across processes ---------------------------------------------

@pytest.fixture
def fresh_process(tmp_path, monkeypatch):
    """Calls that see what a new process would: an empty memory, the parsed sources' cache under ``tmp_path``."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    caches = (fingerprint.of_procedure, fingerprint._whole, fingerprint._is_module, fingerprint._parsed_sources)

    def new_process() -> None:
        for cache in caches:
            cache.cache_clear()

    new_process()
    yield new_process
    new_process()


def test_a_new_process_reads_the_parsed_sources_and_gets_the_same_fingerprints(fresh_process, monkeypatch):
    first = fingerprint.of_procedure("free_vibration")
    cache_file = fingerprint.cache_home() / fingerprint.PARSED_SOURCES
    assert cache_file.is_file()
    fresh_process()
    parses = []
    real_parse = fingerprint.ast.parse
    monkeypatch.setattr(fingerprint.ast, "parse", lambda *a, **k: parses.append(a) or real_parse(*a, **k))
    assert fingerprint.of_procedure("free_vibration") == first
    assert parses == []  # every source known by its bytes: nothing parsed again


@pytest.mark.parametrize("damage", [
    lambda data: data[:-7],  # truncated
    lambda data: data.replace(b'"', b"'", 1),  # edited: the seal no longer matches
    lambda data: b"not a cache",
])
def test_a_damaged_cache_of_parsed_sources_is_parsed_again_to_the_same_fingerprints(fresh_process, damage, capfd):
    first = fingerprint.of_procedure("free_vibration")
    cache_file = fingerprint.cache_home() / fingerprint.PARSED_SOURCES
    cache_file.write_bytes(damage(cache_file.read_bytes()))
    fresh_process()
    assert fingerprint.of_procedure("free_vibration") == first
    fresh_process()  # and the file rewritten whole
    assert fingerprint.ParsedSources(cache_file).entries
    assert capfd.readouterr().err == ""  # a cache miss, silently


def test_an_unwritable_cache_costs_a_parse_not_the_fingerprint(fresh_process, tmp_path, monkeypatch, capfd):
    first = fingerprint.of_procedure("free_vibration")
    fresh_process()
    blocked = tmp_path / "blocked"
    blocked.write_text("a file where the cache's folder would be")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocked))
    assert fingerprint.of_procedure("free_vibration") == first
    assert list(tmp_path.glob("blocked*")) == [blocked]
    assert capfd.readouterr().err == ""


def test_a_new_module_file_changes_what_an_import_reaches_though_its_importer_is_cached(package_copy, fresh_process):
    """``from rtahs.analysis import novel_helper`` is the package's __init__ until novel_helper.py appears: resolved at
    every lookup, never taken from the cache."""
    importer = package_copy / "signals.py"
    importer.write_text(importer.read_text() + "\n\nfrom rtahs.analysis import novel_helper\n\n\ndef _uses() -> object:\n    return novel_helper\n")
    before = fingerprint.of_procedure("free_vibration")
    fresh_process()
    (package_copy / "analysis" / "novel_helper.py").write_text("VALUE = 1\n")
    assert fingerprint.of_procedure("free_vibration").simulation != before.simulation
