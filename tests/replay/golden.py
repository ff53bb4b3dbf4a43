"""Where the golden recordings live and which of them have a controller to replay."""

from __future__ import annotations

from pathlib import Path

from rtahs.results.store import read_json
from rtahs.recordings import run_folders

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "recordings"
RUNS = run_folders(GOLDEN)
RECORDS = {path.name: read_json(path / "run.json") for path in RUNS}
HYBRID = [path for path in RUNS if RECORDS[path.name]["rig"]["kind"] != "conventional"]
CONVENTIONAL = [path for path in RUNS if RECORDS[path.name]["rig"]["kind"] == "conventional"]
ABORTED = [path for path in HYBRID if RECORDS[path.name]["status"] == "aborted"]


def name(path: Path) -> str:
    return path.name


def flat(value, prefix=""):
    """A nested mapping as {dotted.path: leaf}: for messages naming the one field that changed."""
    if isinstance(value, dict):
        out = {}
        for key, item in value.items():
            out.update(flat(item, f"{prefix}.{key}" if prefix else str(key)))
        return out
    return {prefix: value}
