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
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import inspect
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from rtahs.procedures import registry
from rtahs.rig.registry import BACKEND_MODULES

FINGERPRINT_HEX = 16
# the loop, the recording, and every rig backend (the registry names them by string, not by import)
SIMULATION_ROOTS = ("rtahs.execution", "rtahs.recording", *sorted(BACKEND_MODULES))
STEP_METHODS = ("summarize", "compare", "notes", "figures")  # rebuilt from stored data every session: in neither
ANALYSIS_METHODS = ("analyze",)
PACKAGE = "rtahs"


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
    trees: dict[str, str] = {}
    todo: list[str] = []
    for path, methods in stripped:
        tree = _without_methods(ast.parse(path.read_bytes()), methods)
        module = _module_of(path)
        trees[f"{module or path.name} without {','.join(methods)}"] = ast.dump(tree)
        todo += _imported(tree, module.rpartition(".")[0], used=_used_names(tree))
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
    """The ``rtahs`` module ``name``'s syntax tree (dumped) and the ``rtahs`` modules it imports."""
    source = _source_path(name)
    tree = ast.parse(source.read_bytes())
    return ast.dump(tree), tuple(_imported(tree, name if source.name == "__init__.py" else name.rpartition(".")[0]))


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


def _imported(tree: ast.Module, package: str, used: set[str] | None = None) -> list[str]:
    """The ``rtahs`` modules ``tree`` imports (``used``: only those whose bound names it reads)."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                bound = alias.asname or alias.name.partition(".")[0]
                if alias.name.startswith(PACKAGE + ".") and (used is None or bound in used):
                    found.append(alias.name)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node, package)
            for alias in node.names:
                if not (base == PACKAGE or base.startswith(PACKAGE + ".")) or (used is not None and (alias.asname or alias.name) not in used):
                    continue
                submodule = f"{base}.{alias.name}"
                found.append(submodule if _is_module(submodule) else base)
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
