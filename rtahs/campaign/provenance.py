"""Where a run ran, for its run.json: package versions, the git state, the host."""

from __future__ import annotations

from __future__ import annotations

import importlib.metadata
import os
import platform
import socket
import subprocess
from pathlib import Path
from typing import Any


import rtahs


PACKAGES = ("numpy", "scipy", "pandas", "pyarrow", "numba", "pydantic", "rtahs")


def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def git_state(directory: Path) -> dict[str, Any]:
    """``{"revision": HEAD or None, "dirty": bool or None}`` of the git work tree at ``directory``.

    Dirty means ``git status --porcelain`` lists anything (untracked files included). None when
    git is missing or ``directory`` is not the top of a work tree (an installed package must not
    report the revision of a repository it happens to sit in). Read-only: no optional locks.
    """
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0"}

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "--no-optional-locks", "-C", str(directory), *args], capture_output=True, text=True,
                                  timeout=20, env=env, check=False)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    top = git("rev-parse", "--show-toplevel")
    if top is None or Path(top.strip()).resolve() != directory.resolve():
        return {"revision": None, "dirty": None}
    revision = git("rev-parse", "HEAD")
    porcelain = git("status", "--porcelain")
    return {"revision": revision.strip() if revision else None, "dirty": None if porcelain is None else bool(porcelain.strip())}


def provenance() -> dict[str, Any]:
    """What every run.json records about where it ran: package versions, git state, host."""
    versions: dict[str, Any] = {name: _version(name) for name in PACKAGES}
    versions["python"] = platform.python_version()
    return {"versions": versions, "git": git_state(Path(rtahs.__file__).resolve().parent.parent), "host": socket.gethostname()}
