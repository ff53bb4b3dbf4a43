"""One rtahs process per results folder (a campaign, or ``rtahs report``): the folder's ``lock`` file.

The lock is created with ``O_CREAT | O_EXCL`` (of two processes exactly one succeeds) and holds
one JSON line: pid, host, start time and the command. A second process finds it and stops with
``LockHeld`` (the CLI prints its one line and exits 2). A lock is *stale*, and is taken over with a
warning, when it was written on this host and its process is gone: the pid is not running, or the
pid now belongs to a process that started after the lock was written (a reused pid), or the file
is unreadable and older than ``UNREADABLE_STALE_S`` (a crash between create and write). A lock
from another host is never judged stale: its pid means nothing here. The take-over renames the
stale file aside (atomic) and checks it moved the file it judged, so two processes taking over
the same stale lock cannot both win. The lock is never read through a symbolic link, nor if it is
not a regular file (``rtahs.results.atomic.NotRegularFile``: the CLI's file-system error, exit 3).
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path
from typing import Any, Self

from rtahs.results.atomic import naming, open_regular, read_regular
from rtahs.results.journal import now_iso
from rtahs.results.layout import LOCK

UNREADABLE_STALE_S = 60.0
_HELD: set[Path] = set()  # the locks this process holds (a lock with our pid not among them is an earlier process's)


class LockHeld(Exception):
    """The results folder is in use by another live process; ``str()`` is one line for the user."""


def _host() -> str:
    return socket.gethostname()


def _process_start_unix(pid: int) -> float | None:
    """When process ``pid`` started (Unix time), from /proc; None where /proc cannot say."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        boot = next(float(line.split()[1]) for line in Path("/proc/stat").read_text().splitlines() if line.startswith("btime "))
        ticks = float(stat.rpartition(")")[2].split()[19])  # field 22, starttime, in clock ticks after boot
        return boot + ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, StopIteration):
        return None


def _alive(pid: int, since_unix: float | None, path: Path) -> bool:
    """Whether the process that wrote the lock ``path`` at ``since_unix`` is still running as ``pid``."""
    if pid == os.getpid():
        return path.resolve() in _HELD  # if this process does not hold it, an earlier one with our pid wrote it
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # someone else's process: alive
    started = _process_start_unix(pid)
    reused = started is not None and since_unix is not None and started > since_unix + 1.0  # a younger process has the pid
    return not reused


class CampaignLock:
    """The lock of one results folder, held from ``acquire`` to ``release`` (also a context manager).

    ``warning`` is set (one line) when a stale lock was taken over.
    """

    def __init__(self, out_dir: Path, command: str = "") -> None:
        self.out_dir = out_dir
        self.path = out_dir / LOCK
        self.command = command
        self.warning = ""
        self._text = ""

    def acquire(self) -> Self:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        info = {"pid": os.getpid(), "host": _host(), "started": now_iso(), "started_unix": time.time(), "command": self.command}
        text = json.dumps(info) + "\n"
        for _ in range(5):
            try:
                fd = open_regular(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
            except FileExistsError:
                self._take_over_if_stale()
                continue
            try:
                with naming(self.path):
                    os.write(fd, text.encode())
                    os.fsync(fd)
            except BaseException:  # a full disk: no empty lock may stay behind to block the next process
                self.path.unlink(missing_ok=True)
                raise
            finally:
                os.close(fd)
            self._text = text
            _HELD.add(self.path.resolve())
            return self
        raise LockHeld(f"{self.out_dir}: cannot take the lock {self.path} (it keeps changing hands)")

    def _take_over_if_stale(self) -> None:
        """Remove the lock if stale (setting ``warning``); raise ``LockHeld`` if it is held."""
        try:
            text = read_regular(self.path).decode("utf-8", "replace")
            age_s = time.time() - os.lstat(self.path).st_mtime
        except FileNotFoundError:
            return  # released meanwhile: try again
        holder = _parse(text)
        if holder is None:
            if age_s < UNREADABLE_STALE_S:
                raise LockHeld(f"{self.out_dir}: in use by another rtahs process (its lock {self.path} is being written); "
                               f"wait, or delete {self.path} if no rtahs process is running")
            why = f"unreadable lock, {age_s:.0f} s old"
        else:
            pid, host = holder.get("pid"), holder.get("host")
            held = f"pid {pid} on host {host}, started {holder.get('started', '?')}"
            command = " ".join(str(holder["command"]).split()) + ": " if holder.get("command") else ""  # one line
            if holder_may_run(holder, self.path):
                raise LockHeld(f"{self.out_dir}: in use by another rtahs process ({command}{held}); wait for it to finish, "
                               f"or delete {self.path} if that process is gone")
            why = f"{held}, is not running"
        aside = self.path.with_name(f"{LOCK}.stale.{os.getpid()}")
        try:
            os.replace(self.path, aside)
        except FileNotFoundError:
            return
        if read_regular(aside).decode("utf-8", "replace") != text:  # another process replaced it meanwhile: put it back
            try:
                os.link(aside, self.path)
            except FileExistsError:
                pass
            aside.unlink(missing_ok=True)
            return
        aside.unlink(missing_ok=True)
        self.warning = f"warning: {self.path}: took over a stale lock ({why})"

    def release(self) -> None:
        """Remove the lock if it is still this process's."""
        if not self._text:
            return
        _HELD.discard(self.path.resolve())
        try:
            if read_regular(self.path).decode("utf-8", "replace") == self._text:
                self.path.unlink()
        except OSError:  # gone, or the folder became unwritable: a lock left behind is stale, taken over next time
            pass
        self._text = ""

    @property
    def held(self) -> bool:
        return bool(self._text)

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


def holder_may_run(holder: dict[str, Any], path: Path) -> bool:
    """Whether the process the lock ``path`` names (``holder``) may still be running: one on another
    host or without a pid cannot be judged, so it may; one on this host must be alive as that pid."""
    pid = holder.get("pid")
    if holder.get("host") != _host() or not isinstance(pid, int):
        return True
    return _alive(pid, holder.get("started_unix"), path)


def read_lock(out_dir: Path) -> dict[str, Any] | None:
    """The holder recorded in ``out_dir``'s lock, or None when there is no readable lock."""
    try:
        return _parse(read_regular(out_dir / LOCK).decode("utf-8", "replace"))
    except FileNotFoundError:
        return None
