"""YAML documents with the line of every value, so errors can name the line the user wrote.

``load_document`` composes the file with PyYAML's ``SafeLoader`` and builds plain Python data
(dicts, lists, scalars) together with ``Document.lines``: dotted path (``steps.0.params.mass_kg``)
-> 1-based line of the key (mapping entries) or item (list entries). Broken YAML, duplicate keys,
non-scalar keys and unreadable files raise ``CampaignError`` with the line of the problem.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rtahs.campaign.errors import NO_VALUE, CampaignError, Location

CAMPAIGNS_DIR = "campaigns"
SET_FILE = "--set"


def join(*parts: Any) -> str:
    """The dotted path of ``parts`` (the empty path is the document's root)."""
    return ".".join(str(p) for p in parts if p != "")


@dataclass(frozen=True)
class Document:
    """A YAML document's data, the line of each dotted path, and the paths ``--set`` replaced.

    ``overrides`` maps a dotted path (list indices as numbers) to the ``KEY=VALUE`` text of the
    ``--set`` that supplied everything at and below it.
    """

    file: str
    data: Any
    lines: Mapping[str, int]
    overrides: Mapping[str, str] = field(default_factory=dict)
    files: Mapping[str, str] = field(default_factory=dict)  # path prefix -> file it was included from

    def file_of(self, path: str) -> str:
        """The file that supplied ``path``: an included campaign's, or this document's."""
        prefixes = [key for key in self.files if path == key or path.startswith(key + ".")]
        return self.files[max(prefixes, key=len)] if prefixes else self.file

    def locate(self, path: str) -> Location:
        """Where the value at ``path`` came from: a ``--set`` entry, its line, or its nearest parent's line."""
        covering = [key for key in self.overrides if path == key or path.startswith(key + ".")]
        if covering:
            return Location(SET_FILE, None, path, self.overrides[max(covering, key=len)])
        if path in self.lines:
            return Location(self.file_of(path), self.lines[path], path)
        below = [entry for key, entry in self.overrides.items() if not path or key.startswith(path + ".")]
        if below:
            return Location(SET_FILE, None, path, below[0])
        parent = path
        while parent not in self.lines:
            parent = parent.rpartition(".")[0]
        return Location(self.file_of(parent), self.lines[parent], path)

    def error(self, path: str, value: Any = NO_VALUE, allowed: str = "") -> CampaignError:
        return CampaignError.at(self.locate(path), value, allowed)


def parse_document(text: str, file: str) -> Document:
    """The document in ``text``; ``file`` names it in errors."""
    lines: dict[str, int] = {"": 1}
    try:
        loader = yaml.SafeLoader(text)
        try:
            node = loader.get_single_node()
            data = None
            if node is not None:
                lines[""] = node.start_mark.line + 1
                data = _build(loader, node, "", lines, file, set())
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "cannot parse"
        raise CampaignError(file, None if mark is None else mark.line + 1, "", NO_VALUE, f"invalid YAML: {problem}") from None
    except yaml.YAMLError as exc:
        raise CampaignError(file, None, "", NO_VALUE, f"invalid YAML: {' '.join(str(exc).split())}") from None
    return Document(file, data, lines)


def _build(loader: yaml.SafeLoader, node: yaml.Node, path: str, lines: dict[str, int], file: str, active: set[int]) -> Any:
    """Plain data of ``node``, recording the line of every path below ``path``."""
    if id(node) in active:
        raise CampaignError(file, node.start_mark.line + 1, path, NO_VALUE, "recursive alias")
    if isinstance(node, yaml.MappingNode):
        active = active | {id(node)}
        loader.flatten_mapping(node)
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            line = key_node.start_mark.line + 1
            if not isinstance(key_node, yaml.ScalarNode):
                raise CampaignError(file, line, path, NO_VALUE, "mapping keys must be plain scalars")
            key = loader.construct_object(key_node, deep=True)
            child = join(path, key)
            if key in out:
                raise CampaignError(file, line, child, NO_VALUE, "duplicate key")
            lines[child] = line
            out[key] = _build(loader, value_node, child, lines, file, active)
        return out
    if isinstance(node, yaml.SequenceNode):
        active = active | {id(node)}
        items = []
        for index, item in enumerate(node.value):
            child = join(path, index)
            lines[child] = item.start_mark.line + 1
            items.append(_build(loader, item, child, lines, file, active))
        return items
    return loader.construct_object(node, deep=True)


INCLUDE = "include"


def compose(document: Document, directory: Path) -> Document:
    """Splice the campaigns an ``include:`` list names (relative to ``directory``) into ``document``.

    Their steps come first, in order, each carrying its campaign's ``rig:``/``controller:`` blocks
    as step-level overrides (the step's own values win); their ``reference:`` blocks are merged
    under the including one's. Errors keep the included file and line. Includes do not nest.
    """
    data = document.data
    if not isinstance(data, dict) or INCLUDE not in data:
        return document
    names = data[INCLUDE]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names) or not names:
        raise document.error(INCLUDE, names, "must be a non-empty list of campaign file names")
    steps: list[Any] = []
    lines = {key: line for key, line in document.lines.items() if not key.startswith("steps.") and not key.startswith(INCLUDE)}
    files: dict[str, str] = {}
    reference: dict[str, Any] = {}
    for k, name in enumerate(names):
        path = directory / name
        if not path.is_file():
            raise document.error(join(INCLUDE, k), name, f"no such campaign file {path}")
        sub = load_document(path)
        if isinstance(sub.data, dict) and INCLUDE in sub.data:
            raise sub.error(INCLUDE, sub.data[INCLUDE], "includes do not nest")
        if not isinstance(sub.data, dict) or not isinstance(sub.data.get("steps"), list):
            raise sub.error("steps", sub.data.get("steps") if isinstance(sub.data, dict) else sub.data, "an included campaign must have steps")
        for j, step in enumerate(sub.data["steps"]):
            index = len(steps)
            merged = dict(step) if isinstance(step, dict) else step
            if isinstance(merged, dict):
                for section in ("rig", "controller"):
                    if isinstance(sub.data.get(section), dict):
                        merged[section] = _deep_merge(sub.data[section], merged.get(section) or {})
            steps.append(merged)
            old, new = f"steps.{j}", f"steps.{index}"
            for key, line in sub.lines.items():
                if key == old or key.startswith(old + "."):
                    lines[new + key[len(old):]] = line
            files[new] = sub.file
        reference.update(sub.data.get("reference") or {})
    own_steps = data.get("steps") or []
    for j, step in enumerate(own_steps if isinstance(own_steps, list) else []):
        index = len(steps)
        steps.append(step)
        for key, line in document.lines.items():
            if key == f"steps.{j}" or key.startswith(f"steps.{j}."):
                lines[f"steps.{index}" + key[len(f"steps.{j}"):]] = line
    reference.update(data.get("reference") or {})
    composed = {key: value for key, value in data.items() if key != INCLUDE}
    composed["steps"] = steps
    composed["reference"] = reference
    lines.setdefault("steps", document.lines.get(INCLUDE, 1))
    return Document(document.file, composed, lines, document.overrides, files)


def _deep_merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in top.items():
        out[key] = _deep_merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def load_document(path: Path) -> Document:
    """The YAML file at ``path`` (named as given in errors)."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise CampaignError(str(path), None, "", NO_VALUE, "not UTF-8 text") from None
    except OSError as exc:
        raise CampaignError(str(path), None, "", NO_VALUE, f"cannot read: {exc.strerror or exc}") from None
    return parse_document(text, str(path))


def find_campaign(arg: str | Path) -> Path:
    """The campaign file ``arg`` names: as given, else (a bare name) in ``campaigns/``; ``.yaml`` optional."""
    given = Path(arg)
    candidates = [given]
    if not given.is_absolute() and len(given.parts) == 1:
        candidates.append(Path(CAMPAIGNS_DIR) / given)
    if not given.suffix:
        candidates += [c.with_name(c.name + ".yaml") for c in candidates]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise CampaignError(str(arg), None, "", NO_VALUE, f"no such campaign file (looked in ./ and {CAMPAIGNS_DIR}/)")
