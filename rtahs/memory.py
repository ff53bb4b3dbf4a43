"""Peak memory of one run against its length (``make bench``, ``tests/test_streaming.py``).

A run's peak resident memory (VmHWM) is measured in a fresh process that plans one run of a
procedure (``PROBES``: the first simulated-rig run of a campaign step, made ``long_s`` or
``short_s`` long by one parameter) and executes it as a campaign does: the run with its time
series streamed to disk and turned into Parquet, then, with ``analyse``, its analysis
(``execute_run``). The interpreter and its libraries are in both numbers, so the ratio of a long
run to a 60 s run says how memory grows with the run's length.

Measured on this project's machine (3600 s against 60 s, run, storage and analysis): free
vibration 1.05 (312 MB / 296 MB), delay identification 1.16, force balance 1.14, sine sweep
(4 x 899 s) 1.17; the VIV sweep's 3600 s run trips the accelerometer's range at 1437 s (the
lock-in grows), 1.03. What still grows with the run: its ``RunPlan`` arrays (prescribed target,
applied force: 29 MB each at 3600 s, resident only where written), the channels an analysis
reads (float32, 7 MB each) and their float64 copies where a whole record is one computation.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple

PROJECT = Path(__file__).resolve().parent.parent


class Probe(NamedTuple):
    """The first simulated-rig run of ``campaign``'s step ``step``, made ``duration_s`` long by
    setting ``parameter`` to ``duration_s / segments``."""

    campaign: str
    step: int
    parameter: str
    segments: int = 1  # the run is this many times the parameter (the sine sweep's frequencies)


PROBES = {
    "free_vibration": Probe("free_vibration.yaml", 0, "duration_s"),
    "delay_identification": Probe("delay_identification.yaml", 0, "duration_s"),
    "force_balance": Probe("force_balance.yaml", 0, "duration_s"),
    "sine_sweep": Probe("sine_sweep.yaml", 0, "segment_s", segments=4),
    "viv": Probe("viv.yaml", 1, "duration_s"),
}


def peak_rss_mb(process: int | str = "self") -> float:
    """The peak resident set (VmHWM) in MB of ``process`` (a pid; this process by default);
    OSError once it is gone."""
    status = Path(f"/proc/{process}/status")
    for line in status.read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmHWM in {status}")


def _child(procedure: str, duration_s: float, out: Path, analyse: bool) -> None:
    """In the measured process: the probe's run, ``duration_s`` long, executed and stored as a
    campaign does, then analysed (``analyse``) or not."""
    from rtahs.campaign.plan import load_campaign, plan_runs
    from rtahs.campaign.one_run import execute_run, execute_streamed
    from rtahs.campaign.run_folder import FolderOnDisk
    from rtahs.rig.registry import backend
    probe = PROBES[procedure]
    value = round(duration_s / probe.segments, 6)
    runs = plan_runs(load_campaign(PROJECT / "campaigns" / probe.campaign, sets=[f"steps.{probe.step}.params.{probe.parameter}={value}"]))
    step = list(dict.fromkeys(run.step for run in runs))[probe.step]
    run = next(run for run in runs if run.step == step and backend(run.rig.kind).compiled)  # the simulated rig
    if analyse:
        status = execute_run(run, out / "run", realtime=False, provenance={})["status"]
    else:
        status = execute_streamed(run, FolderOnDisk(out / "run"), realtime=False, stop_requested=None)[0].status
    print(json.dumps({"peak_mb": peak_rss_mb(), "status": status}))


def run_peak_mb(duration_s: float, analyse: bool = True, procedure: str = "free_vibration") -> dict[str, float]:
    """Peak memory [MB] of a fresh process that runs, stores and (``analyse``) analyses one
    ``duration_s`` run of ``procedure`` (a key of ``PROBES``)."""
    with tempfile.TemporaryDirectory(prefix="rtahs-memory-") as out:
        done = subprocess.run([sys.executable, "-m", "rtahs.memory", procedure, str(duration_s), out, str(int(analyse))],
                              capture_output=True, text=True, check=False, cwd=PROJECT)
    if done.returncode != 0:
        raise RuntimeError(f"memory probe of a {duration_s:g} s {procedure} run exited {done.returncode}: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def growth(long_s: float = 3600.0, short_s: float = 60.0, analyse: bool = True, procedure: str = "free_vibration") -> dict[str, float | str]:
    """Peak memory of a ``long_s`` run, of a ``short_s`` run, and their ratio (see ``run_peak_mb``),
    with each run's status (a long run may trip: it is measured up to its trip).
    A first, unmeasured ``short_s`` run fills numba's compile cache: a process that compiles
    peaks ~100 MB higher, and neither measured process must be the one that does."""
    run_peak_mb(short_s, analyse, procedure)
    long_run, short_run = run_peak_mb(long_s, analyse, procedure), run_peak_mb(short_s, analyse, procedure)
    return {"procedure": procedure, "short_s": short_s, "long_s": long_s, "short_peak_mb": short_run["peak_mb"],
            "long_peak_mb": long_run["peak_mb"], "ratio_long_over_short": long_run["peak_mb"] / short_run["peak_mb"],
            "long_status": long_run["status"]}


if __name__ == "__main__":
    _child(sys.argv[1], float(sys.argv[2]), Path(sys.argv[3]), sys.argv[4] == "1")
