"""Every golden recording's analysis, run again on the stored Parquet, gives run.json's metrics.

Metrics are compared after the JSON round trip the runner applies (NaN as null), within
``ANALYSIS_RTOL`` (``tolerance.py``: the recordings were made on another CPU, whose float64
arithmetic differs in the last bits), and per-run tables cell by cell as the store writes them,
within the same tolerance. A run whose analysis failed when it was made must fail again with the
same exception. A failure names each metric that changed.
"""

from __future__ import annotations

import io
import json

import pandas as pd
import pytest

from rtahs.results.store import FLOAT_FORMAT, jsonable, read_timeseries
from rtahs.procedures.registry import PROCEDURES

from .golden import RECORDS, RUNS, name
from .tolerance import ANALYSIS_RTOL, changed_fields, table_changes


@pytest.mark.parametrize("run_dir", RUNS, ids=name)
def test_analysis_of_the_stored_recording_reproduces_the_stored_metrics(run_dir):
    record = RECORDS[run_dir.name]
    procedure = PROCEDURES[record["procedure"]]
    params = procedure.Params.model_validate(record["params"])
    recording = read_timeseries(run_dir / "timeseries.parquet")
    if record.get("error"):  # the analysis failed when the run was made: it must fail the same way
        with pytest.raises(Exception) as caught:
            procedure.analyze(recording, params)
        assert f"{type(caught.value).__name__}: {caught.value}" == record["error"].strip().splitlines()[-1]
        assert record["metrics"] == {}
        return
    analysis = procedure.analyze(recording, params)
    metrics = json.loads(json.dumps(jsonable(analysis.metrics)))
    changed = changed_fields(record["metrics"], metrics, ANALYSIS_RTOL)
    assert not changed, f"{run_dir.name}: the analysis changed:\n  " + "\n  ".join(changed)
    assert sorted(analysis.tables) == sorted(record["tables"])
    for table_name, table in analysis.tables.items():
        now = pd.read_csv(io.StringIO(table.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n")))
        changes = table_changes(pd.read_csv(run_dir / f"{table_name}.csv"), now, ANALYSIS_RTOL)
        assert not changes, f"{run_dir.name}: table {table_name} changed:\n  " + "\n  ".join(changes)
