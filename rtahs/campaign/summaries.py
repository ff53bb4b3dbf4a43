"""The campaign-level tables, rebuilt from stored data alone: runs.parquet and summary/*.csv.

Each step's ``procedure.summarize`` sees a ``StepResults`` whose per-run tables come from
``runs/<run_id>/<table>.csv`` and whose recordings load from the Parquet files
(``rtahs.procedures.steps.step_results``), so ``rtahs report`` can redo all of it from a results
folder (``rebuild_from_store``).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from rtahs.procedures import registry
from rtahs.procedures.base import StepResults
from rtahs.procedures.steps import step_results
from rtahs.results.atomic import storage_failure
from rtahs.results.layout import CAMPAIGN_YAML, RUNS_TABLE, SUMMARY_DIR, summary_file
from rtahs.results.store import write_runs_parquet, write_table_csv
from rtahs.results.tables import each_stored_record, runs_table


def rebuild(out_dir: Path, run_ids: Sequence[str], reference: dict[str, Any], *, write_runs: bool = True) -> list[str]:
    """Write runs.parquet (unless not ``write_runs``) and the summary tables of every step of
    ``run_ids`` (intact runs only: the caller checked them), and remove every other summary (of a
    step none of whose runs is tabled, or whose summary failed): the summaries are those of
    ``run_ids``, never left over from other runs. Returns the summaries that failed (one line each)."""
    runs = runs_table(each_stored_record(out_dir, run_ids))
    if write_runs:
        write_runs_parquet(out_dir / RUNS_TABLE, runs)
    problems, written = [], set()
    for step in runs["step"].drop_duplicates():
        try:
            written |= _summarize(out_dir, step_results(out_dir, str(step), runs, reference))
        except Exception as exc:  # a procedure's summary bug must not lose the runs: report it, go on
            if storage_failure(exc):  # the folder's failure (full, read-only), not the procedure's: the session ends
                raise
            problems.append(f"summary of step {step!r} failed: {type(exc).__name__}: {' '.join(str(exc).split())}")
    for stale in set((out_dir / SUMMARY_DIR).glob("*.csv")) - written:  # a step without a tabled run has no summary
        stale.unlink()
    return problems


def _summarize(out_dir: Path, results: StepResults) -> set[Path]:
    """Write the step's summary tables; the paths written."""
    procedure = registry.PROCEDURES[str(results.runs["procedure"].iloc[0])]
    written = set()
    for key, table in procedure.summarize(results).items():
        path = summary_file(out_dir, results.name, key)
        write_table_csv(path, table)
        written.add(path)
    return written


def rebuild_from_store(out_dir: Path, intact: Collection[str]) -> list[str]:
    """``rebuild`` for a results folder alone: its runs.parquet's runs and campaign.yaml's reference.

    Only the ``intact`` runs (``rtahs.results.verify``) feed the summaries; when one of
    runs.parquet's runs is not intact, runs.parquet itself is left as it is (a file missing for a
    moment must not shrink it): the next campaign session re-runs the run and rebuilds it.
    """
    run_ids = list(pd.read_parquet(out_dir / RUNS_TABLE, columns=["run_id"])["run_id"])
    campaign = yaml.safe_load((out_dir / CAMPAIGN_YAML).read_text(encoding="utf-8")) or {}
    kept = [run_id for run_id in run_ids if run_id in intact]
    return rebuild(out_dir, kept, campaign.get("reference") or {}, write_runs=len(kept) == len(run_ids))
