"""What a campaign session shows: the progress bar's run labels, the compile notice, and the status
tables it ends with (counts per step, and the runs that did not finish), made to fit 80 columns."""

from __future__ import annotations

import itertools
import os
from pathlib import Path

from rich import box
from rich.table import Table
from rich.text import Text

from rtahs.campaign.plan import Run, varied_text
from rtahs.campaign.result import NOT_RUN, STOPPED_FAILURES, STOPPED_INTERRUPTED, CampaignResult
from rtahs.results.journal import ABORTED, FAILED, FINISHED, INTERRUPTED


COMPILING = ("compiling the controller and the rig for this version of rtahs (once: about 10-40 s; later runs load it "
             "from the cache)")


def compile_cache_empty() -> bool:
    """Whether numba's cache (``NUMBA_CACHE_DIR``, set by ``rtahs/__init__.py``) holds no compiled
    function yet: the first run will compile the kernels."""
    setting = os.environ.get("NUMBA_CACHE_DIR")
    if not setting:
        return False  # numba's own cache beside the sources: not ours to judge
    folder = Path(setting)
    return not folder.is_dir() or next(folder.rglob("*.nbi"), None) is None


def run_label(run: Run) -> str:
    """A run as the progress bar names it: its step and what the step varies (``free mass_kg=20.0``), not its hash."""
    return f"{run.step} {varied_text(run, ' ')}".rstrip()


STATUS_COLUMNS = (FINISHED, ABORTED, FAILED, INTERRUPTED, NOT_RUN)


def status_tables(result: CampaignResult, title: str = "") -> list[Table]:
    """Counts per step (and in all), then one row per run that did not finish, with its reason.

    Made to fit 80 columns: no vertical rules, and a status column only when some run has that
    status (``finished`` always)."""
    steps: dict[str, list[Run]] = {}
    for run in result.runs:
        steps.setdefault(run.step, []).append(run)
    seen = set(result.statuses.get(r.run_id, NOT_RUN) for r in result.runs) | {FINISHED}
    shown = [status for status in STATUS_COLUMNS if status in seen]
    counts = Table(title=f"{title} status" if title else "status", title_justify="left", box=box.SIMPLE_HEAD)
    counts.add_column("step", overflow="fold")  # a long step name wraps; the counts never do
    for column in ("runs", *shown, "kept"):
        counts.add_column(column, justify="right", no_wrap=True)

    def row(name: str, runs: list[Run]) -> list[str]:
        statuses = [result.statuses.get(r.run_id, NOT_RUN) for r in runs]
        return [name, str(len(runs)), *(str(statuses.count(s)) for s in shown), str(sum(r.run_id in result.kept for r in runs))]

    for name, runs in steps.items():
        counts.add_row(*row(name, runs))
    if len(steps) > 1:
        counts.add_row(*row("all", result.runs), style="bold")  # step names match [a-z0-9_]+: no markup
    tables = [counts]
    ended = [run for run in result.runs if result.statuses.get(run.run_id, NOT_RUN) not in (FINISHED, NOT_RUN)]
    not_run = [run for run in result.runs if result.statuses.get(run.run_id, NOT_RUN) == NOT_RUN]
    if ended or not_run:
        detail = Table(title="runs that did not finish", title_justify="left", box=box.SIMPLE_HEAD)
        for column in ("step", "#", "run_id", "status", "reason"):
            detail.add_column(column, overflow="fold")
        for run in ended:
            detail.add_row(run.step, str(run.index), run.run_id, result.statuses[run.run_id], Text(result.reasons.get(run.run_id, "")))
        for step, runs in itertools.groupby(not_run, key=lambda r: r.step):  # one row per step: there may be hundreds
            runs = list(runs)
            which = runs[0].run_id if len(runs) == 1 else f"{len(runs)} runs"
            indices = str(runs[0].index) if len(runs) == 1 else _ranges([r.index for r in runs])
            detail.add_row(step, indices, which, NOT_RUN, _not_run_reason(result))
        tables.append(detail)
    return tables


def _ranges(indices: list[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``0-2,5``."""
    parts = []
    for _, group in itertools.groupby(enumerate(indices), key=lambda p: p[1] - p[0]):
        values = [v for _, v in group]
        parts.append(str(values[0]) if len(values) == 1 else f"{values[0]}-{values[-1]}")
    return ",".join(parts)


def _not_run_reason(result: CampaignResult) -> str:
    return {STOPPED_INTERRUPTED: "the campaign was interrupted first",
            STOPPED_FAILURES: "the failure limit stopped the campaign first"}.get(result.stopped, "")
