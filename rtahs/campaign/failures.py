"""The failure policy of a session: after ``max_failures`` failed or aborted runs no further run starts."""

from __future__ import annotations

from dataclasses import dataclass

from rtahs.results.journal import ABORTED, FAILED


@dataclass
class FailureLimit:
    """Counts the runs of one session that failed or were aborted against ``max_failures``
    (None: never stop; ``--fail-fast`` is 1)."""

    max_failures: int | None
    failures: int = 0
    reached: bool = False

    def count(self, status: str, by_design: bool = False) -> bool:
        """Count a run that ended with ``status``; True when this run reaches the limit (once). A
        run that ended as its procedure designs (``by_design``: a flutter run's trip) is not counted."""
        if status not in (FAILED, ABORTED) or by_design:
            return False
        self.failures += 1
        if self.max_failures is None or self.failures < self.max_failures or self.reached:
            return False
        self.reached = True
        return True

    @property
    def flag(self) -> str:
        """The command-line option that set the limit."""
        return "--fail-fast" if self.max_failures == 1 else f"--max-failures {self.max_failures}"
