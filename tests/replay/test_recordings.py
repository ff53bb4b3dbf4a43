"""``python -m rtahs.recordings`` is deterministic and the checked-in recordings are current.

Regenerating into a temporary folder must give the checked-in files: the same files; time series
with the same channels and ticks, each sample within ``SERIES_FLOAT32_ULPS`` float32 spacings of its
channel's peak; run.json (but for the volatile fields: wall-clock times, versions, a failed
analysis's traceback) and per-run tables within ``REGENERATED_RTOL``; every other file byte for byte
(``tolerance.py`` says why these tolerances: the recordings were made on another CPU). This is the
one golden test that also sees the simulated rig: a change of its physics changes the recorded
measurements. A failure names what changed; if the change is intended, run ``make recordings``.
A 1 % change of a compensator gain must fail the same comparison.
"""

from __future__ import annotations

import pandas as pd

from rtahs.campaign.plan import load_campaign, plan_runs
from rtahs.campaign.one_run import execute_run
from rtahs.results.store import read_json, read_timeseries
from rtahs.recordings import CAMPAIGN_FILE, generate, provenance, run_folders, stable_record

from .golden import GOLDEN, flat
from .tolerance import REGENERATED_RTOL, changed_fields, series_change, table_changes, values_close

HINT = "regenerate with `make recordings` if the change is intended"


def timeseries_changes(stored_path, fresh_path) -> list[str]:
    """What differs beyond tolerance between a stored and a regenerated time series (empty: close)."""
    stored, fresh = read_timeseries(stored_path), read_timeseries(fresh_path)
    changes = []
    if stored.n_ticks != fresh.n_ticks:
        changes.append(f"{stored.n_ticks} ticks stored, {fresh.n_ticks} now")
    if (stored.status, stored.reason) != (fresh.status, fresh.reason) or not values_close(
            stored.metadata, fresh.metadata, REGENERATED_RTOL):
        changes.append(f"status/reason/metadata: stored {(stored.status, stored.reason, stored.metadata)!r}, "
                       f"now {(fresh.status, fresh.reason, fresh.metadata)!r}")
    for name in dict.fromkeys([*stored.channels, *fresh.channels]):
        if name not in stored.channels or name not in fresh.channels:
            changes.append(f"channel {name} only in the {'fresh' if name in fresh.channels else 'stored'} file")
            continue
        change = series_change(name, stored[name], fresh[name])
        if change:
            changes.append(change)
    return changes


def file_changes(stored_path, fresh_path) -> list[str]:
    """What differs beyond tolerance between a checked-in file and its regenerated twin."""
    if stored_path.name == "run.json":
        return changed_fields(flat(stable_record(read_json(stored_path))), flat(stable_record(read_json(fresh_path))),
                              REGENERATED_RTOL)
    if stored_path.suffix == ".parquet":
        return timeseries_changes(stored_path, fresh_path)
    if stored_path.suffix == ".csv":
        return table_changes(pd.read_csv(stored_path), pd.read_csv(fresh_path), REGENERATED_RTOL)
    return [] if stored_path.read_bytes() == fresh_path.read_bytes() else ["the bytes differ"]


def test_regenerating_the_recordings_gives_the_checked_in_files(tmp_path):
    generate(tmp_path)
    fresh = {p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()}
    stored = {p.relative_to(GOLDEN) for p in GOLDEN.rglob("*") if p.is_file() and "replay" not in p.relative_to(GOLDEN).parts}
    assert fresh == stored, f"files differ: only stored {sorted(map(str, stored - fresh))}, only fresh {sorted(map(str, fresh - stored))}; {HINT}"
    problems = [f"{relative}: {change}" for relative in sorted(fresh) for change in file_changes(GOLDEN / relative, tmp_path / relative)]
    assert not problems, f"the recordings the code makes today differ from the checked-in ones ({HINT}):\n  " + "\n  ".join(problems)
    assert [p.name for p in run_folders(tmp_path)] == [p.name for p in run_folders(GOLDEN)]


def test_a_one_percent_compensator_gain_change_fails_the_comparison(tmp_path):
    """The tolerances leave room for another CPU's last bits, not for a change of behaviour."""
    campaign = load_campaign(GOLDEN / CAMPAIGN_FILE, sets=["controller.compensation.kp=0.404"])
    (run,) = [r for r in plan_runs(campaign) if r.step == "sine_sweep"]
    assert run.controller.compensation.kp == 0.404  # 1 % above the recording's 0.4
    execute_run(run, tmp_path / "sine_sweep", realtime=False, provenance=provenance())
    series = timeseries_changes(GOLDEN / "sine_sweep" / "timeseries.parquet", tmp_path / "sine_sweep" / "timeseries.parquet")
    assert any(change.startswith("command_heave_m: largest difference") for change in series), series
    record = file_changes(GOLDEN / "sine_sweep" / "run.json", tmp_path / "sine_sweep" / "run.json")
    assert any(change.startswith("metrics.") for change in record), record
