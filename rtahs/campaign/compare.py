"""Two results folders compared, and a folder checked for half-written files.

``differences``: the files that differ between two results folders of the same campaign, byte for
byte, apart from what the wall clock writes: the journal (transition times, sessions), the lock,
the manifest (the order in which files were claimed),
a paced run's ``tick_timing.parquet``, and in ``run.json`` its timing and time stamps. Used by
``make bench`` (``--jobs 2`` against ``--jobs 1``) and ``make crash-test`` (a killed and resumed
campaign against one nobody interrupted).

``unreadable``: the files of a folder a reader could not take whole -- what a crash must never
leave behind (every file is written through ``rtahs.results.atomic``). Temporaries (``.*.tmp``) are a
crash's expected leftovers, which the next session removes; the journal may end in one torn line,
which ``read_journal`` skips by design.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pyarrow.csv
import pyarrow.parquet
import yaml

from rtahs.results.layout import JOURNAL, LOCK, MANIFEST, RUN_JSON, TICK_TIMING

CLOCK_FIELDS = ("timing", "wall_s", "started_at", "finished_at")
PNG_SIGNATURE, PNG_END = b"\x89PNG\r\n\x1a\n", b"IEND\xaeB`\x82"


def _compared(directory: Path) -> dict[str, Path]:
    return {str(p.relative_to(directory)): p for p in directory.rglob("*")
            if p.is_file() and p.name not in (JOURNAL, LOCK, MANIFEST, TICK_TIMING)}


def without_clock(record: dict[str, Any]) -> dict[str, Any]:
    """A ``run.json`` record without the fields the wall clock writes."""
    return {key: value for key, value in record.items() if key not in CLOCK_FIELDS}


def differences(a: Path, b: Path) -> list[str]:
    """The files that differ between folders ``a`` and ``b`` or are in one only, as relative paths
    (sorted); a ``run.json`` with the fields that differ, e.g. ``runs/x/run.json (git, metrics)``
    (``git`` alone: the source tree changed between the two, as provenance should say)."""
    left, right = _compared(a), _compared(b)
    differ = [f"{name} (in one folder only)" for name in set(left) ^ set(right)]
    for name in set(left) & set(right):
        x, y = left[name].read_bytes(), right[name].read_bytes()
        if left[name].name == RUN_JSON:
            x, y = (without_clock(json.loads(data)) for data in (x, y))
            keys = sorted(key for key in x.keys() | y.keys() if x.get(key) != y.get(key))
            if keys:
                differ.append(f"{name} ({', '.join(keys)})")
        elif x != y:
            differ.append(name)
    return sorted(differ)


def _problem(path: Path) -> str | None:
    """Why a reader could not take ``path`` whole, or None."""
    data = path.read_bytes()
    try:
        if path.suffix == ".parquet":
            pyarrow.parquet.read_table(path)
        elif path.suffix == ".json":
            json.loads(data)
        elif path.suffix == ".yaml":
            yaml.safe_load(data)
        elif path.suffix == ".csv":
            pyarrow.csv.read_csv(path)
        elif path.suffix == ".png" and not (data.startswith(PNG_SIGNATURE) and data.endswith(PNG_END)):
            return "not a whole PNG"
        elif path.suffix == ".html" and not data.rstrip().endswith(b"</html>"):
            return "no closing </html>"
        elif path.name == JOURNAL:
            for line in data.split(b"\n")[:-1]:  # every complete line (what follows the last newline may be torn)
                json.loads(line)
    except Exception as exc:  # what a reader would meet
        return f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
    return None


def unreadable(directory: Path) -> list[str]:
    """``relative path: problem`` for every file under ``directory`` a reader could not take whole."""
    found = []
    for path in sorted(directory.rglob("*")):
        if path.is_file() and not (path.name.startswith(".") and path.name.endswith(".tmp")):
            problem = _problem(path)
            if problem:
                found.append(f"{path.relative_to(directory)}: {problem}")
    return found
