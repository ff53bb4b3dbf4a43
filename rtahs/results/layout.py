"""The names of a results folder's files and folders: the one place they are spelled.

```
<out>/campaign.yaml  runs.parquet  journal.jsonl  manifest.jsonl  lock
<out>/runs/<run_id>/run.json  timeseries.parquet  tick_timing.parquet  <table>.csv  replay/<label>/
<out>/summary/<step>.csv  <step>_<table>.csv
<out>/report/
```
"""

from __future__ import annotations

from pathlib import Path

CAMPAIGN_YAML = "campaign.yaml"  # the resolved campaign
RUNS_TABLE = "runs.parquet"  # one row per run
JOURNAL = "journal.jsonl"  # every run's state transitions
MANIFEST = "manifest.jsonl"  # every file rtahs wrote (what --fresh may delete)
LOCK = "lock"  # present while a process works on the folder
RUNS_DIR = "runs"
RUN_JSON = "run.json"
TIMESERIES = "timeseries.parquet"
TICK_TIMING = "tick_timing.parquet"  # real-time runs only: each tick's compute time and lateness
REPLAY_DIR = "replay"  # a run's replays (rtahs replay), one folder per label
SUMMARY_DIR = "summary"
REPORT_DIR = "report"
STORE_TIMESERIES, STORE_METRICS = "timeseries", "metrics"  # what a step keeps of each run (its `store:`)
STORES = (STORE_TIMESERIES, STORE_METRICS)


def run_dir(out_dir: Path, run_id: str) -> Path:
    """The folder of run ``run_id``."""
    return out_dir / RUNS_DIR / run_id


def summary_file(out_dir: Path, step: str, key: str) -> Path:
    """The summary table ``key`` of ``step`` (``<step>.csv`` for the step's own table, key "")."""
    return out_dir / SUMMARY_DIR / (f"{step}_{key}.csv" if key else f"{step}.csv")
