"""One rtahs process per results folder (a campaign, or ``rtahs report``): the folder's ``lock`` file.

The lock is the kernel's: an exclusive ``flock(2)`` on the file ``lock``, held while the
descriptor that took it is open and released by the kernel when the process ends, however it
ends (SIGKILL included). So a lock file a killed process left behind is simply free: the next
process takes it as it is, without a warning and without judging pids, hosts or ages. The file
holds one JSON line (pid, host, start time, command), written once the lock is held, for one
purpose: a second process that finds the lock held stops with ``LockHeld``, whose one line names
the holder (the CLI prints it and exits 2).

- The file is never opened through a symbolic link nor if it is not a regular file
  (``rtahs.results.atomic.NotRegularFile``: the CLI's file-system error, exit 3).
- Release removes the file while the lock is still held, then closes it. A process that opened
  the old file before it was removed, and gets its lock after, holds a lock on a file no longer
  at the path: ``acquire`` checks that the file it locked is the one at the path, else tries again.
- A JSON line whose write fails (a full disk) releases the lock and removes the file at once.
- Forked children (``--jobs`` workers, the report's figure processes) share the lock with the
  process that took it (one open file): the folder stays locked until the last of them is gone.
  Only the process that took it releases it.
- ``is_held`` asks whether a process holds the lock without taking it for longer than a
  system call (a shared lock taken and dropped at once: ``--dry-run``'s and ``rtahs verify``'s
  note); ``acquire`` that finds the lock busy asks again a few times over ``BUSY_RETRY_S``, so
  such a look never makes a campaign refuse to start.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path
from typing import Any, Self

from rtahs.results.atomic import naming, open_regular, read_regular
from rtahs.results.journal import now_iso
from rtahs.results.layout import LOCK

BUSY_RETRY_S = (0.002, 0.01, 0.05)  # waits before asking a busy lock again (another process's is_held holds it for microseconds)
_MOVED_RETRIES = 5  # a lock file released and made anew this many times while acquire looked: give up


class LockHeld(Exception):
    """The results folder is in use by another live process; ``str()`` is one line for the user."""


def _locked(fd: int, operation: int) -> bool:
    """Take ``flock(fd, operation | LOCK_NB)``; False when another open file holds a conflicting lock."""
    try:
        fcntl.flock(fd, operation | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def _same_file(fd: int, path: Path) -> bool:
    """Whether the open file ``fd`` is still the file at ``path`` (not removed nor replaced)."""
    try:
        there = os.lstat(path)
    except FileNotFoundError:
        return False
    here = os.fstat(fd)
    return (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino)


class CampaignLock:
    """The lock of one results folder, held from ``acquire`` to ``release`` (also a context manager)."""

    def __init__(self, out_dir: Path, command: str = "") -> None:
        self.out_dir = out_dir
        self.path = out_dir / LOCK
        self.command = command
        self._fd: int | None = None
        self._owner = 0  # the pid that took it: a forked child shares the lock and must not release it

    def acquire(self) -> Self:
        """Take the lock, or raise ``LockHeld`` naming its holder."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        for _ in range(_MOVED_RETRIES):
            fd = open_regular(self.path, os.O_RDWR | os.O_CREAT)
            if not self._take(fd):
                holder = _parse(os.pread(fd, 4096, 0).decode("utf-8", "replace"))
                os.close(fd)
                raise LockHeld(f"{self.out_dir}: in use by another rtahs process ({_holder_line(holder)}); wait for it to finish")
            if not _same_file(fd, self.path):  # released (removed) by its holder between our open and our lock
                os.close(fd)
                continue
            self._write_holder(fd)
            self._fd, self._owner = fd, os.getpid()
            return self
        raise LockHeld(f"{self.out_dir}: cannot take the lock {self.path} (it keeps changing hands)")

    @staticmethod
    def _take(fd: int) -> bool:
        """The exclusive lock on ``fd``, asked again over ``BUSY_RETRY_S`` while it is busy."""
        for wait_s in (*BUSY_RETRY_S, None):
            if _locked(fd, fcntl.LOCK_EX):
                return True
            if wait_s is not None:
                time.sleep(wait_s)
        return False

    def _write_holder(self, fd: int) -> None:
        """This process's JSON line in the held lock file; on failure the lock is removed and released."""
        info = {"pid": os.getpid(), "host": socket.gethostname(), "started": now_iso(), "command": self.command}
        try:
            with naming(self.path):
                os.ftruncate(fd, 0)
                os.write(fd, (json.dumps(info) + "\n").encode())  # at offset 0: the file was just opened
                os.fsync(fd)
        except BaseException:  # a full disk: no half-written lock file stays behind
            self.path.unlink(missing_ok=True)
            os.close(fd)
            raise

    def release(self) -> None:
        """Remove the lock file and release the lock (only in the process that took it)."""
        if self._fd is None or os.getpid() != self._owner:
            return
        try:
            if _same_file(self._fd, self.path):
                self.path.unlink()
        except OSError:  # the folder became unwritable: the file stays, free once the descriptor is closed
            pass
        os.close(self._fd)
        self._fd = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> Self:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _parse(text: str) -> dict[str, Any] | None:
    try:
        value = json.loads(text)
    except ValueError:
        return None
    return value if isinstance(value, dict) else None


def _holder_line(holder: dict[str, Any] | None) -> str:
    """``COMMAND: pid N on host H, started T`` from a lock's JSON line (what of it there is)."""
    if holder is None:
        return "its lock is being written"
    command = " ".join(str(holder["command"]).split()) + ": " if holder.get("command") else ""  # one line
    return f"{command}pid {holder.get('pid')} on host {holder.get('host')}, started {holder.get('started', '?')}"


def is_held(path: Path) -> bool:
    """Whether a process holds the lock file ``path`` now (False when there is none)."""
    try:
        fd = open_regular(path, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        free = _locked(fd, fcntl.LOCK_SH)
        if free:
            fcntl.flock(fd, fcntl.LOCK_UN)
        return not free
    finally:
        os.close(fd)


def read_lock(out_dir: Path) -> dict[str, Any] | None:
    """The holder recorded in ``out_dir``'s lock, or None when there is no readable lock."""
    try:
        return _parse(read_regular(out_dir / LOCK).decode("utf-8", "replace"))
    except FileNotFoundError:
        return None
