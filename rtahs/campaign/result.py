"""How a campaign session ended (``CampaignResult``): each run's status, and why it stopped early."""

from __future__ import annotations

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


from rtahs.campaign.actions import StaleRun
from rtahs.campaign.plan import Run
from rtahs.procedures.registry import ended_as_designed
from rtahs.exits import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK
from rtahs.results.journal import FINISHED


NOT_RUN = "not run"


STOPPED_INTERRUPTED, STOPPED_FAILURES = "interrupted", "failures"


@dataclass
class CampaignResult:
    """How a session ended: each planned run's status and reason, problems, why it stopped early."""

    out_dir: Path
    runs: list[Run] = field(default_factory=list)
    statuses: dict[str, str] = field(default_factory=dict)  # run_id -> finished | aborted | failed | interrupted | not run
    reasons: dict[str, str] = field(default_factory=dict)  # run_id -> reason (non-finished runs of this session)
    kept: set[str] = field(default_factory=set)  # finished runs found and kept (resume)
    reanalysed: set[str] = field(default_factory=set)  # stored runs analysed again, nothing simulated (analysis code changed)
    problems: list[str] = field(default_factory=list)  # summary or report failures, one line each
    stale: list[StaleRun] = field(default_factory=list)
    stopped: str = ""  # "" (every run attempted), "interrupted" (Ctrl-C, SIGTERM) or "failures" (max_failures reached)
    stopped_by: str = ""  # the signal that interrupted the session: "Ctrl-C" or "SIGTERM"

    @property
    def skipped(self) -> int:
        return len(self.kept)

    @property
    def interrupted(self) -> bool:
        return self.stopped == STOPPED_INTERRUPTED

    @property
    def every_run_done(self) -> bool:
        """Every run finished, or ended in a trip its procedure counts as a result: a resumed
        session would keep them all."""
        procedures = {run.run_id: run.procedure for run in self.runs}
        return all(s == FINISHED or (run_id in procedures and ended_as_designed(procedures[run_id], s))
                   for run_id, s in self.statuses.items())

    @property
    def complete(self) -> bool:
        """Every run done (``every_run_done``) and nothing failed: a re-run would keep everything."""
        return not self.stopped and not self.problems and self.every_run_done

    def count(self, status: str) -> int:
        return sum(1 for s in self.statuses.values() if s == status)

    @property
    def exit_code(self) -> int:
        """130 interrupted; 1 some run failed, aborted or did not run, or a summary failed; 0 otherwise."""
        if self.interrupted:
            return EXIT_INTERRUPTED
        return EXIT_OK if self.complete else EXIT_FAILED
