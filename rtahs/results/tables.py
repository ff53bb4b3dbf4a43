"""The rows of runs.parquet and the per-run tables, from and to stored data.

``runs.parquet`` has one row per stored run: run_id, step, index, procedure, status, reason,
seed, the grid's non-parameter keys (``rig.tunnel.wind_speed_m_s``), the parameters flattened as
``params.<field>``, then the metrics by name (lists and mappings as JSON text). A run's own
tables are ``runs/<run_id>/<table>.csv``. ``rtahs.campaign.summaries`` builds the step
summaries from them.

A run of a step that keeps metrics only (``store: metrics``) has no time series: its run.json
says ``"store": "metrics"`` and keeps the recording's ``dt_s``, tick count and plan metadata
(``recording``), so ``load_recording`` gives its metadata, and asking for a channel raises
``TimeseriesNotStored``, which says so.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rtahs.dotted import flatten
from rtahs.recording import Recording
from rtahs.results.identity import canonical_json
from rtahs.results.layout import RUN_JSON, STORE_METRICS, TIMESERIES, run_dir
from rtahs.results.store import read_json, read_timeseries, table_csv

TABLE_NAME = re.compile(r"^[A-Za-z0-9_-]+$")
BASE_COLUMNS = ("run_id", "step", "index", "procedure", "status", "reason", "seed")


def _cell(value: Any) -> Any:
    """A value as one table cell: lists and mappings become canonical JSON text."""
    return canonical_json(value) if isinstance(value, (list, dict)) else value


def row_of(record: dict[str, Any]) -> dict[str, Any]:
    """The runs.parquet row of one run.json record."""
    row = {key: record[key] for key in BASE_COLUMNS}
    row["trip_rule"] = record.get("trip_rule", "")
    for key in ("time_s", "value", "limit"):
        row[f"trip_{key}"] = (record.get("trip") or {}).get(key, float("nan"))
    row.update({key: _cell(value) for key, value in record["grid"].items() if not key.startswith("params.")})
    row.update({name: _cell(value) for name, value in flatten(record["params"], "params").items()})
    for name, value in record["metrics"].items():
        row[f"metrics.{name}" if name in row else name] = _cell(value)
    return row


def runs_table(records: Iterable[dict[str, Any]]) -> pd.DataFrame:
    """runs.parquet's table of those run.json records, one row each in order (taken one at a time:
    only the rows are held, never every record)."""
    rows = [row_of(r) for r in records]
    return pd.DataFrame(rows, columns=None if rows else list(BASE_COLUMNS))


def each_stored_record(out_dir: Path, run_ids: Iterable[str]) -> Iterator[dict[str, Any]]:
    """The run.json records of those runs that have one, in the given order, read one at a time."""
    paths = (run_dir(out_dir, run_id) / RUN_JSON for run_id in run_ids)
    return (read_json(path) for path in paths if path.is_file())


def stored_records(out_dir: Path, run_ids: Sequence[str]) -> list[dict[str, Any]]:
    """The run.json records of those runs that have one, in the given order."""
    return list(each_stored_record(out_dir, run_ids))


class TimeseriesNotStored(LookupError):
    """A channel of a run whose step kept metrics only (``store: metrics``) was asked for."""


class NotStoredChannels(Mapping[str, np.ndarray]):
    """The channels of a run that kept metrics only: none to read; asking for one raises
    ``TimeseriesNotStored`` naming the run."""

    def __init__(self, run_id: str, n_rows: int) -> None:
        self.run_id, self.n_rows = run_id, n_rows

    def __getitem__(self, name: str) -> np.ndarray:
        raise TimeseriesNotStored(f"run {self.run_id} kept its metrics and tables only (its step says store: {STORE_METRICS}): "
                                  f"no time series to read {name} from; run the step with store: timeseries for that")

    def __iter__(self) -> Iterator[str]:
        return iter(())

    def __len__(self) -> int:
        return 0


def load_recording(out_dir: Path, run_id: str) -> Recording:
    """The stored time series of run ``run_id``; for a run that kept metrics only, its metadata
    with channels that raise ``TimeseriesNotStored``."""
    directory = run_dir(out_dir, run_id)
    if not (directory / TIMESERIES).exists():
        record = read_json(directory / RUN_JSON)
        if record.get("store") == STORE_METRICS:
            kept = record["recording"]
            return Recording(kept["dt_s"], NotStoredChannels(run_id, kept["n_ticks"]), kept["metadata"], record["status"],
                             record["reason"])
    return read_timeseries(directory / TIMESERIES)


def run_table_files(tables: dict[str, pd.DataFrame]) -> dict[str, bytes]:
    """A run's tables as the files that store them: ``<name>.csv`` -> CSV bytes (run.json lists the names)."""
    for name in tables:
        if not TABLE_NAME.match(name):
            raise ValueError(f"table name {name!r} must match {TABLE_NAME.pattern}")
    return {f"{name}.csv": table_csv(table) for name, table in tables.items()}


