"""Where a run's files go while it runs: its folder on disk, or memory (``RunFolder``).

``one_run`` writes a run through one of these, so that the same code serves both executors:
a local run (sequential or a forked ``--jobs`` worker) writes straight into ``runs/<run_id>/``
(``FolderOnDisk``: the time series streamed to its partial file as it goes, every file written
whole, ``rtahs.results.atomic``); a Dask worker writes no file (``FolderInMemory``: the same bytes
by name) and returns them, and the client alone stores them (``store_files``), run.json last. The
two give the same bytes for the same run.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path
from typing import Any, Protocol

from rtahs.results.layout import RUN_JSON, TIMESERIES
from rtahs.results.store import TimeseriesBuffer, TimeseriesWriter, write_bytes, write_json
from rtahs.results.verify import CLOCKED_FILES, file_hashes


class RunFolder(Protocol):
    """A run's files by name (no run.json: the caller writes it last)."""

    def timeseries(self, dt_s: float, metadata: dict[str, Any]) -> TimeseriesWriter:
        """The sink that streams the run's record into ``timeseries.parquet`` (a record sink of ``rtahs.execution``)."""
        ...

    def put(self, name: str, data: bytes) -> None:
        """The file ``name`` with ``data``, whole."""
        ...

    def discard(self, name: str) -> None:
        """No file ``name`` (there or not)."""
        ...

    def hashes(self, *, clocked: bool = False) -> dict[str, str]:
        """``name: sha256`` of its files, as ``rtahs.results.verify.file_hashes`` gives them."""
        ...


class FolderOnDisk:
    """A run's folder ``directory``, emptied when made: a re-run keeps nothing of an earlier attempt."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        if directory.exists():
            shutil.rmtree(directory)
        directory.mkdir(parents=True)

    def timeseries(self, dt_s: float, metadata: dict[str, Any]) -> TimeseriesWriter:
        return TimeseriesWriter(self.directory / TIMESERIES, dt_s, metadata)

    def put(self, name: str, data: bytes) -> None:
        write_bytes(self.directory / name, data)

    def discard(self, name: str) -> None:
        (self.directory / name).unlink(missing_ok=True)

    def hashes(self, *, clocked: bool = False) -> dict[str, str]:
        return file_hashes(self.directory, clocked=clocked)


class FolderInMemory:
    """A run's files as bytes by name (``files``), for a process that writes none."""

    def __init__(self) -> None:
        self.files: dict[str, bytes] = {}

    def timeseries(self, dt_s: float, metadata: dict[str, Any]) -> TimeseriesWriter:
        return TimeseriesBuffer(Path(TIMESERIES), dt_s, metadata, self.files)

    def put(self, name: str, data: bytes) -> None:
        self.files[name] = data

    def discard(self, name: str) -> None:
        self.files.pop(name, None)

    def hashes(self, *, clocked: bool = False) -> dict[str, str]:
        return {name: hashlib.sha256(self.files[name]).hexdigest() for name in sorted(self.files)
                if (name in CLOCKED_FILES) == clocked}


def store_files(directory: Path, files: dict[str, bytes], record: dict[str, Any]) -> None:
    """Store a run computed elsewhere in its emptied ``directory``: every file of ``files``, then
    ``record`` as its run.json (last: a folder without it is an unfinished run)."""
    folder = FolderOnDisk(directory)
    for name, data in files.items():
        folder.put(name, data)
    write_json(directory / RUN_JSON, record)
