"""What the operating system offers a paced loop, taken when permitted and reported.

``realtime_means(cpu)`` is a context manager around a paced loop (the ``--realtime`` stepped run,
``rtahs rig-server --realtime``). On entry it freezes the garbage collector and disables it (no
collection pause inside the loop; ``gc.freeze``, without a collection first: 80 ms), locks the
process's memory (``mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)`` through ctypes: a locked
page is never swapped out; with ``MCL_ONFAULT`` the pages are locked as they are touched, not
all faulted in at once, 45 ms instead of 240 ms for this process, falling back to the plain
flags on a kernel older than 4.4),
pins the process to one CPU (``os.sched_setaffinity``) and asks for the ``SCHED_FIFO`` real-time
scheduling class (``os.sched_setscheduler``; a ``SCHED_FIFO`` task runs until it blocks, before any
ordinary one). Each that the OS refuses (no ``CAP_SYS_NICE``/``CAP_IPC_LOCK``, a container's
limits, another OS) is skipped and reported as not granted; nothing is fatal. On exit everything
is undone, in reverse. The report is a dict of floats, for run.json's ``timing``:
``rt_sched_fifo_priority`` (0: not granted), ``rt_mlockall``, ``rt_gc_frozen`` (1/0) and ``rt_cpu``
(-1: not pinned).

Linux's real-time throttling (``/proc/sys/kernel/sched_rt_runtime_us``, 95 % by default) leaves
ordinary tasks 5 % of the CPU: a ``SCHED_FIFO`` loop that spins for the whole of every tick is
stopped for 50 ms once a second (measured here: a 50 ms stall at 1.7 s). So a paced loop waits
for its next deadline with ``wait_until_ns``: it sleeps until ``SPIN_NS`` before the deadline (a
``SCHED_FIFO`` task's timer wakes it with no slack) and spins only the rest.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import gc
import os
import time
from collections.abc import Iterator

FIFO_PRIORITY = 49  # of 1..99: just below the kernel's threaded interrupt handlers (50), so the network card's still run
_MCL_CURRENT, _MCL_FUTURE, _MCL_ONFAULT = 1, 2, 4
SPIN_NS = 200_000  # the last stretch before a deadline is spun, not slept: a wake-up can be this late


def wait_until_ns(deadline_ns: int) -> int:
    """Wait until ``time.perf_counter_ns()`` reaches ``deadline_ns`` (module docstring); returns the time then."""
    now = time.perf_counter_ns()
    if deadline_ns - now > SPIN_NS:
        time.sleep((deadline_ns - now - SPIN_NS) / 1e9)
    while (now := time.perf_counter_ns()) < deadline_ns:
        pass
    return now


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name, use_errno=True) if name else None
    except OSError:
        return None


@contextlib.contextmanager
def _gc_frozen() -> Iterator[bool]:
    was_enabled = gc.isenabled()
    gc.freeze()
    gc.disable()
    try:
        yield True
    finally:
        if was_enabled:
            gc.enable()
        gc.unfreeze()


@contextlib.contextmanager
def _memory_locked() -> Iterator[bool]:
    libc = _libc()
    locked = libc is not None and hasattr(libc, "mlockall") and any(
        libc.mlockall(flags) == 0 for flags in (_MCL_CURRENT | _MCL_FUTURE | _MCL_ONFAULT, _MCL_CURRENT | _MCL_FUTURE))
    try:
        yield locked
    finally:
        if locked and libc is not None:
            libc.munlockall()


@contextlib.contextmanager
def _pinned(cpu: int) -> Iterator[int]:
    if not hasattr(os, "sched_setaffinity"):
        yield -1
        return
    before = os.sched_getaffinity(0)
    chosen = cpu if cpu in before else max(before)
    try:
        os.sched_setaffinity(0, {chosen})
    except OSError:
        yield -1
        return
    try:
        yield chosen
    finally:
        os.sched_setaffinity(0, before)


@contextlib.contextmanager
def _fifo() -> Iterator[int]:
    if not hasattr(os, "sched_setscheduler"):
        yield 0
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
    except OSError:
        yield 0
        return
    try:
        yield FIFO_PRIORITY
    finally:
        os.sched_setscheduler(0, policy, param)


@contextlib.contextmanager
def realtime_means(cpu: int) -> Iterator[dict[str, float]]:
    """Take what the OS grants for a paced loop on ``cpu`` (the highest allowed CPU if ``cpu``
    is not allowed) for the ``with`` block; yields the report (module docstring)."""
    with _gc_frozen() as frozen, _memory_locked() as locked, _pinned(cpu) as pinned, _fifo() as priority:
        yield {"rt_sched_fifo_priority": float(priority), "rt_mlockall": float(locked), "rt_gc_frozen": float(frozen),
               "rt_cpu": float(pinned)}


def last_cpu() -> int:
    """The highest CPU this process may run on (the controller's loop; the rig server takes the lowest)."""
    return max(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 0
