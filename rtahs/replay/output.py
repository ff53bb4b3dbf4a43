"""What a replay writes below its run: ``replay/<label>/comparison.parquet`` and ``summary.json``."""

from __future__ import annotations

from __future__ import annotations

import dataclasses
import io
import re
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from rtahs.dotted import flatten
from rtahs.replay.metrics import DOF_CHANNELS, offline_metrics
from rtahs.replay.recorded import ReplayError
from rtahs.replay.run import OPEN_LOOP_NOTE, ReplayResult
from rtahs.results.layout import REPLAY_DIR
from rtahs.results.store import write_bytes, write_json


COMPARISON = "comparison.parquet"


SUMMARY = "summary.json"


def override_label(overrides: dict[str, Any]) -> str:
    """A folder name for a set of overrides: ``compensation.method-inverse+compensation.kp-0.5``."""
    parts = [f"{key}-{value}" for key, value in flatten(overrides).items()]
    label = re.sub(r"[^A-Za-z0-9._+-]", "_", "+".join(parts)) or "recorded"
    return label[:120]


def comparison_table(result: ReplayResult) -> pa.Table:
    """Tick by tick: the recorded and the replayed target and command of each DOF, and the measured."""
    recording = result.run.recording
    n = min(result.n_recorded, result.n_replayed)
    columns: dict[str, tuple[np.ndarray, str]] = {
        "tick": (np.arange(n, dtype=np.int64), ""), "time_s": (recording.time_s[:n].astype(np.float64), "s")}
    for target_name, command_name, measured_name, unit in DOF_CHANNELS.values():
        for name in (command_name, target_name):
            columns[f"recorded_{name}"] = (np.asarray(recording[name][:n], dtype=np.float32), unit)
            columns[f"replayed_{name}"] = (result.replayed[name][:n], unit)
        columns[f"recorded_{measured_name}"] = (np.asarray(recording[measured_name][:n], dtype=np.float32), unit)
    fields = [pa.field(name, pa.from_numpy_dtype(values.dtype), metadata={"unit": unit}) for name, (values, unit) in columns.items()]
    schema = pa.schema(fields, metadata={"dt_s": repr(float(recording.dt_s)), "closed_loop": "false"})
    return pa.Table.from_arrays([pa.array(values) for values, _ in columns.values()], schema=schema)


def summary(result: ReplayResult, label: str) -> dict[str, Any]:
    """summary.json: what was replayed with what, how it ended, and the offline metrics."""
    record = result.run.record
    recorded_flat, replayed_flat = flatten(record["controller"]), flatten(result.controller.model_dump(mode="json"))
    changed = {key: {"recorded": recorded_flat.get(key), "replayed": value} for key, value in replayed_flat.items()
               if recorded_flat.get(key) != value}
    return {
        "run_dir": str(result.run.directory), "run_id": record.get("run_id"), "procedure": result.run.procedure.name,
        "label": label, "closed_loop": False, "note": OPEN_LOOP_NOTE,
        "overrides": result.overrides, "changed": changed, "controller": result.controller.model_dump(mode="json"),
        "ticks_recorded": result.n_recorded, "ticks_replayed": result.n_replayed,
        "recorded_status": record.get("status"), "recorded_reason": record.get("reason", ""),
        "replayed_status": result.outcome.status, "replayed_reason": result.outcome.reason,
        "identical": result.identical, "largest_difference": {name: d.largest for name, d in result.differences.items()},
        "first_difference": None if result.first_difference is None else dataclasses.asdict(result.first_difference),
        "dof": offline_metrics(result),
    }


def write_comparison(result: ReplayResult, label: str | None = None) -> Path:
    """Write ``<run_dir>/replay/<label>/comparison.parquet`` and ``summary.json``; returns the folder."""
    label = label or override_label(result.overrides)
    if not re.fullmatch(r"[A-Za-z0-9._+-]+", label) or label in (".", ".."):
        raise ReplayError(f"label = {label!r}: must be a folder name of letters, digits and . _ + -")
    folder = result.run.directory / REPLAY_DIR / label
    sink = io.BytesIO()
    pq.write_table(comparison_table(result), sink, compression="zstd")
    write_bytes(folder / COMPARISON, sink.getvalue())
    write_json(folder / SUMMARY, summary(result, label))
    return folder
