"""A step's results as its procedure sees them (``StepResults``), read from a results folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from rtahs.procedures import registry
from rtahs.procedures.base import Procedure, StepResults, rig_label
from rtahs.results.layout import run_dir
from rtahs.results.store import read_table_csv
from rtahs.results.tables import each_stored_record, load_recording


_GRID_SECTIONS = ("rig.", "controller.")  # runs.parquet holds a column of these only for a key some grid varies
REPLICATE_KEY = "params.replicate"
RIG_KIND = "rig.kind"


def varied_keys(step_runs: pd.DataFrame) -> list[str]:
    """The inputs a step's runs differ in, as runs.parquet columns, replicates left out (they are
    averaged, as the thesis's tables do): every rig/controller key a grid gives them, and every
    parameter with more than one value among them, but for one zipped to another (the free
    vibration's initial displacement, one per frequency): it adds no group of its own."""
    keys = [c for c in step_runs.columns if c.startswith(_GRID_SECTIONS) and step_runs[c].notna().any()]
    keys += [c for c in step_runs.columns if c.startswith("params.") and c != REPLICATE_KEY and step_runs[c].nunique(dropna=False) > 1]
    values = step_runs[keys].astype(str)  # NaN as a value of its own

    def determines(a: str, b: str) -> bool:
        return bool((values.groupby(a)[b].nunique() <= 1).all())

    return [k for i, k in enumerate(keys) if not any(determines(j, k) and (not determines(k, j) or keys.index(j) < i)
                                                     for j in keys if j != k)]


def input_column(key: str, procedure: Procedure) -> str:
    """The summary column of a varied input: the procedure's metric that holds it, else the key
    itself (``rig.kind`` as ``rig``, which names the rigs as the thesis does: hybrid, conventional)."""
    return procedure.INPUT_COLUMNS.get(key, "rig" if key == RIG_KIND else key)


def input_columns(step_runs: pd.DataFrame, procedure: Procedure) -> list[str]:
    """The summary columns of every input the step varies (``varied_keys``): what its gates and
    comparisons group by."""
    return [input_column(key, procedure) for key in varied_keys(step_runs)]


def step_results(out_dir: Path, step: str, runs: pd.DataFrame, reference: dict[str, Any]) -> StepResults:
    """What a procedure's summary, comparison and figures may use of a step, from stored data only.

    ``runs`` is the whole campaign's runs.parquet (a step may join another's results, as the VIV
    sweep takes its Scruton numbers from the pre-test); ``reference`` the campaign's reference block.
    """
    group = runs[runs["step"] == step].reset_index(drop=True)
    procedure = registry.PROCEDURES[str(group["procedure"].iloc[0])]
    extra = [key for key in varied_keys(group) if key not in procedure.INPUT_COLUMNS]
    group = group.assign(**{input_column(key, procedure): group[key].map(rig_label) if key == RIG_KIND else group[key] for key in extra})
    tables = {r["run_id"]: {name: read_table_csv(run_dir(out_dir, r["run_id"]) / f"{name}.csv") for name in r["tables"]}
              for r in each_stored_record(out_dir, group["run_id"])}
    return StepResults(step, group, tables, lambda run_id: load_recording(out_dir, run_id), reference.get(step, {}), campaign_runs=runs,
                       varied=[input_column(key, procedure) for key in extra])
