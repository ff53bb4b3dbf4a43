"""What rtahs wrote in a results folder, and ``--fresh``: delete that and nothing else.

A session makes sure its folder has a manifest (``manifest.jsonl``, ``start``) before it writes
anything; from then on every file written through ``rtahs.results.atomic`` is claimed in it before it is
created (``rtahs.results.atomic.claim``), by the campaign, its workers, ``rtahs report`` and ``rtahs
replay`` alike. rtahs's own files of a folder are then:

* ``lock``, ``journal.jsonl`` and ``manifest.jsonl`` at its top (by name; the lock is the
  session's own and is kept);
* every claimed path that is a regular file;
* a temporary ``.<name>.<8 random characters>.tmp`` of ``atomic.write_bytes`` beside a claimed
  ``<name>`` (a killed writer's leftover);
* folders, which are removed once empty.

``fresh_deletion`` walks the folder (names sorted, never following a symbolic link) and returns
what ``--fresh`` deletes, or raises ``ForeignFile`` at the first entry that is none of the above
(a user's note, a symbolic link, a fifo, a file of a folder made before manifests existed): then
nothing is deleted at all. ``delete`` removes the files, then the folders left empty, then the
manifest, which ``start`` begins anew.
"""

from __future__ import annotations

import errno
import os
import re
from dataclasses import dataclass
from pathlib import Path

from rtahs.results.atomic import json_lines, open_regular, read_regular
from rtahs.results.layout import JOURNAL, LOCK, MANIFEST

OWN_FILES = (LOCK, JOURNAL, MANIFEST)
TEMPORARY = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp$")  # tempfile.mkstemp(prefix=".<name>.", suffix=".tmp")


class ForeignFile(Exception):
    """``--fresh`` met something rtahs did not write; ``str()`` is one line for the user."""

    def __init__(self, out_dir: Path, relative: str, has_manifest: bool) -> None:
        why = f"not in its {MANIFEST}" if has_manifest else f"the folder has no {MANIFEST}: made by an older rtahs, or not by rtahs"
        super().__init__(f"{out_dir}: --fresh deletes only what rtahs wrote, and {out_dir / relative} is not ({why}); "
                         f"nothing was deleted: move it away, or delete the folder yourself")


@dataclass(frozen=True)
class Deletion:
    """What ``--fresh`` deletes in a results folder: paths relative to it, in the order of deletion."""

    files: tuple[str, ...]  # sorted; the session's lock is not among them, the manifest is last
    folders: tuple[str, ...]  # deepest first

    def listing(self) -> list[str]:
        """Every path to delete, folders with a trailing ``/``, in the order they go."""
        return [*self.files, *(f"{folder}/" for folder in self.folders)]


def start(out_dir: Path) -> None:
    """Create ``out_dir``'s manifest unless it has one (``NotRegularFile`` if something else is there)."""
    os.close(open_regular(out_dir / MANIFEST, os.O_WRONLY | os.O_APPEND | os.O_CREAT))


def claimed(out_dir: Path) -> set[str] | None:
    """The paths (relative, POSIX) the manifest of ``out_dir`` claims; None without a manifest.

    A record torn by a full disk or a crash is not a path and is skipped (its file was never made).
    """
    try:
        data = read_regular(out_dir / MANIFEST)
    except FileNotFoundError:
        return None
    return {path for path in json_lines(data) if isinstance(path, str)}


def _ours(relative: str, claims: set[str]) -> bool:
    """Whether the regular file at ``relative`` is rtahs's (see the module docstring)."""
    if relative in claims or relative in OWN_FILES:
        return True
    folder, _, name = relative.rpartition("/")
    temporary = TEMPORARY.match(name)
    return temporary is not None and (f"{folder}/" if folder else "") + temporary["name"] in claims


def fresh_deletion(out_dir: Path) -> Deletion:
    """What ``--fresh`` deletes in ``out_dir`` (nothing if it does not exist); ``ForeignFile`` at the
    first entry rtahs did not write, in a walk of sorted names that never follows a link."""
    if not out_dir.is_dir():
        return Deletion((), ())
    found = claimed(out_dir)
    claims = found or set()
    files: list[str] = []
    folders: list[str] = []

    def walk(folder: Path, prefix: str) -> None:
        with os.scandir(folder) as scan:
            entries = sorted(scan, key=lambda entry: entry.name)
        for entry in entries:
            relative = prefix + entry.name
            if entry.is_dir(follow_symlinks=False):
                walk(Path(entry.path), f"{relative}/")
                folders.append(relative)
            elif entry.is_file(follow_symlinks=False) and _ours(relative, claims):
                if relative not in (LOCK, MANIFEST):
                    files.append(relative)
            else:
                raise ForeignFile(out_dir, relative, found is not None)

    walk(out_dir, "")
    if found is not None:
        files.append(MANIFEST)
    return Deletion(tuple(files), tuple(sorted(folders, key=lambda f: (-f.count("/"), f))))


def delete(out_dir: Path, deletion: Deletion) -> None:
    """Delete what ``fresh_deletion`` found: files, then the folders (those still empty), the manifest last."""
    for relative in deletion.files:
        (out_dir / relative).unlink(missing_ok=True)
    for relative in deletion.folders:
        try:
            (out_dir / relative).rmdir()
        except FileNotFoundError:
            pass
        except OSError as error:
            if error.errno != errno.ENOTEMPTY:  # something appeared meanwhile: it is not ours, it stays
                raise
