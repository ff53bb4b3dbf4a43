"""Run a planned campaign into its results folder: resumable, interruptible, one process per folder.

Each call of ``run_campaign`` is a *session*:

1. lock the folder (``lock``: ``flock``, released by the kernel when its holder dies; a second
   process stops with ``LockHeld``); ``resume=False`` (``--fresh``) then deletes what rtahs wrote there, and
   refuses to delete anything if it holds a file rtahs did not write (``rtahs.results.manifest``);
   temporaries a killed process left behind (``.*.tmp``) are removed;
2. decide per run (``plan_actions``): ``keep`` when its ``run.json`` says finished, the folder is
   intact (``rtahs.results.verify``: run id, inputs, the journal's hash of run.json, every file's
   hash) and the code that made it is this code (``rtahs.campaign.fingerprint``); ``re-analyse``
   when only its analysis code changed (the stored time series analyzed again, nothing simulated);
   otherwise run it (new inputs, unfinished with the journal's last state, not intact and why, or
   simulation code changed). Stored runs no longer in the campaign are ``stale``: listed, never
   deleted, left out of the tables;
3. run the others step by step in plan order, or ``jobs`` at a time in forked processes, or on Dask
   workers (``rtahs.campaign.executors``; only on rigs whose backend is ``parallel_safe``, never in
   real time), journalling planned -> started -> finished | failed | aborted |
   interrupted in ``journal.jsonl`` (``rtahs.results.journal``, fsync'd at each transition; with
   ``jobs`` > 1 the runs that ended and the ones that replace them are written together, after
   the freed workers have their next runs);
4. after each step rebuild ``runs.parquet`` and the summaries from stored data, in plan order, so
   the results are byte-identical whatever ``jobs`` and however many sessions it took (only runs
   whose folder was intact at the start or that this session wrote); when every run was attempted,
   build the report.

One run: ``rtahs.campaign.one_run``. What each run gets: ``rtahs.campaign.actions``; the failure
policy: ``rtahs.campaign.failures``; the closing tables: ``rtahs.campaign.display``.

Ctrl-C or SIGTERM (``rtahs.interrupt``): the first is deferred. A stepped run (``--realtime``, or a
rig without the compiled loop) finishes its tick, the controller ramps to rest (rule
``operator_stop``) and the partial run is stored with status ``interrupted`` (time series
readable, no analysis). A compiled free run cannot be stopped inside, but lasts milliseconds: it
completes and is stored and analyzed as usual, ``finished``. Then no further run starts, the
tables are rebuilt and the session ends ``interrupted`` (exit 130). With ``jobs`` > 1 the workers
ignore both signals; the parent submits no more runs and waits for the ones in flight (compiled
free runs: they finish). A second signal raises ``KeyboardInterrupt`` at once: the journal marks
the runs in flight interrupted, workers are killed, the lock is released and the exception
propagates (its message: the reason). Finished runs are never touched: every file is written whole or not at all.
With Dask the same holds: the runs out on workers are waited for and stored by this process,
which alone writes the folder; a second signal closes the client (and its LocalCluster).
"""

from __future__ import annotations

import itertools
import os
import socket
import threading
from collections import deque
from collections.abc import Sequence
from contextlib import nullcontext
from pathlib import Path
from typing import Any, NoReturn

from rich.console import Console
from rich.table import Column
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from rtahs.campaign import fingerprint
from rtahs.campaign.actions import KEEP, REANALYZE, plan_actions, stale_runs
from rtahs.campaign.display import COMPILING, compile_cache_empty, run_label
from rtahs.campaign.executors import DaskPool, DaskSettings, LocalPool
from rtahs.campaign.failures import FailureLimit
from rtahs.campaign.one_run import base_record, execute_run, reanalyze_run
from rtahs.campaign.plan import Campaign, Run, resolved_document, run_name
from rtahs.campaign.provenance import provenance
from rtahs.campaign.result import NOT_RUN, STOPPED_FAILURES, STOPPED_INTERRUPTED, CampaignResult
from rtahs.campaign.summaries import rebuild
from rtahs.exits import EXIT_INTERRUPTED
from rtahs.interrupt import REPORT_NOTICE, DeferredInterrupt, OutputConsole
from rtahs.plots import preload as preload_report
from rtahs.procedures.registry import ended_as_designed
from rtahs.report.document import build_report
from rtahs.results import manifest
from rtahs.results.atomic import storage_failure
from rtahs.results.journal import ABORTED, FAILED, FINISHED, INTERRUPTED, STARTED, Journal, now_iso, run_line
from rtahs.results.layout import CAMPAIGN_YAML, RUN_JSON, run_dir
from rtahs.results.lock import CampaignLock
from rtahs.results.store import sha256_file, write_json, write_yaml
from rtahs.rig.registry import Backend, backend




class StoppedAtOnce(KeyboardInterrupt):
    """A second stop signal ended the session; its message is the reason, already journalled."""


def stopped_at_once(signal_name: str) -> str:
    """The reason of the runs a second stop signal cut short (``signal_name``: "Ctrl-C" or "SIGTERM")."""
    return f"stopped at once by a second {signal_name or 'Ctrl-C'}"


# --- what a session will do -------------------------------------------------------------------


# --- provenance ---------------------------------------------------------------------------------


# --- one run ------------------------------------------------------------------------------------


# --- a session ----------------------------------------------------------------------------------


def run_campaign(campaign: Campaign, runs: Sequence[Run], out_dir: Path, *, resume: bool = True, realtime: bool = False,
                 progress: bool = True, jobs: int = 1, max_failures: int | None = None, command: str = "",
                 dask: DaskSettings | None = None) -> CampaignResult:
    """Run ``runs`` of ``campaign`` into ``out_dir`` (the campaign's results folder); see the module docstring.

    ``resume=False`` first deletes what rtahs wrote in the folder (``manifest.fresh_deletion``).
    ``jobs`` > 1 runs a step's runs in that many forked processes (forced to 1 in real time or on
    a rig a process cannot own). ``dask`` sends them to Dask workers instead (``DaskPool``; never
    in real time nor on such a rig: ``ValueError``); ``jobs`` then only draws the report's figures.
    ``max_failures`` stops the session after that many failed or
    aborted runs (None: keep going). ``command`` is stored in the lock and the journal. Raises
    ``LockHeld`` if another live process holds the folder, ``manifest.ForeignFile`` (nothing
    deleted) if ``--fresh`` finds a file rtahs did not write, ``DaskUnavailable`` (nothing written)
    when Dask is not installed or its scheduler cannot be reached, ``KeyboardInterrupt`` on a second
    Ctrl-C or SIGTERM, and the ``OSError`` of a storage failure (the journal holds whole lines).
    """
    console = OutputConsole(highlight=False)
    local_only = realtime or not all(backend(run.rig.kind).parallel_safe for run in runs)
    if dask is not None and local_only:
        raise ValueError("Dask workers run neither in real time nor rigs a process cannot own")
    with DeferredInterrupt() as interrupt:  # from here a first Ctrl-C or SIGTERM only stops the session cleanly
        pool = DaskPool(dask, provenance()) if dask is not None else None
        if pool is not None:
            console.print(pool.describe(), markup=False, soft_wrap=True)
        try:
            lock = CampaignLock(out_dir, command).acquire()
        except BaseException:
            if pool is not None:
                pool.close(at_once=True)
            raise
        try:
            if not resume:
                manifest.delete(out_dir, manifest.fresh_deletion(out_dir))
            manifest.start(out_dir)
            _remove_temporaries(out_dir)
            write_yaml(out_dir / CAMPAIGN_YAML, resolved_document(campaign))
            if local_only:
                jobs = 1
            with Journal(out_dir) as journal:
                session = _Session(campaign, list(runs), out_dir, journal, console, interrupt, realtime=realtime, progress=progress,
                                   jobs=jobs, max_failures=max_failures, command=command, dask=pool)
                return session.run()
        finally:
            if pool is not None:
                pool.close(at_once=True)  # closed already unless the session ended early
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
                 command: str, dask: DaskPool | None = None) -> None:
        self.campaign, self.runs, self.out_dir, self.journal, self.console = campaign, runs, out_dir, journal, console
        self.realtime, self.jobs, self.command = realtime, jobs, command
        self.limit = FailureLimit(max_failures)
        self.result = CampaignResult(out_dir, runs)
        self.interrupt = interrupt
        self.provenance = provenance()
        for kind in {run.procedure for run in runs}:  # once, in this process: forked workers inherit them
            fingerprint.of_procedure(kind)
        self.reanalyze: set[str] = set()  # runs whose analysis alone is redone
        self.intact: set[str] = set()  # runs whose stored data may be tabled: intact at the start, or written now
        self.in_flight: dict[str, Run] = {}
        self.dask = dask  # the Dask workers, else --jobs forked processes (opened when needed)
        self.pool: LocalPool | DaskPool | None = None
        self.workers = dask.threads if dask is not None else jobs  # runs at once, for the speed shown
        self.preloading: threading.Thread | None = None  # the plotting library's import, with jobs > 1
        self.unwritten: list[dict[str, Any]] = []  # journal lines of runs that ended or started since the last write
        self.rate = {"simulated_s": 0.0, "wall_s": 0.0}
        self.bar = Progress(TextColumn("{task.description}", table_column=Column(ratio=1, no_wrap=True, overflow="ellipsis")),
                            BarColumn(bar_width=20), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
                            console=console) if progress else None
        self.task: Any = None
        self.limit_reached = False
        self.warmed: set[Backend] = set()  # backends whose compiled code this process has run (forked workers inherit it)

    def stop_reason(self) -> str:
        """Why no further run may start: "interrupted" (Ctrl-C, SIGTERM), "failures" (the limit), or ""."""
        if self.interrupt.requested:
            return STOPPED_INTERRUPTED
        return STOPPED_FAILURES if self.limit.reached else ""

    def run(self) -> CampaignResult:
        result, journal = self.result, self.journal
        actions = plan_actions(self.out_dir, self.runs)
        todo = {a.run.run_id for a in actions if a.kind != KEEP}
        self.reanalyze = {a.run.run_id for a in actions if a.kind == REANALYZE}
        result.reanalysed = set(self.reanalyze)
        self.intact = {a.run.run_id for a in actions if a.intact}
        for action in actions:
            result.statuses[action.run.run_id] = NOT_RUN if action.run.run_id in todo else action.status  # a kept run: as stored
            if action.kind == KEEP:
                result.kept.add(action.run.run_id)
        result.stale = stale_runs(self.out_dir, self.runs)
        if result.stale:
            self.console.print(f"note: {len(result.stale)} stored run(s) are no longer in the campaign (stale: kept, not in the "
                               f"tables; --dry-run lists them)", markup=False, soft_wrap=True)
        try:  # from the journal's begin line to its end line, a second stop signal ends the session cleanly
            journal.begin(pid=os.getpid(), host=socket.gethostname(), command=self.command, runs=len(self.runs),
                          keep=len(result.kept), to_run=len(todo), jobs=self.jobs,
                          **({"executor": "dask", "workers": self.workers} if self.dask is not None else {}))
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
                        **{status.replace(" ", "_"): result.count(status) for status in (FINISHED, ABORTED, FAILED, INTERRUPTED, NOT_RUN)},
                        **(self.dask.timing() if self.dask is not None else {}))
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
                        (self._run_sequential if self.jobs == 1 and self.dask is None else self._run_parallel)(pending)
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
        if self.dask is not None:  # its workers cannot read the stored time series: re-analyses here
            self._run_sequential([run for run in pending if run.run_id in self.reanalyze])
            queue = deque(run for run in pending if run.run_id not in self.reanalyze)
            warm_s = self.dask.warm_up(queue)
            if warm_s:
                self.console.print(f"dask: workers warmed up in {warm_s:.1f} s (each ran a run of each procedure once)", markup=False,
                                   soft_wrap=True)
        else:
            queue = deque(self._warm_up(pending))
        if not queue:
            return
        futures: dict[Any, Run] = {}
        self._submit(queue, futures)
        if self.preloading is None:  # the parent mostly waits: meanwhile import the plotting library the report needs,
            self.preloading = threading.Thread(target=preload_report, name="preload-report", daemon=True)
            self.preloading.start()  # in a thread, so that a finished run is never kept waiting for it
        while futures:
            self._write_unwritten()
            pool = self._open_pool()
            for future in pool.completed(futures):
                if future not in futures:  # run again: its broken pool never started it
                    continue
                run = futures.pop(future)
                try:
                    record = pool.record(future, run, run_dir(self.out_dir, run.run_id))
                except Exception as exc:  # the worker died (BrokenProcessPool, KilledWorker) or its result was lost
                    if storage_failure(exc):  # the folder's failure (full, read-only; in a worker or here): the session ends
                        raise
                    if pool.broken(exc) and pool.owns(future):
                        again = self._run_again(pool.unstarted([future, *futures]), future, run, futures, queue)
                        self._close_pool(at_once=True)
                        if again:
                            continue
                    record = self._lost(run, f"worker process failed: {type(exc).__name__}: {' '.join(str(exc).split())}")
                self.unwritten.append(self._settle(run, record))
            self._submit(queue, futures)
        self._write_unwritten()

    def _run_again(self, unstarted: list[Any], future: Any, run: Run, futures: dict[Any, Run], queue: deque[Run]) -> bool:
        """A broken pool's runs that no worker had taken go back to the front of ``queue``, in the order
        they went out (they are neither failed nor counted); returns whether ``future`` (``run``, out
        of ``futures`` already) is one of them."""
        again = [run if f is future else futures.pop(f) for f in unstarted]
        for lost in again:
            self.in_flight.pop(lost.run_id, None)
        queue.extendleft(reversed(again))
        return future in unstarted

    def _warm_up(self, pending: list[Run]) -> list[Run]:
        """Run here, before any worker is forked, the first run of each backend with a compiled
        kernel (``Backend.compiled``) this process has not run yet, so that the workers inherit its
        compiled code instead of each compiling (or loading) it again; returns the runs left for the
        workers. A pool forked before a new backend was warmed is closed first (its workers lack
        that code)."""
        first: dict[Backend, Run] = {}  # the first run of each cold compiled backend, in plan order
        for run in pending:
            rig = backend(run.rig.kind)
            if rig.compiled and rig not in self.warmed and rig not in first and run.run_id not in self.reanalyze:
                first[rig] = run
        if not first:
            return pending
        self._close_pool(at_once=False)
        self._run_sequential(list(first.values()))
        self.warmed.update(first)
        done = {run.run_id for run in first.values()}
        return [run for run in pending if run.run_id not in done]

    def _submit(self, queue: deque[Run], futures: dict[Any, Run]) -> None:
        """Fill the free workers from ``queue`` (unless stopping); their journal lines join the unwritten ones."""
        while queue and len(futures) < self._open_pool().slots and not self.stop_reason():
            run = queue.popleft()
            futures[self._open_pool().submit(run, run_dir(self.out_dir, run.run_id), analysis_only=run.run_id in self.reanalyze)] = run
            self.unwritten.append(self._start(run))

    def _write_unwritten(self) -> None:
        lines, self.unwritten = self.unwritten, []
        self.journal.write(lines)

    def _open_pool(self) -> LocalPool | DaskPool:
        if self.pool is None:
            if self.dask is not None:
                self.pool = self.dask
            else:
                if self.preloading is not None:
                    self.preloading.join()  # a replacement pool (the last one broke): never fork in the middle of an import
                self.pool = LocalPool(self.jobs, self.provenance)
        return self.pool

    def _close_pool(self, *, at_once: bool) -> None:
        pool, self.pool = self.pool, None
        if pool is not None:
            pool.close(at_once=at_once)

    def _lost(self, run: Run, reason: str) -> dict[str, Any]:
        """The record of a run whose worker died: failed, stored so that the tables show it."""
        record = base_record(run) | {"reason": reason, "finished_at": now_iso()} | self.provenance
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
            self.console.print(f"{run_name(run)} {status}: {reason}", markup=False, soft_wrap=True)
        if self.limit.count(status, ended_as_designed(run.procedure, status)) and self.result.count(NOT_RUN) > len(self.in_flight):
            self.console.print(f"stopping: {self.limit.failures} run(s) failed or aborted ({self.limit.flag}); no further run starts",
                               markup=False, soft_wrap=True)
        if run.run_id not in self.reanalyze:  # a re-analysis simulated nothing now
            self.rate["simulated_s"] += record.get("simulated_s", 0.0)
            self.rate["wall_s"] += record.get("timing", {}).get("run_wall_s", 0.0)
        if self.bar:
            wall = self.rate["wall_s"]
            speed = f"{self.rate['simulated_s'] / wall * self.workers:,.0f} sim-s/s" if wall > 0 else ""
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

