import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from rtahs import channels as ch
from rtahs.results.store import read_json, read_timeseries, units_of, write_json, write_runs_parquet, write_table_csv, write_timeseries
from rtahs.recording import Recording


def recording(n: int = 50) -> Recording:
    rng = np.random.default_rng(1)
    channels = {"time_s": np.arange(n) * 0.002}
    channels |= {c.name: rng.normal(size=n).astype(np.float32) for c in ch.RECORD_CHANNELS}
    return Recording(0.002, channels, {"release_time_s": 0.5, "frequencies_hz": [1.0, 2.0], "peak": np.float64(3.0)},
                     "aborted", "stroke exceeded: motor 2 at 41 mm > 40 mm")


def test_timeseries_round_trip_with_units_and_metadata(tmp_path):
    path = tmp_path / "run" / "timeseries.parquet"
    original = recording()
    write_timeseries(path, original)
    back = read_timeseries(path)
    assert list(back.channels) == list(original.channels)
    for name, values in original.channels.items():
        assert back[name].dtype == values.dtype
        np.testing.assert_array_equal(back[name], values)
    assert back.time_s.dtype == np.float64 and back["measured_heave_m"].dtype == np.float32
    assert (back.dt_s, back.status, back.reason) == (0.002, "aborted", original.reason)
    assert back.metadata == {"release_time_s": 0.5, "frequencies_hz": [1.0, 2.0], "peak": 3.0}
    units = units_of(path)
    assert units["time_s"] == "s" and units["measured_heave_m"] == "m" and units["force_moment_nm"] == "N m"
    column = pq.read_metadata(path).row_group(0).column(1)  # the time series' encoding: LZ4, no statistics, non-null
    assert (column.compression, column.is_stats_set) == ("LZ4", False)  # pyarrow writes the LZ4_RAW codec under this name
    assert not any(field.nullable for field in pq.read_schema(path))


def test_writes_are_byte_identical_and_leave_no_temporaries(tmp_path):
    first, second = tmp_path / "a.parquet", tmp_path / "b.parquet"
    write_timeseries(first, recording())
    write_timeseries(second, recording())
    write_timeseries(second, recording())  # replacing an existing file
    assert first.read_bytes() == second.read_bytes()
    runs = pd.DataFrame({"run_id": ["a", "b"], "x": [1.5, np.nan], "mixed": ["text", 2.0], "label": ["p", None]})
    write_runs_parquet(tmp_path / "r1.parquet", runs)
    write_runs_parquet(tmp_path / "r2.parquet", runs)
    assert (tmp_path / "r1.parquet").read_bytes() == (tmp_path / "r2.parquet").read_bytes()
    assert list(pd.read_parquet(tmp_path / "r1.parquet")["mixed"]) == ["text", "2.0"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.parquet", "b.parquet", "r1.parquet", "r2.parquet"]


def test_csv_and_json(tmp_path):
    write_table_csv(tmp_path / "t.csv", pd.DataFrame({"f": [1 / 3, 2.0, np.nan], "s": ["a", "b", "c"]}))
    assert (tmp_path / "t.csv").read_text() == "f,s\n0.3333333333,a\n2,b\n,c\n"
    write_json(tmp_path / "r.json", {"a": np.float32(1.5), "nan": float("nan"), "arr": np.arange(2)})
    assert read_json(tmp_path / "r.json") == {"a": 1.5, "nan": None, "arr": [0, 1]}
