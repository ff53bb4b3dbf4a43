"""Results folders compared (clock fields aside) and checked for half-written files."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from rtahs.campaign.compare import differences, unreadable


def results(root: Path, *, metric: float = 1.0, wall_s: float = 0.1, value: float = 2.0) -> Path:
    run = root / "runs" / "abc"
    run.mkdir(parents=True)
    pq.write_table(pa.table({"x": [value, 3.0]}), run / "timeseries.parquet")
    (run / "run.json").write_text(json.dumps({"run_id": "abc", "metrics": {"m": metric}, "timing": {"wall_s": wall_s},
                                              "started_at": f"t{wall_s}", "finished_at": f"t{wall_s}"}))
    (root / "summary").mkdir()
    (root / "summary" / "step.csv").write_text("a,b\n1,2\n")
    (root / "journal.jsonl").write_text(f'{{"time": "{wall_s}"}}\n')
    return root


def test_the_clock_aside_two_folders_of_the_same_work_are_the_same(tmp_path):
    assert differences(results(tmp_path / "a"), results(tmp_path / "b", wall_s=9.0)) == []


def test_a_changed_metric_a_changed_sample_and_a_missing_file_are_differences(tmp_path):
    a = results(tmp_path / "a")
    assert differences(a, results(tmp_path / "b", metric=1.5)) == ["runs/abc/run.json (metrics)"]
    assert differences(a, results(tmp_path / "c", value=2.5)) == ["runs/abc/timeseries.parquet"]
    d = results(tmp_path / "d")
    (d / "summary" / "step.csv").unlink()
    assert differences(a, d) == ["summary/step.csv (in one folder only)"]


def test_half_written_files_are_found_and_a_crash_s_expected_leftovers_are_not(tmp_path):
    root = results(tmp_path / "a")
    assert unreadable(root) == []
    (root / "runs" / "abc" / ".timeseries.parquet.x1.tmp").write_bytes(b"PAR1 half")  # a temporary: removed by the next session
    with open(root / "journal.jsonl", "a") as journal:
        journal.write('{"time": "torn')  # a torn last line: skipped by read_journal
    assert unreadable(root) == []
    data = (root / "runs" / "abc" / "timeseries.parquet").read_bytes()
    (root / "runs" / "abc" / "timeseries.parquet").write_bytes(data[: len(data) // 2])
    (root / "runs" / "abc" / "run.json").write_text('{"run_id": "ab')
    (root / "report").mkdir()
    (root / "report" / "fig.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 40)
    found = unreadable(root)
    assert [line.split(":")[0] for line in found] == ["report/fig.png", "runs/abc/run.json", "runs/abc/timeseries.parquet"]
