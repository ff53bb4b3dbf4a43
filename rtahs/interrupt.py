"""Ctrl-C and SIGTERM during a campaign, after QCoDeS's ``DelayedKeyboardInterrupt``: the first is deferred, the second is not.

Inside ``DeferredInterrupt`` the first SIGINT (Ctrl-C) or SIGTERM (``kill``, a job scheduler, a
CI cancel) only sets ``requested`` and ``signal_name`` (and says so on stderr): the runner lets
the run in flight end safely (a stepped run ramps to rest, see ``rtahs.execution``), stores it,
starts nothing more and exits 130. A second one of either raises ``KeyboardInterrupt`` at once.
Outside the main thread (where Python cannot install signal handlers) the context does nothing
and the signals behave as usual.

Worker processes (``--jobs``, report figures) ignore both (``worker_pool``'s initializer): a
terminal's Ctrl-C, or a SIGTERM to the process group, reaches every process, and only the parent
decides what stops. It stops them at once with ``kill_pool`` (SIGKILL). A worker also dies with
its parent (Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``), so a parent killed alone (the OOM
killer) leaves no worker blocked forever on its queue; elsewhere such workers need a SIGKILL.

A closed standard output (``rtahs campaign ... | head``) stops a session too: ``OutputConsole``
raises ``OutputClosed``, a ``SystemExit`` with ``EXIT_OUTPUT_CLOSED`` (141, what a shell reports for
a process a closed pipe killed), which passes every ``except Exception`` on its way out: the
journal is closed with whole lines, workers are shut down, the lock is released.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from types import FrameType
from typing import Any, Self

from rich.console import Console

from rtahs.exits import EXIT_OUTPUT_CLOSED

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
FIRST_NOTICE = ("\n{signal}: finishing the run in flight safely (a stepped run ramps to rest), then stopping; "
                "press Ctrl-C (or send SIGTERM) again to stop at once\n")
SIGNAL_NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM"}
REPORT_NOTICE = ("\n{signal}: every run is stored; finishing the report, which takes seconds; "
                 "press Ctrl-C (or send SIGTERM) again to stop at once\n")


class DeferredInterrupt:
    """SIGINT and SIGTERM handler for the duration of a ``with`` block; ``requested`` after the first."""

    def __init__(self, notice: str = FIRST_NOTICE) -> None:
        self.notice = notice
        self.requested = False
        self.signal_name = ""  # "Ctrl-C" or "SIGTERM": the latest stop signal
        self._previous: dict[int, Any] = {}

    def __call__(self) -> bool:
        """Whether a stop was requested (the ``stop_requested`` callable of ``rtahs.execution``)."""
        return self.requested

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.signal_name = SIGNAL_NAMES.get(signum, signal.Signals(signum).name)
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        try:
            os.write(2, self.notice.format(signal=self.signal_name).encode())  # unbuffered: never re-enters a Python stream mid-write
        except OSError:
            pass

    def ignore_further(self) -> None:
        """From now on (until the block ends) stop signals are ignored: the session is stopping already."""
        for signum in self._previous:
            signal.signal(signum, signal.SIG_IGN)

    def __enter__(self) -> Self:
        if threading.current_thread() is threading.main_thread():
            self._previous = {signum: signal.signal(signum, self._handle) for signum in STOP_SIGNALS}
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous = {}


PR_SET_PDEATHSIG = 1  # linux/prctl.h
REAP_TIMEOUT_S, REAP_POLL_S = 5.0, 0.01  # a SIGKILLed worker is gone in milliseconds


def ignore_stops_and_die_with(parent_pid: int) -> None:
    """In a worker process: Ctrl-C and SIGTERM are the parent's business; die with it (initializer of
    ``worker_pool``'s workers, and set up in the Dask workers of a LocalCluster the runner starts)."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent_pid:  # the parent died before the line above
        os._exit(1)


def worker_pool(jobs: int) -> ProcessPoolExecutor:
    """``jobs`` forked worker processes (they share the parent's imports and compiled code) that
    ignore stop signals and die with this process."""
    return ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork"), initializer=ignore_stops_and_die_with,
                               initargs=(os.getpid(),))


def kill_pool(pool: ProcessPoolExecutor) -> None:
    """Stop ``pool`` at once: nothing queued starts, its workers are SIGKILLed (they ignore SIGTERM) and
    reaped (waited for up to ``REAP_TIMEOUT_S`` in all).

    The pool's own thread reaps the killed workers too, and of two threads waiting for a process
    one may see it gone before the other has recorded its exit: wait for the exit code itself.
    """
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + REAP_TIMEOUT_S
    for process in processes:
        process.join(timeout=max(0.0, deadline - time.monotonic()))
        while process.exitcode is None and time.monotonic() < deadline:  # reaped: no zombie outlives the pool
            time.sleep(REAP_POLL_S)




class OutputClosed(SystemExit):
    """Standard output went away (a closed pipe); leaves with ``EXIT_OUTPUT_CLOSED``."""

    def __init__(self) -> None:
        super().__init__(EXIT_OUTPUT_CLOSED)


class OutputConsole(Console):
    """A rich ``Console`` that stops the command with ``OutputClosed`` when its stream is a closed pipe.

    rich's own reaction (``SystemExit(1)``) would read as "some run failed". Further output,
    rich's and the interpreter's, goes to ``/dev/null``, as in rich.
    """

    def on_broken_pipe(self) -> None:
        self.quiet = True
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, self.file.fileno())
        os.close(devnull)
        raise OutputClosed
