"""The campaign-level tables, rebuilt from stored data alone: runs.parquet and summary/*.csv.

``runs.parquet`` has one row per stored run: run_id, step, index, procedure, status, reason,
seed, the grid's non-parameter keys (``rig.tunnel.wind_speed_ms``), the parameters flattened as
``params.<field>``, then the metrics by name (lists and mappings as JSON text). Each step's
``procedure.summarize`` then sees a ``StepResults`` whose per-run tables come from
``runs/<run_id>/<table>.csv`` and whose recordings load from the Parquet files, so
``rtahs report`` can redo all of it from a results folder (``rebuild_from_store``).
"""

from __future__ import annotations

import re
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from rtahs.atomic import storage_failure
from rtahs.campaign.plan import canonical_json
from rtahs.campaign.store import read_json, read_table_csv, read_timeseries, write_runs_parquet, write_table_csv
from rtahs.procedures import registry
from rtahs.procedures.base import StepResults
from rtahs.recording import Recording

RUNS_DIR = "runs"
RUN_JSON = "run.json"
TIMESERIES = "timeseries.parquet"
TICK_TIMING = "tick_timing.parquet"  # real-time runs only: each tick's compute time and lateness
RUNS_TABLE = "runs.parquet"
SUMMARY_DIR = "summary"
CAMPAIGN_YAML = "campaign.yaml"
TABLE_NAME = re.compile(r"^[A-Za-z0-9_-]+$")
_BASE_COLUMNS = ("run_id", "step", "index", "procedure", "status", "reason", "seed")


def run_dir(out_dir: Path, run_id: str) -> Path:
    return out_dir / RUNS_DIR / run_id


def _cell(value: Any) -> Any:
    """A value as one table cell: lists and mappings become canonical JSON text."""
    return canonical_json(value) if isinstance(value, (list, dict)) else value


def _flatten(mapping: dict[str, Any], prefix: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}.{key}"
        out.update(_flatten(value, name) if isinstance(value, dict) and value else {name: _cell(value)})
    return out


def row_of(record: dict[str, Any]) -> dict[str, Any]:
    """The runs.parquet row of one run.json record."""
    row = {key: record[key] for key in _BASE_COLUMNS}
    row["trip_rule"] = record.get("trip_rule", "")
    for key in ("time_s", "value", "limit"):
        row[f"trip_{key}"] = (record.get("trip") or {}).get(key, float("nan"))
    row.update({key: _cell(value) for key, value in record["grid"].items() if not key.startswith("params.")})
    row.update(_flatten(record["params"], "params"))
    for name, value in record["metrics"].items():
        row[f"metrics.{name}" if name in row else name] = _cell(value)
    return row


def stored_records(out_dir: Path, run_ids: Sequence[str]) -> list[dict[str, Any]]:
    """The run.json records of those runs that have one, in the given order."""
    paths = (run_dir(out_dir, run_id) / RUN_JSON for run_id in run_ids)
    return [read_json(path) for path in paths if path.is_file()]


def rebuild(out_dir: Path, run_ids: Sequence[str], reference: dict[str, Any], *, write_runs: bool = True) -> list[str]:
    """Write runs.parquet (unless not ``write_runs``) and the summary tables of every step of
    ``run_ids`` (intact runs only: the caller checked them), and remove every other summary (of a
    step none of whose runs is tabled, or whose summary failed): the summaries are those of
    ``run_ids``, never left over from other runs. Returns the summaries that failed (one line each)."""
    records = stored_records(out_dir, run_ids)
    runs = pd.DataFrame([row_of(r) for r in records], columns=None if records else list(_BASE_COLUMNS))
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


def step_results(out_dir: Path, step: str, runs: pd.DataFrame, reference: dict[str, Any]) -> StepResults:
    """What a procedure's summary, comparison and figures may use of a step, from stored data only.

    ``runs`` is the whole campaign's runs.parquet (a step may join another's results, as the VIV
    sweep takes its Scruton numbers from the pre-test); ``reference`` the campaign's reference block.
    """
    group = runs[runs["step"] == step].reset_index(drop=True)
    records = stored_records(out_dir, list(group["run_id"]))
    tables = {r["run_id"]: {name: read_table_csv(run_dir(out_dir, r["run_id"]) / f"{name}.csv") for name in r["tables"]}
              for r in records}
    return StepResults(step, group, tables, lambda run_id: load_recording(out_dir, run_id), reference.get(step, {}), campaign_runs=runs)


def _summarize(out_dir: Path, results: StepResults) -> set[Path]:
    """Write the step's summary tables; the paths written."""
    procedure = registry.PROCEDURES[str(results.runs["procedure"].iloc[0])]
    written = set()
    for key, table in procedure.summarize(results).items():
        path = out_dir / SUMMARY_DIR / (f"{results.name}_{key}.csv" if key else f"{results.name}.csv")
        write_table_csv(path, table)
        written.add(path)
    return written


def load_recording(out_dir: Path, run_id: str) -> Recording:
    return read_timeseries(run_dir(out_dir, run_id) / TIMESERIES)


def write_run_tables(directory: Path, tables: dict[str, pd.DataFrame]) -> list[str]:
    """Store a run's tables as ``<name>.csv``; returns their names (for run.json)."""
    for name, table in tables.items():
        if not TABLE_NAME.match(name):
            raise ValueError(f"table name {name!r} must match {TABLE_NAME.pattern}")
        write_table_csv(directory / f"{name}.csv", table)
    return list(tables)


def rebuild_from_store(out_dir: Path, intact: Collection[str]) -> list[str]:
    """``rebuild`` for a results folder alone: its runs.parquet's runs and campaign.yaml's reference.

    Only the ``intact`` runs (``rtahs.campaign.verify``) feed the summaries; when one of
    runs.parquet's runs is not intact, runs.parquet itself is left as it is (a file missing for a
    moment must not shrink it): the next campaign session re-runs the run and rebuilds it.
    """
    run_ids = list(pd.read_parquet(out_dir / RUNS_TABLE, columns=["run_id"])["run_id"])
    campaign = yaml.safe_load((out_dir / CAMPAIGN_YAML).read_text(encoding="utf-8")) or {}
    kept = [run_id for run_id in run_ids if run_id in intact]
    return rebuild(out_dir, kept, campaign.get("reference") or {}, write_runs=len(kept) == len(run_ids))
