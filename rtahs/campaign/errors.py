"""A user's mistake in a campaign, as one line naming where, the field, the value and what is allowed.

``CampaignError`` is the only exception the campaign front end (loader, overrides, schema, plan)
lets through for bad input; the CLI prints ``str(error)`` and exits 2 (DESIGN.md section 7)::

    campaigns/x.yaml:12: steps.0.params.mass_kg = -3.0: must be > 0
    --set rig.motr.x=1: rig.motr: unknown field; allowed: kind, motor, load_cell, ...

``from_validation`` turns the first error of a pydantic ``ValidationError`` into one, given a
function that maps the error's location to the place in the user's files that supplied it.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError


class _NoValue:
    def __repr__(self) -> str:
        return "NO_VALUE"


NO_VALUE: Any = _NoValue()
"""Marks an error without a value to show (an unknown or missing field, broken YAML)."""

MAX_VALUE_CHARS = 60


@dataclass(frozen=True)
class Location:
    """Where a value came from: a file and line (``line`` None if unknown), or a ``--set`` entry.

    ``field`` is the dotted path of the value in that document (``steps.0.params.mass_kg``);
    ``entry`` is the ``KEY=VALUE`` text of the ``--set`` that supplied it (file ``"--set"``).
    """

    file: str
    line: int | None
    field: str
    entry: str = ""

    def __str__(self) -> str:
        """Where, as an error line starts: ``file:line``, ``--set KEY=VALUE`` or the file alone."""
        return self.file + (f":{self.line}" if self.line is not None else "") + (f" {self.entry}" if self.entry else "")


class CampaignError(Exception):
    """Invalid campaign input. ``str()`` is one line: ``file:line: field = value: allowed``.

    ``line`` may be None, ``field`` may be empty (broken YAML) and ``value`` may be ``NO_VALUE``;
    the parts that are missing are left out of the line. ``allowed`` says what is allowed (or what
    went wrong, when nothing more specific can be said).
    """

    def __init__(self, file: str, line: int | None, field: str, value: Any = NO_VALUE, allowed: str = "", *, entry: str = "") -> None:
        self.file = file
        self.line = line
        self.field = field
        self.value = value
        self.allowed = allowed
        self.entry = entry
        super().__init__(str(self))

    @classmethod
    def at(cls, location: Location, value: Any = NO_VALUE, allowed: str = "") -> CampaignError:
        return cls(location.file, location.line, location.field, value, allowed, entry=location.entry)

    def __str__(self) -> str:
        where = str(Location(self.file, self.line, self.field, self.entry))
        subject = " = ".join(part for part in (self.field, format_value(self.value) if self.value is not NO_VALUE else "") if part)
        return _one_line(": ".join(part for part in (where, subject, self.allowed) if part))


def _one_line(text: str) -> str:
    """``text`` with every unprintable character (a newline in a YAML key) written as its escape."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def format_value(value: Any) -> str:
    """A value as it appears in an error line: one line, at most ``MAX_VALUE_CHARS`` characters."""
    text = " ".join(repr(value).split())
    return text if len(text) <= MAX_VALUE_CHARS else text[: MAX_VALUE_CHARS - 3] + "..."


def type_name(value: Any) -> str:
    """The YAML-facing name of a value's type: 'a number', 'a string', 'a mapping', ..."""
    names = {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list",
             dict: "a mapping", type(None): "null"}
    return names.get(type(value), type(value).__name__)


_EXPECTED = {
    "float_type": "a number", "float_parsing": "a number", "int_type": "an integer", "int_from_float": "an integer",
    "int_parsing": "an integer", "string_type": "a string", "bool_type": "true or false", "list_type": "a list",
    "tuple_type": "a list", "dict_type": "a mapping", "model_type": "a mapping", "model_attributes_type": "a mapping",
    "dataclass_type": "a mapping",
}
_BOUNDS = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="), "less_than": ("lt", "<"),
           "less_than_equal": ("le", "<=")}
_OPERATORS = dict(_BOUNDS.values())  # gt -> >, ...

# Names a speed had when it shared ``_ms`` with milliseconds: refused, with the name to use.
RENAMED = {"wind_speed_ms": "wind_speed_m_s", "lock_in_ms": "lock_in_m_s", "wind_speed_at_peak_ms": "wind_speed_at_peak_m_s",
           "lock_in_lower_ms": "lock_in_lower_m_s", "lock_in_upper_ms": "lock_in_upper_m_s"}

# Unit of a field from its name's suffix (DESIGN.md section 7); longest suffixes first.
_UNITS = (
    ("_deg_per_hz", "deg/Hz"), ("_s2_per_s", "s^2/s"), ("_s_per_s", "s/s"), ("_per_s", "1/s"), ("_m_s", "m/s"), ("_kgm2", "kg m^2"), ("_ms2", "m/s^2"),
    ("_rads2", "rad/s^2"), ("_pct", "%"), ("_deg", "deg"), ("_rad", "rad"), ("_hz", "Hz"), ("_kg", "kg"), ("_mm", "mm"),
    ("_um", "um"), ("_ms", "ms"), ("_nm", "N m"), ("_n", "N"), ("_m", "m"), ("_s", "s"),
)


def unit_of(name: str) -> str:
    """The unit a field's name declares by its suffix (``amplitude_mm`` -> mm), or ''."""
    return next((unit for suffix, unit in _UNITS if name.endswith(suffix)), "")


def _number(bound: Any) -> str:
    return format(bound, "g") if isinstance(bound, float) else str(bound)


def describe(error: dict[str, Any], allowed_fields: list[str] | None, bounds: dict[str, Any] | None = None, unit: str = "") -> str:
    """What a pydantic error (one item of ``ValidationError.errors()``) says is allowed.

    ``bounds`` are the field's own (``{"gt": 0, "le": 1000}``) and ``unit`` the one its name
    declares: a bound error then states the whole range (``must be > 0; allowed: (0, 1000] Hz``).
    """
    kind, ctx = error["type"], error.get("ctx") or {}
    if kind == "extra_forbidden":
        return "unknown field" + (f"; allowed: {', '.join(allowed_fields)}" if allowed_fields else "")
    if kind == "missing":
        return "required field missing"
    if kind == "finite_number":
        return "must be a finite number (not .nan or .inf)"
    if kind in _EXPECTED:
        return f"expected {_EXPECTED[kind]}, got {type_name(error['input'])}"
    if kind in _BOUNDS:
        key, op = _BOUNDS[kind]
        violated = f"must be {op} {_number(ctx[key])}"
        if len(bounds or {}) == 2:  # bounded on both sides: the whole range too
            return f"{violated}; allowed: {interval(bounds or {}, unit)}"
        return f"{violated} {unit}".rstrip()
    if kind == "literal_error":
        return f"must be one of {ctx['expected']}"
    if kind == "string_pattern_mismatch":
        return f"must match {ctx['pattern']}"
    if kind == "string_too_long":
        return f"must be at most {ctx['max_length']} characters long"
    if kind == "too_short":
        return "must not be empty" if ctx.get("min_length") == 1 else f"needs at least {ctx['min_length']} items"
    if kind == "too_long":
        return f"allows at most {ctx['max_length']} items"
    if kind in ("value_error", "assertion_error") and "error" in ctx:
        return str(ctx["error"])
    return error["msg"][0].lower() + error["msg"][1:]


def interval(bounds: dict[str, Any], unit: str) -> str:
    """The range ``bounds`` allow, with ``unit``: ``(0, 1000] Hz``, ``>= 0 %`` (one side), or '' (none)."""
    low = next(((key, bounds[key]) for key in ("gt", "ge") if key in bounds), None)
    high = next(((key, bounds[key]) for key in ("lt", "le") if key in bounds), None)
    unit = f" {unit}" if unit else ""
    if low is not None and high is not None:
        return f"{'(' if low[0] == 'gt' else '['}{_number(low[1])}, {_number(high[1])}{')' if high[0] == 'lt' else ']'}{unit}"
    one = low or high
    return f"{_OPERATORS[one[0]]} {_number(one[1])}{unit}" if one else ""


Loc = tuple[str, ...]


def loc_path(loc: tuple[Any, ...]) -> Loc:
    """A pydantic error location as path parts, without pydantic's own tags (``[key]``)."""
    return tuple(str(part) for part in loc if part != "[key]")


def from_validation(exc: ValidationError, model: type[BaseModel], locate: Callable[[Loc], Location]) -> CampaignError:
    """The first error of ``exc`` (raised validating ``model``) at the location ``locate`` gives."""
    error = exc.errors()[0]
    loc = loc_path(error["loc"])
    if error["type"] == "extra_forbidden":
        renamed = RENAMED.get(loc[-1]) if loc else None
        hint = f"; renamed {renamed} (a speed ends in _m_s, _ms is milliseconds)" if renamed else ""
        return CampaignError.at(locate(loc), NO_VALUE, describe(error, fields_at(model, loc[:-1])) + hint)
    value = NO_VALUE if error["type"] == "missing" else error["input"]
    return CampaignError.at(locate(loc), value, describe(error, None, *bounds_at(model, loc)))


def _annotation_at(model: type[BaseModel], loc: Loc) -> tuple[Any, list[Any], str] | None:
    """(annotation, constraint metadata, name of the innermost model field on the way) of the value
    at ``loc`` inside ``model`` (None if unknown)."""
    annotation: Any = model
    metadata: list[Any] = []
    name = ""
    for part in loc:
        annotation, _ = _unwrap(annotation)
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            field = annotation.model_fields.get(part)
            if field is None:
                return None
            annotation, metadata, name = field.annotation, list(field.metadata), part
        elif typing.get_origin(annotation) in (list, dict, tuple):
            annotation, metadata = (typing.get_args(annotation)[-1] if typing.get_args(annotation) else Any), []
        else:
            return None
    annotation, extra = _unwrap(annotation)
    return annotation, metadata + extra, name


def fields_at(model: type[BaseModel], loc: Loc) -> list[str] | None:
    """Field names of the model found at ``loc`` inside ``model`` (None if it is not a model)."""
    found = _annotation_at(model, loc)
    if found is not None and isinstance(found[0], type) and issubclass(found[0], BaseModel):
        return list(found[0].model_fields)
    return None


def bounds_at(model: type[BaseModel], loc: Loc) -> tuple[dict[str, Any], str]:
    """The numeric bounds (``gt``, ``ge``, ``lt``, ``le``) of the value at ``loc`` inside ``model``,
    and the unit of the field it belongs to (``frequencies_hz.2``: Hz)."""
    found = _annotation_at(model, loc)
    if found is None:
        return {}, ""
    bounds: dict[str, Any] = {}
    for constraint in found[1]:
        for item in getattr(constraint, "metadata", [constraint]):  # a Field(...) in Annotated carries its own
            bounds.update({key: getattr(item, key) for key in ("gt", "ge", "lt", "le") if getattr(item, key, None) is not None})
    return bounds, unit_of(found[2])


def _unwrap(annotation: Any) -> tuple[Any, list[Any]]:
    """The type inside ``Annotated[...]`` and ``X | None``, with the ``Annotated`` metadata met on the way."""
    metadata: list[Any] = []
    while True:
        origin = typing.get_origin(annotation)
        if origin is typing.Annotated:
            annotation, *extra = typing.get_args(annotation)
            metadata += extra
        elif origin in (typing.Union, types.UnionType):
            members = [a for a in typing.get_args(annotation) if a is not type(None)]
            if len(members) != 1:
                return annotation, metadata
            annotation = members[0]
        else:
            return annotation, metadata
