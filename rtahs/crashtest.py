"""Crash test (``make crash-test``): a campaign killed with SIGKILL at random moments, then resumed.

Issue 4's check, runnable by anyone: the campaign (default the 108-case free vibration) is first
run once uninterrupted into ``<work>/reference``. Then, ``--trials`` times, it is started afresh
as its own process group, and parent and workers are killed together with SIGKILL -- as a power
cut or the OOM killer would -- at a moment drawn by ``numpy.random.default_rng(--seed)``: once
the journal shows k finished runs (k uniform from 0 to all of them: with all finished the kill
lands in the tables or the report), plus a delay uniform in 0-100 ms (a run takes ~35 ms per
worker on the bench machine). Timing the kill by the journal, not the clock, puts every kill
inside the campaign however busy the machine is. After each kill:

* no file may be half-written (``rtahs.campaign.compare.unreadable``: every Parquet, JSON, YAML
  and CSV parses, PNGs and HTML are whole; a torn last journal line and ``.*.tmp`` leftovers are
  allowed, and counted);
* re-running the same command resumes it to exit 0, and the folder then holds the same bytes as
  the reference: ``summary/``, ``runs.parquet``, every run's Parquet, tables, run.json (clock
  fields aside) and the report (``rtahs.campaign.compare.differences``).

Leave the source tree alone while it runs: ``run.json`` records whether the tree was dirty, so an
edit between the reference and a resumption shows up as ``run.json (git)`` differences.

Writes ``<out>/crash_test.json`` (one record per trial) and prints a line per trial; exits 1 if
any trial failed (a trial whose campaign ended before its kill tested nothing: it is reported,
neither passed nor failed). The record says how many runs had finished when each kill landed.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from rtahs.campaign.compare import differences, unreadable
from rtahs.cli import campaign_argv
from rtahs.results.journal import FINISHED, last_states, read_journal
from rtahs.results.layout import JOURNAL
from rtahs.results.store import write_json

PROJECT = Path(__file__).resolve().parent.parent


@dataclass
class Trial:
    """One kill and its resumption."""

    kill_at_finished: int  # the kill waits for this many finished runs in the journal ...
    kill_delay_s: float  # ... and then this long
    finished_at_kill: int = 0  # runs the journal called finished when the kill landed
    exited_before_kill: bool = False  # the campaign was already done: the trial tested nothing
    temporaries: int = 0  # .*.tmp files the kill left (removed by the resume)
    unreadable: list[str] = field(default_factory=list)
    resume_exit: int | None = None
    differences: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """Killed inside the campaign, nothing half-written, resumed to the reference's bytes."""
        return not self.exited_before_kill and not self.unreadable and self.resume_exit == 0 and not self.differences


def run_to_end(command: list[str], cwd: Path) -> tuple[int, float]:
    """Exit code and wall time of ``command`` run to its end."""
    started = time.perf_counter()
    completed = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    return completed.returncode, time.perf_counter() - started


def _finished(journal: Path) -> int | None:
    """Finished-run lines in the journal so far (None before it exists); cheap enough to poll."""
    try:
        return journal.read_bytes().count(b'"state": "finished"')
    except FileNotFoundError:
        return None


def _reached(journal: Path, finished: int) -> bool:
    """The journal exists and shows at least ``finished`` finished runs."""
    seen = _finished(journal)
    return seen is not None and seen >= finished


def kill_trial(command: list[str], cwd: Path, results: Path, reference: Path, kill_at_finished: int, kill_delay_s: float) -> Trial:
    """Start ``command``; once its journal shows ``kill_at_finished`` finished runs, wait
    ``kill_delay_s`` and SIGKILL its process group; check, resume, compare."""
    trial = Trial(kill_at_finished, kill_delay_s)
    process = subprocess.Popen(command, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    while process.poll() is None and not _reached(results / JOURNAL, kill_at_finished):
        time.sleep(0.002)
    time.sleep(kill_delay_s)
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    else:
        trial.exited_before_kill = True
    if results.is_dir():
        states = last_states(read_journal(results / JOURNAL))
        trial.finished_at_kill = sum(1 for entry in states.values() if entry["state"] == FINISHED)
        trial.temporaries = sum(1 for p in results.rglob(".*.tmp"))
        trial.unreadable = unreadable(results)
    trial.resume_exit, _ = run_to_end(command, cwd)
    if trial.resume_exit == 0:
        trial.differences = differences(results, reference)
    return trial


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--campaign", type=Path, default=PROJECT / "campaigns" / "free_vibration.yaml")
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=1, help="fixes the kill moments")
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help="passed to the campaign")
    parser.add_argument("--out", type=Path, default=PROJECT / "results" / "crash_test")
    parser.add_argument("--work", type=Path, default=None, help="scratch folder (default: a temporary one, removed)")
    args = parser.parse_args(argv)
    extra = [item for pair in (("--set", s) for s in args.sets) for item in pair]
    work = args.work or Path(tempfile.mkdtemp(prefix="rtahs-crash-"))
    name = args.campaign.stem
    try:
        shutil.rmtree(work / "reference", ignore_errors=True)
        code, reference_s = run_to_end(campaign_argv(args.campaign, work / "reference", args.jobs, *extra), PROJECT)
        if code != 0:
            print(f"the uninterrupted reference campaign exited {code}", file=sys.stderr)
            return 1
        n_runs = _finished(work / "reference" / name / JOURNAL) or 0
        print(f"reference: {name}, {n_runs} runs in {reference_s:.1f} s (--jobs {args.jobs})")
        rng = np.random.default_rng(args.seed)
        trials = []
        for k in range(args.trials):
            out = work / f"trial{k}"
            shutil.rmtree(out, ignore_errors=True)
            trial = kill_trial(campaign_argv(args.campaign, out, args.jobs, *extra), PROJECT, out / name, work / "reference" / name,
                               int(rng.integers(0, n_runs + 1)), float(rng.uniform(0.0, 0.1)))
            trials.append(trial)
            print(f"trial {k}: killed {1e3 * trial.kill_delay_s:.0f} ms after {trial.kill_at_finished} finished runs, with "
                  f"{trial.finished_at_kill} runs finished, "
                  f"{trial.temporaries} temporaries, {len(trial.unreadable)} unreadable files; resume exit {trial.resume_exit}, "
                  f"{len(trial.differences)} files differ from the reference: "
                  + ("not killed (the campaign had ended first)" if trial.exited_before_kill else "ok" if trial.passed else "FAILED"))
            for problem in trial.unreadable + trial.differences:
                print(f"    {problem}")
        write_json(args.out / "crash_test.json", {"campaign": str(args.campaign), "jobs": args.jobs, "seed": args.seed, "sets": args.sets,
                                                  "reference_wall_s": reference_s, "runs": n_runs,
                                                  "trials": [asdict(t) | {"passed": t.passed} for t in trials]})
        passed = sum(t.passed for t in trials)
        untested = sum(t.exited_before_kill for t in trials)
        print(f"{passed} of {len(trials)} trials passed" + (f" ({untested} not killed: the campaign ended first)" if untested else "")
              + f"; written {args.out / 'crash_test.json'}")
        failed = [t for t in trials if not t.passed and not t.exited_before_kill]
        return 1 if failed or not passed else 0
    finally:
        if args.work is None:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
