"""The results folder's journal: one JSON line per run state transition, fsync'd as the runner takes it in.

A run is journalled ``started`` before it runs in this process, and right after it was handed to a
worker with ``--jobs``; there the lines of the runs that ended and of those that replaced them go
out in one write, after the replacements were handed over, so that no worker waits on the disk.

``journal.jsonl`` is append-only. A run line::

    {"time": "2025-02-01T10:00:00.123Z", "session": 2, "run_id": "3f0c...", "step": "free", "index": 0, "state": "started"}

with ``"reason"`` when a run fails, aborts or is interrupted, ``"run_json_sha256"`` (the sha256 of
the ``run.json`` it just wrote: the file cannot hold its own hash) on the end line of a run that
wrote one, and ``"analysis_only": true`` on the lines of a run re-analysed from its stored time
series (its analysis code changed, its simulation code did not). States move
``planned -> started -> finished | failed | aborted | interrupted``; a re-run starts again at
``planned`` in a later session. Each invocation of the runner is a session, opened and closed by a
line with ``"event": "begin"`` (pid, host, command, counts) and ``"event": "end"`` (outcome).

Each append is one ``write(2)`` of whole lines on an ``O_APPEND`` descriptor, then ``fsync``; an
append that fails (a full disk, an I/O error, a second Ctrl-C in the middle) is cut off again
(``ftruncate`` to the length before it), so the file holds whole lines only. A crash or SIGKILL
leaves at most a torn last line, which ``read_journal`` skips and the next writer closes with a
newline before appending. The journal is never opened through a symbolic link, and only if it is
a regular file (``rtahs.results.atomic.open_regular``). The journal records what happened and why; what
*finished* is decided by the runs' ``run.json`` (written last, atomically), never by the journal
alone, and whether that run.json is the one the run wrote by the hash its end line records
(``rtahs.results.verify``). Only
``time`` (wall clock) and the session lines differ between two sessions that do the same work.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Protocol, Self

from rtahs.results.atomic import json_lines, naming, open_regular, read_regular
from rtahs.results.layout import JOURNAL

PLANNED, STARTED, FINISHED, FAILED, ABORTED, INTERRUPTED = "planned", "started", "finished", "failed", "aborted", "interrupted"
STATES = (PLANNED, STARTED, FINISHED, FAILED, ABORTED, INTERRUPTED)
END_STATES = (FINISHED, FAILED, ABORTED, INTERRUPTED)


class RunLike(Protocol):
    run_id: str
    step: str
    index: int


def now_iso() -> str:
    """The wall-clock time as ISO 8601 UTC with milliseconds (``2025-02-01T10:00:00.123Z``)."""
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def read_journal(path: Path) -> list[dict[str, Any]]:
    """Every complete line of the journal at ``path`` (none if it does not exist); torn lines are skipped."""
    try:
        data = read_regular(path)
    except FileNotFoundError:
        return []
    return _parse(data)


def _parse(data: bytes) -> list[dict[str, Any]]:
    return [entry for entry in json_lines(data) if isinstance(entry, dict)]


def recorded_run_json(entries: Iterable[dict[str, Any]]) -> dict[str, str]:
    """run_id -> the sha256 of its run.json that the run's last end line records (runs whose last
    end line records none are left out)."""
    recorded: dict[str, str] = {}
    for entry in entries:
        if "run_id" in entry and entry.get("state") in END_STATES:
            sha = entry.get("run_json_sha256")
            if isinstance(sha, str) and sha:
                recorded[entry["run_id"]] = sha
            else:
                recorded.pop(entry["run_id"], None)
    return recorded


def last_states(entries: Iterable[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """run_id -> the last run line the journal holds for it."""
    last: dict[str, dict[str, Any]] = {}
    for entry in entries:
        if "run_id" in entry and entry.get("state") in STATES:
            last[entry["run_id"]] = entry
    return last


class Journal:
    """The journal of one session, open for appending; every ``write`` is on disk when it returns."""

    def __init__(self, out_dir: Path) -> None:
        self.path = out_dir / JOURNAL
        self._fd = open_regular(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT)
        with open(self._fd, "rb", closefd=False) as existing:
            data = existing.read()
        self.entries = _parse(data)
        self.session = 1 + sum(1 for e in self.entries if e.get("event") == "begin")
        if data and not data.endswith(b"\n"):
            self._write_raw(b"\n")  # close a line torn by a crash: it stays unreadable, the next one is whole

    def _write_raw(self, data: bytes) -> None:
        """Append ``data`` and fsync, or leave the file as it was (and raise)."""
        length = os.fstat(self._fd).st_size  # only this session's process appends (it holds the lock)
        try:
            with naming(self.path):
                view = memoryview(data)
                while view:
                    view = view[os.write(self._fd, view):]
                os.fsync(self._fd)
        except BaseException:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, length)
            raise

    def write(self, entries: Sequence[dict[str, Any]]) -> None:
        """Append ``entries`` (one line each, stamped with time and session) in one write, then fsync."""
        lines = [json.dumps({"time": now_iso(), "session": self.session, **e}, separators=(", ", ": ")) + "\n" for e in entries]
        if lines:
            self._write_raw("".join(lines).encode())

    def begin(self, **info: Any) -> None:
        self.write([{"event": "begin", **info}])

    def end(self, **info: Any) -> None:
        self.write([{"event": "end", **info}])

    def planned(self, runs: Sequence[RunLike]) -> None:
        """``planned`` for every run of ``runs``, in one write."""
        self.write([run_line(run, PLANNED) for run in runs])

    def transition(self, run: RunLike, state: str, reason: str = "") -> None:
        """One run moves to ``state`` (``reason`` kept for failed, aborted and interrupted runs)."""
        self.write([run_line(run, state, reason)])

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run_line(run: RunLike, state: str, reason: str = "", *, run_json_sha256: str = "", analysis_only: bool = False) -> dict[str, Any]:
    """The journal line of ``run`` moving to ``state``, for ``Journal.write`` (several in one write).

    ``run_json_sha256`` (end states only) is the hash of the run.json the run wrote;
    ``analysis_only`` marks a re-analysis.
    """
    if state not in STATES:
        raise ValueError(f"unknown run state {state!r}; allowed: {', '.join(STATES)}")
    line: dict[str, Any] = {"run_id": run.run_id, "step": run.step, "index": run.index, "state": state}
    if state in (FAILED, ABORTED, INTERRUPTED):
        line["reason"] = reason
    if analysis_only:
        line["analysis_only"] = True
    if run_json_sha256 and state in END_STATES:
        line["run_json_sha256"] = run_json_sha256
    return line
