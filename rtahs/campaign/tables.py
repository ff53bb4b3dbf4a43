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
from rtahs.procedures.base import RIG_LABELS, Procedure, StepResults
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
_GRID_SECTIONS = ("rig.", "controller.")  # runs.parquet holds a column of these only for a key some grid varies
REPLICATE_KEY = "params.replicate"
RIG_KIND = "rig.kind"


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


def varied_keys(step_runs: pd.DataFrame) -> list[str]:
    """The inputs a step's runs differ in, as runs.parquet columns, replicates left out (they are
    averaged, as the thesis's tables do): every rig/controller key a grid gives them, and every
    parameter with more than one value among them, but for one zipped to another (the free
    vibration's initial displacement, one per frequency): it adds no group of its own."""
    keys = [c for c in step_runs.columns if c.startswith(_GRID_SECTIONS) and step_runs[c].notna().any()]
    keys += [c for c in step_runs.columns if c.startswith("params.") and c != REPLICATE_KEY and step_runs[c].nunique(dropna=False) > 1]
    values = step_runs[keys].astype(str)  # NaN as a value of its own

    def determines(a: str, b: str) -> bool:
        return bool((values.groupby(a)[b].nunique() <= 1).all())

    return [k for i, k in enumerate(keys) if not any(determines(j, k) and (not determines(k, j) or keys.index(j) < i)
                                                     for j in keys if j != k)]


def input_column(key: str, procedure: Procedure) -> str:
    """The summary column of a varied input: the procedure's metric that holds it, else the key
    itself (``rig.kind`` as ``rig``, which names the rigs as the thesis does: hybrid, conventional)."""
    return procedure.INPUT_COLUMNS.get(key, "rig" if key == RIG_KIND else key)


def input_columns(step_runs: pd.DataFrame, procedure: Procedure) -> list[str]:
    """The summary columns of every input the step varies (``varied_keys``): what its gates and
    comparisons group by."""
    return [input_column(key, procedure) for key in varied_keys(step_runs)]


def step_results(out_dir: Path, step: str, runs: pd.DataFrame, reference: dict[str, Any]) -> StepResults:
    """What a procedure's summary, comparison and figures may use of a step, from stored data only.

    ``runs`` is the whole campaign's runs.parquet (a step may join another's results, as the VIV
    sweep takes its Scruton numbers from the pre-test); ``reference`` the campaign's reference block.
    """
    group = runs[runs["step"] == step].reset_index(drop=True)
    procedure = registry.PROCEDURES[str(group["procedure"].iloc[0])]
    extra = [key for key in varied_keys(group) if key not in procedure.INPUT_COLUMNS]
    group = group.assign(**{input_column(key, procedure): group[key].map(RIG_LABELS) if key == RIG_KIND else group[key] for key in extra})
    records = stored_records(out_dir, list(group["run_id"]))
    tables = {r["run_id"]: {name: read_table_csv(run_dir(out_dir, r["run_id"]) / f"{name}.csv") for name in r["tables"]}
              for r in records}
    return StepResults(step, group, tables, lambda run_id: load_recording(out_dir, run_id), reference.get(step, {}), campaign_runs=runs,
                       varied=[input_column(key, procedure) for key in extra])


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
