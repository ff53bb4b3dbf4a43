"""What the runner sets up in the Dask workers of a LocalCluster it starts (imported with dask only)."""

from __future__ import annotations

from typing import Any

from distributed import WorkerPlugin

from rtahs.interrupt import ignore_stops_and_die_with


class QuietWorker(WorkerPlugin):
    """The worker ignores Ctrl-C and SIGTERM (the client decides what stops, as with ``--jobs``) and
    dies with the client process ``client_pid`` (``rtahs.interrupt.ignore_stops_and_die_with``)."""

    def __init__(self, client_pid: int) -> None:
        self.client_pid = client_pid

    def setup(self, worker: Any) -> None:
        ignore_stops_and_die_with(self.client_pid)
