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

    def locate(self, path: str) -> Location:
        """Where the value at ``path`` came from: a ``--set`` entry, its line, or its nearest parent's line."""
        covering = [key for key in self.overrides if path == key or path.startswith(key + ".")]
        if covering:
            return Location(SET_FILE, None, path, self.overrides[max(covering, key=len)])
        if path in self.lines:
            return Location(self.file, self.lines[path], path)
        below = [entry for key, entry in self.overrides.items() if not path or key.startswith(path + ".")]
        if below:
            return Location(SET_FILE, None, path, below[0])
        parent = path
        while parent not in self.lines:
            parent = parent.rpartition(".")[0]
        return Location(self.file, self.lines[parent], path)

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
