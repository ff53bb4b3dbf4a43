"""Nested mappings as dotted keys (``{"rig": {"motor": {"stroke_mm": 40}}}`` -> ``rig.motor.stroke_mm``):
the one flattener of runs.parquet's columns, the report's settings and a replay's overrides."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def flatten(mapping: Mapping[str, Any], prefix: str = "", *, keep_empty: bool = True) -> dict[str, Any]:
    """Every leaf of ``mapping`` under its dotted path (``prefix.`` first, when given), in order.

    A nested empty mapping is a leaf of its own (``{}``) when ``keep_empty``, and gives nothing
    otherwise (it sets nothing)."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping) and (value or not keep_empty):
            out.update(flatten(value, name, keep_empty=keep_empty))
        else:
            out[name] = value
    return out
