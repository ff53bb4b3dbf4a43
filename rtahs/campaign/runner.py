"""Run a planned campaign into its results folder, one run at a time, keeping what finished.

For each run: prepare -> build the rig -> ``execute`` -> ``timeseries.parquet`` -> analyze (from
the stored file) -> per-run tables -> ``run.json``, written last so that its presence with status
``finished`` marks a run a resumed campaign skips. A Python exception inside a run marks that run
``failed`` (an ``aborted`` run, stopped by a safety trip, stays aborted) and the campaign goes on.
After each step ``runs.parquet`` and the summaries are rebuilt from stored data; at the end the
report is built if ``rtahs.report`` provides ``build_report``.

Ctrl-C is caught around each run: the run in flight is dropped (no run.json), the tables are
rebuilt from what finished and the result says ``interrupted`` (exit 130).
"""

from __future__ import annotations

import importlib.metadata
import itertools
import multiprocessing
import platform
import shutil
import subprocess
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numba
import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

import rtahs
from rtahs.campaign.plan import Campaign, Run, resolved_document
from rtahs.campaign.store import read_json, read_timeseries, write_json, write_timeseries, write_yaml
from rtahs.campaign.tables import CAMPAIGN_YAML, RUN_JSON, TIMESERIES, rebuild, run_dir, write_run_tables
from rtahs.config import RigConfig
from rtahs.execution import execute
from rtahs.procedures import registry
from rtahs.recording import Recording
from rtahs.rig.base import Rig
from rtahs.rig.conventional import ConventionalRig
from rtahs.rig.simulated import SimulatedRig

EXIT_OK, EXIT_FAILED, EXIT_INTERRUPTED = 0, 1, 130
RIGS: dict[str, Callable[[RigConfig, float], Rig]] = {"simulated": SimulatedRig, "conventional": ConventionalRig}


@dataclass
class CampaignResult:
    """How a campaign run ended: each run's status, any summary/report problem, interruption."""

    out_dir: Path
    statuses: dict[str, str] = field(default_factory=dict)  # run_id -> finished | aborted | failed
    skipped: int = 0  # finished runs found and kept (resume)
    problems: list[str] = field(default_factory=list)
    interrupted: bool = False

    @property
    def exit_code(self) -> int:
        """0 all runs finished, 1 some failed or aborted (or a summary failed), 130 interrupted."""
        if self.interrupted:
            return EXIT_INTERRUPTED
        if self.problems or any(s != "finished" for s in self.statuses.values()):
            return EXIT_FAILED
        return EXIT_OK


def build_rig(config: RigConfig, dt_s: float) -> Rig:
    """The rig backend of ``config.kind``, ticking every ``dt_s``."""
    return RIGS[config.kind](config, dt_s)


def git_revision(directory: Path) -> str | None:
    """``git rev-parse HEAD`` in ``directory``, or None when git or the repository is not there."""
    try:
        done = subprocess.run(["git", "rev-parse", "HEAD"], cwd=directory, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return (done.stdout.strip() or None) if done.returncode == 0 else None


def environment() -> dict[str, Any]:
    """Versions and git revision recorded in every run.json."""
    return {
        "rtahs": importlib.metadata.version("rtahs"), "python": platform.python_version(),
        "numpy": np.__version__, "numba": numba.__version__,
        "git_revision": git_revision(Path(rtahs.__file__).resolve().parent.parent),
    }


def is_finished(directory: Path) -> bool:
    path = directory / RUN_JSON
    return path.is_file() and read_json(path).get("status") == "finished"


def execute_run(run: Run, directory: Path, *, realtime: bool, versions: dict[str, Any]) -> dict[str, Any]:
    """Run, store and analyze one run; returns its run.json record (written last)."""
    (directory / RUN_JSON).unlink(missing_ok=True)
    procedure = registry.PROCEDURES[run.procedure]
    started = time.perf_counter()
    record: dict[str, Any] = {
        "run_id": run.run_id, "step": run.step, "index": run.index, "procedure": run.procedure,
        "status": "failed", "reason": "", "trip_rule": "", "seed": run.seed, "grid": run.grid,
        "params": run.params.model_dump(mode="json"), "rig": run.rig.model_dump(mode="json"),
        "controller": run.controller.model_dump(mode="json"), "metrics": {}, "tables": [],
        "simulated_s": 0.0, "timing": {},
    }
    stage = "run"
    try:
        plan = procedure.prepare(run.params, run.rig, run.controller)
        outcome = execute(plan, build_rig(run.rig, run.controller.dt_s), run.controller, run.seed, realtime=realtime)
        write_timeseries(directory / TIMESERIES, Recording.from_outcome(outcome, plan.metadata))
        record.update(status=outcome.status, reason=outcome.reason, trip_rule=outcome.trip_rule,
                      simulated_s=outcome.record.shape[0] * outcome.dt_s, timing=dict(outcome.timing))
        stage = "analysis"
        analysis = procedure.analyze(read_timeseries(directory / TIMESERIES), run.params)
        record["tables"] = write_run_tables(directory, analysis.tables)
        record["metrics"] = analysis.metrics
    except Exception as exc:  # one run's bug must not stop the campaign: record it, go on
        record["error"] = traceback.format_exc()
        if record["status"] != "aborted":
            record.update(status="failed", reason=f"{stage} failed: {type(exc).__name__}: {' '.join(str(exc).split())}")
    record["timing"]["run_wall_s"] = time.perf_counter() - started
    record["versions"] = versions
    write_json(directory / RUN_JSON, record)
    return record


PARALLEL_RIGS = ("simulated", "conventional")  # rigs a process can own; hardware is exclusive


def run_campaign(campaign: Campaign, runs: Sequence[Run], out_dir: Path, *, resume: bool = True,
                 realtime: bool = False, progress: bool = True, jobs: int = 1) -> CampaignResult:
    """Run ``runs`` of ``campaign`` into ``out_dir`` (the campaign's results folder).

    ``resume`` keeps finished runs found there; otherwise the folder is deleted first. ``jobs`` > 1
    runs a step's runs in that many processes (forked before the progress bar starts, so they
    share the compiled code); only simulated rigs, and never in real time. Each run writes only its
    own folder and the tables are rebuilt in run order, so the results are byte-identical to
    ``jobs=1``.
    """
    if not resume and out_dir.exists():
        shutil.rmtree(out_dir)
    write_yaml(out_dir / CAMPAIGN_YAML, resolved_document(campaign))
    result = CampaignResult(out_dir)
    console = Console(highlight=False)
    versions = environment()
    if realtime or any(run.rig.kind not in PARALLEL_RIGS for run in runs):
        jobs = 1
    pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) if jobs > 1 else None
    done: list[str] = []
    rate = {"simulated_s": 0.0, "wall_s": 0.0}
    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
                   TimeElapsedColumn(), console=console) if progress else None

    def finished_one(run: Run, record: dict[str, Any] | None) -> None:
        if record is None:
            result.statuses[run.run_id] = "finished"
            result.skipped += 1
        else:
            result.statuses[run.run_id] = record["status"]
            rate["simulated_s"] += record["simulated_s"]
            rate["wall_s"] += record["timing"]["run_wall_s"]
            if record["status"] != "finished":
                console.print(f"{run.step} [{run.index}] {run.run_id} {record['status']}: {record['reason']}", markup=False, soft_wrap=True)
        if bar:
            speed = f"{rate['simulated_s'] / rate['wall_s'] * jobs:,.0f} sim-s/s" if rate["wall_s"] > 0 else ""
            bar.update(task, advance=1, description=f"{run.step} [{run.index}] {run.run_id}", rate=speed)

    try:
        with bar or nullcontext():
            task = bar.add_task("runs", total=len(runs), rate="") if bar else None
            for _, step_iter in itertools.groupby(runs, key=lambda r: r.step):
                step_runs = list(step_iter)
                todo = [run for run in step_runs if not (resume and is_finished(run_dir(out_dir, run.run_id)))]
                for run in step_runs:
                    if run not in todo:
                        finished_one(run, None)
                try:
                    if pool is None:
                        for run in todo:
                            finished_one(run, execute_run(run, run_dir(out_dir, run.run_id), realtime=realtime, versions=versions))
                    else:
                        futures = {pool.submit(execute_run, run, run_dir(out_dir, run.run_id), realtime=False, versions=versions): run for run in todo}
                        for future in as_completed(futures):
                            finished_one(futures[future], future.result())
                except KeyboardInterrupt:
                    result.interrupted = True
                done += [run.run_id for run in step_runs if run.run_id in result.statuses]
                result.problems = rebuild(out_dir, done, campaign.spec.reference)
                if result.interrupted:
                    break
    finally:
        if pool is not None:
            pool.shutdown(wait=not result.interrupted, cancel_futures=True)
    if not result.interrupted:
        result.problems += _build_report(out_dir)
    for problem in result.problems:
        console.print(problem, markup=False, soft_wrap=True)
    return result


def _build_report(out_dir: Path) -> list[str]:
    """Build the report if ``rtahs.report.build_report`` exists; its failure as one line."""
    try:
        from rtahs.report import build_report
    except ImportError:
        return []
    try:
        build_report(out_dir)
    except Exception as exc:  # the runs are stored; a report bug is reported, not fatal
        return [f"report failed: {type(exc).__name__}: {' '.join(str(exc).split())}"]
    return []
