"""The results folder's files (DESIGN.md section 4), each written whole or not at all.

Every writer writes to a temporary name in the target's directory and ``os.replace``s it into
place, so a reader (or a resumed campaign) never sees a half-written file. A run's time series
is streamed while it runs (``TimeseriesWriter``: an Arrow IPC stream, ``timeseries.partial.arrows``,
readable up to its last complete chunk) and turned into ``timeseries.parquet`` when the run ends;
``TimeseriesBuffer`` makes the same bytes in memory, for a process that writes no file (a Dask worker).
Writers are deterministic: the same content gives the same bytes (Parquet files carry no
timestamps; CSV floats use ``%.10g``; JSON keys keep their order).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from rtahs import channels as ch
from rtahs.recording import UNITS, Recording
from rtahs.results.atomic import claim, naming, write_bytes, write_with

TABLE_ENCODING = {"compression": "zstd", "compression_level": 3}  # the tables (runs.parquet, tick timing): small, written once per session
# a run's time series is written once per run, on the campaign's critical path: LZ4 (raw), no
# column statistics, every column declared non-null (no definition levels to encode). A 60 s run
# of the 108-case campaign: 2.4 ms and 1.35 MB, against 6.2 ms and 1.29 MB with zstd at level 1,
# statistics and nullable columns, the earlier format (the same values, other bytes; both are read)
TIMESERIES_ENCODING = {"compression": "lz4", "write_statistics": False}
FLOAT_FORMAT = "%.10g"
ROW_GROUP_TICKS = 65_536  # rows per row group of a time series: ~6 MB of channels, 131 s at 2 ms
PARTIAL_SUFFIX = ".partial.arrows"  # a time series being streamed (Arrow IPC stream)
PARTIAL, FINISHED = "partial", "finished"
RECORD_FIELDS = [pa.field("time_s", pa.float64(), nullable=False, metadata={"unit": UNITS["time_s"]})] + [
    pa.field(c.name, pa.float32(), nullable=False, metadata={"unit": c.unit}) for c in ch.RECORD_CHANNELS]  # a streamed run's columns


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


def table_csv(table: pd.DataFrame) -> bytes:
    """``table`` as CSV without the index; floats as ``%.10g``."""
    return table.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n").encode()


def write_table_csv(path: Path, table: pd.DataFrame) -> None:
    write_bytes(path, table_csv(table))


def read_table_csv(path: Path) -> pd.DataFrame:
    return pd.read_csv(path)


def _parquet_options(schema: pa.Schema, encoding: dict[str, Any]) -> dict[str, Any]:
    """Parquet compressed as ``encoding`` says (``TABLE_ENCODING``, ``TIMESERIES_ENCODING``); float
    columns byte-stream-split (sensor noise defeats dictionaries and plain compression: splitting
    the bytes makes a 60 s run 39 % smaller and 5x faster to write)."""
    floats = [f.name for f in schema if pa.types.is_floating(f.type)]
    return {**encoding, "use_dictionary": [f.name for f in schema if f.name not in floats],
            "column_encoding": dict.fromkeys(floats, "BYTE_STREAM_SPLIT")}


def _parquet_bytes(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    pq.write_table(table, sink, **_parquet_options(table.schema, TABLE_ENCODING))
    return sink.getvalue()


def partial_path(path: Path) -> Path:
    """Where the time series ``path`` (``timeseries.parquet``) is streamed while its run goes on:
    ``timeseries.partial.arrows`` beside it."""
    return path.with_name(f"{path.stem}{PARTIAL_SUFFIX}")


def _timeseries_schema(fields: list[pa.Field], dt_s: float, metadata_json: str, status: str, reason: str) -> pa.Schema:
    return pa.schema(fields, metadata={"dt_s": repr(float(dt_s)), "status": status, "reason": reason, "metadata": metadata_json})


def _write_row_groups(file: BinaryIO | pa.NativeFile, schema: pa.Schema, tables: Iterable[pa.Table]) -> None:
    """``tables`` (each at most ``ROW_GROUP_TICKS`` rows, contiguous) as one Parquet file, a row group each."""
    with pq.ParquetWriter(file, schema, **_parquet_options(schema, TIMESERIES_ENCODING)) as writer:
        for table in tables:
            writer.write_table(table, row_group_size=ROW_GROUP_TICKS)


def _row_groups_buffer(schema: pa.Schema, tables: Iterable[pa.Table]) -> pa.Buffer:
    """``_write_row_groups`` into memory: the file's bytes. Into an Arrow buffer, then written
    whole, a 60 s run's file takes 2.1 ms instead of 2.6 ms through a Python file (each of the
    writer's writes a call into Python)."""
    sink = pa.BufferOutputStream()
    _write_row_groups(sink, schema, tables)
    return sink.getvalue()


def write_timeseries(path: Path, recording: Recording) -> None:
    """The recording as Parquet: one column per channel in its own dtype, units in the schema.

    Each field carries ``{"unit": ...}``; the schema carries ``dt_s``, ``status``, ``reason``
    and ``metadata`` (JSON of the plan's metadata). Row groups of ``ROW_GROUP_TICKS`` rows: the
    same bytes as ``TimeseriesWriter`` writes for the same channels.
    """
    fields = [pa.field(name, pa.from_numpy_dtype(np.asarray(values).dtype), nullable=False, metadata={"unit": UNITS.get(name, "")})
              for name, values in recording.channels.items()]
    schema = _timeseries_schema(fields, recording.dt_s, json.dumps(jsonable(recording.metadata)), recording.status, recording.reason)
    table = pa.Table.from_arrays([pa.array(np.asarray(v)) for v in recording.channels.values()], schema=schema)
    groups = (table.slice(start, ROW_GROUP_TICKS) for start in range(0, table.num_rows, ROW_GROUP_TICKS))
    write_with(path, lambda file: _write_row_groups(file, schema, groups))


class TimeseriesWriter:
    """A run's time series written while the run goes on (a record sink of ``rtahs.execution``).

    Each call appends a chunk of ticks (rows of ``channels.RECORD_CHANNELS``, float64; stored as
    float32, with ``time_s`` in float64) as one batch of an Arrow IPC stream at
    ``partial_path(path)``, whose schema says ``status: partial``. The batch is in the file when
    the call returns: a process killed later leaves every chunk before the one it was writing
    readable (``read_partial_timeseries``). ``finish`` turns the stream into ``path`` (Parquet,
    row groups of ``ROW_GROUP_TICKS``, the run's status and reason; written atomically) and removes
    the stream. A run of at most one row group (every thesis run) keeps its chunks' batches too,
    and ``finish`` writes them without reading the stream back (the same bytes: one row group of
    the same values); a longer run drops them when it outgrows the row group and is read back.
    Memory: at most one row group while writing and while finishing.
    """

    def __init__(self, path: Path, dt_s: float, metadata: dict[str, Any]) -> None:
        self.path, self.dt_s, self.n_ticks = path, dt_s, 0
        self.partial = partial_path(path)
        self._metadata_json = json.dumps(jsonable(metadata))
        self._schema = _timeseries_schema(RECORD_FIELDS, dt_s, self._metadata_json, PARTIAL, "")
        self._batches: list[pa.RecordBatch] | None = []  # the run's batches while it fits in one row group
        with naming(self.partial):  # Arrow's errors name no file
            self._file = self._open()
            self._stream = pa.ipc.new_stream(self._file, self._schema)
            self._file.flush()

    def _open(self) -> pa.NativeFile:
        """Where the Arrow stream goes: the partial file, claimed in the results folder's manifest
        before it exists (--fresh may delete it)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        claim(self.partial)
        return pa.BufferedOutputStream(pa.OSFile(str(self.partial), "wb"), buffer_size=1 << 20)

    def __call__(self, chunk: np.ndarray) -> None:
        """Append ``chunk`` (ticks x ``channels.N_RECORD``) as the next ticks of the run; it is in
        the file (handed to the OS) when this returns."""
        n = chunk.shape[0]
        time_s = np.arange(self.n_ticks, self.n_ticks + n) * self.dt_s
        # one pass: a contiguous row per channel, one Arrow array over them all, a slice each (no copy)
        channels = pa.array(np.ascontiguousarray(chunk.T, dtype=np.float32).ravel())
        batch = pa.RecordBatch.from_arrays([pa.array(time_s)] + [channels.slice(i * n, n) for i in range(chunk.shape[1])],
                                           schema=self._schema)
        with naming(self.partial):
            self._stream.write_batch(batch)
            self._file.flush()
        self.n_ticks += chunk.shape[0]
        if self._batches is not None and self.n_ticks <= ROW_GROUP_TICKS:
            self._batches.append(batch)  # its arrays are this call's own (float32 copies), not the caller's chunk
        else:
            self._batches = None

    def close(self) -> None:
        """End the stream (its end-of-stream marker written) and leave it as the partial time series."""
        if not self._file.closed:
            with naming(self.partial):
                self._stream.close()
                self._file.close()

    def finish(self, status: str, reason: str) -> Recording:
        """The run ended ``status`` (``reason``): write ``path``, remove the stream; the recording as
        stored (the values ``read_timeseries(path)`` gives; a run of one row group at most keeps
        them from its batches, ``KeptChannels``, and reads nothing back)."""
        self.close()
        schema = self._final_schema(status, reason)
        if self._batches is not None:  # one row group at most, in memory: as _row_groups would give it (not combined: the same bytes)
            kept = pa.Table.from_batches(self._batches, schema=self._schema)
            groups = [kept] if self._batches else []
            self._batches = None
            self._write_parquet_whole(schema, groups)
            self._drop_stream()
            return _recording(schema, KeptChannels(kept))
        stored = self._write_parquet_from_stream(schema)
        pa.default_memory_pool().release_unused()  # the row groups' buffers: Arrow's pool would keep them
        return read_timeseries(stored)

    def _write_parquet(self, schema: pa.Schema, groups: Iterable[pa.Table]) -> None:
        """``path`` from ``groups`` (row groups of ``ROW_GROUP_TICKS`` rows), written atomically, a
        row group at a time (a long run's file is never whole in memory)."""
        write_with(self.path, lambda file: _write_row_groups(file, schema, groups))

    def _write_parquet_whole(self, schema: pa.Schema, groups: list[pa.Table]) -> None:
        """``_write_parquet`` for one row group at most (in memory already): made in memory, written at once."""
        write_bytes(self.path, memoryview(_row_groups_buffer(schema, groups)))

    def _drop_stream(self) -> None:
        self.partial.unlink()

    def _write_parquet_from_stream(self, schema: pa.Schema) -> Path | pa.Buffer:
        """``path`` from the stream read back (a run longer than one row group), the stream then
        removed; where the Parquet file is, for reading."""
        with naming(self.partial), pa.OSFile(str(self.partial)) as source:  # not memory-mapped: mapped pages would count as resident
            self._write_parquet(schema, _row_groups(pa.ipc.open_stream(source)))
        self._drop_stream()
        return self.path

    def _final_schema(self, status: str, reason: str) -> pa.Schema:
        return _timeseries_schema(RECORD_FIELDS, self.dt_s, self._metadata_json, status, reason)


class TimeseriesBuffer(TimeseriesWriter):
    """``TimeseriesWriter`` in memory, for a process that writes no file (a Dask worker).

    The same bytes, kept in ``files`` under the names the writer gives its files (``path`` is
    only named): the Arrow stream as ``timeseries.partial.arrows`` once ``close``d (a run that
    raised), and after ``finish`` the Parquet file alone, whose recording ``finish`` returns
    (from the kept batches, or read from those bytes, as ``read_timeseries`` reads the file).
    """

    def __init__(self, path: Path, dt_s: float, metadata: dict[str, Any], files: dict[str, bytes]) -> None:
        self.files = files
        super().__init__(path, dt_s, metadata)

    def _open(self) -> pa.NativeFile:
        return pa.BufferOutputStream()

    def close(self) -> None:
        if not self._file.closed:
            self._stream.close()
            self.files[self.partial.name] = self._file.getvalue().to_pybytes()  # getvalue closes the stream

    def _write_parquet(self, schema: pa.Schema, groups: Iterable[pa.Table]) -> None:
        self.files[self.path.name] = _row_groups_buffer(schema, groups).to_pybytes()

    def _write_parquet_whole(self, schema: pa.Schema, groups: list[pa.Table]) -> None:
        self._write_parquet(schema, groups)

    def _drop_stream(self) -> None:
        self.files.pop(self.partial.name)

    def _write_parquet_from_stream(self, schema: pa.Schema) -> Path | pa.Buffer:
        self._write_parquet(schema, _row_groups(pa.ipc.open_stream(self.files[self.partial.name])))
        self._drop_stream()
        return pa.py_buffer(self.files[self.path.name])


def _row_groups(batches: Iterable[pa.RecordBatch]) -> Iterator[pa.Table]:
    """``batches`` regrouped into contiguous tables of ``ROW_GROUP_TICKS`` rows (the last may be shorter)."""
    pending: list[pa.RecordBatch] = []
    rows = 0
    for batch in batches:
        pending.append(batch)
        rows += batch.num_rows
        while rows >= ROW_GROUP_TICKS:
            table = pa.Table.from_batches(pending).combine_chunks()
            yield table.slice(0, ROW_GROUP_TICKS)
            rest = table.slice(ROW_GROUP_TICKS)
            pending, rows = rest.to_batches(), rest.num_rows
    if rows:
        yield pa.Table.from_batches(pending).combine_chunks()


class KeptChannels(Mapping[str, np.ndarray]):
    """The channels of a time series just written, from the table it was written from: the values
    ``StoredChannels`` would read back from the file (Parquet stores float32 and float64 exactly),
    each a fresh array made when first asked for (and kept), with no file read."""

    def __init__(self, table: pa.Table) -> None:
        self._table = table
        self.n_rows = table.num_rows
        self._made: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._made:
            if name not in self._table.column_names:
                raise KeyError(name)
            column = self._table.column(name)
            dtype = column.type.to_pandas_dtype()
            self._made[name] = np.concatenate([chunk.to_numpy() for chunk in column.chunks]) if column.num_chunks else np.empty(0, dtype)
        return self._made[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._table.column_names)

    def __len__(self) -> int:
        return self._table.num_columns


class StoredChannels(Mapping[str, np.ndarray]):
    """A time series file's channels by name, each read from the file when first asked for (and
    kept): an analysis holds in memory only the channels it uses, in their stored dtypes."""

    def __init__(self, path: Path | pa.Buffer, names: Iterable[str], n_rows: int) -> None:
        self._path, self._names = path, tuple(names)
        self.n_rows = n_rows  # each channel's length, from the file's footer: no channel read for it
        self._read: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._read:
            if name not in self._names:
                raise KeyError(name)
            self._read[name] = _read_column(self._path, name)
        return self._read[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def _read_column(path: Path | pa.Buffer, name: str) -> np.ndarray:
    """One column of a Parquet file, row group by row group into one array: in memory the column
    and one row group of it, never the file (Arrow's freed buffers are given back at once)."""
    parquet = pq.ParquetFile(path)
    field = parquet.schema_arrow.field(name)
    column = np.empty(parquet.metadata.num_rows, dtype=field.type.to_pandas_dtype())
    start = 0
    for group in range(parquet.num_row_groups):
        values = parquet.read_row_group(group, columns=[name]).column(0).to_numpy()
        column[start : start + values.size] = values
        start += values.size
    pa.default_memory_pool().release_unused()
    return column


def _recording(schema: pa.Schema, channels: Mapping[str, np.ndarray]) -> Recording:
    meta = {k.decode(): v.decode() for k, v in (schema.metadata or {}).items()}
    return Recording(float(meta["dt_s"]), channels, json.loads(meta.get("metadata", "{}")), meta.get("status", FINISHED),
                     meta.get("reason", ""))


def read_timeseries(path: Path | pa.Buffer) -> Recording:
    """A recording written by ``write_timeseries`` or ``TimeseriesWriter`` (a file, or its bytes),
    channels in their stored dtypes, each read when first used (``StoredChannels``)."""
    schema = pq.read_schema(path)
    return _recording(schema, StoredChannels(path, schema.names, pq.read_metadata(path).num_rows))


def read_partial_timeseries(path: Path) -> Recording:
    """The time series a run was still streaming (``partial_path``) when it stopped: every complete
    chunk, status ``partial``. A process killed while writing a chunk leaves that chunk torn: it
    and anything after it are left out."""
    batches = []
    with pa.OSFile(str(path)) as source:
        reader = pa.ipc.open_stream(source)
        while True:
            try:
                batches.append(reader.read_next_batch())
            except StopIteration:
                break
            except (pa.ArrowInvalid, OSError):  # the torn chunk of a killed writer
                break
        table = pa.Table.from_batches(batches, schema=reader.schema)
    return _recording(reader.schema, {name: table.column(name).to_numpy() for name in table.column_names})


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


def tick_timing_parquet(compute_us: np.ndarray, late_us: np.ndarray) -> bytes:
    """A paced run's per-tick compute time and lateness against the schedule, in microseconds (Parquet)."""
    table = pa.table({"tick": pa.array(np.arange(compute_us.size, dtype=np.int32)),
                      "compute_us": pa.array(np.asarray(compute_us, dtype=np.float32)),
                      "late_us": pa.array(np.asarray(late_us, dtype=np.float32))})
    return _parquet_bytes(table)


def read_tick_timing(path: Path) -> pd.DataFrame:
    return pq.read_table(path).to_pandas()
