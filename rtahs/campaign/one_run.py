"""One run (``execute_run``): prepare -> rig -> execute, its record streamed to ``timeseries.partial.arrows``
chunk by chunk, then ``timeseries.parquet`` -> analyze (the stored file: float32 channels, JSON metadata,
only the channels the analysis uses read) -> per-run tables -> ``run.json``, written last, with the provenance (package
versions, git revision and dirtiness, host, wall-clock times, tick timing), the code fingerprints
(``code``) and the sha256 of every other file of the folder (``files``); the journal's end line
records run.json's own sha256. ``compute_run`` does the same in memory and writes no file (a Dask
worker): it returns run.json's record and the files' bytes, which the client stores
(``run_folder.store_files``), the same bytes as ``execute_run`` writes. A run of a step that keeps
metrics only (``store: metrics``) is analyzed from its time series as stored, which is then
dropped: its run.json says ``"store": "metrics"``, lists no time series in ``files`` and keeps
the recording's ``dt_s``, tick count and metadata (``recording``). A re-analysis (``reanalyze_run``) reads the stored time series,
rewrites the per-run tables and run.json (metrics, ``files``, ``code``, ``timing.reanalyzed_at``)
and never touches the time series. A Python exception
inside a run marks it ``failed`` (an ``OSError`` is the storage's, not the run's: it ends the
session), a safety trip ``aborted``; the campaign goes on unless
``max_failures`` such runs happened in this session (``--fail-fast`` is 1).
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any


from rtahs.campaign import fingerprint
from rtahs.campaign.plan import Run
from rtahs.campaign.run_folder import FolderInMemory, FolderOnDisk, RunFolder
from rtahs.execution import execute
from rtahs.outcome import RunOutcome
from rtahs.procedures import registry
from rtahs.recording import Recording
from rtahs.results.atomic import storage_failure
from rtahs.results.journal import ABORTED, FAILED, INTERRUPTED, now_iso
from rtahs.results.layout import RUN_JSON, STORE_METRICS, TICK_TIMING, TIMESERIES
from rtahs.results.store import partial_path, read_json, read_timeseries, tick_timing_parquet, write_bytes, write_json
from rtahs.results.tables import run_table_files
from rtahs.results.verify import file_hashes
from rtahs.rig.registry import build_rig


def base_record(run: Run) -> dict[str, Any]:
    return {
        "run_id": run.run_id, "step": run.step, "index": run.index, "procedure": run.procedure,
        "status": FAILED, "reason": "", "trip_rule": "", "seed": run.seed, "grid": run.grid,
        "params": run.params.model_dump(mode="json"), "rig": run.rig.model_dump(mode="json"),
        "controller": run.controller.model_dump(mode="json"), "code": fingerprint.of_procedure(run.procedure).as_record(),
        "metrics": {}, "tables": [], "files": {}, "simulated_s": 0.0, "timing": {}, "started_at": now_iso(),
    }


def execute_streamed(run: Run, folder: RunFolder, *, realtime: bool, stop_requested: Callable[[], bool] | None) -> tuple[RunOutcome, Recording]:
    """Prepare and execute ``run``, its record streamed to ``folder``'s time series as it goes; the
    outcome (no record) and the recording as stored (channels read when used). A run that raises
    leaves its partial time series (status partial). The plan, whose arrays grow with the run,
    is gone when this returns: the analysis does not hold it."""
    plan = registry.PROCEDURES[run.procedure].prepare(run.params, run.rig, run.controller)
    writer = folder.timeseries(run.controller.dt_s, plan.metadata)
    try:
        outcome = execute(plan, build_rig(run.rig, run.controller.dt_s), run.controller, run.seed, realtime=realtime,
                          stop_requested=stop_requested, sink=writer)
    finally:
        writer.close()
    return outcome, writer.finish(outcome.status, outcome.reason)


def execute_run(run: Run, directory: Path, *, realtime: bool, provenance: dict[str, Any],
                stop_requested: Callable[[], bool] | None = None) -> dict[str, Any]:
    """Run, store and analyze one run in an emptied ``directory``; returns its run.json record (written last).

    ``stop_requested`` reaches the stepped loop (operator stop); an ``interrupted`` run is stored
    but not analyzed. ``provenance`` (versions, git, host) is copied into the record.
    """
    record = _produce(run, FolderOnDisk(directory), realtime=realtime, provenance=provenance, stop_requested=stop_requested)
    write_json(directory / RUN_JSON, record)
    return record


def compute_run(run: Run, *, provenance: dict[str, Any]) -> tuple[dict[str, Any], dict[str, bytes]]:
    """``execute_run`` without a file: run.json's record and the bytes of the run's other files by
    name, for the caller to store (``run_folder.store_files``). Never paced (no wall clock)."""
    folder = FolderInMemory()
    return _produce(run, folder, realtime=False, provenance=provenance, stop_requested=None), folder.files


def compute_runs(runs: list[Run], *, provenance: dict[str, Any]) -> list[tuple[dict[str, Any], dict[str, bytes]]]:
    """``compute_run`` of each of ``runs``, in order: one Dask task of several short runs."""
    return [compute_run(run, provenance=provenance) for run in runs]


def _produce(run: Run, folder: RunFolder, *, realtime: bool, provenance: dict[str, Any],
             stop_requested: Callable[[], bool] | None) -> dict[str, Any]:
    """Run, store in ``folder`` and analyze one run; returns its run.json record (not written)."""
    procedure = registry.PROCEDURES[run.procedure]
    started = time.perf_counter()
    record = base_record(run)
    stage = "run"
    kept: dict[str, Any] = {}  # store: metrics: what run.json keeps of the recording
    try:
        outcome, recording = execute_streamed(run, folder, realtime=realtime, stop_requested=stop_requested)
        record.update(status=outcome.status, reason=outcome.reason, trip_rule=outcome.trip_rule, trip=outcome.trip,
                      safety_events=outcome.safety_events, safety_events_dropped=outcome.safety_events_dropped,
                      simulated_s=recording.n_ticks * outcome.dt_s, timing=dict(outcome.timing, pacing=outcome.pacing))
        if run.store == STORE_METRICS:
            kept = {"dt_s": recording.dt_s, "n_ticks": recording.n_ticks, "metadata": recording.metadata}
        if outcome.pacing == "realtime":  # the wall clock's record, apart from the (deterministic) data
            folder.put(TICK_TIMING, tick_timing_parquet(outcome.tick_compute_us, outcome.tick_late_us))
        if outcome.status != INTERRUPTED:  # a partial run is kept as data, not measured
            stage = "analysis"
            analysis = procedure.analyze(recording, run.params)  # as stored: float32 channels, JSON metadata
            _put_tables(folder.put, analysis.tables)
            record["tables"], record["metrics"] = list(analysis.tables), analysis.metrics
    except Exception as exc:  # one run's bug must not stop the campaign: record it, go on
        if storage_failure(exc):  # the folder's failure (full, read-only), not the run's: the session ends
            raise
        record["error"] = traceback.format_exc()
        if record["status"] not in (ABORTED, INTERRUPTED):
            record.update(status=FAILED, reason=f"{stage} failed: {type(exc).__name__}: {' '.join(str(exc).split())}")
    if run.store == STORE_METRICS:  # analyzed as stored; now dropped (a failed run's partial stream too)
        folder.discard(TIMESERIES)
        folder.discard(partial_path(Path(TIMESERIES)).name)
        record.update(store=STORE_METRICS, **({"recording": kept} if kept else {}))
    record["timing"]["run_wall_s"] = time.perf_counter() - started
    record["finished_at"] = now_iso()
    record.update(provenance)
    record["files"] = folder.hashes()
    record["timing"]["files"] = folder.hashes(clocked=True)
    return record


def _put_tables(put: Callable[[str, bytes], None], tables: dict[str, Any]) -> None:
    for name, data in run_table_files(tables).items():
        put(name, data)


def reanalyze_run(run: Run, directory: Path) -> dict[str, Any]:
    """Analyze a finished run's stored time series again with this code; returns its new run.json record.

    For a run whose analysis code alone changed (``plan_actions``: re-analyse): the per-run tables
    of the earlier analysis are removed, the new ones written, and run.json rewritten with the new
    metrics, tables, ``files``, ``code`` and ``timing.reanalyzed_at``; the time series is only read. A
    failing analysis leaves the run ``failed`` (its reason, its traceback in ``error``), as in
    ``execute_run``: the next session runs it again.
    """
    record = read_json(directory / RUN_JSON)
    for name in record.get("tables", []):
        (directory / f"{name}.csv").unlink(missing_ok=True)
    record.update(metrics={}, tables=[], code=fingerprint.of_procedure(run.procedure).as_record())
    record.pop("error", None)
    try:
        analysis = registry.PROCEDURES[run.procedure].analyze(read_timeseries(directory / TIMESERIES), run.params)
        _put_tables(lambda name, data: write_bytes(directory / name, data), analysis.tables)
        record["tables"], record["metrics"] = list(analysis.tables), analysis.metrics
    except Exception as exc:  # as in execute_run: recorded, the campaign goes on
        if storage_failure(exc):  # the folder's failure (full, read-only), not the analysis's: the session ends
            raise
        record.update(status=FAILED, reason=f"analysis failed: {type(exc).__name__}: {' '.join(str(exc).split())}",
                      error=traceback.format_exc())
    record["timing"] = dict(record.get("timing") or {}, reanalyzed_at=now_iso())  # wall clock, like the run's own times
    record["files"] = file_hashes(directory)
    write_json(directory / RUN_JSON, record)
    return record
