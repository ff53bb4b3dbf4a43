"""Every compiled kernel also runs as plain Python (``NUMBA_DISABLE_JIT=1``), with the same results.

Under ``NUMBA_DISABLE_JIT=1`` numba's ``njit`` returns the Python function itself, so the kernels
can be stepped in a debugger and measured for coverage (docs/architecture.md, "Debugging the
kernels"). What made them fail as Python: their state is one-element structured arrays whose
element numba reads as a record with attribute access (``state[0].tick``), while numpy's element of
a plain structured dtype is a ``numpy.void`` without it. The state dtypes are therefore declared
with ``numpy.record`` as their type: numpy's element is then a ``numpy.record`` (attribute access,
a view into the array) and numba types the array exactly as before (the same ``Record`` type and
signature, so the same compiled code).

**Tolerance.** The compiled and the Python kernels do the same float64 operations in the same
order: numba compiles without ``fastmath`` (LLVM neither contracts a*b+c into an FMA nor reorders a
sum), and ``math.exp``/``math.cos`` are the same C library's functions in both. What may still
differ is the last bit of an operation the two lower differently (``x ** 2`` in ``viv_lift`` is
``pow()`` in CPython, correctly rounded in nearly every case but not guaranteed to equal the
product numba may compile). Such a difference is the same kind as a CPU's last-bit difference
in the rig's set-up, so the results are held to the tolerances the golden recordings are held to
across machines (``replay.tolerance``): each recorded
channel within ``SERIES_FLOAT32_ULPS`` float32 spacings of its peak, metrics and summary tables
within ``REGENERATED_RTOL``, statuses, reasons and safety events' rules and ticks exactly.
Measured on the development machine: no difference at all (``campaign.compare.differences`` of the
two folders is empty, report included).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

import rtahs.control.compensation
import rtahs.control.integrator
import rtahs.control.loop
import rtahs.control.safety
import rtahs.execution
import rtahs.rig.conventional
import rtahs.rig.simulated
import rtahs.rig.tunnel
from rtahs.campaign.compare import without_clock

from replay.tolerance import ABS_FLOOR, REGENERATED_RTOL, changed_fields, series_change

REPO = Path(__file__).resolve().parents[1]
CAMPAIGN = REPO / "tests" / "data" / "campaigns" / "nojit.yaml"
KERNEL_MODULES = (rtahs.control.compensation, rtahs.control.integrator, rtahs.control.loop, rtahs.control.safety,
                  rtahs.execution, rtahs.rig.conventional, rtahs.rig.simulated, rtahs.rig.tunnel)
# the command line, after checking that the kernels it will run are plain Python functions or compiled ones
LAUNCH = """
import sys, types
import rtahs.control.loop, rtahs.execution, rtahs.rig.simulated
plain = [isinstance(f, types.FunctionType) for f in (rtahs.control.loop.tick, rtahs.execution._free_run, rtahs.rig.simulated.sense)]
assert all(plain) if sys.argv[1] == "plain" else not any(plain), (sys.argv[1], plain)
sys.argv = ["rtahs", *sys.argv[2:]]
from rtahs.cli import main
main()
"""


def kernel_dtypes() -> dict[str, np.dtype]:
    """Every structured dtype a module with compiled code defines (the kernels' state records)."""
    return {f"{module.__name__}.{name}": value for module in KERNEL_MODULES for name, value in vars(module).items()
            if isinstance(value, np.dtype) and value.names is not None}


def test_every_kernel_state_is_a_record_with_its_fields_as_attributes():
    """As Python, ``state[0].field`` must be the array's field: a ``numpy.record`` element, and no
    field named like one of its attributes (``size``, ``base``, ``real``, ...), which would shadow it."""
    dtypes = kernel_dtypes()
    assert {"rtahs.control.loop.CONTROLLER_DTYPE", "rtahs.rig.simulated.RIG_DTYPE", "rtahs.rig.tunnel.VIV_DTYPE"} <= dtypes.keys()
    for name, dtype in dtypes.items():
        assert dtype.type is np.record, f"{name}: declare it np.dtype((np.record, [...]))"
        shadowed = sorted(set(dtype.names) & set(dir(np.record)))
        assert not shadowed, f"{name}: fields {shadowed} are attributes of numpy.record"
        state = np.zeros(1, dtype=dtype)
        element = state[0]
        for field in dtype.names:
            value = getattr(element, field)
            if isinstance(value, np.ndarray):  # an array field: a view into the state, as compiled
                assert np.shares_memory(value, state), (name, field)
            else:
                setattr(element, field, 1)
                assert state[field][0] == 1, (name, field)


def run_campaign(out: Path, mode: str) -> Path:
    """``rtahs campaign tests/data/campaigns/nojit.yaml`` in a fresh process, compiled or as plain Python."""
    env = os.environ | {"NUMBA_DISABLE_JIT": "1" if mode == "plain" else "0"}
    done = subprocess.run([sys.executable, "-c", LAUNCH, mode, "campaign", str(CAMPAIGN), "--out", str(out)],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=1200)
    assert done.returncode == 1, done.stdout + done.stderr  # 1: the faults step's run is aborted, on purpose
    return out / "nojit"


def table_change(name: str, compiled: pd.DataFrame, plain: pd.DataFrame) -> str | None:
    """Why two tables are not the same columns, rows and text with numbers within ``REGENERATED_RTOL``
    (``ABS_FLOOR`` near 0), or None."""
    try:
        pd.testing.assert_frame_equal(compiled, plain, check_exact=False, rtol=REGENERATED_RTOL, atol=ABS_FLOOR)
    except AssertionError as exc:
        return f"{name}: {' '.join(str(exc).split())}"
    return None


def outcome_changes(run_id: str, compiled: dict, plain: dict) -> list[str]:
    """What differs between two run.json records: statuses, reasons, trips and the safety events'
    rules and times exactly, every number within ``REGENERATED_RTOL``."""
    def comparable(record: dict) -> dict:
        kept = {key: value for key, value in without_clock(record).items() if key not in ("git", "files", "safety_events")}
        kept["safety_events"] = [(e["rule"], e["time_s"]) for e in record["safety_events"]]
        kept["safety_event_values"] = [[e["value"], e["limit"]] for e in record["safety_events"]]
        return kept

    return [f"runs/{run_id}/run.json: {change}" for change in changed_fields(comparable(compiled), comparable(plain), REGENERATED_RTOL)]


def run_changes(run_id: str, compiled: Path, plain: Path) -> list[str]:
    """What differs between two folders of run ``run_id`` beyond the tolerance."""
    names = [sorted(p.name for p in folder.iterdir()) for folder in (compiled, plain)]
    if names[0] != names[1]:
        return [f"runs/{run_id}: files {names[0]} and {names[1]}"]
    changes = outcome_changes(run_id, *(json.loads((f / "run.json").read_text()) for f in (compiled, plain)))
    series = [pq.read_table(f / "timeseries.parquet") for f in (compiled, plain)]
    if series[0].column_names != series[1].column_names:
        return [*changes, f"runs/{run_id}: channels {series[0].column_names} and {series[1].column_names}"]
    for channel in series[0].column_names:
        change = series_change(channel, series[0][channel].to_numpy(), series[1][channel].to_numpy())
        changes += [f"runs/{run_id}: {change}"] if change else []
    return changes


def campaign_changes(compiled: Path, plain: Path) -> list[str]:
    """What differs between the results of the same campaign beyond the tolerance (module docstring)."""
    runs = [sorted(p.name for p in (folder / "runs").iterdir()) for folder in (compiled, plain)]
    summaries = [sorted(p.name for p in (folder / "summary").glob("*.csv")) for folder in (compiled, plain)]
    if runs[0] != runs[1] or summaries[0] != summaries[1]:
        return [f"runs {runs[0]} and {runs[1]}, summaries {summaries[0]} and {summaries[1]}"]
    changes = [change for run_id in runs[0] for change in run_changes(run_id, compiled / "runs" / run_id, plain / "runs" / run_id)]
    tables = {"runs.parquet": [pd.read_parquet(folder / "runs.parquet") for folder in (compiled, plain)]}
    tables |= {f"summary/{name}": [pd.read_csv(folder / "summary" / name) for folder in (compiled, plain)] for name in summaries[0]}
    return changes + [change for name, pair in tables.items() if (change := table_change(name, *pair))]


@pytest.mark.slow
def test_a_campaign_as_plain_python_matches_the_compiled_campaign(tmp_path):
    compiled, plain = run_campaign(tmp_path / "compiled", "compiled"), run_campaign(tmp_path / "plain", "plain")
    assert campaign_changes(compiled, plain) == []
    statuses = pd.read_parquet(compiled / "runs.parquet").sort_values("run_id")["status"].tolist()
    assert sorted(statuses) == ["aborted", "finished", "finished", "finished"]  # the runs went where the campaign sends them
