"""Every rig and controller setting a campaign may give, read from the models themselves.

``setting_rows()`` walks ``RigConfig`` and ``ControllerConfig`` (``rtahs.config``): per leaf
field its dotted path (``rig.motor.transport_delay_ms``; a list of models as ``rig.faults[].kind``),
unit (from the name's suffix, else the ``[unit]`` that ends its description), default, allowed
range and meaning (the field's ``description``). ``rtahs settings`` prints them.
"""

from __future__ import annotations

import re
import typing
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from rtahs.campaign.errors import bounds_at, format_value, interval, unit_of
from rtahs.config import ControllerConfig, RigConfig

_UNIT_AT_END = re.compile(r"\[([^\]]+)\]\)?$")


@dataclass(frozen=True)
class SettingRow:
    path: str
    unit: str
    default: str
    allowed: str
    description: str


def _model_in(annotation: Any) -> tuple[type[BaseModel] | None, bool]:
    """The model an annotation holds (itself, or a list's items) and whether it is a list."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        return _model_in(args[0])
    if origin is list and args:
        inner, _ = _model_in(args[0])
        return inner, True
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation, False
    return None, False


def _rows(model: type[BaseModel], prefix: str) -> list[SettingRow]:
    rows = []
    for name, field in model.model_fields.items():
        path = f"{prefix}.{name}"
        inner, is_list = _model_in(field.annotation)
        if inner is not None:
            rows += _rows(inner, path + ("[]" if is_list else ""))
            continue
        description = field.description or ""
        found = _UNIT_AT_END.search(description)
        unit = unit_of(name) or (found.group(1) if found and found.group(1) != "-" else "")
        default = "(required)" if field.is_required() else format_value(field.get_default(call_default_factory=True))
        rows.append(SettingRow(path, unit, default, _allowed(model, name, field.annotation, unit), description))
    return rows


def _allowed(model: type[BaseModel], name: str, annotation: Any, unit: str) -> str:
    """The choices of a ``Literal``, else the numeric range (a list's: of each item), with the unit."""
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    if typing.get_origin(annotation) is typing.Literal:
        return ", ".join(map(str, typing.get_args(annotation)))
    bounds, _ = bounds_at(model, (name, "0") if typing.get_origin(annotation) is list else (name,))
    return interval(bounds, unit) + (" each" if bounds and typing.get_origin(annotation) is list else "")


def setting_rows() -> list[SettingRow]:
    """Every leaf setting of the rig and the controller, in the models' order."""
    return _rows(RigConfig, "rig") + _rows(ControllerConfig, "controller")
