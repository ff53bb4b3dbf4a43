"""A step's results as its procedure sees them (``StepResults``), read from a results folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from rtahs.procedures.base import StepResults
from rtahs.results.layout import run_dir
from rtahs.results.store import read_table_csv
from rtahs.results.tables import load_recording, stored_records


def step_results(out_dir: Path, step: str, runs: pd.DataFrame, reference: dict[str, Any]) -> StepResults:
    """What a procedure's summary, comparison and figures may use of a step, from stored data only.

    ``runs`` is the whole campaign's runs.parquet (a step may join another's results, as the VIV
    sweep takes its Scruton numbers from the pre-test); ``reference`` the campaign's reference block.
    """
    group = runs[runs["step"] == step].reset_index(drop=True)
    records = stored_records(out_dir, list(group["run_id"]))
    tables = {r["run_id"]: {name: read_table_csv(run_dir(out_dir, r["run_id"]) / f"{name}.csv") for name in r["tables"]}
              for r in records}
    return StepResults(step, group, tables, lambda run_id: load_recording(out_dir, run_id), reference.get(step, {}), campaign_runs=runs)
