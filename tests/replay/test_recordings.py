"""``python -m rtahs.recordings`` is deterministic and the checked-in recordings are current.

Regenerating into a temporary folder must give the checked-in files: Parquet and tables byte for
byte, run.json but for the volatile fields (wall-clock times, versions, a failed analysis's
traceback). This is the one golden test that also sees the simulated rig: a change of its physics
changes the recorded measurements. A failure names what changed; if the change is intended, run
``make recordings``.
"""

from __future__ import annotations

import numpy as np

from rtahs.campaign.store import read_json, read_timeseries
from rtahs.recordings import generate, run_folders, stable_record

from .golden import GOLDEN, flat

HINT = "regenerate with `make recordings` if the change is intended"


def timeseries_changes(stored_path, fresh_path) -> list[str]:
    stored, fresh = read_timeseries(stored_path), read_timeseries(fresh_path)
    changes = []
    if stored.n_ticks != fresh.n_ticks:
        changes.append(f"{stored.n_ticks} ticks stored, {fresh.n_ticks} now")
    if (stored.status, stored.reason, stored.metadata) != (fresh.status, fresh.reason, fresh.metadata):
        changes.append(f"status/reason/metadata: stored {(stored.status, stored.reason, stored.metadata)!r}, "
                       f"now {(fresh.status, fresh.reason, fresh.metadata)!r}")
    for name in dict.fromkeys([*stored.channels, *fresh.channels]):
        if name not in stored.channels or name not in fresh.channels:
            changes.append(f"channel {name} only in the {'fresh' if name in fresh.channels else 'stored'} file")
            continue
        a, b = stored[name], fresh[name]
        n = min(a.size, b.size)
        ticks = np.flatnonzero((a[:n] != b[:n]) & ~(np.isnan(a[:n]) & np.isnan(b[:n])))
        if ticks.size:
            k = int(ticks[0])
            changes.append(f"{name} from tick {k}: stored {float(a[k]):.9g}, now {float(b[k]):.9g}")
    return changes or ["same content, different bytes (Parquet writer or its settings)"]


def test_regenerating_the_recordings_gives_the_checked_in_files(tmp_path):
    generate(tmp_path)
    fresh = {p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()}
    stored = {p.relative_to(GOLDEN) for p in GOLDEN.rglob("*") if p.is_file() and "replay" not in p.relative_to(GOLDEN).parts}
    assert fresh == stored, f"files differ: only stored {sorted(map(str, stored - fresh))}, only fresh {sorted(map(str, fresh - stored))}; {HINT}"
    problems = []
    for relative in sorted(fresh):
        if relative.name == "run.json":
            then, now = flat(stable_record(read_json(GOLDEN / relative))), flat(stable_record(read_json(tmp_path / relative)))
            problems += [f"{relative}: {key}: stored {then.get(key, '<absent>')!r}, now {now.get(key, '<absent>')!r}"
                         for key in dict.fromkeys([*then, *now]) if then.get(key, "<absent>") != now.get(key, "<absent>")]
        elif (tmp_path / relative).read_bytes() != (GOLDEN / relative).read_bytes():
            if relative.suffix == ".parquet":
                problems += [f"{relative}: {change}" for change in timeseries_changes(GOLDEN / relative, tmp_path / relative)]
            else:
                problems.append(f"{relative}: the bytes differ")
    assert not problems, f"the recordings the code makes today differ from the checked-in ones ({HINT}):\n  " + "\n  ".join(problems)
    assert [p.name for p in run_folders(tmp_path)] == [p.name for p in run_folders(GOLDEN)]
