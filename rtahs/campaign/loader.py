"""YAML documents with the line of every value, so errors can name the line the user wrote.

``load_document`` composes the file with PyYAML's ``SafeLoader`` (with YAML 1.2 floats: ``1e9``
is a number) and builds plain Python data (dicts, lists, scalars) together with
``Document.lines``: dotted path (``steps.0.params.mass_kg``) -> 1-based line of the key (mapping
entries) or item (list entries). Broken YAML, duplicate keys, non-scalar keys, unreadable files
and input beyond the limits below (file size, nesting, values after alias expansion, key length)
raise ``CampaignError`` with the line of the problem, before anything large is built.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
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


MAX_FILE_BYTES = 1_000_000  # a campaign file (the thesis's largest is 3 kB)
MAX_DEPTH = 20  # nesting of mappings and lists (a campaign needs 7: steps.0.rig.tunnel.coefficients.cd.0)
MAX_VALUES = 100_000  # values in a document once its aliases are expanded (an alias bomb stops here)
MAX_KEY_CHARS = 128  # a mapping key (field names, grid keys, reference keys)

FLOAT_TAG = "tag:yaml.org,2002:float"
MERGE_TAG = "tag:yaml.org,2002:merge"
COLLECTION_TAGS = ("tag:yaml.org,2002:map", "tag:yaml.org,2002:seq")  # what a mapping or list resolves to untagged
# YAML 1.2 core schema floats: an exponent needs no dot (1e9, 1.0e-9); PyYAML's YAML 1.1
# resolver reads 1e9 as a string. Underscores (1_000.5) as YAML 1.1 allows; .inf and .nan.
FLOAT_1_2 = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                          |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
                          |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                          |[-+]?\.(?:inf|Inf|INF)
                          |\.(?:nan|NaN|NAN))$""", re.X)


class CampaignLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 floats that stops composing below ``MAX_DEPTH`` levels
    (PyYAML composes recursively: a deep enough document would exhaust Python's stack)."""

    def __init__(self, stream: str, file: str) -> None:
        super().__init__(stream)
        self.file = file
        self.depth = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        self.depth += 1
        try:
            if self.depth > MAX_DEPTH:
                line = self.peek_event().start_mark.line + 1
                raise CampaignError(self.file, line, "", NO_VALUE, f"nested more than {MAX_DEPTH} levels deep")
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


CampaignLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != FLOAT_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
CampaignLoader.add_implicit_resolver(FLOAT_TAG, FLOAT_1_2, list("-+0123456789."))


def parse_document(text: str, file: str) -> Document:
    """The document in ``text``; ``file`` names it in errors.

    Refused (``CampaignError`` at the line): broken YAML, duplicate keys, non-scalar or overlong
    keys, recursive aliases, nesting deeper than ``MAX_DEPTH`` and more than ``MAX_VALUES`` values
    after alias expansion. Merge keys (``<<: *base``) merge as YAML says: the mapping's own keys win.
    """
    lines: dict[str, int] = {"": 1}
    try:
        loader = CampaignLoader(text, file)
        try:
            node = loader.get_single_node()
            data = None
            if node is not None:
                lines[""] = node.start_mark.line + 1
                data = _Builder(loader, file, lines).build(node, "", frozenset(), 0)
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "cannot parse"
        raise CampaignError(file, None if mark is None else mark.line + 1, "", NO_VALUE, f"invalid YAML: {problem}") from None
    except yaml.YAMLError as exc:
        raise CampaignError(file, None, "", NO_VALUE, f"invalid YAML: {' '.join(str(exc).split())}") from None
    return Document(file, data, lines)


class _Builder:
    """Plain data of a composed document, recording the line of every path and counting values."""

    def __init__(self, loader: CampaignLoader, file: str, lines: dict[str, int]) -> None:
        self.loader = loader
        self.file = file
        self.lines = lines
        self.values = 0

    def error(self, node: yaml.Node, path: str, allowed: str) -> CampaignError:
        return CampaignError(self.file, node.start_mark.line + 1, path, NO_VALUE, allowed)

    def build(self, node: yaml.Node, path: str, active: frozenset[int], depth: int) -> Any:
        """The data of ``node`` at ``path``; ``active`` holds the collections being built around it."""
        self.values += 1
        if self.values > MAX_VALUES:
            raise self.error(node, path, f"more than {MAX_VALUES} values once aliases are expanded (an alias bomb?)")
        if depth > MAX_DEPTH:
            raise self.error(node, path, f"nested more than {MAX_DEPTH} levels deep once aliases are expanded")
        if id(node) in active:
            raise self.error(node, path, "recursive alias")
        if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)) and node.tag not in COLLECTION_TAGS:
            raise self.error(node, path, f"the tag {node.tag!r} is not allowed: a campaign holds plain mappings and lists")
        if isinstance(node, yaml.MappingNode):
            return self._mapping(node, path, active | {id(node)}, depth + 1)
        if isinstance(node, yaml.SequenceNode):
            return self._sequence(node, path, active | {id(node)}, depth + 1)
        return self._scalar(node, path)

    def _scalar(self, node: yaml.Node, path: str) -> Any:
        """The value of a scalar node; one Python cannot make (an integer of more than 4300 digits,
        a date like 2021-13-45) is refused like broken YAML."""
        try:
            return self.loader.construct_object(node, deep=True)
        except ValueError as exc:
            raise self.error(node, path, f"cannot read this value: {str(exc).partition(';')[0]}") from None

    def _mapping(self, node: yaml.MappingNode, path: str, active: frozenset[int], depth: int) -> dict[Any, Any]:
        own = {id(key) for key, _ in node.value if key.tag != MERGE_TAG}
        self.loader.flatten_mapping(node)  # merged entries first, then the mapping's own: later wins, as in PyYAML
        out: dict[Any, Any] = {}
        seen_own: set[Any] = set()
        for key_node, value_node in node.value:
            line = key_node.start_mark.line + 1
            if not isinstance(key_node, yaml.ScalarNode):
                raise self.error(key_node, path, "mapping keys must be plain scalars")
            key = self._scalar(key_node, path)
            if len(str(key)) > MAX_KEY_CHARS:
                raise self.error(key_node, path, f"a key is at most {MAX_KEY_CHARS} characters (this one has {len(str(key))})")
            child = join(path, key)
            if id(key_node) in own:
                if key in seen_own:
                    raise CampaignError(self.file, line, child, NO_VALUE, "duplicate key")
                seen_own.add(key)
            if key in out:  # a merged value the mapping's own (or a later merged one) replaces
                _drop_lines(self.lines, child, out[key])
            self.lines[child] = line
            out[key] = self.build(value_node, child, active, depth)
        return out

    def _sequence(self, node: yaml.SequenceNode, path: str, active: frozenset[int], depth: int) -> list[Any]:
        items = []
        for index, item in enumerate(node.value):
            child = join(path, index)
            self.lines[child] = item.start_mark.line + 1
            items.append(self.build(item, child, active, depth))
        return items


def _drop_lines(lines: dict[str, int], path: str, value: Any) -> None:
    """Forget the lines of ``path`` and of every path inside ``value``, the data built there: the
    cost of the value, not of the document (a scan of every line per merged key was quadratic)."""
    lines.pop(path, None)
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, item in items:
        _drop_lines(lines, join(path, key), item)


INCLUDE = "include"
REFERENCE = "reference"
MAX_INCLUDES = 20
CAMPAIGN_SUFFIXES = (".yaml", ".yml")


def parse_value(text: str) -> Any:
    """A ``--set`` value read as a campaign file is read (YAML 1.2 numbers, the same limits);
    ``ValueError`` saying what is wrong with it when it cannot be read."""
    try:
        return parse_document(text, SET_FILE).data
    except CampaignError as exc:
        raise ValueError(exc.allowed.removeprefix("invalid YAML: ")) from None


def compose(document: Document, directory: Path) -> Document:
    """Splice the campaigns an ``include:`` list names (relative to ``directory``) into ``document``.

    Their steps come first, in order, each carrying its campaign's ``rig:``/``controller:`` blocks
    as step-level overrides (the step's own values win); their ``reference:`` blocks are merged
    under the including one's. Errors keep the included file and line. Includes do not nest.

    Only campaign files are read: a name must end in ``.yaml`` or ``.yml``, be included once, at
    most ``MAX_INCLUDES`` of them, and the file must hold a mapping with ``name`` and a ``steps``
    list; what a file that is not a campaign holds is never shown in an error.
    """
    data = document.data
    if not isinstance(data, dict) or INCLUDE not in data:
        return document
    names = data[INCLUDE]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names) or not names:
        raise document.error(INCLUDE, names, "must be a non-empty list of campaign file names")
    if len(names) > MAX_INCLUDES:
        raise document.error(INCLUDE, NO_VALUE, f"names {len(names)} files; at most {MAX_INCLUDES} may be included")
    steps: list[Any] = []
    lines = {key: line for key, line in document.lines.items() if not key.startswith("steps.") and not key.startswith(INCLUDE)}
    files: dict[str, str] = {}
    reference: dict[str, Any] = {}
    for k, name in enumerate(names):
        sub = _included(document, directory, names, k)
        for j, step in enumerate(sub.data["steps"]):
            merged = dict(step) if isinstance(step, dict) else step
            if isinstance(merged, dict):
                for section in ("rig", "controller"):
                    if isinstance(sub.data.get(section), dict):
                        merged[section] = _deep_merge(sub.data[section], merged.get(section) or {})
            files[f"steps.{len(steps)}"] = sub.file
            _move_lines(sub.lines, lines, f"steps.{j}", f"steps.{len(steps)}")
            steps.append(merged)
        for step_name in _reference_of(sub):
            files[join(REFERENCE, step_name)] = sub.file
            _move_lines(sub.lines, lines, join(REFERENCE, step_name), join(REFERENCE, step_name))
        reference.update(_reference_of(sub))
    own_steps = data.get("steps") or []
    for j, step in enumerate(own_steps if isinstance(own_steps, list) else []):
        _move_lines(document.lines, lines, f"steps.{j}", f"steps.{len(steps)}")
        steps.append(step)
    for step_name in _reference_of(document):  # the including campaign's own reference wins
        files.pop(join(REFERENCE, step_name), None)
        _move_lines(document.lines, lines, join(REFERENCE, step_name), join(REFERENCE, step_name))
    reference.update(_reference_of(document))
    composed = {key: value for key, value in data.items() if key != INCLUDE}
    composed["steps"] = steps
    composed[REFERENCE] = reference
    lines.setdefault("steps", document.lines.get(INCLUDE, 1))
    lines.setdefault(REFERENCE, document.lines.get(INCLUDE, 1))
    return Document(document.file, composed, lines, document.overrides, files)


def _included(document: Document, directory: Path, names: list[str], k: int) -> Document:
    """The campaign ``names[k]`` names, checked to be one (without showing what else it holds)."""
    name, where = names[k], join(INCLUDE, k)
    if not name.endswith(CAMPAIGN_SUFFIXES):
        raise document.error(where, name, f"must name a campaign file ({' or '.join('*' + s for s in CAMPAIGN_SUFFIXES)})")
    if name in names[:k]:
        raise document.error(where, name, f"is already included ({join(INCLUDE, names.index(name))})")
    path = directory / name
    if not is_file(path, lambda problem: document.error(where, name, problem)):
        raise document.error(where, name, f"no such campaign file {path}")
    sub = load_document(path)
    is_mapping = isinstance(sub.data, dict) and "name" in sub.data
    if is_mapping and INCLUDE in sub.data:
        raise sub.error(INCLUDE, sub.data[INCLUDE], "includes do not nest")
    if not is_mapping or not isinstance(sub.data.get("steps"), list):
        raise document.error(where, name, "is not a campaign file (a mapping with name and a steps list)")
    return sub


def _reference_of(document: Document) -> dict[str, Any]:
    """The ``reference:`` mapping of a campaign document (empty if it has none)."""
    value = document.data.get(REFERENCE)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise document.error(REFERENCE, value, "must be a mapping of step names to the thesis's values")
    return value


def _move_lines(source: Mapping[str, int], target: dict[str, int], old: str, new: str) -> None:
    """Copy the lines of ``old`` and everything below it in ``source`` to ``new`` in ``target``
    (replacing what ``target`` had at and below ``new``)."""
    for key in [key for key in target if key == new or key.startswith(new + ".")]:
        del target[key]
    for key, line in source.items():
        if key == old or key.startswith(old + "."):
            target[new + key[len(old):]] = line


def _deep_merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in top.items():
        out[key] = _deep_merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def load_document(path: Path) -> Document:
    """The YAML file at ``path`` (named as given in errors), at most ``MAX_FILE_BYTES`` long."""
    try:
        with path.open("rb") as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
        if len(raw) > MAX_FILE_BYTES:
            raise CampaignError(str(path), None, "", NO_VALUE, f"too large: a campaign file is at most {MAX_FILE_BYTES} bytes")
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise CampaignError(str(path), None, "", NO_VALUE, "not UTF-8 text") from None
    except OSError as exc:
        raise CampaignError(str(path), None, "", NO_VALUE, f"cannot read: {exc.strerror or exc}") from None
    return parse_document(text, str(path))


def is_file(path: Path, error: Callable[[str], CampaignError]) -> bool:
    """Whether ``path`` is a regular file; a name the system refuses to look up (too long, a
    loop of links) is ``error("cannot read: <why>")``, not an ``OSError``."""
    try:
        return path.is_file()
    except OSError as exc:
        raise error(f"cannot read: {exc.strerror or exc}") from None


def find_campaign(arg: str | Path) -> Path:
    """The campaign file ``arg`` names: as given, else (a bare name) in ``campaigns/``; ``.yaml`` optional."""
    given = Path(arg)
    candidates = [given]
    if not given.is_absolute() and len(given.parts) == 1:
        candidates.append(Path(CAMPAIGNS_DIR) / given)
    if not given.suffix:
        candidates += [c.with_name(c.name + ".yaml") for c in candidates]
    for candidate in candidates:
        if is_file(candidate, lambda problem: CampaignError(str(arg), None, "", NO_VALUE, problem)):
            return candidate
    raise CampaignError(str(arg), None, "", NO_VALUE, f"no such campaign file (looked in ./ and {CAMPAIGNS_DIR}/)")
