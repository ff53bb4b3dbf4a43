"""Speed benchmark (``make bench``): ratios, not absolute times, on this machine.

Measures, each as simulated seconds per wall second where that applies:

* one 60 s free-vibration run in the compiled free run (median of repeats), against the simplest
  honest alternative measured in the same process: the same run stepped tick by tick from a
  Python loop through the Rig protocol (``run_stepped``, what a hardware rig needs);
* the controller tick alone, called from Python once per tick (p50/p99/max in microseconds), and
  a whole stepped loop tick (read + tick + command);
* peak memory (VmHWM, fresh processes: ``rtahs.memory``) of a 3600 s free-vibration run against a
  60 s one, as a ratio: run and storage alone (the time series streamed), and with the analysis;
* the 108-case free-vibration campaign, storage and report included, with ``--jobs 1`` and
  ``--jobs 2``, alternately ``--repeats`` times each (the median is reported, every trial listed):
  - as a user runs it, a fresh ``rtahs campaign`` process each time: wall time, simulated-time
    ratio, where the time went (start-up, runs, tables and report, exit: from the journal), peak
    memory, bytes on disk, and whether the two give the same bytes;
  - through ``run_campaign`` in this already warm process (imports, compiled code and plotting
    loaded; forked workers inherit them), as each step of a multi-step campaign after the first
    sees it: the part of the work that ``--jobs`` can share.

* the command line's start-up: wall and CPU time of fresh ``rtahs --help``, ``rtahs procedures``
  and ``rtahs validate campaigns/free_vibration.yaml`` processes (median of ``--repeats`` x 3);
* the same campaign cold, with an empty compile cache (a temporary ``XDG_CACHE_HOME``), with
  ``--jobs 1`` and ``--jobs 2``: the first run compiles the kernels once, in the parent before
  the workers are forked, so ``--jobs 2`` is not slower (``--skip-cold`` leaves it out).

Writes ``<out>/bench.json`` and prints a table. Never run from the tests: machines here are noisy.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import numpy as np

from rtahs import memory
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
    end = next(t for t, e in zip(stamp, entries) if e.get("event") == "end")
    return {"startup_s": begin - launched_at, "runs_s": last_run - begin, "tables_and_report_s": end - last_run,
            "exit_s": ended_at - end}


def campaign_cli(jobs: int, workdir: Path) -> dict[str, float]:
    """The 108-case campaign as a user runs it: a fresh ``rtahs campaign`` process, report included,
    into an empty results folder (the previous trial's is deleted first, outside the timing)."""
    out = workdir / f"jobs{jobs}"
    shutil.rmtree(out, ignore_errors=True)
    command = campaign_argv(CAMPAIGN, out, jobs)
    launched_at = time.time()
    started = time.perf_counter()
    with tempfile.TemporaryFile() as log:
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=log, cwd=PROJECT)
        _, status, usage = os.wait4(process.pid, 0)  # this process's own peak memory, its workers' included
        wall = time.perf_counter() - started
        ended_at = time.time()
        process.returncode = os.waitstatus_to_exitcode(status)
        if process.returncode != 0:
            log.seek(0)
            raise RuntimeError(f"campaign with --jobs {jobs} exited {process.returncode}: {log.read()[-2000:].decode(errors='replace')}")
    results = out / "free_vibration"
    records = _run_records(results)
    simulated, disk_bytes = _simulated_s(records), _disk_bytes(results)
    return {
        "jobs": jobs, "wall_s": wall, "simulated_s": simulated, "realtime_ratio": simulated / wall,
        **_phases(results, launched_at, ended_at), "first_run_extra_s": _first_run_extra_s(records),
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
    started = time.perf_counter()
    outcome = run_campaign(campaign_plan, plan_runs(campaign_plan), results, progress=False, jobs=jobs)
    wall = time.perf_counter() - started
    if not outcome.complete:
        raise RuntimeError(f"in-process campaign with jobs={jobs} did not complete: {outcome.statuses}")
    simulated = _simulated_s(_run_records(results))
    return {"jobs": jobs, "wall_s": wall, "simulated_s": simulated, "realtime_ratio": simulated / wall}


START_UP_COMMANDS = {"help": ["--help"], "procedures": ["procedures"], "validate": ["validate", str(CAMPAIGN)]}


def _process_times(command: list[str], env: dict[str, str] | None = None) -> dict[str, float]:
    """Wall and CPU (user + system, its children's included) seconds of one fresh process that must exit 0."""
    with tempfile.TemporaryFile() as log:
        started = time.perf_counter()
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=log, cwd=PROJECT, env=env)
        _, status, usage = os.wait4(process.pid, 0)
        wall = time.perf_counter() - started
        process.returncode = os.waitstatus_to_exitcode(status)  # reaped by wait4: Popen must not wait again
        if process.returncode != 0:
            log.seek(0)
            raise RuntimeError(f"{' '.join(command)} exited {process.returncode}: {log.read()[-2000:].decode(errors='replace')}")
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime}


def cli_start_up(repeats: int) -> dict[str, dict[str, float]]:
    """Median wall and CPU time of each start-up command (``START_UP_COMMANDS``) in fresh processes, every wall time listed."""
    section = {}
    for name, args in START_UP_COMMANDS.items():
        trials = [_process_times([sys.executable, "-m", "rtahs.cli", *args]) for _ in range(repeats)]
        section[name] = {"wall_s": float(np.median([t["wall_s"] for t in trials])), "cpu_s": float(np.median([t["cpu_s"] for t in trials])),
                         "wall_s_trials": [t["wall_s"] for t in trials]}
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
    """``measure(jobs, workdir)`` for jobs 1 and 2, alternately, ``repeats`` times each; the run with
    the median wall time of each, every wall time, and the ratio of the medians."""
    trials: dict[int, list[dict]] = {1: [], 2: []}
    for _ in range(repeats):
        for jobs in trials:
            trials[jobs].append(measure(jobs, workdir))
    section = {}
    for jobs, runs in trials.items():
        median = sorted(runs, key=lambda r: r["wall_s"])[len(runs) // 2]
        section[f"jobs{jobs}"] = dict(median, wall_s_trials=[r["wall_s"] for r in runs])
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


def _rows(prefix: str, value: object):
    """(dotted name, leaf value) of a nested report; lists of numbers printed as they are."""
    if isinstance(value, dict):
        for key, inner in value.items():
            yield from _rows(f"{prefix}.{key}" if prefix else key, inner)
    else:
        yield prefix, [round(v, 3) for v in value] if isinstance(value, list) else value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=PROJECT / "results" / "bench")
    parser.add_argument("--skip-campaign", action="store_true")
    parser.add_argument("--skip-cold", action="store_true", help="leave out the campaign with an empty compile cache (~1-2 min)")
    parser.add_argument("--repeats", type=int, default=5, help="campaigns per jobs setting, alternating (median reported)")
    args = parser.parse_args()
    report: dict[str, object] = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]}}
    report["single_run"] = single_run()
    report["single_run_stepped_python_loop"] = single_run(run_stepped, repeats=3)
    report["single_run"]["speedup_over_python_loop"] = (report["single_run"]["realtime_ratio"]
                                                        / report["single_run_stepped_python_loop"]["realtime_ratio"])
    report["tick"] = tick_timing()
    report["memory"] = {"run_and_storage": memory.growth(analyse=False),
                        "run_storage_and_analysis": {name: memory.growth(procedure=name) for name in memory.PROBES}}
    report["cli_start_up"] = cli_start_up(3 * args.repeats)
    if not args.skip_campaign:
        workdir = Path(tempfile.mkdtemp(prefix="rtahs-bench-"))
        try:
            report["campaign_cli"] = _alternating(campaign_cli, workdir, args.repeats)
            report["campaign_cli"]["amdahl"] = amdahl_bound(report["campaign_cli"]["jobs1"])
            report["campaign_cli"]["identical_jobs1_jobs2"] = not differences(workdir / "jobs1" / "free_vibration",
                                                                              workdir / "jobs2" / "free_vibration")
            if not args.skip_cold:
                report["campaign_cold_cache"] = cold_campaign(workdir)
            campaign_in_process(1, workdir)  # warm this process up: imports, compiled code, plotting
            report["campaign_in_process"] = _alternating(campaign_in_process, workdir, args.repeats)
        finally:
            shutil.rmtree(workdir, ignore_errors=True)
    write_json(args.out / "bench.json", report)
    print(f"{'measure':56s} value")
    for name, value in _rows("", report):
        print(f"{name:56s} {value:.4g}" if isinstance(value, float) else f"{name:56s} {value}")
    print(f"written {args.out / 'bench.json'}")


if __name__ == "__main__":
    main()
