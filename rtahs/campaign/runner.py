"""Run a planned campaign into its results folder: resumable, interruptible, one process per folder.

Each call of ``run_campaign`` is a *session*:

1. lock the folder (``lock``: a second process stops with ``LockHeld``, a stale lock is taken
   over with a warning); ``resume=False`` (``--fresh``) then deletes what rtahs wrote there, and
   refuses to delete anything if it holds a file rtahs did not write (``rtahs.campaign.manifest``);
   temporaries a killed process left behind (``.*.tmp``) are removed;
2. decide per run (``plan_actions``): ``keep`` when its ``run.json`` says finished, the folder is
   intact (``rtahs.campaign.verify``: run id, inputs, the journal's hash of run.json, every file's
   hash) and the code that made it is this code (``rtahs.campaign.fingerprint``); ``re-analyse``
   when only its analysis code changed (the stored time series analyzed again, nothing simulated);
   otherwise run it (new inputs, unfinished with the journal's last state, not intact and why, or
   simulation code changed). Stored runs no longer in the campaign are ``stale``: listed, never
   deleted, left out of the tables;
3. run the others step by step in plan order, or ``jobs`` at a time in forked processes (simulated
   and conventional rigs only, never in real time), journalling planned -> started -> finished | failed | aborted |
   interrupted in ``journal.jsonl`` (``rtahs.campaign.journal``, fsync'd at each transition; with
   ``jobs`` > 1 the runs that ended and the ones that replace them are written together, after
   the freed workers have their next runs);
4. after each step rebuild ``runs.parquet`` and the summaries from stored data, in plan order, so
   the results are byte-identical whatever ``jobs`` and however many sessions it took (only runs
   whose folder was intact at the start or that this session wrote); when every run was attempted,
   build the report.

One run (``execute_run``): prepare -> rig -> execute, its record streamed to ``timeseries.partial.arrows``
chunk by chunk, then ``timeseries.parquet`` -> analyze (the stored file: float32 channels, JSON metadata,
only the channels the analysis uses read) -> per-run tables -> ``run.json``, written last, with the provenance (package
versions, git revision and dirtiness, host, wall-clock times, tick timing), the code fingerprints
(``code``) and the sha256 of every other file of the folder (``files``); the journal's end line
records run.json's own sha256. A re-analysis (``reanalyze_run``) reads the stored time series,
rewrites the per-run tables and run.json (metrics, ``files``, ``code``, ``timing.reanalyzed_at``)
and never touches the time series. A Python exception
inside a run marks it ``failed`` (an ``OSError`` is the storage's, not the run's: it ends the
session), a safety trip ``aborted``; the campaign goes on unless
``max_failures`` such runs happened in this session (``--fail-fast`` is 1).

Ctrl-C or SIGTERM (``rtahs.campaign.interrupt``): the first is deferred. A stepped run (``--realtime``, or a
rig without the compiled loop) finishes its tick, the controller ramps to rest (rule
``operator_stop``) and the partial run is stored with status ``interrupted`` (time series
readable, no analysis). A compiled free run cannot be stopped inside, but lasts milliseconds: it
completes and is stored and analyzed as usual, ``finished``. Then no further run starts, the
tables are rebuilt and the session ends ``interrupted`` (exit 130). With ``jobs`` > 1 the workers
ignore both signals; the parent submits no more runs and waits for the ones in flight (compiled
free runs: they finish). A second signal raises ``KeyboardInterrupt`` at once: the journal marks
the runs in flight interrupted, workers are killed, the lock is released and the exception
propagates (its message: the reason). Finished runs are never touched: every file is written whole or not at all.
"""

from __future__ import annotations

import importlib.metadata
import itertools
import os
import platform
import shutil
import socket
import subprocess
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich import box
from rich.table import Column, Table
from rich.text import Text

import rtahs
from rtahs.atomic import storage_failure
from rtahs.campaign import fingerprint
from rtahs.campaign.interrupt import REPORT_NOTICE, DeferredInterrupt, OutputConsole, kill_pool, worker_pool
from rtahs.campaign.journal import (ABORTED, FAILED, FINISHED, INTERRUPTED, JOURNAL, STARTED, Journal, last_states, now_iso,
                                    read_journal, run_line)
from rtahs.campaign import manifest
from rtahs.campaign.lock import CampaignLock, LockHeld
from rtahs.campaign.plan import Campaign, Run, resolved_document, varied_text
from rtahs.campaign.store import (TimeseriesWriter, read_json, read_timeseries, sha256_file, write_json, write_tick_timing,
                                  write_yaml)
from rtahs.campaign.tables import CAMPAIGN_YAML, RUN_JSON, RUNS_DIR, TICK_TIMING, TIMESERIES, rebuild, run_dir, write_run_tables
from rtahs.campaign.verify import check_run, file_hashes, journal_hashes
from rtahs.execution import build_rig, execute
from rtahs.report import build_report
from rtahs.report.plots import preload as preload_report
from rtahs.outcome import RunOutcome
from rtahs.procedures import registry
from rtahs.recording import Recording

__all__ = ["EXIT_FAILED", "EXIT_INTERRUPTED", "EXIT_OK", "Action", "CampaignResult", "LockHeld", "StaleRun", "execute_run",
           "execute_streamed", "plan_actions", "provenance", "reanalyze_run", "run_campaign", "stale_runs", "status_tables"]

EXIT_OK, EXIT_FAILED, EXIT_INTERRUPTED = 0, 1, 130
NOT_RUN = "not run"
PARALLEL_RIGS = ("simulated", "conventional")  # rigs a process can own; hardware is exclusive
PACKAGES = ("numpy", "scipy", "pandas", "pyarrow", "numba", "pydantic", "rtahs")
STOPPED_INTERRUPTED, STOPPED_FAILURES = "interrupted", "failures"


class StoppedAtOnce(KeyboardInterrupt):
    """A second stop signal ended the session; its message is the reason, already journalled."""


def stopped_at_once(signal_name: str) -> str:
    """The reason of the runs a second stop signal cut short (``signal_name``: "Ctrl-C" or "SIGTERM")."""
    return f"stopped at once by a second {signal_name or 'Ctrl-C'}"


# --- what a session will do -------------------------------------------------------------------

KEEP, NEW, UNFINISHED, FRESH, NOT_INTACT, SIMULATION_CHANGED, REANALYZE = (
    "keep", "new", "unfinished", "fresh", "not intact", "simulation code changed", "re-analyse")
_TALLIES = {KEEP: "keep", NEW: "run (new inputs)", UNFINISHED: "run (unfinished)", FRESH: "run (fresh start)",
            NOT_INTACT: "run (not intact)", SIMULATION_CHANGED: "run (simulation code changed)",
            REANALYZE: "re-analyse (analysis code changed)"}


@dataclass(frozen=True)
class Action:
    """What a session does with one planned run: keep it, re-analyse it or run it (and why)."""

    run: Run
    kind: str  # keep | new | unfinished | fresh | not intact | simulation code changed | re-analyse
    why: str = ""  # unfinished: the journal's last state (or run.json's status); not intact: the first problem
    intact: bool = False  # its stored folder passed every check (rtahs.campaign.verify): its data may be tabled

    def __str__(self) -> str:
        if self.kind == UNFINISHED:
            return f"run (unfinished: {self.why})"
        if self.kind == NOT_INTACT:
            return f"run ({self.why})"
        return {KEEP: "keep (finished, verified)"}.get(self.kind, _TALLIES[self.kind])

    @property
    def tally(self) -> str:
        """The action without its run's details, for counts (``run (unfinished)``)."""
        return _TALLIES[self.kind]


@dataclass(frozen=True)
class StaleRun:
    """A stored run whose id the campaign no longer plans (its inputs changed or it was removed)."""

    run_id: str
    step: str = ""
    index: int | None = None
    status: str = ""

    def __str__(self) -> str:
        where = f"{self.step} [{self.index}] " if self.step else ""
        return f"{where}{self.run_id}" + (f" ({self.status})" if self.status else "")


def plan_actions(out_dir: Path, runs: Sequence[Run], *, resume: bool = True) -> list[Action]:
    """Per run, in order: keep (finished, intact, same code), re-analyse (only the analysis code
    changed) or run, and why; each with whether its stored folder is intact."""
    if not resume:
        return [Action(run, FRESH) for run in runs]
    last = last_states(read_journal(out_dir / JOURNAL))
    hashes = journal_hashes(out_dir)
    actions = []
    for run in runs:
        directory = run_dir(out_dir, run.run_id)
        stored = check_run(directory, hashes) if (directory / RUN_JSON).exists() else None
        intact = stored is not None and stored.intact
        status = None if stored is None or stored.record is None else str(stored.record.get("status"))
        if status == FINISHED:
            assert stored is not None and stored.record is not None
            kind, why = _finished_action(run, stored.record, stored.problems)
        elif run.run_id in last:
            state = last[run.run_id]["state"]
            kind, why = UNFINISHED, f"{state}, but its run.json is missing" if state == FINISHED and stored is None else state
        elif status is not None:
            kind, why = UNFINISHED, status
        elif stored is not None:  # a run.json that does not read
            kind, why = NOT_INTACT, stored.problems[0]
        else:
            kind, why = (UNFINISHED, STARTED) if directory.exists() else (NEW, "")
        actions.append(Action(run, kind, why, intact))
    return actions


def _finished_action(run: Run, record: dict[str, Any], problems: Sequence[str]) -> tuple[str, str]:
    """A finished run's kind and why: not intact (its first problem), its code changed, or keep."""
    if problems:
        return NOT_INTACT, problems[0]
    stored, current = record.get("code") or {}, fingerprint.of_procedure(run.procedure)
    if stored.get("simulation") != current.simulation:
        return SIMULATION_CHANGED, ""
    if stored.get("analysis") != current.analysis:
        return REANALYZE, ""
    return KEEP, ""


def stale_runs(out_dir: Path, runs: Sequence[Run]) -> list[StaleRun]:
    """Stored run folders whose id is not among ``runs``, by id."""
    planned = {run.run_id for run in runs}
    stale = []
    folder = out_dir / RUNS_DIR
    for directory in sorted(folder.iterdir()) if folder.is_dir() else []:
        if not directory.is_dir() or directory.name in planned:
            continue
        try:
            record = read_json(directory / RUN_JSON)
            stale.append(StaleRun(directory.name, str(record.get("step", "")), record.get("index"), str(record.get("status", ""))))
        except (OSError, ValueError, AttributeError):
            stale.append(StaleRun(directory.name))
    return stale


# --- provenance ---------------------------------------------------------------------------------

def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def git_state(directory: Path) -> dict[str, Any]:
    """``{"revision": HEAD or None, "dirty": bool or None}`` of the git work tree at ``directory``.

    Dirty means ``git status --porcelain`` lists anything (untracked files included). None when
    git is missing or ``directory`` is not the top of a work tree (an installed package must not
    report the revision of a repository it happens to sit in). Read-only: no optional locks.
    """
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0"}

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "--no-optional-locks", "-C", str(directory), *args], capture_output=True, text=True,
                                  timeout=20, env=env, check=False)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    top = git("rev-parse", "--show-toplevel")
    if top is None or Path(top.strip()).resolve() != directory.resolve():
        return {"revision": None, "dirty": None}
    revision = git("rev-parse", "HEAD")
    porcelain = git("status", "--porcelain")
    return {"revision": revision.strip() if revision else None, "dirty": None if porcelain is None else bool(porcelain.strip())}


def provenance() -> dict[str, Any]:
    """What every run.json records about where it ran: package versions, git state, host."""
    versions: dict[str, Any] = {name: _version(name) for name in PACKAGES}
    versions["python"] = platform.python_version()
    return {"versions": versions, "git": git_state(Path(rtahs.__file__).resolve().parent.parent), "host": socket.gethostname()}


# --- one run ------------------------------------------------------------------------------------

def _base_record(run: Run) -> dict[str, Any]:
    return {
        "run_id": run.run_id, "step": run.step, "index": run.index, "procedure": run.procedure,
        "status": FAILED, "reason": "", "trip_rule": "", "seed": run.seed, "grid": run.grid,
        "params": run.params.model_dump(mode="json"), "rig": run.rig.model_dump(mode="json"),
        "controller": run.controller.model_dump(mode="json"), "code": fingerprint.of_procedure(run.procedure).as_record(),
        "metrics": {}, "tables": [], "files": {}, "simulated_s": 0.0, "timing": {}, "started_at": now_iso(),
    }


def execute_streamed(run: Run, path: Path, *, realtime: bool, stop_requested: Callable[[], bool] | None) -> tuple[RunOutcome, Recording]:
    """Prepare and execute ``run``, its record streamed to the time series ``path`` as it goes; the
    outcome (no record) and the recording as stored (channels read when used). A run that raises
    leaves its partial time series (status partial). The plan, whose arrays grow with the run,
    is gone when this returns: the analysis does not hold it."""
    plan = registry.PROCEDURES[run.procedure].prepare(run.params, run.rig, run.controller)
    writer = TimeseriesWriter(path, run.controller.dt_s, plan.metadata)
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
    if directory.exists():
        shutil.rmtree(directory)  # a re-run starts clean: nothing of an earlier attempt survives
    directory.mkdir(parents=True)
    procedure = registry.PROCEDURES[run.procedure]
    started = time.perf_counter()
    record = _base_record(run)
    stage = "run"
    try:
        outcome, recording = execute_streamed(run, directory / TIMESERIES, realtime=realtime, stop_requested=stop_requested)
        record.update(status=outcome.status, reason=outcome.reason, trip_rule=outcome.trip_rule, trip=outcome.trip,
                      safety_events=outcome.safety_events, safety_events_dropped=outcome.safety_events_dropped,
                      simulated_s=recording.n_ticks * outcome.dt_s, timing=dict(outcome.timing, pacing=outcome.pacing))
        if outcome.pacing == "realtime":  # the wall clock's record, apart from the (deterministic) data
            write_tick_timing(directory / TICK_TIMING, outcome.tick_compute_us, outcome.tick_late_us)
        if outcome.status != INTERRUPTED:  # a partial run is kept as data, not measured
            stage = "analysis"
            analysis = procedure.analyze(recording, run.params)  # as stored: float32 channels, JSON metadata
            record["tables"] = write_run_tables(directory, analysis.tables)
            record["metrics"] = analysis.metrics
    except Exception as exc:  # one run's bug must not stop the campaign: record it, go on
        if storage_failure(exc):  # the folder's failure (full, read-only), not the run's: the session ends
            raise
        record["error"] = traceback.format_exc()
        if record["status"] not in (ABORTED, INTERRUPTED):
            record.update(status=FAILED, reason=f"{stage} failed: {type(exc).__name__}: {' '.join(str(exc).split())}")
    record["timing"]["run_wall_s"] = time.perf_counter() - started
    record["finished_at"] = now_iso()
    record.update(provenance)
    record["files"] = file_hashes(directory)
    record["timing"]["files"] = file_hashes(directory, clocked=True)
    write_json(directory / RUN_JSON, record)
    return record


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
        record["tables"] = write_run_tables(directory, analysis.tables)
        record["metrics"] = analysis.metrics
    except Exception as exc:  # as in execute_run: recorded, the campaign goes on
        if storage_failure(exc):  # the folder's failure (full, read-only), not the analysis's: the session ends
            raise
        record.update(status=FAILED, reason=f"analysis failed: {type(exc).__name__}: {' '.join(str(exc).split())}",
                      error=traceback.format_exc())
    record["timing"] = dict(record.get("timing") or {}, reanalyzed_at=now_iso())  # wall clock, like the run's own times
    record["files"] = file_hashes(directory)
    write_json(directory / RUN_JSON, record)
    return record


# --- a session ----------------------------------------------------------------------------------

@dataclass
class CampaignResult:
    """How a session ended: each planned run's status and reason, problems, why it stopped early."""

    out_dir: Path
    runs: list[Run] = field(default_factory=list)
    statuses: dict[str, str] = field(default_factory=dict)  # run_id -> finished | aborted | failed | interrupted | not run
    reasons: dict[str, str] = field(default_factory=dict)  # run_id -> reason (non-finished runs of this session)
    kept: set[str] = field(default_factory=set)  # finished runs found and kept (resume)
    reanalysed: set[str] = field(default_factory=set)  # stored runs analysed again, nothing simulated (analysis code changed)
    problems: list[str] = field(default_factory=list)  # summary or report failures, one line each
    stale: list[StaleRun] = field(default_factory=list)
    stopped: str = ""  # "" (every run attempted), "interrupted" (Ctrl-C, SIGTERM) or "failures" (max_failures reached)
    stopped_by: str = ""  # the signal that interrupted the session: "Ctrl-C" or "SIGTERM"

    @property
    def skipped(self) -> int:
        return len(self.kept)

    @property
    def interrupted(self) -> bool:
        return self.stopped == STOPPED_INTERRUPTED

    @property
    def complete(self) -> bool:
        """Every run finished and nothing failed: a re-run would keep everything."""
        return not self.stopped and not self.problems and all(s == FINISHED for s in self.statuses.values())

    def count(self, status: str) -> int:
        return sum(1 for s in self.statuses.values() if s == status)

    @property
    def exit_code(self) -> int:
        """130 interrupted; 1 some run failed, aborted or did not run, or a summary failed; 0 otherwise."""
        if self.interrupted:
            return EXIT_INTERRUPTED
        return EXIT_OK if self.complete else EXIT_FAILED


def run_campaign(campaign: Campaign, runs: Sequence[Run], out_dir: Path, *, resume: bool = True, realtime: bool = False,
                 progress: bool = True, jobs: int = 1, max_failures: int | None = None, command: str = "") -> CampaignResult:
    """Run ``runs`` of ``campaign`` into ``out_dir`` (the campaign's results folder); see the module docstring.

    ``resume=False`` first deletes what rtahs wrote in the folder (``manifest.fresh_deletion``).
    ``jobs`` > 1 runs a step's runs in that many forked processes (forced to 1 in real time or on
    a rig a process cannot own). ``max_failures`` stops the session after that many failed or
    aborted runs (None: keep going). ``command`` is stored in the lock and the journal. Raises
    ``LockHeld`` if another live process holds the folder, ``manifest.ForeignFile`` (nothing
    deleted) if ``--fresh`` finds a file rtahs did not write, ``KeyboardInterrupt`` on a second
    Ctrl-C or SIGTERM, and the ``OSError`` of a storage failure (the journal holds whole lines).
    """
    console = OutputConsole(highlight=False)
    with DeferredInterrupt() as interrupt:  # from here a first Ctrl-C or SIGTERM only stops the session cleanly
        lock = CampaignLock(out_dir, command).acquire()
        try:
            if lock.warning:
                Console(stderr=True, highlight=False).print(lock.warning, markup=False, soft_wrap=True)
            if not resume:
                manifest.delete(out_dir, manifest.fresh_deletion(out_dir))
            manifest.start(out_dir)
            _remove_temporaries(out_dir)
            write_yaml(out_dir / CAMPAIGN_YAML, resolved_document(campaign))
            if realtime or any(run.rig.kind not in PARALLEL_RIGS for run in runs):
                jobs = 1
            with Journal(out_dir) as journal:
                session = _Session(campaign, list(runs), out_dir, journal, console, interrupt, realtime=realtime, progress=progress,
                                   jobs=jobs, max_failures=max_failures, command=command)
                return session.run()
        finally:
            lock.release()


def _remove_temporaries(out_dir: Path) -> None:
    """Delete the temporaries of ``atomic.write_bytes`` a killed process left (only ours: we hold the lock)."""
    for path in out_dir.rglob(".*.tmp"):
        if path.is_file():
            path.unlink(missing_ok=True)


class _Session:
    """The state of one ``run_campaign`` call between the lock and the journal's end line."""

    def __init__(self, campaign: Campaign, runs: list[Run], out_dir: Path, journal: Journal, console: Console,
                 interrupt: DeferredInterrupt, *, realtime: bool, progress: bool, jobs: int, max_failures: int | None,
                 command: str) -> None:
        self.campaign, self.runs, self.out_dir, self.journal, self.console = campaign, runs, out_dir, journal, console
        self.realtime, self.jobs, self.max_failures, self.command = realtime, jobs, max_failures, command
        self.result = CampaignResult(out_dir, runs)
        self.interrupt = interrupt
        self.provenance = provenance()
        for kind in {run.procedure for run in runs}:  # once, in this process: forked workers inherit them
            fingerprint.of_procedure(kind)
        self.reanalyze: set[str] = set()  # runs whose analysis alone is redone
        self.intact: set[str] = set()  # runs whose stored data may be tabled: intact at the start, or written now
        self.failures = 0
        self.in_flight: dict[str, Run] = {}
        self.pool: ProcessPoolExecutor | None = None
        self.preloading: threading.Thread | None = None  # the plotting library's import, with jobs > 1
        self.unwritten: list[dict[str, Any]] = []  # journal lines of runs that ended or started since the last write
        self.rate = {"simulated_s": 0.0, "wall_s": 0.0}
        self.bar = Progress(TextColumn("{task.description}", table_column=Column(ratio=1, no_wrap=True, overflow="ellipsis")),
                            BarColumn(bar_width=20), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
                            console=console) if progress else None
        self.task: Any = None
        self.limit_reached = False
        self.warmed: set[str] = set()  # rig kinds whose compiled code this process has run (forked workers inherit it)

    def stop_reason(self) -> str:
        """Why no further run may start: "interrupted" (Ctrl-C, SIGTERM), "failures" (the limit), or ""."""
        if self.interrupt.requested:
            return STOPPED_INTERRUPTED
        return STOPPED_FAILURES if self.limit_reached else ""

    def run(self) -> CampaignResult:
        result, journal = self.result, self.journal
        actions = plan_actions(self.out_dir, self.runs)
        todo = {a.run.run_id for a in actions if a.kind != KEEP}
        self.reanalyze = {a.run.run_id for a in actions if a.kind == REANALYZE}
        result.reanalysed = set(self.reanalyze)
        self.intact = {a.run.run_id for a in actions if a.intact}
        for action in actions:
            result.statuses[action.run.run_id] = NOT_RUN if action.run.run_id in todo else FINISHED
            if action.kind == KEEP:
                result.kept.add(action.run.run_id)
        result.stale = stale_runs(self.out_dir, self.runs)
        if result.stale:
            self.console.print(f"note: {len(result.stale)} stored run(s) are no longer in the campaign (stale: kept, not in the "
                               f"tables; --dry-run lists them)", markup=False, soft_wrap=True)
        try:  # from the journal's begin line to its end line, a second stop signal ends the session cleanly
            journal.begin(pid=os.getpid(), host=socket.gethostname(), command=self.command, runs=len(self.runs),
                          keep=len(result.kept), to_run=len(todo), jobs=self.jobs)
            journal.planned([run for run in self.runs if run.run_id in todo])
            if todo - self.reanalyze and compile_cache_empty():
                self.console.print(COMPILING, markup=False, soft_wrap=True)
            self._run_steps(todo)
            if not result.stopped:
                if self.preloading is not None:
                    self.preloading.join()  # before the report forks its figure workers
                result.problems += _build_report(self.out_dir, self.jobs)
            for problem in result.problems:
                self.console.print(problem, markup=False, soft_wrap=True)
            journal.end(outcome=result.stopped or ("complete" if result.complete else "done with failures"), exit_code=result.exit_code,
                        **{status.replace(" ", "_"): result.count(status) for status in (FINISHED, ABORTED, FAILED, INTERRUPTED, NOT_RUN)})
        except StoppedAtOnce:
            raise
        except KeyboardInterrupt:
            self._stop_at_once()
        return result

    def _run_steps(self, todo: set[str]) -> None:
        """Every step's runs that are to do, each step's tables after it; sets ``result.stopped``."""
        result = self.result
        try:
            with self.bar or nullcontext():
                if self.bar:
                    self.task = self.bar.add_task("runs", total=len(self.runs), rate="")
                    self.bar.update(self.task, advance=len(result.kept))
                done: list[str] = []
                for _, step_iter in itertools.groupby(self.runs, key=lambda r: r.step):
                    step_runs = list(step_iter)
                    pending = [run for run in step_runs if run.run_id in todo]
                    if pending and not self.stop_reason():
                        (self._run_sequential if self.jobs == 1 else self._run_parallel)(pending)
                    done += [run.run_id for run in step_runs]
                    stopped = self.stop_reason()
                    # on a stop, the tables show every intact run of the campaign (later steps' kept ones too)
                    tabled = [r.run_id for r in self.runs] if stopped else done
                    result.problems = rebuild(self.out_dir, [i for i in tabled if i in self.intact], self.campaign.spec.reference)
                    if stopped:
                        break
                left = result.count(NOT_RUN) > 0
                result.stopped = self.stop_reason() if self.interrupt.requested or left else ""
                result.stopped_by = self.interrupt.signal_name if self.interrupt.requested else ""
                if not result.stopped:
                    self.interrupt.notice = REPORT_NOTICE  # a first signal from here on has no run to stop
        except KeyboardInterrupt:  # before the finally below waits for the workers
            self._stop_at_once()
        finally:
            self._close_pool(at_once=False)

    def _stop_at_once(self) -> NoReturn:
        """A second stop signal: the journal's pending lines, then the runs in flight marked
        interrupted and the session's end; workers killed; ``StoppedAtOnce(reason)``."""
        self.interrupt.ignore_further()  # a third press must not cut this short
        reason = stopped_at_once(self.interrupt.signal_name)
        self.journal.write(self.unwritten + [run_line(run, INTERRUPTED, reason) for run in self.in_flight.values()])
        self.unwritten = []
        for run in self.in_flight.values():
            self.result.statuses[run.run_id] = INTERRUPTED
        self._close_pool(at_once=True)
        self.journal.end(outcome=reason, exit_code=EXIT_INTERRUPTED)
        raise StoppedAtOnce(reason) from None

    # -- running --------------------------------------------------------------------------------

    def _run_sequential(self, pending: list[Run]) -> None:
        for run in pending:
            if self.stop_reason():
                return
            self._started(run)
            directory = run_dir(self.out_dir, run.run_id)
            record = (reanalyze_run(run, directory) if run.run_id in self.reanalyze else
                      execute_run(run, directory, realtime=self.realtime, provenance=self.provenance, stop_requested=self.interrupt))
            self._ended(run, record)

    def _run_parallel(self, pending: list[Run]) -> None:
        """At most ``jobs`` runs in flight, submitted in plan order; nothing new once a stop is asked for.

        When runs finish, their results are taken in, the freed workers get their next runs, and
        only then is the journal written, once, for both: a worker never waits for an fsync.
        """
        queue = deque(self._warm_up(pending))
        if not queue:
            return
        futures: dict[Future, Run] = {}
        self._submit(queue, futures)
        if self.preloading is None:  # the parent mostly waits: meanwhile import the plotting library the report needs,
            self.preloading = threading.Thread(target=preload_report, name="preload-report", daemon=True)
            self.preloading.start()  # in a thread, so that a finished run is never kept waiting for it
        while futures:
            self._write_unwritten()
            finished, _ = wait(futures, return_when=FIRST_COMPLETED)
            for future in finished:
                run = futures.pop(future)
                try:
                    record = future.result()
                except Exception as exc:  # the worker died (BrokenProcessPool) or its result was lost
                    if storage_failure(exc):  # the folder's failure in a worker (full, read-only): the session ends
                        raise
                    if isinstance(exc, BrokenProcessPool):
                        self._close_pool(at_once=True)
                    record = self._lost(run, f"worker process failed: {type(exc).__name__}: {' '.join(str(exc).split())}")
                self.unwritten.append(self._settle(run, record))
            self._submit(queue, futures)
        self._write_unwritten()

    def _warm_up(self, pending: list[Run]) -> list[Run]:
        """Run here, before any worker is forked, the first run of each rig kind this process has
        not run yet, so that the workers inherit its compiled code instead of each compiling (or
        loading) it again; returns the runs left for the workers. A pool forked before a new kind
        was warmed is closed first (its workers lack that code)."""
        cold = [run for run in pending if run.rig.kind not in self.warmed and run.run_id not in self.reanalyze]
        first = list({run.rig.kind: run for run in reversed(cold)}.values())[::-1]  # the first run of each kind, in plan order
        if not first:
            return pending
        self._close_pool(at_once=False)
        self._run_sequential(first)
        self.warmed.update(run.rig.kind for run in first)
        done = {run.run_id for run in first}
        return [run for run in pending if run.run_id not in done]

    def _submit(self, queue: deque[Run], futures: dict[Future, Run]) -> None:
        """Fill the free workers from ``queue`` (unless stopping); their journal lines join the unwritten ones."""
        while queue and len(futures) < self.jobs and not self.stop_reason():
            run = queue.popleft()
            directory = run_dir(self.out_dir, run.run_id)
            pool = self._open_pool()
            futures[pool.submit(reanalyze_run, run, directory) if run.run_id in self.reanalyze else
                    pool.submit(execute_run, run, directory, realtime=False, provenance=self.provenance)] = run
            self.unwritten.append(self._start(run))

    def _write_unwritten(self) -> None:
        lines, self.unwritten = self.unwritten, []
        self.journal.write(lines)

    def _open_pool(self) -> ProcessPoolExecutor:
        if self.pool is None:
            if self.preloading is not None:
                self.preloading.join()  # a replacement pool (the last one broke): never fork in the middle of an import
            self.pool = worker_pool(self.jobs)
        return self.pool

    def _close_pool(self, *, at_once: bool) -> None:
        pool, self.pool = self.pool, None
        if pool is None:
            return
        if at_once:
            kill_pool(pool)
        else:
            pool.shutdown(wait=True, cancel_futures=True)

    def _lost(self, run: Run, reason: str) -> dict[str, Any]:
        """The record of a run whose worker died: failed, stored so that the tables show it."""
        record = _base_record(run) | {"reason": reason, "finished_at": now_iso()} | self.provenance
        write_json(run_dir(self.out_dir, run.run_id) / RUN_JSON, record)
        return record

    def _started(self, run: Run) -> None:
        self.journal.write([self._start(run)])

    def _start(self, run: Run) -> dict[str, Any]:
        """Count ``run`` in flight; returns its ``started`` journal line, for the caller to write."""
        self.in_flight[run.run_id] = run
        return run_line(run, STARTED, analysis_only=run.run_id in self.reanalyze)

    def _ended(self, run: Run, record: dict[str, Any]) -> None:
        self.journal.write([self._settle(run, record)])

    def _settle(self, run: Run, record: dict[str, Any]) -> dict[str, Any]:
        """Take in a run's result: its status, the failure count and limit, the screen. Returns its
        journal line, for the caller to write."""
        self.in_flight.pop(run.run_id, None)
        self.intact.add(run.run_id)  # written by this session: its files are what its run.json says
        status, reason = record["status"], record["reason"]
        self.result.statuses[run.run_id] = status
        if status != FINISHED:
            self.result.reasons[run.run_id] = reason
            self.console.print(f"{run.step} [{run.index}] {run.run_id} {status}: {reason}", markup=False, soft_wrap=True)
        if status in (FAILED, ABORTED):
            self.failures += 1
            if self.max_failures is not None and self.failures >= self.max_failures and not self.limit_reached:
                self.limit_reached = True
                if self.result.count(NOT_RUN) > len(self.in_flight):
                    flag = "--fail-fast" if self.max_failures == 1 else f"--max-failures {self.max_failures}"
                    self.console.print(f"stopping: {self.failures} run(s) failed or aborted ({flag}); no further run starts",
                                       markup=False, soft_wrap=True)
        if run.run_id not in self.reanalyze:  # a re-analysis simulated nothing now
            self.rate["simulated_s"] += record.get("simulated_s", 0.0)
            self.rate["wall_s"] += record.get("timing", {}).get("run_wall_s", 0.0)
        if self.bar:
            wall = self.rate["wall_s"]
            speed = f"{self.rate['simulated_s'] / wall * self.jobs:,.0f} sim-s/s" if wall > 0 else ""
            self.bar.update(self.task, advance=1, description=run_label(run), rate=speed)
        return run_line(run, status, reason, run_json_sha256=_sha256_of(run_dir(self.out_dir, run.run_id) / RUN_JSON),
                        analysis_only=run.run_id in self.reanalyze)


def _sha256_of(path: Path) -> str:
    """The sha256 of the run.json a run just wrote, for its journal line ("" if it could not be read)."""
    try:
        return sha256_file(path)
    except OSError:
        return ""


def _build_report(out_dir: Path, jobs: int) -> list[str]:
    """Build the report (figures drawn in ``jobs`` processes); its failure as one line."""
    try:
        build_report(out_dir, jobs)
    except Exception as exc:  # the runs are stored; a report bug is reported, not fatal
        if storage_failure(exc):  # the folder's failure (full, read-only), not a report bug: the session ends
            raise
        return [f"report failed: {type(exc).__name__}: {' '.join(str(exc).split())}"]
    return []


# --- the status table ---------------------------------------------------------------------------

COMPILING = ("compiling the controller and the rig for this version of rtahs (once: about 10-40 s; later runs load it "
             "from the cache)")


def compile_cache_empty() -> bool:
    """Whether numba's cache (``NUMBA_CACHE_DIR``, set by ``rtahs/__init__.py``) holds no compiled
    function yet: the first run will compile the kernels."""
    setting = os.environ.get("NUMBA_CACHE_DIR")
    if not setting:
        return False  # numba's own cache beside the sources: not ours to judge
    folder = Path(setting)
    return not folder.is_dir() or next(folder.rglob("*.nbi"), None) is None


def run_label(run: Run) -> str:
    """A run as the progress bar names it: its step and what the step varies (``free mass_kg=20.0``), not its hash."""
    return f"{run.step} {varied_text(run, ' ')}".rstrip()


STATUS_COLUMNS = (FINISHED, ABORTED, FAILED, INTERRUPTED, NOT_RUN)


def status_tables(result: CampaignResult, title: str = "") -> list[Table]:
    """Counts per step (and in all), then one row per run that did not finish, with its reason.

    Made to fit 80 columns: no vertical rules, and a status column only when some run has that
    status (``finished`` always)."""
    steps: dict[str, list[Run]] = {}
    for run in result.runs:
        steps.setdefault(run.step, []).append(run)
    seen = set(result.statuses.get(r.run_id, NOT_RUN) for r in result.runs) | {FINISHED}
    shown = [status for status in STATUS_COLUMNS if status in seen]
    counts = Table(title=f"{title} status" if title else "status", title_justify="left", box=box.SIMPLE_HEAD)
    counts.add_column("step", overflow="fold")  # a long step name wraps; the counts never do
    for column in ("runs", *shown, "kept"):
        counts.add_column(column, justify="right", no_wrap=True)

    def row(name: str, runs: list[Run]) -> list[str]:
        statuses = [result.statuses.get(r.run_id, NOT_RUN) for r in runs]
        return [name, str(len(runs)), *(str(statuses.count(s)) for s in shown), str(sum(r.run_id in result.kept for r in runs))]

    for name, runs in steps.items():
        counts.add_row(*row(name, runs))
    if len(steps) > 1:
        counts.add_row(*row("all", result.runs), style="bold")  # step names match [a-z0-9_]+: no markup
    tables = [counts]
    ended = [run for run in result.runs if result.statuses.get(run.run_id, NOT_RUN) not in (FINISHED, NOT_RUN)]
    not_run = [run for run in result.runs if result.statuses.get(run.run_id, NOT_RUN) == NOT_RUN]
    if ended or not_run:
        detail = Table(title="runs that did not finish", title_justify="left", box=box.SIMPLE_HEAD)
        for column in ("step", "#", "run_id", "status", "reason"):
            detail.add_column(column, overflow="fold")
        for run in ended:
            detail.add_row(run.step, str(run.index), run.run_id, result.statuses[run.run_id], Text(result.reasons.get(run.run_id, "")))
        for step, runs in itertools.groupby(not_run, key=lambda r: r.step):  # one row per step: there may be hundreds
            runs = list(runs)
            which = runs[0].run_id if len(runs) == 1 else f"{len(runs)} runs"
            indices = str(runs[0].index) if len(runs) == 1 else _ranges([r.index for r in runs])
            detail.add_row(step, indices, which, NOT_RUN, _not_run_reason(result))
        tables.append(detail)
    return tables


def _ranges(indices: list[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``0-2,5``."""
    parts = []
    for _, group in itertools.groupby(enumerate(indices), key=lambda p: p[1] - p[0]):
        values = [v for _, v in group]
        parts.append(str(values[0]) if len(values) == 1 else f"{values[0]}-{values[-1]}")
    return ",".join(parts)


def _not_run_reason(result: CampaignResult) -> str:
    return {STOPPED_INTERRUPTED: "the campaign was interrupted first",
            STOPPED_FAILURES: "the failure limit stopped the campaign first"}.get(result.stopped, "")
