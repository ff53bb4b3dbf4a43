"""What a session will do with each planned run: keep it, re-analyse it or run it, and why (``plan_actions``).

``keep`` when its ``run.json`` says finished, the folder is intact (``rtahs.results.verify``: run id,
inputs, the journal's hash of run.json, every file's hash) and the code that made it is this code
(``rtahs.campaign.fingerprint``); ``re-analyse`` when only its analysis code changed and its time
series is stored; otherwise run it (new inputs, unfinished with the journal's last state, not
intact and why, simulation code changed, analysis code changed on a run that kept metrics only,
or its step now keeps time series that it did not). Stored runs no longer in the campaign are
``stale``: listed, never deleted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


from rtahs.campaign import fingerprint
from rtahs.campaign.plan import Run
from rtahs.procedures.registry import ended_as_designed
from rtahs.results.journal import FINISHED, STARTED, last_states, read_journal
from rtahs.results.layout import JOURNAL, RUNS_DIR, RUN_JSON, STORE_METRICS, STORE_TIMESERIES, run_dir
from rtahs.results.store import read_json
from rtahs.results.verify import check_run, journal_hashes


KEEP, NEW, UNFINISHED, FRESH, NOT_INTACT, SIMULATION_CHANGED, REANALYZE = (
    "keep", "new", "unfinished", "fresh", "not intact", "simulation code changed", "re-analyse")
ANALYSIS_CHANGED, NO_TIMESERIES = "analysis code changed, no time series", "time series not kept"


_TALLIES = {KEEP: "keep", NEW: "run (new inputs)", UNFINISHED: "run (unfinished)", FRESH: "run (fresh start)",
            NOT_INTACT: "run (not intact)", SIMULATION_CHANGED: "run (simulation code changed)",
            REANALYZE: "re-analyse (analysis code changed)",
            ANALYSIS_CHANGED: f"run (analysis code changed; it kept metrics only: store: {STORE_METRICS})",
            NO_TIMESERIES: f"run (its step now keeps time series; it kept metrics only: store: {STORE_METRICS})"}


@dataclass(frozen=True)
class Action:
    """What a session does with one planned run: keep it, re-analyse it or run it (and why)."""

    run: Run
    kind: str  # keep | new | unfinished | fresh | not intact | simulation code changed | re-analyse | ANALYSIS_CHANGED | NO_TIMESERIES
    why: str = ""  # unfinished: the journal's last state (or run.json's status); not intact: the first problem
    intact: bool = False  # its stored folder passed every check (rtahs.results.verify): its data may be tabled
    status: str = FINISHED  # a kept run's stored status: finished, or aborted where its procedure counts a trip as a result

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
        if status is not None and ended_as_designed(run.procedure, status):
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
        actions.append(Action(run, kind, why, intact, status if kind == KEEP and status is not None else FINISHED))
    return actions


def _finished_action(run: Run, record: dict[str, Any], problems: Sequence[str]) -> tuple[str, str]:
    """A finished run's kind and why: not intact (its first problem), its code changed, its step
    wants the time series it did not keep, or keep. A run that kept more than its step now asks
    (a time series, under ``store: metrics``) is kept as it is."""
    if problems:
        return NOT_INTACT, problems[0]
    metrics_only = record.get("store", STORE_TIMESERIES) == STORE_METRICS
    if metrics_only and run.store == STORE_TIMESERIES:
        return NO_TIMESERIES, ""
    stored, current = record.get("code") or {}, fingerprint.of_procedure(run.procedure)
    if stored.get("simulation") != current.simulation:
        return SIMULATION_CHANGED, ""
    if stored.get("analysis") != current.analysis:
        return (ANALYSIS_CHANGED if metrics_only else REANALYZE), ""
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
