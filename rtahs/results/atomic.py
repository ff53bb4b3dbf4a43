"""Whole files or none: every file rtahs writes goes through ``write_bytes`` or ``write_with``.

A temporary file in the same directory, renamed over the target: a crash, SIGKILL or Ctrl-C leaves
the old file or the new one, never half of either (at most a ``.<name>.*.tmp`` leftover, which the
campaign runner removes). Kept apart from the campaign store so that figures and the benchmark,
which are not campaign code, use the same guarantee.

Before a file is created it is *claimed*: its path is appended to the manifest
(``manifest.jsonl``) of the results folder it lies in, the nearest folder above it that holds one.
The manifest is what ``--fresh`` may delete (``rtahs.results.manifest``); a file nobody claimed is
not rtahs's. Outside a results folder (the benchmark, the golden recordings) nothing is claimed.

``open_regular`` and ``read_regular`` open the files rtahs appends to or reads back as its own
state (the journal, the lock, the manifest) without ever following a symbolic link, and only if
they are regular files: a fifo there would block a reader, a link would lead elsewhere.
"""

from __future__ import annotations

import errno
import json
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO

from rtahs.results.layout import MANIFEST

_UMASK = os.umask(0o022)
os.umask(_UMASK)
FILE_MODE = 0o666 & ~_UMASK  # what open() would have given (mkstemp makes 0600)


class NotRegularFile(OSError):
    """A path rtahs keeps its own state in is a symbolic link, a folder, a fifo or a device."""

    def __init__(self, path: Path | str) -> None:
        super().__init__(errno.EINVAL, "not a regular file (a symbolic link, folder or device); rtahs never follows a link "
                                       "for its journal, lock or manifest: move it away", str(path))


def storage_failure(error: BaseException | None) -> bool:
    """Whether ``error`` is the file system's failure (full, read-only, no permission, I/O, a file
    where a folder should be, a name too long, a link where rtahs keeps its state): every
    ``OSError`` but a missing file, which is a bug of whoever said it would be there (a procedure
    naming a figure it never drew). Handlers that keep a campaign going past a procedure's bug
    let a storage failure through: it ends the session (exit 3)."""
    return isinstance(error, OSError) and not isinstance(error, FileNotFoundError)


def with_path(error: OSError, path: Path) -> OSError:
    """``error``, or when it names no file (``os.write``'s and Arrow's do not) the same error naming
    ``path``, its text the system's for its errno (Arrow's own text where it has none)."""
    if error.filename is not None:
        return error
    return OSError(error.errno, os.strerror(error.errno) if error.errno else (error.strerror or str(error)), str(path))


@contextmanager
def naming(path: Path) -> Iterator[None]:
    """Any ``OSError`` raised inside names ``path`` (``with_path``)."""
    try:
        yield
    except OSError as error:
        raise with_path(error, path) from error


def open_regular(path: Path, flags: int, mode: int = 0o644) -> int:
    """``os.open(path, flags)`` that refuses a symbolic link at ``path`` (``O_NOFOLLOW``) and anything
    but a regular file (``NotRegularFile``); the descriptor is close-on-exec."""
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, mode)
    except OSError as error:
        if error.errno in (errno.ELOOP, errno.ENXIO):  # a link (O_NOFOLLOW), a fifo without reader (O_NONBLOCK)
            raise NotRegularFile(path) from None
        raise
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise NotRegularFile(path)
    return fd


def read_regular(path: Path) -> bytes:
    """The bytes of the regular file ``path``, never through a symbolic link (``FileNotFoundError`` if absent)."""
    fd = open_regular(path, os.O_RDONLY)
    with open(fd, "rb") as file:
        return file.read()


def json_lines(data: bytes) -> Iterator[Any]:
    """The JSON value of every line of ``data`` that holds one: a line torn by a crash or a full disk
    holds none and is skipped (the journal and the manifest are appended a line at a time)."""
    for line in data.split(b"\n"):
        try:
            yield json.loads(line)
        except ValueError:
            continue


def claim(path: Path) -> None:
    """Record ``path`` in the manifest of the results folder it lies in, before it is created.

    One ``write(2)`` on an ``O_APPEND`` descriptor, so forked workers may claim at the same time.
    Each record is a newline and the path relative to the folder as a JSON string: a record torn
    by a full disk is followed by the next record's newline and never spoils it. Not fsync'd: a
    power cut may lose a claim, and ``--fresh`` then refuses to delete the unclaimed file.
    """
    for folder in path.parents:
        manifest = folder / MANIFEST
        try:
            fd = open_regular(manifest, os.O_WRONLY | os.O_APPEND)
        except (FileNotFoundError, NotRegularFile):  # not a results folder (a session refuses a manifest that is no file)
            continue
        try:
            with naming(manifest):
                os.write(fd, ("\n" + json.dumps(path.relative_to(folder).as_posix())).encode())
        finally:
            os.close(fd)
        return


def write_with(path: Path, write: Callable[[BinaryIO], None]) -> None:
    """Let ``write`` fill a temporary file in ``path``'s directory, then rename it to ``path``: a
    file written piece by piece (e.g. Parquet row groups) appears whole or not at all. The path is
    claimed first (``claim``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    claim(path)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with naming(path):
            with os.fdopen(handle, "wb") as file:
                write(file)
                os.fchmod(file.fileno(), FILE_MODE)
            os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_bytes(path: Path, data: bytes | memoryview) -> None:
    """Write ``data`` to ``path`` atomically (temporary file in the same directory, then rename)."""
    write_with(path, lambda file: file.write(data))
