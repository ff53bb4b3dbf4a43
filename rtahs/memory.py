"""Peak memory of one run against its length (``make bench``, ``tests/test_streaming.py``).

A run's peak resident memory (VmHWM) is measured in a fresh process that plans one
free-vibration run of ``duration_s`` and executes it as a campaign does: the run with its time
series streamed to disk and turned into Parquet, then, with ``analyse``, its analysis
(``execute_run``). The interpreter and its libraries (the analysis's scipy included) are in both
numbers, so the ratio of a long run to a 60 s run says how memory grows with the run's length.

Bound (``tests/test_streaming.py``): a 3600 s run, streamed and stored, peaks at most 1.2x a
60 s run (measured 1.11-1.13x): the record is never whole in memory. With the analysis
(``make bench`` reports it), what grows is the analysis of the whole free record: the measured
channel (float32), its float64 copy and the FFT of 2^21 points (spectrum and pocketfft's work
arrays, ~60 MB at its peak) when nothing else of the record is held (see
``FreeVibration.analyze``). That FFT is the method's floor for metrics that stay bit-identical,
so the ratio with the analysis is 1.19-1.21x, depending on how large the interpreter's own
footprint (the denominator) is in the environment: measured 1.19 (372 MB / 442 MB) in one
virtual environment and 1.21 (303 MB / 368 MB) in another on the same machine.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

PROJECT = Path(__file__).resolve().parent.parent
CAMPAIGN = PROJECT / "campaigns" / "free_vibration.yaml"


def _peak_rss_mb() -> float:
    """This process's peak resident set (VmHWM) in MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def _child(duration_s: float, out: Path, analyse: bool) -> None:
    """In the measured process: one run of the 108-case campaign's first case, ``duration_s`` long,
    executed and stored as a campaign does, then analysed (``analyse``) or not."""
    from rtahs.campaign.plan import load_campaign, plan_runs
    from rtahs.campaign.one_run import execute_run, execute_streamed
    campaign = load_campaign(CAMPAIGN, sets=[f"steps.0.params.duration_s={duration_s}"])
    run = plan_runs(campaign)[0]
    if analyse:
        status = execute_run(run, out / "run", realtime=False, provenance={})["status"]
    else:
        (out / "run").mkdir()
        status = execute_streamed(run, out / "run" / "timeseries.parquet", realtime=False, stop_requested=None)[0].status
    print(json.dumps({"peak_mb": _peak_rss_mb(), "status": status}))


def run_peak_mb(duration_s: float, analyse: bool = True) -> dict[str, float]:
    """Peak memory [MB] of a fresh process that runs, stores and (``analyse``) analyses one
    ``duration_s`` run."""
    with tempfile.TemporaryDirectory(prefix="rtahs-memory-") as out:
        done = subprocess.run([sys.executable, "-m", "rtahs.memory", str(duration_s), out, str(int(analyse))], capture_output=True,
                              text=True, check=False, cwd=PROJECT)
    if done.returncode != 0:
        raise RuntimeError(f"memory probe of a {duration_s:g} s run exited {done.returncode}: {done.stderr[-2000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if result["status"] != "finished":
        raise RuntimeError(f"memory probe of a {duration_s:g} s run ended {result['status']}")
    return result


def growth(long_s: float = 3600.0, short_s: float = 60.0, analyse: bool = True) -> dict[str, float]:
    """Peak memory of a ``long_s`` run, of a ``short_s`` run, and their ratio (see ``run_peak_mb``).
    A first, unmeasured ``short_s`` run fills numba's compile cache: a process that compiles
    peaks ~100 MB higher, and neither measured process must be the one that does."""
    run_peak_mb(short_s, analyse)
    long_run, short_run = run_peak_mb(long_s, analyse), run_peak_mb(short_s, analyse)
    return {"short_s": short_s, "long_s": long_s, "short_peak_mb": short_run["peak_mb"], "long_peak_mb": long_run["peak_mb"],
            "ratio_long_over_short": long_run["peak_mb"] / short_run["peak_mb"]}


if __name__ == "__main__":
    _child(float(sys.argv[1]), Path(sys.argv[2]), sys.argv[3] == "1")
