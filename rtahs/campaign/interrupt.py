"""Ctrl-C during a campaign, after QCoDeS's ``DelayedKeyboardInterrupt``: the first is deferred, the second is not.

Inside ``DeferredInterrupt`` the first SIGINT only sets ``requested`` (and says so on stderr): the
runner lets the run in flight end safely (a stepped run ramps to rest, see
``rtahs.execution``), stores it, starts nothing more and exits 130. A second SIGINT raises
``KeyboardInterrupt`` at once. Outside the main thread (where Python cannot install signal
handlers) the context does nothing and Ctrl-C behaves as usual.

Worker processes of ``--jobs`` ignore SIGINT (``ignore_sigint`` as the pool's initializer): a
terminal's Ctrl-C reaches the whole process group, and only the parent decides what stops.
"""

from __future__ import annotations

import os
import signal
import threading
from types import FrameType
from typing import Any, Self

FIRST_NOTICE = ("\nCtrl-C: finishing the run in flight safely (a stepped run ramps to rest), then stopping; "
                "press Ctrl-C again to stop at once\n")


class DeferredInterrupt:
    """SIGINT handler for the duration of a ``with`` block; ``requested`` after the first Ctrl-C."""

    def __init__(self, notice: str = FIRST_NOTICE) -> None:
        self.notice = notice
        self.requested = False
        self._previous: Any = None
        self._installed = False

    def __call__(self) -> bool:
        """Whether a stop was requested (the ``stop_requested`` callable of ``rtahs.execution``)."""
        return self.requested

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        try:
            os.write(2, self.notice.encode())  # unbuffered: never re-enters a Python stream mid-write
        except OSError:
            pass

    def __enter__(self) -> Self:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self._installed = True
        return self

    def __exit__(self, *exc: object) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)
            self._installed = False


def ignore_sigint() -> None:
    """Initializer of worker processes: Ctrl-C is the parent's business."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
