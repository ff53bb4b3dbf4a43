"""Every golden recording's analysis, run again on the stored Parquet, gives run.json's metrics.

Metrics are compared after the JSON round trip the runner applies (floats exactly, NaN as null),
and per-run tables byte for byte as the store writes them. A run whose analysis failed when it was
made must fail again with the same exception. A failure names each metric that changed.
"""

from __future__ import annotations

import json

import pytest

from rtahs.campaign.store import FLOAT_FORMAT, jsonable, read_timeseries
from rtahs.procedures.registry import PROCEDURES

from .golden import RECORDS, RUNS, name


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
    changed = [f"{key}: stored {record['metrics'].get(key)!r}, now {metrics.get(key)!r}"
               for key in dict.fromkeys([*record["metrics"], *metrics]) if record["metrics"].get(key, "<absent>") != metrics.get(key, "<absent>")]
    assert not changed, f"{run_dir.name}: the analysis changed:\n  " + "\n  ".join(changed)
    assert sorted(analysis.tables) == sorted(record["tables"])
    for table_name, table in analysis.tables.items():
        text = table.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n")
        assert text == (run_dir / f"{table_name}.csv").read_text(), f"{run_dir.name}: table {table_name} changed"
