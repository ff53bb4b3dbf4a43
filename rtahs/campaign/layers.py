"""A run's input mapping assembled from layers, remembering which document supplied each part.

A run's rig (or controller, or parameters) is the model's defaults under the campaign's block,
the step's block and the grid point's values. ``Layered`` merges those (mappings merge key by
key, anything else replaces) and keeps, for every path it was given, the document and dotted
path the value came from, so that a validation error on the merged mapping names the line the
user wrote (``procedures/x.yaml:7`` for a protocol default, ``--set ...`` for an override).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from rtahs.campaign.errors import Loc, Location, from_validation
from rtahs.campaign.loader import Document, join

M = TypeVar("M", bound=BaseModel)


class Layered:
    """A nested mapping built by ``overlay``/``put``; ``locate`` finds who supplied a path.

    Paths nobody supplied (the model's own defaults) are located under ``fallback``: a document
    and the dotted path the section would have there (``steps.0.params``).
    """

    def __init__(self, fallback: tuple[Document, str], base: Mapping[str, Any] | None = None) -> None:
        self.tree: dict[str, Any] = copy.deepcopy(dict(base or {}))
        self._fallback = fallback
        self._sources: dict[Loc, tuple[Document, str]] = {}

    def overlay(self, values: Mapping[str, Any], document: Document, docpath: str, at: Loc = ()) -> None:
        """Merge ``values`` (found at ``docpath`` in ``document``) into the mapping at ``at``."""
        for key, value in values.items():
            path, source = at + (str(key),), join(docpath, key)
            if isinstance(value, Mapping):
                self._mapping_at(path)
                self._sources[path] = (document, source)  # merged into: what was below stays supplied
                self.overlay(value, document, source, path)
            else:
                self.put(path, value, document, source)

    def put(self, path: Loc, value: Any, document: Document, docpath: str) -> None:
        """Set ``path`` to ``value`` (replacing whatever was there), supplied at ``docpath``."""
        self._mapping_at(path[:-1])[path[-1]] = copy.deepcopy(value)
        self._forget(path)
        self._sources[path] = (document, docpath)

    def locate(self, loc: Loc) -> Location:
        """Where the value at ``loc`` came from: its nearest supplied ancestor, else the first value
        supplied below it (an unknown section that only a grid key put there), else the fallback."""
        for n in range(len(loc), 0, -1):
            if loc[:n] in self._sources:
                document, docpath = self._sources[loc[:n]]
                return document.locate(join(docpath, *loc[n:]))
        below = next((source for path, source in self._sources.items() if path[: len(loc)] == loc), None)
        if below is not None:
            document, docpath = below
            return document.locate(docpath)
        document, prefix = self._fallback
        return document.locate(join(prefix, *loc))

    def validate(self, model: type[M], data: Mapping[str, Any] | None = None) -> M:
        """``data`` (default: the merged mapping) as ``model``; errors located by ``locate``."""
        try:
            return model.model_validate(self.tree if data is None else data)
        except ValidationError as exc:
            raise from_validation(exc, model, self.locate) from None

    def _mapping_at(self, path: Loc) -> dict[str, Any]:
        """The mapping at ``path``, created (replacing any non-mapping on the way) if needed."""
        node = self.tree
        for n, key in enumerate(path):
            if not isinstance(node.get(key), dict):
                node[key] = {}
                self._forget(path[: n + 1])
            node = node[key]
        return node

    def _forget(self, path: Loc) -> None:
        """Drop the sources at and below ``path`` (their values were replaced)."""
        for known in [p for p in self._sources if p[: len(path)] == path]:
            del self._sources[known]
