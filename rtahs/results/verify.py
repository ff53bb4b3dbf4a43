"""Is a stored run what it says it is? The checks resume, ``rtahs report`` and ``rtahs verify`` share.

A run folder ``runs/<run_id>/`` is *intact* when

1. its ``run.json`` reads as a JSON object whose ``run_id`` is the folder's name (else: it names
   another run, e.g. two run.json files swapped);
2. the run's inputs in it (procedure, params, rig, controller, seed) hash to that run id (else its
   inputs were edited);
3. every file its ``files`` lists (``name: sha256``: the time series, the per-run tables), and
   its ``timing.files`` (a paced run's tick timing, which the wall clock writes), is there with
   that hash (else it is missing, truncated or corrupt). A run.json without ``files`` (written by
   an rtahs without these checks) is not intact, and that is its one problem;
4. its sha256 equals the one the journal's last end line for the run records (else it was edited
   after it was written: metrics, status, tables). The journal is the only record of that hash (a
   file cannot hold its own); a folder without ``journal.jsonl`` (copied without it) has no run
   whose run.json can be checked, so none is intact: a campaign re-runs them all and ``rtahs
   verify`` and ``rtahs report`` say so in one line. A journal that does not record a run's hash
   (a run whose end line a kill lost) leaves that run not intact.

These are checks against accidents (a half-copied folder, a colleague's edit), not against a
forger who recomputes the hashes and rewrites the journal. The functions here only read; they
return problems as one-line strings (``timeseries.parquet: sha256 differs from run.json``).
Hashing is the cost: the 108-run free-vibration campaign (134 MB) verifies in ~0.15 s.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from rtahs.results.identity import RUN_INPUTS, run_id_of
from rtahs.results.journal import PLANNED, read_journal, recorded_run_json
from rtahs.results.layout import JOURNAL, RUNS_DIR, RUNS_TABLE, RUN_JSON, TICK_TIMING, run_dir
from rtahs.results.store import sha256_file

CLOCKED_FILES = (TICK_TIMING,)
NO_JOURNAL = f"run.json cannot be checked: {JOURNAL} is missing"


@dataclass(frozen=True)
class StoredRun:
    """A run folder as found: its run.json record (None if unreadable) and what is wrong with it."""

    run_id: str
    record: dict[str, Any] | None
    problems: tuple[str, ...]

    @property
    def intact(self) -> bool:
        return not self.problems


def journal_hashes(out_dir: Path) -> dict[str, str] | None:
    """run_id -> the run.json sha256 the journal records; None when the folder has no journal. A
    journal that is not a regular file (a link, a fifo) raises ``NotRegularFile``, as it does for a
    campaign: rtahs never reads its journal through one."""
    path = out_dir / JOURNAL
    if not os.path.lexists(path):
        return None
    return recorded_run_json(read_journal(path))


def journal_stored(out_dir: Path) -> list[str]:
    """The runs the journal says are stored, in its order: planned by its last session that planned
    runs (the campaign as it was then; a run it no longer plans is stale, its folder optional) and
    ended with the hash of the run.json they wrote."""
    path = out_dir / JOURNAL
    if not path.is_file():
        return []
    entries = read_journal(path)
    sessions = [e.get("session") for e in entries if e.get("state") == PLANNED]
    if not sessions:
        return []
    planned = dict.fromkeys(e["run_id"] for e in entries if e.get("state") == PLANNED and e.get("session") == sessions[-1])
    recorded = recorded_run_json(entries)
    return [run_id for run_id in planned if run_id in recorded]


def check_run(directory: Path, hashes: Mapping[str, str] | None) -> StoredRun:
    """The run in ``directory`` checked against itself and ``hashes`` (``journal_hashes``)."""
    run_id = directory.name
    path = directory / RUN_JSON
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return StoredRun(run_id, None, (f"{RUN_JSON}: missing",))
    except OSError as exc:
        return StoredRun(run_id, None, (f"{RUN_JSON}: unreadable ({type(exc).__name__})",))
    try:
        record = json.loads(data)
    except ValueError:
        record = None
    if not isinstance(record, dict):
        return StoredRun(run_id, None, (f"{RUN_JSON}: not a JSON object",))
    files, clocked = record.get("files"), (record.get("timing") or {}).get("files", {})
    if not isinstance(files, dict) or not isinstance(clocked, dict):  # nothing else can be checked either
        return StoredRun(run_id, record, (f"{RUN_JSON}: records no file hashes (written by an older rtahs)",))
    identity = _identity_problems(run_id, record)
    if identity:  # not this run's record: its hashes say nothing about this folder
        return StoredRun(run_id, record, tuple(identity))
    problems = _file_problems(directory, files | clocked) + _journal_problems(run_id, hashlib.sha256(data).hexdigest(), hashes)
    return StoredRun(run_id, record, tuple(problems))


def _identity_problems(run_id: str, record: dict[str, Any]) -> list[str]:
    named = record.get("run_id")
    if named != run_id:
        return [f"{RUN_JSON}: names run {named}, not this folder's"]
    try:
        computed = run_id_of(record)
    except (KeyError, TypeError, ValueError):
        return [f"{RUN_JSON}: lacks a run input ({', '.join(RUN_INPUTS)})"]
    return [] if computed == run_id else [f"{RUN_JSON}: its inputs hash to run {computed}, not to this folder's"]


def _journal_problems(run_id: str, sha: str, hashes: Mapping[str, str] | None) -> list[str]:
    if hashes is None:
        return [NO_JOURNAL]
    recorded = hashes.get(run_id)
    if recorded is None:
        return [f"{RUN_JSON}: {JOURNAL} records no sha256 of it"]
    return [] if recorded == sha else [f"{RUN_JSON}: sha256 differs from {JOURNAL}'s"]


def _file_problems(directory: Path, files: dict[str, Any]) -> list[str]:
    """A problem for each file of ``files`` (name -> sha256) that is not in ``directory`` with that hash."""
    problems = []
    for name, sha in files.items():
        if not isinstance(name, str) or Path(name).name != name or name in (RUN_JSON, "..", "."):
            problems.append(f"{RUN_JSON}: lists a file {name!r} that is not in the run's folder")
            continue
        path = directory / name
        if path.is_symlink():  # rtahs writes regular files only: a link's target is not the run's data
            problems.append(f"{name}: a symbolic link, not the file the run wrote")
            continue
        try:
            actual = sha256_file(path)
        except FileNotFoundError:
            problems.append(f"{name}: missing")
            continue
        except OSError as exc:
            problems.append(f"{name}: unreadable ({type(exc).__name__})")
            continue
        if actual != sha:
            problems.append(f"{name}: sha256 differs from {RUN_JSON}")
    return problems


def file_hashes(directory: Path, *, clocked: bool = False) -> dict[str, str]:
    """``name: sha256`` of the files in a run's folder but run.json, by name: the deterministic ones
    (run.json's ``files``), or with ``clocked`` those the wall clock writes (``timing.files``: a
    paced run's tick timing, kept apart so that two runs of the same inputs store the same ``files``)."""
    return {path.name: sha256_file(path) for path in sorted(directory.iterdir())
            if path.is_file() and path.name != RUN_JSON and (path.name in CLOCKED_FILES) == clocked}


@dataclass
class FolderCheck:
    """Every run of a results folder checked: the runs, and the problems as one line each."""

    runs: list[StoredRun] = field(default_factory=list)
    no_journal: bool = False
    table_problem: str = ""  # runs.parquet unreadable: its runs are then found by their folders alone

    @property
    def missing(self) -> dict[str, str]:
        """run_id -> why it is not intact (its first problem), for runs that are not."""
        return {run.run_id: run.problems[0] for run in self.runs if run.problems}

    def problems(self) -> list[str]:
        """One line per problem: ``runs/<id>: <problem>``; a missing journal once for all runs."""
        lines = [self.table_problem] if self.table_problem else []
        if self.no_journal:
            lines.append(f"{JOURNAL}: missing, so no run.json can be checked ({len(self.runs)} run(s) not verified)")
        for run in self.runs:
            lines += [f"{RUNS_DIR}/{run.run_id}: {problem}" for problem in run.problems if problem != NO_JOURNAL]
        return lines


def check_folder(out_dir: Path, run_ids: Sequence[str] | None = None) -> FolderCheck:
    """Check ``run_ids`` (default: those of runs.parquet, then every other folder under runs/, by
    name, then every run the journal says is stored (``journal_stored``) that neither lists: a run
    whose folder and runs.parquet row are both gone is still missed)."""
    hashes = journal_hashes(out_dir)
    check = FolderCheck(no_journal=hashes is None)
    if run_ids is None:
        try:
            run_ids = stored_run_ids(out_dir)
        except FileNotFoundError:
            check.table_problem = f"{RUNS_TABLE}: missing"
            run_ids = stored_run_ids(out_dir, tabled=False)
        except (OSError, ValueError, KeyError) as exc:
            check.table_problem = f"{RUNS_TABLE}: unreadable ({type(exc).__name__})"
            run_ids = stored_run_ids(out_dir, tabled=False)
        run_ids += [run_id for run_id in journal_stored(out_dir) if run_id not in run_ids]
    for run_id in run_ids:
        directory = run_dir(out_dir, run_id)
        if not directory.is_dir():
            check.runs.append(StoredRun(run_id, None, ("folder missing",)))
        else:
            check.runs.append(check_run(directory, hashes))
    return check


def stored_run_ids(out_dir: Path, *, tabled: bool = True, folders: bool = True) -> list[str]:
    """The run ids of runs.parquet in its order (``tabled``), then every other folder under runs/,
    by name (``folders``). An unreadable runs.parquet raises (OSError, ValueError or KeyError)."""
    ids = [str(i) for i in pd.read_parquet(out_dir / RUNS_TABLE, columns=["run_id"])["run_id"]] if tabled else []
    folder = out_dir / RUNS_DIR
    if folders and folder.is_dir():
        ids += sorted(p.name for p in folder.iterdir() if p.is_dir() and p.name not in ids)
    return ids
