"""Fingerprints of the code that makes a run: its simulation and its analysis, per procedure kind.

A run's ``run_id`` hashes its inputs; ``run.json`` also records ``code: {simulation, analysis}``,
two hashes of source code read from disk (never imported), so that a resumed campaign re-runs a
run whose simulation code changed and re-analyses one whose analysis code alone changed.

What counts as which (each module as its syntax tree, ``ast.dump``: comments and formatting do
not count, docstrings do):

- **simulation**: ``rtahs.execution``, ``rtahs.recording`` and every rig backend's module
  (``rtahs.rig.registry.BACKEND_MODULES``) (the loop, the rigs, the controller,
  the run plan, channels, config, outcome, and every ``rtahs`` module they import, transitively),
  plus the procedure's *planning side*: each module defining a class of the procedure (its class
  and bases, e.g. ``procedures/free_vibration.py`` and ``procedures/base.py``) without the methods
  ``analyze``, ``summarize``, ``compare``, ``notes`` and ``figures``, and every ``rtahs`` module
  that what is left uses (an import whose names only those methods use does not count);
- **analysis**: the same procedure modules without ``summarize``, ``compare``, ``notes`` and
  ``figures`` (so with ``analyze`` and everything it calls in the module) and every ``rtahs``
  module they use, transitively (``rtahs.analysis`` among them).

The step-level methods (``summarize``, ``compare``, ``notes``, ``figures``) and the report are in
neither: the summaries and the report are rebuilt from stored data at every session and by
``rtahs report``. A module reached by an import counts whole (a helper of the analysis that the
planning also imports, like ``analysis.damping`` for ``release.py``, is simulation code too); a
package's ``__init__`` counts only where it is imported by name. The campaign machinery
(``rtahs.campaign``) and the results folder's (``rtahs.results``: storage, run ids, tables) are in
neither: a change there that alters results must change the format or the run ids itself.

Each fingerprint is computed once per process and procedure kind (``of_procedure``, cached).
Parsing and dumping ~40 modules costs ~0.15 s a kind, at every campaign's start: what a source
file gives (its dump's sha256 and the imports it names) is kept across processes in
``parsed_sources.json`` in ``rtahs.cache_home()`` (``ParsedSources``), keyed by the sha256 of the
file's bytes, the Python version (``ast.dump`` differs between versions) and how it was read (whole,
or without which methods, in which package). An import's target is resolved against the files
present at every lookup (``from rtahs.x import y``: module ``rtahs.x.y`` if there is such a file),
never cached. The cache file carries the sha256 of its contents: one that does not match, or
cannot be read or written, is ignored (a fingerprint then costs its parse, never its value).
"""

from __future__ import annotations

import ast
import contextlib
import functools
import hashlib
import importlib.util
import inspect
import json
import os
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from rtahs import cache_home
from rtahs.procedures import registry
from rtahs.rig.registry import BACKEND_MODULES

FINGERPRINT_HEX = 16
# the loop, the recording, and every rig backend (the registry names them by string, not by import)
SIMULATION_ROOTS = ("rtahs.execution", "rtahs.recording", *sorted(BACKEND_MODULES))
STEP_METHODS = ("summarize", "compare", "notes", "figures")  # rebuilt from stored data every session: in neither
ANALYSIS_METHODS = ("analyze",)
PACKAGE = "rtahs"
PARSED_SOURCES = "parsed_sources.json"  # in rtahs.cache_home()
PARSED_SOURCES_MAX = 2048  # entries kept (the newest): ~100 per version of the package
ImportRef = tuple[str, str]  # ("rtahs.x", "") for ``import rtahs.x``, ("rtahs.x", "y") for ``from rtahs.x import y``


@dataclass(frozen=True)
class CodeFingerprint:
    """The two fingerprints a run.json stores as ``code``."""

    simulation: str
    analysis: str

    def as_record(self) -> dict[str, str]:
        return {"simulation": self.simulation, "analysis": self.analysis}


@functools.cache
def of_procedure(kind: str) -> CodeFingerprint:
    """The code fingerprints of a run of procedure ``kind`` (a registry key), once per process."""
    classes = [c for c in type(registry.PROCEDURES[kind]).__mro__ if c.__module__ not in ("builtins", "abc")]
    files = sorted({_source_file(c) for c in classes})
    simulation = _closure(SIMULATION_ROOTS, [(path, (*ANALYSIS_METHODS, *STEP_METHODS)) for path in files])
    analysis = _closure((), [(path, STEP_METHODS) for path in files])
    _parsed_sources().save()
    return CodeFingerprint(simulation, analysis)


def _source_file(cls: type) -> Path:
    """The file that defines ``cls`` (LookupError without one: its code could not be fingerprinted)."""
    source = inspect.getsourcefile(cls)
    if source is None:
        raise LookupError(f"no source file for {cls.__module__}.{cls.__qualname__}: its code cannot be fingerprinted")
    return Path(source)


def _closure(modules: Iterable[str], stripped: Iterable[tuple[Path, tuple[str, ...]]]) -> str:
    """The hash of ``modules`` whole, of each file of ``stripped`` without those methods, and of
    every ``rtahs`` module they import (transitively), in a fixed order."""
    trees: dict[str, str] = {}  # what counts -> the sha256 of its syntax tree, dumped
    todo: list[str] = []
    for path, methods in stripped:
        module = _module_of(path)
        trees[f"{module or path.name} without {','.join(methods)}"], refs = _parsed(path.read_bytes(), module.rpartition(".")[0], methods)
        todo += _resolved(refs)
    todo += modules
    while todo:
        name = todo.pop()
        if name not in trees:
            trees[name], imports = _whole(name)
            todo += imports
    digest = hashlib.sha256()
    for key in sorted(trees):
        digest.update(f"{key}\n{trees[key]}\n".encode())
    return digest.hexdigest()[:FINGERPRINT_HEX]


@functools.cache
def _whole(name: str) -> tuple[str, tuple[str, ...]]:
    """The sha256 of the ``rtahs`` module ``name``'s syntax tree (dumped) and the ``rtahs`` modules it imports."""
    source = _source_path(name)
    digest, refs = _parsed(source.read_bytes(), name if source.name == "__init__.py" else name.rpartition(".")[0], None)
    return digest, tuple(_resolved(refs))


def _parsed(source: bytes, package: str, methods: tuple[str, ...] | None) -> tuple[str, tuple[ImportRef, ...]]:
    """The sha256 of ``source``'s syntax tree, dumped, and the ``rtahs`` imports it names
    (``package``: where its relative imports start); with ``methods``, the tree without those
    methods and only the imports whose bound names what is left reads. From the cache of parsed
    sources when this source was read so before."""
    key = hashlib.sha256(f"{sys.version_info[:2]}|{package}|{methods}\n".encode() + source).hexdigest()
    cache = _parsed_sources()
    if (known := cache.get(key)) is not None:
        return known
    tree = ast.parse(source)
    if methods is not None:
        tree = _without_methods(tree, methods)
    parsed = hashlib.sha256(ast.dump(tree).encode()).hexdigest(), tuple(_import_refs(tree, package, None if methods is None else _used_names(tree)))
    cache.put(key, parsed)
    return parsed


class ParsedSources:
    """What ``_parsed`` found, by key, read from and saved to the file ``path`` (sealed with the
    sha256 of its contents; a file that does not match, or any error reading or writing it, is an
    empty cache, never an error)."""

    def __init__(self, path: Path) -> None:
        self.path, self.changed = path, False
        self.entries: dict[str, tuple[str, tuple[ImportRef, ...]]] = {}
        try:
            seal, _, payload = path.read_bytes().partition(b"\n")
            if seal.decode() == hashlib.sha256(payload).hexdigest():
                self.entries = {key: (digest, tuple((module, name) for module, name in refs))
                                for key, (digest, refs) in json.loads(payload).items()}
        except (OSError, ValueError, TypeError):  # none yet, unreadable, or not ours: parse again
            self.entries = {}

    def get(self, key: str) -> tuple[str, tuple[ImportRef, ...]] | None:
        return self.entries.get(key)

    def put(self, key: str, parsed: tuple[str, tuple[ImportRef, ...]]) -> None:
        self.entries[key], self.changed = parsed, True

    def save(self) -> None:
        """Write the cache (the newest ``PARSED_SOURCES_MAX`` entries) if it changed, atomically."""
        if not self.changed:
            return
        kept = dict(list(self.entries.items())[-PARSED_SOURCES_MAX:])
        payload = json.dumps(kept, separators=(",", ":")).encode()
        temporary = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")  # a process's own: never half-read
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            temporary.write_bytes(hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload)
            os.replace(temporary, self.path)
            self.changed = False
        except OSError:  # a read-only or full disk: the next process parses again
            with contextlib.suppress(OSError):
                temporary.unlink(missing_ok=True)


@functools.cache
def _parsed_sources() -> ParsedSources:
    return ParsedSources(cache_home() / PARSED_SOURCES)


def _without_methods(tree: ast.Module, methods: tuple[str, ...]) -> ast.Module:
    """``tree`` with the functions named ``methods`` removed from every class (in place)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            node.body = [item for item in node.body
                         if not (isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)) and item.name in methods)] or [ast.Pass()]
    return tree


def _used_names(tree: ast.Module) -> set[str]:
    """Every name the module's code reads (``np`` of ``np.zeros``, ``plots`` of ``plots.line``)."""
    return {node.id for node in ast.walk(tree) if isinstance(node, ast.Name)}


def _import_refs(tree: ast.Module, package: str, used: set[str] | None) -> list[ImportRef]:
    """The ``rtahs`` imports ``tree`` names (``used``: only those whose bound names it reads), unresolved."""
    found: list[ImportRef] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                bound = alias.asname or alias.name.partition(".")[0]
                if alias.name.startswith(PACKAGE + ".") and (used is None or bound in used):
                    found.append((alias.name, ""))
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node, package)
            for alias in node.names:
                if (base == PACKAGE or base.startswith(PACKAGE + ".")) and (used is None or (alias.asname or alias.name) in used):
                    found.append((base, alias.name))
    return found


def _resolved(refs: Iterable[ImportRef]) -> list[str]:
    """The ``rtahs`` modules ``refs`` import: ``from rtahs.x import y`` is module ``rtahs.x.y``
    where there is such a file, else ``rtahs.x`` (the package's ``__init__``)."""
    found = [module if not name else f"{module}.{name}" if _is_module(f"{module}.{name}") else module for module, name in refs]
    return [name for name in found if name != PACKAGE]


def _absolute(node: ast.ImportFrom, package: str) -> str:
    """The module an ``ImportFrom`` reads from, relative imports resolved against ``package``."""
    if not node.level:
        return node.module or ""
    parts = package.split(".")[: len(package.split(".")) - node.level + 1]
    return ".".join(parts + ([node.module] if node.module else []))


@functools.cache
def _is_module(name: str) -> bool:
    try:
        _source_path(name)
    except LookupError:
        return False
    return True


@functools.cache
def _root() -> Path:
    spec = importlib.util.find_spec(PACKAGE)
    assert spec is not None and spec.origin is not None
    return Path(spec.origin).parent


def _source_path(name: str) -> Path:
    """The source file of the ``rtahs`` module ``name`` (from the package folder, not imported)."""
    relative = Path(*name.split(".")[1:])
    for path in (_root() / relative.with_suffix(".py"), _root() / relative / "__init__.py"):
        if path.is_file():
            return path
    raise LookupError(f"no source file for module {name}")


def _module_of(path: Path) -> str:
    """The dotted name of a source file inside ``rtahs`` ("" for a file elsewhere, e.g. a test's):
    never its absolute path, so that a fingerprint does not depend on where the code is."""
    try:
        relative = path.resolve().relative_to(_root().parent)
    except ValueError:
        return ""
    return ".".join(relative.with_suffix("").parts)
