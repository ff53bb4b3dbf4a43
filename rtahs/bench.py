"""Speed benchmark (``make bench``): ratios, not absolute times, on this machine.

First the figures issue 13 asks for (``headline`` in bench.json, each against its target):

* ``rtahs --help`` and ``rtahs validate campaigns/free_vibration.yaml``: wall time of a fresh process;
* the per-run cost beyond the compiled loop with one job: the slope of the ``--jobs 1`` wall time
  from the 108-case campaign to the 324-case one (the same cases, 9 replicates instead of 3:
  ``--set steps.0.replicates=9``) less the median run's compiled loop as those runs timed it
  (run.json ``timing.kernel_s``: the kernel alone, the same moment; ``compiled_loop``, the
  kernel timed apart in ns a tick times the run's ticks, is quoted beside); and the run's own
  share of it, the median ``timing.run_wall_s`` less the loop (prepare, rig, storage, analysis,
  run.json: the runner's journal and tables aside);
* the 108-case campaign, a fresh ``rtahs campaign`` process with ``--jobs 2``, storage and report
  included: simulated seconds per wall second;
* the 324-case campaign: ``--jobs 2`` against ``--jobs 1`` (the ratio of the medians);
* the 10,000-run study (``campaigns/examples/large_study.yaml``: 10 s runs, ``store: metrics``) on
  a LocalCluster of 2 workers, a fresh process, report included: the client's peak memory (VmHWM,
  read every 0.2 s), against 600 MB (``--skip-study`` leaves it out);
* optional parts written by others, each skipped with a note when absent: the Dask executor on the
  324-case campaign (if ``rtahs campaign --help`` offers ``--executor``) and the real-time figures
  (``rtahs.realtime_bench.realtime_figures(workdir)``).

Every trial records the machine's load from other processes (``machine_load``): busy jiffies of the
whole machine (``/proc/stat``) less this trial's own CPU time (this process and every child it
reaped: the campaign and its workers), over the trial's wall time, in cores. A headline is the
median of the *quiet* trials only (load from others at most ``QUIET_LOAD_CORES``); how many were
dropped is stated beside it, and with no quiet trial at all the median of every trial is given,
flagged ``quiet: false``. Trials of the two settings compared alternate, so that a burst of load
spoils both alike.

Then, as before:

* one 60 s free-vibration run in the compiled free run (median of repeats), against the simplest
  honest alternative measured in the same process: the same run stepped tick by tick from a
  Python loop through the Rig protocol (``run_stepped``, what a hardware rig needs);
* the controller tick alone, called from Python once per tick (p50/p99/max in microseconds), and
  a whole stepped loop tick (read + tick + command);
* peak memory (VmHWM, fresh processes: ``rtahs.memory``) of a 3600 s free-vibration run against a
  60 s one, as a ratio: run and storage alone (the time series streamed), and with the analysis;
* the 108-case campaign as a user runs it (``campaign_cli``: wall time, simulated-time ratio, where
  the time went from the journal, peak memory, bytes on disk, and whether ``--jobs 1`` and ``2``
  give the same bytes) and through ``run_campaign`` in this already warm process
  (``campaign_in_process``: what every step of a multi-step campaign after the first sees);
* the command line's start-up: wall and CPU time of fresh ``rtahs --help``, ``rtahs procedures``
  and ``rtahs validate campaigns/free_vibration.yaml`` processes (``--repeats`` x 3 each);
* the same campaign cold, with an empty compile cache (a temporary ``XDG_CACHE_HOME``), with
  ``--jobs 1`` and ``--jobs 2``: the first run compiles the kernels once, in the parent before
  the workers are forked, so ``--jobs 2`` is not slower (``--skip-cold`` leaves it out).

Writes ``<out>/bench.json`` and prints a table. Never run from the tests: machines here are noisy.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path

import numpy as np

from rtahs import execution, memory
from rtahs.campaign.compare import differences
from rtahs.cli import campaign_argv
from rtahs.config import ControllerConfig, RigConfig
from rtahs.execution import build_controller, execute, run_stepped
from rtahs.procedures.registry import get_procedure
from rtahs.results.journal import END_STATES, read_journal
from rtahs.results.layout import JOURNAL, RUNS_TABLE
from rtahs.results.store import write_json
from rtahs.results.tables import stored_records
from rtahs.rig.simulated import SimulatedRig

PROJECT = Path(__file__).resolve().parent.parent
CAMPAIGN = PROJECT / "campaigns" / "free_vibration.yaml"
LARGE_CAMPAIGN = ("--set", "steps.0.replicates=9")  # the 108 cases x 3 more replicates: 324 runs
STUDY = PROJECT / "campaigns" / "examples" / "large_study.yaml"  # 10,000 runs of 10 s, store: metrics
MEMORY_SAMPLE_S = 0.2  # how often the study's client memory is read (VmHWM: its peak between reads too)
QUIET_LOAD_CORES = 0.25  # a trial is quiet when other processes kept at most this many cores busy, on average
TARGETS = {  # issue 13, on this 2-core machine: (what, the bound, "max" or "min")
    "help_wall_s": ("rtahs --help, wall [s]", 0.3, "max"),
    "validate_wall_s": ("rtahs validate campaigns/free_vibration.yaml, wall [s]", 0.6, "max"),
    "per_run_beyond_loop_ms": ("per-run cost beyond the compiled loop, --jobs 1 [ms]", 10.0, "max"),
    "campaign108_jobs2_realtime_ratio": ("108 cases, fresh process, --jobs 2, storage and report [x real time]", 2000.0, "min"),
    "campaign324_speedup_jobs2_over_jobs1": ("324 cases, --jobs 2 over --jobs 1 [x]", 1.7, "min"),
    "dask_overhead_over_jobs2": ("324 cases, Dask LocalCluster over local --jobs 2 [x]", 1.25, "max"),
    "study_client_memory_mb": ("10,000-run study (10 s runs, store: metrics) on a LocalCluster, client's peak memory [MB]", 600.0, "max"),
}


def busy_s(stat_line: str, clock_ticks_per_s: float) -> float:
    """Busy CPU seconds of the whole machine since boot from ``/proc/stat``'s ``cpu`` line: user,
    nice, system, irq, softirq and steal (guest time is counted in user already; idle and iowait
    are not busy)."""
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(v) for v in stat_line.split()[1:9])
    return (user + nice + system + irq + softirq + steal) / clock_ticks_per_s


def _machine_busy_s() -> float:
    with open("/proc/stat") as stat:
        return busy_s(stat.readline(), os.sysconf("SC_CLK_TCK"))


def _own_cpu_s() -> float:
    """CPU seconds of this process and of every child it has reaped (a campaign and its workers)."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


@contextmanager
def machine_load():
    """Measures the block: yields a dict filled on exit with ``wall_s``, ``cpu_s`` (its own CPU time:
    this process and the children it reaped) and ``other_load_cores``, the cores other processes
    kept busy meanwhile, on average (``(machine busy - own) / wall``; ~0.01 s a jiffy each)."""
    measured: dict[str, float] = {}
    busy, own, started = _machine_busy_s(), _own_cpu_s(), time.perf_counter()
    yield measured
    wall = time.perf_counter() - started
    cpu = _own_cpu_s() - own
    measured.update(wall_s=wall, cpu_s=cpu, other_load_cores=max(0.0, (_machine_busy_s() - busy - cpu) / wall))


def quiet_median(trials: list[dict], key: str = "wall_s") -> dict[str, object]:
    """The median of ``key`` over the quiet trials (``other_load_cores`` <= ``QUIET_LOAD_CORES``),
    with how many were dropped; over every trial, flagged ``quiet: False``, when none was quiet."""
    quiet = [t for t in trials if t["other_load_cores"] <= QUIET_LOAD_CORES]
    used = quiet or trials
    return {key: float(np.median([t[key] for t in used])), "quiet": bool(quiet), "quiet_trials": len(quiet),
            "dropped_trials": len(trials) - len(quiet), "quiet_load_cores": QUIET_LOAD_CORES,
            "other_load_cores_trials": [t["other_load_cores"] for t in trials], f"{key}_trials": [t[key] for t in trials]}


def _free_vibration_plan():
    procedure = get_procedure("free_vibration")
    params = procedure.Params(mass_kg=15.0, frequency_hz=3.0, damping_pct=0.4)
    rig = RigConfig()
    controller = procedure.controller_for_run(params, ControllerConfig())
    return procedure.prepare(params, rig, controller), rig, controller


def single_run(run=execute, repeats: int = 7) -> dict[str, float]:
    """Simulated seconds per wall second of one run with ``run`` (median of ``repeats``)."""
    plan, rig_config, controller = _free_vibration_plan()
    rig = SimulatedRig(rig_config, controller.dt_s)
    run(plan, rig, controller, seed=1)  # compile / load the cache
    walls = []
    for _ in range(repeats):
        started = time.perf_counter()
        run(plan, rig, controller, seed=1)
        walls.append(time.perf_counter() - started)
    wall = float(np.median(walls))
    return {"simulated_s": plan.duration_s, "wall_s": wall, "realtime_ratio": plan.duration_s / wall}


def compiled_loop(repeats: int = 7) -> dict[str, float]:
    """The compiled loop alone (``execution._free_run``, timed around each of its calls in this
    process: the rig's block inputs and the sink are outside it) over one 60 s free-vibration run,
    in ns a tick: the median and the least of ``repeats`` (after one that loads it), with the load."""
    plan, rig_config, controller = _free_vibration_plan()
    rig = SimulatedRig(rig_config, controller.dt_s)
    kernel, spent_ns = execution._free_run, []

    def timed(*args):
        started = time.perf_counter_ns()
        done = kernel(*args)
        spent_ns[-1] += time.perf_counter_ns() - started
        return done

    execution._free_run = timed  # run_free looks it up at each call
    try:
        with machine_load() as load:
            for _ in range(repeats + 1):
                spent_ns.append(0)
                execute(plan, rig, controller, seed=1, sink=lambda chunk: None)
    finally:
        execution._free_run = kernel
    per_tick = np.array(spent_ns[1:]) / plan.n_ticks
    return {"ns_per_tick": float(np.median(per_tick)), "ns_per_tick_least": float(per_tick.min()),
            "other_load_cores": load["other_load_cores"]}


def tick_timing() -> dict[str, float]:
    plan, rig_config, controller_config = _free_vibration_plan()
    rig = SimulatedRig(rig_config, controller_config.dt_s)
    stepped = run_stepped(plan, rig, controller_config, seed=1)
    measurements = stepped.record[:, : len(rig.channels)].copy()
    controller = build_controller(controller_config, rig, plan)
    controller.set_structure(plan.segments[0].mass, plan.segments[0].damping, plan.segments[0].stiffness)
    applied = plan.applied_force_array()
    durations = np.empty(plan.n_ticks, dtype=np.int64)
    for i in range(plan.n_ticks):
        started = time.perf_counter_ns()
        controller.tick(measurements[i], plan.prescribed_target[i + 1], applied[i], i + 1 >= plan.release_tick)
        durations[i] = time.perf_counter_ns() - started
    return {
        "tick_p50_us": float(np.percentile(durations, 50) / 1e3),
        "tick_p99_us": float(np.percentile(durations, 99) / 1e3),
        "tick_max_us": float(durations.max() / 1e3),
        "loop_step_p50_us": stepped.timing["compute_p50_us"],
        "loop_step_p99_us": stepped.timing["compute_p99_us"],
    }


def _disk_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def _run_records(results: Path) -> list[dict]:
    """Every run's run.json record, in runs.parquet's order."""
    import pandas as pd

    return stored_records(results, list(pd.read_parquet(results / RUNS_TABLE, columns=["run_id"])["run_id"]))


def _simulated_s(records: list[dict]) -> float:
    return sum(float(record.get("simulated_s", 0.0)) for record in records)


def _first_run_extra_s(records: list[dict]) -> float:
    """How much longer the first run of a process took than the median run [s]: loading the compiled
    code and the libraries' first use, paid once per process (each worker's, with --jobs)."""
    walls = {int(record["index"]): float(record["timing"]["run_wall_s"]) for record in records}
    return walls[min(walls)] - float(np.median(list(walls.values())))


def _phases(results: Path, launched_at: float, ended_at: float) -> dict[str, float]:
    """Where a campaign process's wall time went, from its journal's time stamps [s]: start-up (interpreter,
    imports, planning), runs (first run started to last finished; includes each worker's first-run
    warm-up), tables and report, and exit."""
    entries = read_journal(results / JOURNAL)
    stamp = [datetime.fromisoformat(e["time"].replace("Z", "+00:00")).timestamp() for e in entries]
    begin = next(t for t, e in zip(stamp, entries) if e.get("event") == "begin")
    last_run = max(t for t, e in zip(stamp, entries) if e.get("state") in END_STATES)
    end_index, end = next((i, t) for i, (t, e) in enumerate(zip(stamp, entries)) if e.get("event") == "end")
    cluster = {key: float(value) for key, value in entries[end_index].items() if key.startswith("dask_")}  # --executor dask
    return {"startup_s": begin - launched_at, "runs_s": last_run - begin, "tables_and_report_s": end - last_run,
            "exit_s": ended_at - end, **cluster}


def _run_costs(records: list[dict]) -> dict[str, float]:
    """The median run's wall time inside the runner (run.json ``timing.run_wall_s``: prepare, rig,
    loop, storage, analysis, run.json) [ms], its ticks, and the median run's time in the compiled
    kernel alone (``timing.kernel_s``, the same runs at the same moment: what the per-run cost
    beyond the loop subtracts; each process's first run, which loads the compiled code, is past
    the median)."""
    kernel = [float(r["timing"]["kernel_s"]) for r in records if "kernel_s" in r.get("timing", {})]
    return {"run_ms_median": 1e3 * float(np.median([float(r["timing"]["run_wall_s"]) for r in records])),
            "ticks_median_run": float(np.median([float(r["simulated_s"]) / float(r["controller"]["dt_s"]) for r in records])),
            **({"kernel_ms_median": 1e3 * float(np.median(kernel))} if kernel else {})}


def campaign_cli(jobs: int, workdir: Path, *extra: str, label: str = "") -> dict[str, float]:
    """The 108-case campaign (with ``extra`` options: ``LARGE_CAMPAIGN``, an executor) as a user runs
    it: a fresh ``rtahs campaign`` process, report included, into an empty results folder (the
    previous trial's is deleted first, outside the timing), with the machine's load meanwhile."""
    out = workdir / f"{label}jobs{jobs}"
    shutil.rmtree(out, ignore_errors=True)
    command = campaign_argv(CAMPAIGN, out, jobs, *extra)
    launched_at = time.time()
    with tempfile.TemporaryFile() as log, machine_load() as load:
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=log, cwd=PROJECT)
        _, status, usage = os.wait4(process.pid, 0)  # this process's own peak memory, its workers' included
        ended_at = time.time()
        process.returncode = os.waitstatus_to_exitcode(status)
        if process.returncode != 0:
            log.seek(0)
            raise RuntimeError(f"campaign {' '.join(extra)} with --jobs {jobs} exited {process.returncode}: "
                               f"{log.read()[-2000:].decode(errors='replace')}")
    results = out / "free_vibration"
    records = _run_records(results)
    simulated, disk_bytes = _simulated_s(records), _disk_bytes(results)
    return {
        "jobs": jobs, **load, "runs": len(records), "simulated_s": simulated, "realtime_ratio": simulated / load["wall_s"],
        **_phases(results, launched_at, ended_at), "first_run_extra_s": _first_run_extra_s(records), **_run_costs(records),
        "peak_memory_mb_largest_process": usage.ru_maxrss / 1024,  # parent or one worker (wait4: the maximum, not the sum)
        "disk_mb": disk_bytes / 1e6,
        "disk_bytes_per_simulated_s": disk_bytes / simulated,
    }


def campaign_in_process(jobs: int, workdir: Path) -> dict[str, float]:
    """The same campaign through ``run_campaign`` in this (already warm) process: what every step of a
    multi-step campaign after the first, or a notebook, sees; forked workers inherit the imports."""
    from rtahs.campaign.plan import load_campaign, plan_runs
    from rtahs.campaign.runner import run_campaign

    campaign_plan = load_campaign(CAMPAIGN)
    results = workdir / f"warm{jobs}" / "free_vibration"
    shutil.rmtree(results, ignore_errors=True)  # an empty folder, as campaign_cli
    with machine_load() as load:
        outcome = run_campaign(campaign_plan, plan_runs(campaign_plan), results, progress=False, jobs=jobs)
    if not outcome.complete:
        raise RuntimeError(f"in-process campaign with jobs={jobs} did not complete: {outcome.statuses}")
    simulated = _simulated_s(_run_records(results))
    return {"jobs": jobs, **load, "simulated_s": simulated, "realtime_ratio": simulated / load["wall_s"]}


START_UP_COMMANDS = {"help": ["--help"], "procedures": ["procedures"], "validate": ["validate", str(CAMPAIGN)]}


def _process_times(command: list[str], env: dict[str, str] | None = None) -> dict[str, float]:
    """Wall and CPU (user + system, its children's included) seconds of one fresh process that must
    exit 0, and the load from other processes meanwhile (``machine_load``)."""
    with tempfile.TemporaryFile() as log, machine_load() as load:
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=log, cwd=PROJECT, env=env)
        _, status, _ = os.wait4(process.pid, 0)
        process.returncode = os.waitstatus_to_exitcode(status)  # reaped by wait4: Popen must not wait again
        if process.returncode != 0:
            log.seek(0)
            raise RuntimeError(f"{' '.join(command)} exited {process.returncode}: {log.read()[-2000:].decode(errors='replace')}")
    return load


def cli_start_up(repeats: int) -> dict[str, dict[str, object]]:
    """Wall and CPU time of each start-up command (``START_UP_COMMANDS``) in fresh processes: the
    median of the quiet trials (``quiet_median``), every trial listed."""
    section = {}
    for name, args in START_UP_COMMANDS.items():
        trials = [_process_times([sys.executable, "-m", "rtahs.cli", *args]) for _ in range(repeats)]
        section[name] = quiet_median(trials) | {"cpu_s": quiet_median(trials, "cpu_s")["cpu_s"]}
    return section


def cold_campaign(workdir: Path) -> dict[str, float]:
    """The 108-case campaign with an empty compile cache, ``--jobs 1`` then ``--jobs 2``: wall seconds of each (one trial each)."""
    section: dict[str, float] = {}
    for jobs in (1, 2):
        out = workdir / f"cold{jobs}"
        shutil.rmtree(out, ignore_errors=True)
        env = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"} | {"XDG_CACHE_HOME": str(out / "cache")}
        section[f"jobs{jobs}_wall_s"] = _process_times(campaign_argv(CAMPAIGN, out / "results", jobs), env)["wall_s"]
    section["jobs2_over_jobs1"] = section["jobs2_wall_s"] / section["jobs1_wall_s"]
    return section


def _alternating(measure, workdir: Path, repeats: int) -> dict[str, dict]:
    """``measure(jobs, workdir)`` for jobs 1 and 2, alternately, ``repeats`` times each. Per setting:
    the trial whose wall time is the median of the quiet ones (``quiet_median``: the median itself,
    the quiet and dropped counts, every trial's wall time and load); and the ratio of the medians."""
    trials: dict[int, list[dict]] = {1: [], 2: []}
    for _ in range(repeats):
        for jobs in trials:
            trials[jobs].append(measure(jobs, workdir))
    section = {}
    for jobs, runs in trials.items():
        headline = quiet_median(runs)
        quiet = [r for r in runs if r["other_load_cores"] <= QUIET_LOAD_CORES] or runs
        typical = min(quiet, key=lambda r: abs(r["wall_s"] - headline["wall_s"]))  # its phases and costs
        section[f"jobs{jobs}"] = dict(typical, **headline)
    section["speedup_jobs2_over_jobs1"] = section["jobs1"]["wall_s"] / section["jobs2"]["wall_s"]
    return section


def amdahl_bound(jobs1: dict[str, float]) -> dict[str, float]:
    """About what two processes could at best do for the cold campaign, from its --jobs 1 phases [s]:
    the part a second process does not share (start-up, the first run's extra, which every worker
    pays again, tables and report, exit) and the rest shared perfectly. An estimate, not a bound:
    the report's figures, drawn in parallel with --jobs 2, are counted serial (~0.3 s)."""
    serial = jobs1["startup_s"] + jobs1["first_run_extra_s"] + jobs1["tables_and_report_s"] + jobs1["exit_s"]
    return {"serial_s": serial, "parallel_s": jobs1["wall_s"] - serial,
            "estimated_best_speedup_with_2_jobs": jobs1["wall_s"] / (serial + (jobs1["wall_s"] - serial) / 2)}


def large_campaign(jobs: int, workdir: Path) -> dict[str, float]:
    """The 324-case campaign (``LARGE_CAMPAIGN``) as a user runs it (``campaign_cli``)."""
    return campaign_cli(jobs, workdir, *LARGE_CAMPAIGN, label="large")


def _offers_executor() -> bool:
    """Whether ``rtahs campaign --help`` offers ``--executor`` (issue 13 part 3, written elsewhere)."""
    shown = subprocess.run([sys.executable, "-m", "rtahs.cli", "campaign", "--help"], capture_output=True, text=True, cwd=PROJECT,
                           env=os.environ | {"COLUMNS": "200"}, check=False)
    return "--executor" in shown.stdout


CLUSTER_START = """import time; started = time.perf_counter()
from distributed import Client, LocalCluster
with LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster, Client(cluster):
    print(time.perf_counter() - started)
"""


def dask_campaign(workdir: Path, repeats: int, local_jobs2_wall_s: float) -> dict[str, object]:
    """The 324-case campaign with ``--executor dask --jobs 2`` (a LocalCluster of 2 workers), fresh
    processes: the quiet median, its overhead over local ``--jobs 2`` with and without the cluster's
    own start-up and close (as the campaign itself timed them, ``DaskPool.timing`` in its journal's
    end line; the workers' warm-up stays in, as the local parent's does; a bare LocalCluster's
    start in a fresh process is quoted beside), and whether its results are the bytes of
    ``--jobs 1``. Skipped with a note where the command offers no ``--executor``."""
    if not _offers_executor():
        return {"skipped": "not available: `rtahs campaign --help` offers no --executor"}
    trials = [campaign_cli(2, workdir, *LARGE_CAMPAIGN, "--executor", "dask", label="dask") for _ in range(repeats)]
    for trial in trials:  # the cluster's own start and close, as the campaign timed them (its journal's end line)
        trial["wall_without_cluster_s"] = trial["wall_s"] - trial["dask_start_s"] - trial["dask_close_s"]
    headline = quiet_median(trials)
    without = quiet_median(trials, "wall_without_cluster_s")["wall_without_cluster_s"]
    started = subprocess.run([sys.executable, "-c", CLUSTER_START], capture_output=True, text=True, check=True, cwd=PROJECT)
    return headline | {
        "cluster_start_in_campaign_s": float(np.median([t["dask_start_s"] for t in trials])),
        "cluster_close_in_campaign_s": float(np.median([t["dask_close_s"] for t in trials])),
        "workers_warm_up_s": float(np.median([t["dask_warm_up_s"] for t in trials])),  # counted: local --jobs 2 warms up too
        "cluster_start_bare_s": float(started.stdout.split()[-1]),  # a LocalCluster alone, in a fresh process
        "overhead_over_jobs2": headline["wall_s"] / local_jobs2_wall_s,
        "overhead_over_jobs2_without_cluster_start": without / local_jobs2_wall_s,
        "identical_to_jobs1": not differences(workdir / "largejobs1" / "free_vibration", workdir / "daskjobs2" / "free_vibration"),
    }


def large_study(workdir: Path) -> dict[str, object]:
    """The 10,000-run study (``STUDY``: 10 s runs, ``store: metrics``) with ``--executor dask
    --jobs 2`` (a LocalCluster of 2 workers), a fresh process, report included: the client's peak
    resident memory (its VmHWM read every ``MEMORY_SAMPLE_S`` until it exits; the workers are
    other processes), its wall time and runs' statuses, with the machine's load."""
    out = workdir / "study"
    shutil.rmtree(out, ignore_errors=True)
    peak_mb = 0.0
    with tempfile.TemporaryFile() as log, machine_load() as load:
        process = subprocess.Popen(campaign_argv(STUDY, out, 2, "--executor", "dask"), stdout=subprocess.DEVNULL, stderr=log, cwd=PROJECT)
        while process.poll() is None:
            with contextlib.suppress(OSError, RuntimeError):  # it ended (or became a zombie) since the poll
                peak_mb = max(peak_mb, memory.peak_rss_mb(process.pid))
            time.sleep(MEMORY_SAMPLE_S)
        if process.returncode != 0:
            log.seek(0)
            raise RuntimeError(f"the study exited {process.returncode}: {log.read()[-2000:].decode(errors='replace')}")
    records = _run_records(out / "large_study")
    statuses = {status: sum(r["status"] == status for r in records) for status in sorted({r["status"] for r in records})}
    return {**load, "client_peak_memory_mb": peak_mb, "runs": len(records), "statuses": statuses,
            "simulated_s": _simulated_s(records), "realtime_ratio": _simulated_s(records) / load["wall_s"],
            "disk_mb": _disk_bytes(out) / 1e6, "quiet": load["other_load_cores"] <= QUIET_LOAD_CORES}


def realtime_section(workdir: Path) -> dict[str, object]:
    """``rtahs.realtime_bench.realtime_figures(workdir)`` where that module exists (written elsewhere), else a note."""
    if importlib.util.find_spec("rtahs.realtime_bench") is None:
        return {"skipped": "not available: no module rtahs.realtime_bench"}
    return importlib.import_module("rtahs.realtime_bench").realtime_figures(workdir)


def _target(name: str, value: float, quiet: bool) -> dict[str, object]:
    what, bound, kind = TARGETS[name]
    return {"what": what, "value": value, "target": bound, "met": value <= bound if kind == "max" else value >= bound, "quiet": quiet}


def headline(report: dict) -> dict[str, object]:
    """The issue's figures, each with its target and whether it was met (``TARGETS``), from the
    sections measured; a figure whose section was left out is absent."""
    figures: dict[str, object] = {}
    if "cli_start_up" in report:
        for name, command in (("help_wall_s", "help"), ("validate_wall_s", "validate")):
            measured = report["cli_start_up"][command]
            figures[name] = _target(name, measured["wall_s"], measured["quiet"])
    small, large = report.get("campaign_cli"), report.get("campaign_large")
    if small:
        jobs2 = small["jobs2"]
        figures["campaign108_jobs2_realtime_ratio"] = _target("campaign108_jobs2_realtime_ratio", jobs2["simulated_s"] / jobs2["wall_s"],
                                                              jobs2["quiet"])
    if small and large and "compiled_loop" in report:
        one, many = small["jobs1"], large["jobs1"]
        slope_ms = 1e3 * (many["wall_s"] - one["wall_s"]) / (many["runs"] - one["runs"])
        alone_ms = report["compiled_loop"]["ns_per_tick"] * many["ticks_median_run"] / 1e6  # timed apart, at another moment
        # the kernel as the two campaigns' own runs timed it (the machine's speed drifts between sections)
        loop_ms = float(np.mean([one["kernel_ms_median"], many["kernel_ms_median"]])) if "kernel_ms_median" in many else alone_ms
        figures["per_run_beyond_loop_ms"] = _target("per_run_beyond_loop_ms", slope_ms - loop_ms, one["quiet"] and many["quiet"])
        figures["per_run_beyond_loop_ms"] |= {"slope_ms_per_run": slope_ms, "compiled_loop_ms_per_run": loop_ms,
                                              "compiled_loop_timed_apart_ms_per_run": alone_ms,
                                              "inside_a_run_ms": many["run_ms_median"] - loop_ms,  # the run's own share, runner aside
                                              "in_compiled_loops": (slope_ms - loop_ms) / loop_ms}  # load slows both alike: comparable
    if large:
        figures["campaign324_speedup_jobs2_over_jobs1"] = _target("campaign324_speedup_jobs2_over_jobs1", large["speedup_jobs2_over_jobs1"],
                                                                  large["jobs1"]["quiet"] and large["jobs2"]["quiet"])
    dask = report.get("campaign_dask", {})
    if "overhead_over_jobs2" in dask:
        figures["dask_overhead_over_jobs2"] = _target("dask_overhead_over_jobs2", dask["overhead_over_jobs2_without_cluster_start"],
                                                      dask["quiet"])
    elif dask:
        figures["dask_overhead_over_jobs2"] = dask
    study = report.get("study", {})
    if "client_peak_memory_mb" in study:
        figures["study_client_memory_mb"] = _target("study_client_memory_mb", study["client_peak_memory_mb"], study["quiet"])
        figures["study_client_memory_mb"] |= {"runs": study["runs"], "statuses": study["statuses"]}
    elif study:
        figures["study_client_memory_mb"] = study
    return figures


def _rows(prefix: str, value: object):
    """(dotted name, leaf value) of a nested report; lists of numbers printed as they are."""
    if isinstance(value, dict):
        for key, inner in value.items():
            yield from _rows(f"{prefix}.{key}" if prefix else key, inner)
    else:
        yield prefix, [round(v, 3) for v in value] if isinstance(value, list) else value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=PROJECT / "results" / "bench")
    parser.add_argument("--skip-campaign", action="store_true", help="leave out every campaign")
    parser.add_argument("--skip-large", action="store_true", help="leave out the 324-case campaign (~2-3 min) and the Dask one")
    parser.add_argument("--skip-cold", action="store_true", help="leave out the campaign with an empty compile cache (~1-2 min)")
    parser.add_argument("--skip-memory", action="store_true", help="leave out the peak-memory ratios (~1 min)")
    parser.add_argument("--skip-study", action="store_true", help="leave out the 10,000-run study on a LocalCluster (~1.5 min)")
    parser.add_argument("--repeats", type=int, default=5, help="campaigns per jobs setting, alternating (median of the quiet ones)")
    args = parser.parse_args()
    report: dict[str, object] = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0], "quiet_load_cores": QUIET_LOAD_CORES}}
    report["cli_start_up"] = cli_start_up(3 * args.repeats)
    report["single_run"] = single_run()
    report["single_run_stepped_python_loop"] = single_run(run_stepped, repeats=3)
    report["single_run"]["speedup_over_python_loop"] = (report["single_run"]["realtime_ratio"]
                                                        / report["single_run_stepped_python_loop"]["realtime_ratio"])
    report["tick"] = tick_timing()
    report["compiled_loop"] = compiled_loop()
    if not args.skip_memory:
        report["memory"] = {"run_and_storage": memory.growth(analyse=False),
                            "run_storage_and_analysis": {name: memory.growth(procedure=name) for name in memory.PROBES}}
    workdir = Path(tempfile.mkdtemp(prefix="rtahs-bench-"))
    try:
        if not args.skip_campaign:
            report["campaign_cli"] = _alternating(campaign_cli, workdir, args.repeats)
            report["campaign_cli"]["amdahl"] = amdahl_bound(report["campaign_cli"]["jobs1"])
            report["campaign_cli"]["identical_jobs1_jobs2"] = not differences(workdir / "jobs1" / "free_vibration",
                                                                              workdir / "jobs2" / "free_vibration")
            if not args.skip_large:
                report["campaign_large"] = _alternating(large_campaign, workdir, args.repeats)
                report["campaign_large"]["identical_jobs1_jobs2"] = not differences(workdir / "largejobs1" / "free_vibration",
                                                                                    workdir / "largejobs2" / "free_vibration")
                report["campaign_dask"] = dask_campaign(workdir, args.repeats, report["campaign_large"]["jobs2"]["wall_s"])
            if not args.skip_study:
                report["study"] = large_study(workdir) if _offers_executor() else {"skipped": "not available: no --executor"}
            if not args.skip_cold:
                report["campaign_cold_cache"] = cold_campaign(workdir)
            campaign_in_process(1, workdir)  # warm this process up: imports, compiled code, plotting
            report["campaign_in_process"] = _alternating(campaign_in_process, workdir, args.repeats)
        report["realtime"] = realtime_section(workdir)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    report = {"headline": headline(report), **report}
    write_json(args.out / "bench.json", report)
    print(f"{'measure':64s} value")
    for name, value in _rows("", report):
        print(f"{name:64s} {value:.4g}" if isinstance(value, float) else f"{name:64s} {value}")
    print(f"written {args.out / 'bench.json'}")


if __name__ == "__main__":
    main()
