"""The results folder's files (DESIGN.md section 4), each written whole or not at all.

Every writer renders its bytes in memory, writes them to a temporary name in the target's
directory and ``os.replace``s it into place, so a reader (or a resumed campaign) never sees a
half-written file. Writers are deterministic: the same content gives the same bytes (Parquet
files carry no timestamps; CSV floats use ``%.10g``; JSON keys keep their order).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from rtahs.atomic import write_bytes
from rtahs.recording import UNITS, Recording

COMPRESSION = "zstd"
FLOAT_FORMAT = "%.10g"


def sha256_file(path: Path) -> str:
    """The sha256 of the file at ``path``, as hex (read in chunks; OSError if it cannot be read)."""
    with open(path, "rb") as file:
        return hashlib.file_digest(file, "sha256").hexdigest()


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON data: numpy scalars and arrays unwrapped, NaN and infinities as null."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


def write_json(path: Path, value: Any) -> None:
    write_bytes(path, (json.dumps(jsonable(value), indent=2, allow_nan=False) + "\n").encode())


def read_json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def write_yaml(path: Path, value: Any) -> None:
    write_bytes(path, yaml.safe_dump(jsonable(value), sort_keys=False, allow_unicode=True).encode())


def write_table_csv(path: Path, table: pd.DataFrame) -> None:
    """``table`` as CSV without the index; floats as ``%.10g``."""
    write_bytes(path, table.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n").encode())


def read_table_csv(path: Path) -> pd.DataFrame:
    return pd.read_csv(path)


def _parquet_bytes(table: pa.Table) -> bytes:
    """Parquet with zstd; float columns byte-stream-split (sensor noise defeats dictionaries and
    plain zstd: splitting the bytes makes a 60 s run 39 % smaller and 5x faster to write)."""
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    sink = io.BytesIO()
    pq.write_table(table, sink, compression=COMPRESSION, compression_level=3,
                   use_dictionary=[f.name for f in table.schema if f.name not in floats],
                   column_encoding=dict.fromkeys(floats, "BYTE_STREAM_SPLIT"))
    return sink.getvalue()


def write_timeseries(path: Path, recording: Recording) -> None:
    """The recording as Parquet: one column per channel in its own dtype, units in the schema.

    Each field carries ``{"unit": ...}``; the schema carries ``dt_s``, ``status``, ``reason``
    and ``metadata`` (JSON of the plan's metadata).
    """
    fields = [pa.field(name, pa.from_numpy_dtype(np.asarray(values).dtype), metadata={"unit": UNITS.get(name, "")})
              for name, values in recording.channels.items()]
    schema = pa.schema(fields, metadata={"dt_s": repr(float(recording.dt_s)), "status": recording.status,
                                         "reason": recording.reason, "metadata": json.dumps(jsonable(recording.metadata))})
    table = pa.Table.from_arrays([pa.array(np.asarray(v)) for v in recording.channels.values()], schema=schema)
    write_bytes(path, _parquet_bytes(table))


def as_stored(recording: Recording) -> Recording:
    """The recording exactly as ``read_timeseries`` would give it back (its metadata through JSON):
    what the analysis of a run sees, without reading the file it was just written to."""
    return Recording(recording.dt_s, recording.channels, json.loads(json.dumps(jsonable(recording.metadata))),
                     recording.status, recording.reason)


def read_timeseries(path: Path) -> Recording:
    """A recording written by ``write_timeseries``, channels in their stored dtypes."""
    table = pq.read_table(path)
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    channels = {name: table.column(name).to_numpy() for name in table.column_names}
    return Recording(float(meta["dt_s"]), channels, json.loads(meta.get("metadata", "{}")), meta.get("status", "finished"), meta.get("reason", ""))


def units_of(path: Path) -> dict[str, str]:
    """Channel name -> unit, from a time series file's schema."""
    schema = pq.read_schema(path)
    return {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}


def write_runs_parquet(path: Path, runs: pd.DataFrame) -> None:
    """The one-row-per-run table; columns mixing types are stored as text."""
    table = pa.Table.from_pandas(_uniform_columns(runs), preserve_index=False)
    write_bytes(path, _parquet_bytes(table))


def _uniform_columns(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with each object column that mixes types (text and numbers) turned into text."""
    out = frame.copy()
    for name in out.columns:
        if out[name].dtype != object:
            continue
        kinds = {type(v) for v in out[name].dropna()}
        if len(kinds) > 1 and not kinds <= {int, float}:
            out[name] = out[name].map(lambda v: None if v is None or (isinstance(v, float) and math.isnan(v)) else str(v))
    return out


def write_tick_timing(path: Path, compute_us: np.ndarray, late_us: np.ndarray) -> None:
    """A paced run's per-tick compute time and lateness against the schedule, in microseconds."""
    table = pa.table({"tick": pa.array(np.arange(compute_us.size, dtype=np.int32)),
                      "compute_us": pa.array(np.asarray(compute_us, dtype=np.float32)),
                      "late_us": pa.array(np.asarray(late_us, dtype=np.float32))})
    write_bytes(path, _parquet_bytes(table))


def read_tick_timing(path: Path) -> pd.DataFrame:
    return pq.read_table(path).to_pandas()
