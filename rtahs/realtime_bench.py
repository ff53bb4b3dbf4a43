"""Real-time figures: ``python -m rtahs.realtime_bench`` (``make bench`` calls ``realtime_figures``).

One trial is three paced 60 s runs, one after the other, each measured as a user would run it:

* ``local``: ``rtahs campaign --realtime`` of one free vibration (60 kg, 3 Hz, 0.8 %, released
  from 10 mm after a 1 s lead-in and a 0.5 s hold) on the local simulated rig, in a fresh process;
* ``remote``: the same campaign on ``rig.kind: remote`` against ``rtahs rig-server --realtime``
  on 127.0.0.1 (another fresh process; the rig's physics is then the server's);
* ``bare_loop``: the paced wait alone (``rtahs.realtime.wait_until_ns`` every 2 ms under the same
  real-time means, in this process, no tick computed): what the machine itself gives a paced
  loop. Lateness the runs share with it is the machine's (a virtual CPU woken late by its host,
  other processes' interrupts), not rtahs's.

Figures of a run, from its ``tick_timing.parquet`` and run.json: ``first_second_late_max_us``
(the issue's check: at most 2000), ``late_p50_us``/``p99``/``max``, ``compute_p50_us``/``p99``/
``max``, ``missed_deadlines`` (ticks whose lateness and compute time passed 2 ms),
``seconds_late_over_2ms`` (of the run's whole seconds, how many had a tick more than 2 ms late:
the first second is one of them, or not, like any other), the round-trip latency
``remote_rtt_p50_us``/``p99`` (remote), what the OS granted (``rt_*``), the run's ``status`` and
``ticks``. With each, the machine's load from other processes during it, from ``/proc/stat``:
``others_cpus``, the CPU time of user, nice, system, irq and softirq summed over every CPU, less
this process's and its children's, per second of wall time (1.0: one CPU kept busy by others all
along), and ``steal_cpus``, the time the hypervisor gave this machine's CPUs to someone else.
The numbers are the machine's of the moment: compare them within a trial and across trials,
never against a fixed bound in a test.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from rtahs.cli import campaign_argv
from rtahs.realtime import last_cpu, realtime_means, wait_until_ns
from rtahs.results.layout import RUN_JSON, RUNS_DIR, TICK_TIMING

RUN_S = 60.0
DT_NS = 2_000_000  # the campaign's tick (controller.dt_s default, 2 ms)
LATE_LIMIT_US = 2000.0
CAMPAIGN = f"""\
name: realtime_bench
description: one paced {RUN_S:g} s free vibration (rtahs.realtime_bench)
seed: 12
steps:
  - name: free_vibration
    procedure: free_vibration
    params: {{lead_in_s: 1.0, hold_s: 0.5, duration_s: {RUN_S - 1.5:g}, frequency_hz: 3.0, damping_pct: 0.8, end_fraction: 0.6,
             initial_displacement_mm: 10.0, mass_kg: 60.0}}
"""
_BUSY_FIELDS = (0, 1, 2, 5, 6)  # /proc/stat's cpu line: user nice system idle iowait irq softirq steal
_STEAL_FIELD = 7


def _proc_stat_s() -> tuple[float, float]:
    """CPU seconds busy (user, nice, system, irq, softirq) and stolen, summed over every CPU, so far."""
    with open("/proc/stat") as stat:
        ticks = [int(x) for x in stat.readline().split()[1:]]
    per_s = os.sysconf("SC_CLK_TCK")
    return sum(ticks[k] for k in _BUSY_FIELDS) / per_s, ticks[_STEAL_FIELD] / per_s


def _own_cpu_s() -> float:
    """CPU seconds of this process and of its children waited for, so far."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


@contextmanager
def others_load() -> Iterator[dict[str, float]]:
    """The machine's load from other processes during the ``with`` block (``others_cpus``,
    ``steal_cpus``: module docstring), filled in when the block ends; children must be waited for inside."""
    figures: dict[str, float] = {}
    busy0, steal0, own0, wall0 = *_proc_stat_s(), _own_cpu_s(), time.monotonic()
    yield figures
    busy1, steal1, own1, wall_s = *_proc_stat_s(), _own_cpu_s(), time.monotonic() - wall0
    figures.update(others_cpus=max(0.0, (busy1 - busy0) - (own1 - own0)) / wall_s, steal_cpus=(steal1 - steal0) / wall_s)


def lateness_figures(late_us: np.ndarray, ticks_per_s: int) -> dict[str, float]:
    """The first second's largest lateness, p50/p99/max, and how many whole seconds had a tick
    later than ``LATE_LIMIT_US`` (microseconds in, microseconds out)."""
    whole = late_us[: late_us.size // ticks_per_s * ticks_per_s].reshape(-1, ticks_per_s)
    return {"first_second_late_max_us": float(late_us[:ticks_per_s].max()), "late_p50_us": float(np.percentile(late_us, 50)),
            "late_p99_us": float(np.percentile(late_us, 99)), "late_max_us": float(late_us.max()),
            "seconds_late_over_2ms": float(np.count_nonzero(whole.max(axis=1) > LATE_LIMIT_US)), "seconds": float(whole.shape[0])}


def run_figures(results: Path) -> dict[str, Any]:
    """The figures of the one run of a ``realtime_bench`` campaign's results folder (module docstring)."""
    (run_dir,) = (results / RUNS_DIR).iterdir()
    timing = pq.read_table(run_dir / TICK_TIMING).to_pandas()
    record = json.loads((run_dir / RUN_JSON).read_text())
    stored = record["timing"]
    late_us, compute_us = timing["late_us"].to_numpy(), timing["compute_us"].to_numpy()
    figures: dict[str, Any] = {"status": record["status"], "ticks": float(late_us.size), **lateness_figures(late_us, 1_000_000_000 // DT_NS)}
    figures.update(compute_p50_us=float(np.percentile(compute_us, 50)), compute_p99_us=float(np.percentile(compute_us, 99)),
                   compute_max_us=float(compute_us.max()), missed_deadlines=float(np.count_nonzero(late_us + compute_us > DT_NS / 1e3)))
    figures.update({key: value for key, value in stored.items() if key.startswith(("rt_", "remote_rtt_p50", "remote_rtt_p99"))})
    return figures


def _campaign(workdir: Path, out: Path, *extra: str) -> Path:
    """Run the campaign (fresh process) into ``out``; its results folder."""
    path = workdir / "realtime_bench.yaml"
    path.write_text(CAMPAIGN, encoding="utf-8")
    done = subprocess.run(campaign_argv(path, out, 1, "--realtime", "--fresh", *extra), capture_output=True, text=True)
    if done.returncode not in (0, 1):  # 1: the run aborted (a deadline overrun on a loaded machine): still measured
        raise RuntimeError(f"rtahs campaign exited {done.returncode}: {done.stderr.strip()[-2000:]}")
    return out / "realtime_bench"


def local_figures(workdir: Path) -> dict[str, Any]:
    """The paced run on the local simulated rig."""
    with others_load() as load:
        figures = run_figures(_campaign(workdir, workdir / "local"))
    return figures | load


def remote_figures(workdir: Path) -> dict[str, Any]:
    """The paced run against ``rtahs rig-server --realtime`` on 127.0.0.1 (a free port)."""
    with others_load() as load:
        server = subprocess.Popen([sys.executable, "-m", "rtahs.cli", "rig-server", "--port", "0", "--realtime"], stdout=subprocess.PIPE,
                                  stderr=subprocess.DEVNULL, text=True)
        try:
            line = server.stdout.readline() if server.stdout else ""
            port = re.search(r"on udp 127\.0\.0\.1:(\d+) ", line)
            if port is None:
                raise RuntimeError(f"rtahs rig-server did not start: {line.strip()!r}")
            results = _campaign(workdir, workdir / "remote", "--set", "rig.kind=remote", "--set", f"rig.remote.port={port.group(1)}")
        finally:
            server.terminate()  # SIGTERM: the run is over (SIGINT is ignored in a shell's background job)
            server.wait(timeout=30)
        figures = run_figures(results)
    return figures | load


def bare_loop_figures(seconds: float = RUN_S) -> dict[str, Any]:
    """The paced wait alone for ``seconds`` (module docstring): lateness only, nothing computed."""
    n = int(round(seconds * 1e9 / DT_NS))
    late_ns = np.full(n, 0, dtype=np.int64)  # written: no page fault inside the loop
    with others_load() as load, realtime_means(last_cpu()) as granted:
        start = time.perf_counter_ns() + DT_NS
        for i in range(n):
            deadline = start + i * DT_NS
            late_ns[i] = wait_until_ns(deadline) - deadline
    return lateness_figures(late_ns / 1e3, 1_000_000_000 // DT_NS) | granted | load


CASES: dict[str, Callable[[Path], dict[str, Any]]] = {"local": local_figures, "remote": remote_figures,
                                                      "bare_loop": lambda _: bare_loop_figures()}


def realtime_figures(workdir: Path) -> dict[str, dict[str, Any]]:
    """One trial (module docstring): the figures of each case, by case name; ``workdir`` holds
    the campaign file and the results folders (kept, to look at)."""
    workdir.mkdir(parents=True, exist_ok=True)
    return {name: case(workdir) for name, case in CASES.items()}


SHOWN = ("status", "first_second_late_max_us", "late_p50_us", "late_p99_us", "late_max_us", "seconds_late_over_2ms", "compute_p50_us",
         "compute_p99_us", "compute_max_us", "missed_deadlines", "remote_rtt_p50_us", "remote_rtt_p99_us", "others_cpus", "steal_cpus",
         "rt_sched_fifo_priority", "rt_mlockall")


def _line(trial: int, name: str, figures: dict[str, Any]) -> str:
    shown = (f"{key}={value:.4g}" if isinstance(value, float) else f"{key}={value}" for key, value in figures.items() if key in SHOWN)
    return f"trial {trial} {name}: " + " ".join(shown)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m rtahs.realtime_bench", description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1, help="trials, one after the other (each ~4 minutes)")
    parser.add_argument("--work", type=Path, default=None, help="folder for the campaigns' results (default: a temporary one)")
    parser.add_argument("--json", type=Path, default=None, help="also write every trial's figures to this file")
    args = parser.parse_args(argv)
    work = args.work or Path(tempfile.mkdtemp(prefix="rtahs_realtime_bench_"))
    trials = []
    for trial in range(1, args.trials + 1):
        figures = realtime_figures(work / f"trial{trial}")
        trials.append(figures)
        for name, case in figures.items():
            print(_line(trial, name, case), flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(trials, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
