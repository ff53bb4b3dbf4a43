"""``--set KEY=VALUE``: edits of the raw campaign document, applied before validation.

KEY is a dotted path; list items are addressed by index (``steps.0``) or by their ``name``
(``steps.sweep``); missing mapping levels are created; at each mapping level the longest run of
path parts that names an existing key is taken as one key, so dotted grid keys can be replaced
(``steps.0.grid.product.rig.tunnel.wind_speed_m_s=[1, 2]``). VALUE is parsed as YAML (``12``,
``1.5``, ``1e9``, ``true``, ``[1, 2]``, ``none`` is the string 'none') with the campaign files'
reader and its limits (``loader.parse_value``). A path that cannot be set raises
``CampaignError`` naming the ``--set`` entry; unknown field names are left to schema validation,
which reports them at the ``--set`` through ``Document.overrides``.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

from rtahs.campaign.errors import NO_VALUE, CampaignError, type_name
from rtahs.campaign.loader import SET_FILE, Document, join, parse_value


def apply_overrides(document: Document, entries: Sequence[str]) -> Document:
    """A copy of ``document`` with every ``KEY=VALUE`` of ``entries`` applied in order."""
    if not entries:
        return document
    data = {} if document.data is None else copy.deepcopy(document.data)
    overrides = dict(document.overrides)
    for entry in entries:
        parts, value = parse_entry(entry)
        path = _assign(data, parts, value, entry)
        overrides = {key: e for key, e in overrides.items() if key != path and not key.startswith(path + ".")}
        overrides[path] = entry
    return Document(document.file, data, document.lines, overrides, document.files)


def _error(entry: str, field: str, allowed: str) -> CampaignError:
    return CampaignError(SET_FILE, None, field, NO_VALUE, allowed, entry=entry)


def parse_entry(entry: str) -> tuple[list[str], Any]:
    """The one ``--set`` grammar (campaign and replay): ``KEY=VALUE``, KEY dotted, VALUE read as
    YAML the way a campaign file is (``loader.parse_value``); the key's parts and the value, or a
    ``CampaignError`` naming the entry."""
    key, sep, text = entry.partition("=")
    parts = key.strip().split(".")
    if not sep or not all(parts):
        raise _error(entry, "", "expected KEY=VALUE with a dotted KEY (e.g. rig.motor.stroke_mm=30)")
    try:
        value = parse_value(text)
    except ValueError as exc:
        raise _error(entry, key.strip(), f"invalid YAML value: {exc}") from None
    return parts, value


def _assign(data: Any, parts: list[str], value: Any, entry: str) -> str:
    """Set ``value`` at ``parts`` inside ``data``; returns the canonical dotted path (indices as numbers)."""
    node, done, i = data, [], 0
    while True:
        if isinstance(node, dict):
            key, used = _mapping_key(node, parts[i:])
        elif isinstance(node, list):
            key, used = _list_index(node, parts[i], entry, join(*done, parts[i])), 1
        else:
            where = join(*done)
            raise _error(entry, where, f"cannot set inside {type_name(node)}" if where else "the document is not a mapping")
        done.append(key)
        i += used
        if i == len(parts):
            node[key] = value
            return join(*done)
        if isinstance(node, dict) and key not in node:
            node[key] = {}
        node = node[key]


def _mapping_key(node: dict, rest: list[str]) -> tuple[Any, int]:
    """The existing key spelled by the longest prefix of ``rest``, else its first part (new key)."""
    for n in range(len(rest), 0, -1):
        spelled = ".".join(rest[:n])
        for key in node:
            if str(key) == spelled:
                return key, n
    return rest[0], 1


def _list_index(node: list, part: str, entry: str, field: str) -> int:
    if part.isdigit():
        index = int(part)
        if index >= len(node):
            raise _error(entry, field, f"index out of range (the list has {len(node)} items)")
        return index
    names = [item.get("name") for item in node if isinstance(item, dict)]
    for index, item in enumerate(node):
        if isinstance(item, dict) and item.get("name") == part:
            return index
    raise _error(entry, field, f"no item named {part!r}; names: {', '.join(map(str, names)) or 'none'}")
