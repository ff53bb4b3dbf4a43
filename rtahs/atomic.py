"""Whole files or none: every file rtahs writes goes through ``write_bytes`` or ``write_with``.

A temporary file in the same directory, renamed over the target: a crash, SIGKILL or Ctrl-C leaves
the old file or the new one, never half of either (at most a ``.<name>.*.tmp`` leftover, which the
campaign runner removes). Kept apart from the campaign store so that figures and the benchmark,
which are not campaign code, use the same guarantee.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

_UMASK = os.umask(0o022)
os.umask(_UMASK)
FILE_MODE = 0o666 & ~_UMASK  # what open() would have given (mkstemp makes 0600)


def write_with(path: Path, write: Callable[[BinaryIO], None]) -> None:
    """Let ``write`` fill a temporary file in ``path``'s directory, then rename it to ``path``: a
    file written piece by piece (e.g. Parquet row groups) appears whole or not at all."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as file:
            write(file)
            os.fchmod(file.fileno(), FILE_MODE)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file in the same directory, then rename)."""
    write_with(path, lambda file: file.write(data))
