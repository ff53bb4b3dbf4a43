"""What the runner sets up in Dask workers (imported with dask only): the plugin of a LocalCluster's
workers (``QuietWorker``) and the warm-up of every worker (``warm``)."""

from __future__ import annotations

from typing import Any

from distributed import WorkerPlugin

from rtahs.campaign.one_run import compute_run
from rtahs.campaign.plan import Run
from rtahs.interrupt import ignore_stops_and_die_with


class QuietWorker(WorkerPlugin):
    """The worker ignores Ctrl-C and SIGTERM (the client decides what stops, as with ``--jobs``) and
    dies with the client process ``client_pid`` (``rtahs.interrupt.ignore_stops_and_die_with``)."""

    def __init__(self, client_pid: int) -> None:
        self.client_pid = client_pid

    def setup(self, worker: Any) -> None:
        ignore_stops_and_die_with(self.client_pid)


def warm(runs: list[Run]) -> None:
    """Run each of ``runs`` here once and drop what it made (nothing is written): the worker's
    imports, compiled code and code fingerprints are loaded before the campaign's runs arrive, as
    the local runner's warm-up does before it forks."""
    for run in runs:
        compute_run(run, provenance={})
