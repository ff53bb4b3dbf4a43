"""A campaign whose later steps take results of earlier ones, run as consecutive sessions.

``campaign.plan.plan_campaign`` plans what it can: every run up to the first step that takes a
value (``{from: step.metric}``) no stored result gives yet. ``run_in_stages`` runs those
(``runner.run_campaign``, one session), plans again with what the session stored, and runs the
next ones, until every step is planned or a session did not finish every run it was given (a
failure, an interrupt: the waiting steps are then not run, ``Planned.waiting`` says why). A
campaign without such values is one session, as before.

A stored result counts only when its run would be kept by a resumed session (finished, intact,
same code: ``actions.plan_actions``), so that a value is never taken from a run that is about to
run again.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from rtahs.campaign.actions import KEEP, plan_actions
from rtahs.campaign.plan import Campaign, Planned, Result, Run, nothing_stored, plan_campaign
from rtahs.campaign.result import CampaignResult
from rtahs.campaign.runner import run_campaign
from rtahs.results.journal import FINISHED
from rtahs.results.layout import RUN_JSON, run_dir
from rtahs.results.store import read_json


def stored_results(out_dir: Path) -> Callable[[Run], Result]:
    """The stored result of a run in ``out_dir``: its run.json's metrics if a resumed session would
    keep it, else why not (``run (new inputs)``, ``run (unfinished: failed)``, ...)."""

    def result(run: Run) -> Result:
        action = plan_actions(out_dir, [run])[0]
        if action.kind != KEEP:
            return Result(None, str(action))
        return Result(dict(read_json(run_dir(out_dir, run.run_id) / RUN_JSON)["metrics"]))

    return result


def plan_stored(campaign: Campaign, out_dir: Path, *, resume: bool = True) -> Planned:
    """The campaign planned with the results stored in ``out_dir`` (none with ``resume=False``,
    ``--fresh``: they are deleted first)."""
    return plan_campaign(campaign, stored_results(out_dir) if resume else nothing_stored)


def run_in_stages(campaign: Campaign, planned: Planned, out_dir: Path, *, resume: bool = True,
                  **options: Any) -> tuple[CampaignResult, Planned]:
    """Run ``planned`` (``plan_stored``) into ``out_dir``, then what waited for its results, and
    so on; ``options`` are ``run_campaign``'s. Returns the sessions' result, merged (the last
    session's, with what the earlier ones ran counted as run, not kept), and the last plan (its
    ``waiting`` holds what was not run)."""
    result = run_campaign(campaign, planned.runs, out_dir, resume=resume, **options)
    while planned.waiting and not result.stopped:
        again = plan_stored(campaign, out_dir)
        if len(again.runs) == len(planned.runs):  # nothing more could be planned: what waits, and why now
            return result, again
        if not result.every_run_done:  # a next session would run them again
            first = planned.waiting[0].step
            return result, replace(planned, why={first: [f"an earlier run did not finish ({result.count(FINISHED)} of "
                                                        f"{len(result.statuses)} did); resume to run it, then this step"]})
        planned = again
        result = _merged(result, run_campaign(campaign, planned.runs, out_dir, resume=True, **options))
    return result, planned


def _merged(earlier: CampaignResult, later: CampaignResult) -> CampaignResult:
    """``later`` with the runs ``earlier`` ran (not kept) no longer counted as kept by ``later``."""
    ran = {run_id for run_id in earlier.statuses if run_id not in earlier.kept}
    later.kept -= ran
    later.reanalysed |= earlier.reanalysed
    return later
