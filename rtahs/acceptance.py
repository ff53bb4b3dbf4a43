"""Acceptance gates: a step's summary table against the criteria its campaign states (docs/report.md).

A gate (``GateSpec``) tests one metric column of a step's summary table,
per run (each row) or per group of the step's varied inputs (the mean over the rows of a group:
replicates averaged, never an average across a varied input), against a bound, a reference
value with a tolerance, or another column with a tolerance. Each test is one ``Check`` with the
numbers; the gate's verdict is its worst check's.

Verdicts, with ``MARGINAL_FRACTION`` = 0.1 (the allowed band is the tolerance for ``reference`` and
``against``, ``|bound|`` for ``at_most``/``at_least``, ``hi - lo`` for ``within``):

- ``fail``: outside the allowed band, or nothing to test (no row, a missing column, NaN);
- ``marginal``: inside, but within 10 % of the band's width of its edge;
- ``pass``: inside, farther from the edge than that.

``evaluate`` is a pure function of the table (``rtahs.report.gates`` reads a results folder and
evaluates every step's gates on its summary/*.csv).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Literal, Protocol

import numpy as np
from pydantic import Field

from rtahs.config import IDENTIFIER, MAX_NAME_CHARS, Model
from rtahs.lazy import LazyModule

pd = LazyModule("pandas")  # imported when a table is judged, not to plan

GateBound = Annotated[float, Field(ge=-1e9, le=1e9)]  # a gate's bound or reference value
Tolerance = Annotated[float, Field(gt=0, le=1e9)]
ColumnName = Annotated[str, Field(min_length=1, max_length=128)]
GATE_TESTS = ("at_most", "at_least", "within", "reference", "against")


class GateSpec(Model):
    """One acceptance gate of a step (``rtahs.acceptance`` evaluates it, docs/report.md).

    ``metric`` is a column of the step's summary table (``table``: ``""`` is summary/<step>.csv,
    ``va`` summary/<step>_va.csv), restricted to the rows ``where`` says (column: value). It is
    tested by exactly one of: ``at_most`` / ``at_least`` a bound, ``within`` [lo, hi], ``reference``
    +- ``tolerance``, or ``against`` another column +- ``tolerance``; ``per`` ``run`` tests every row,
    ``group`` the mean of each group of the step's varied keys (replicates averaged). ``source``
    says where the criterion comes from (``Table 3.1``).
    """

    name: Annotated[str, Field(pattern=IDENTIFIER, max_length=MAX_NAME_CHARS)]
    metric: ColumnName
    table: Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]*$", max_length=MAX_NAME_CHARS)] = ""
    where: dict[ColumnName, str | float | bool] = {}
    at_most: GateBound | None = None
    at_least: GateBound | None = None
    within: Annotated[list[GateBound], Field(min_length=2, max_length=2)] | None = None
    reference: GateBound | None = None
    against: ColumnName | None = None
    tolerance: Tolerance | None = None
    per: Literal["run", "group"] = "run"
    source: Annotated[str, Field(max_length=200)] = ""


MARGINAL_FRACTION = 0.1
PASS, MARGINAL, FAIL = "pass", "marginal", "fail"
SEVERITY = {PASS: 0, MARGINAL: 1, FAIL: 2}
ALL_ROWS = "all runs"


class Criterion(Protocol):
    """What ``check`` reads of a gate: exactly one test set, and the tolerance it needs."""

    at_most: float | None
    at_least: float | None
    within: list[float] | None
    reference: float | None
    against: str | None
    tolerance: float | None


@dataclass(frozen=True)
class Bound:
    """A criterion that is not a campaign's gate: a comparison row's (``rtahs.procedures.comparison``)."""

    at_most: float | None = None
    at_least: float | None = None
    within: list[float] | None = None
    reference: float | None = None
    against: str | None = None
    tolerance: float | None = None


@dataclass(frozen=True)
class Check:
    """One test of a gate: the ``condition`` (a run's or group's varied inputs), our ``value``,
    what it is held to (``allowed``: ``≤ 1``, ``18 ± 1``), the ``difference`` from the reference
    or the other column (NaN for a bound), the ``room`` left to the band's nearest edge (negative:
    outside it; NaN: nothing to test) and the verdict."""

    condition: str
    value: float
    allowed: str
    difference: float
    room: float
    verdict: str


@dataclass(frozen=True)
class GateResult:
    step: str
    gate: GateSpec
    checks: tuple[Check, ...]
    problem: str = ""  # why nothing could be tested ("" when there are checks)

    @property
    def worst(self) -> Check | None:
        """The check of the worst verdict, and of those the one with the least room (NaN first)."""
        return min(self.checks, key=lambda c: (-SEVERITY[c.verdict], c.room if c.room == c.room else -math.inf), default=None)

    @property
    def verdict(self) -> str:
        """The worst of the checks; ``fail`` when there is none."""
        return self.worst.verdict if self.checks else FAIL

    @property
    def criterion(self) -> str:
        """What the gate asks, in words: ``max_abs_delay_ms ≤ 1 (compensation improved_aic)`` (every run
        or, with ``per: group``, each group's mean)."""
        where = ", ".join(f"{key} {value}" for key, value in self.gate.where.items())
        return (f"{self.gate.metric} {allowed_text(self.gate)}" + (f" ({where})" if where else "")
                + (", mean per group" if self.gate.per == "group" else ""))


def _g(value: float) -> str:
    return f"{value:.4g}"


def allowed_text(gate: Criterion, other: float = math.nan) -> str:
    """The gate's test as text; a bound is written as a bound (``≤ 1``), never as a value."""
    if gate.at_most is not None:
        return f"≤ {_g(gate.at_most)}"
    if gate.at_least is not None:
        return f"≥ {_g(gate.at_least)}"
    if gate.within is not None:
        return f"within [{_g(gate.within[0])}, {_g(gate.within[1])}]"
    if gate.reference is not None:
        return f"= {_g(gate.reference)} ± {_g(gate.tolerance)}"
    centre = f" ({_g(other)})" if not math.isnan(other) else ""
    return f"= {gate.against}{centre} ± {_g(gate.tolerance)}"


def check(gate: Criterion, value: float, other: float = math.nan, condition: str = ALL_ROWS) -> Check:
    """``value`` under ``gate`` (``other``: the ``against`` column's value) as a ``Check``."""
    difference = math.nan
    if gate.at_most is not None or gate.at_least is not None:
        bound = gate.at_most if gate.at_most is not None else gate.at_least
        room = (bound - value) if gate.at_most is not None else (value - bound)
        margin = MARGINAL_FRACTION * abs(bound)
    elif gate.within is not None:
        low, high = gate.within
        room, margin = min(value - low, high - value), MARGINAL_FRACTION * (high - low)
    else:
        difference = value - (gate.reference if gate.reference is not None else other)
        room, margin = gate.tolerance - abs(difference), MARGINAL_FRACTION * gate.tolerance
    outcome = FAIL if not room >= 0 else PASS if room > margin else MARGINAL  # NaN: nothing to test, a fail
    return Check(condition, value, allowed_text(gate, other), difference, room, outcome)


def _selected(gate: GateSpec, table: pd.DataFrame) -> pd.DataFrame:
    """The rows ``gate.where`` selects (a number matches to float precision, a text exactly)."""
    keep = np.ones(len(table), dtype=bool)
    for column, wanted in gate.where.items():
        values = table[column]
        if isinstance(wanted, str):
            keep &= values.astype(str).to_numpy() == wanted
        else:
            keep &= np.isclose(pd.to_numeric(values, errors="coerce").to_numpy(dtype=float), float(wanted))
    return table[keep]


def _condition(row: pd.Series, columns: Sequence[str]) -> str:
    parts = [f"{c} {_g(row[c]) if isinstance(row[c], (float, np.floating)) else row[c]}" for c in columns]
    return ", ".join(parts) or ALL_ROWS


def evaluate(step: str, gate: GateSpec, table: pd.DataFrame, group_by: Sequence[str]) -> GateResult:
    """``gate`` on ``table`` (the step's summary table it names), per run or per group of the
    ``group_by`` columns (the step's varied inputs) that the table has."""
    needed = [gate.metric, *([gate.against] if gate.against else []), *gate.where]
    absent = [column for column in needed if column not in table.columns]
    if absent:
        return GateResult(step, gate, (), f"the table has no column {', '.join(absent)}")
    rows = _selected(gate, table)
    if rows.empty:
        return GateResult(step, gate, (), "no row to test (no finished run matches)")
    keys = [c for c in group_by if c in rows.columns and c not in gate.where]
    numbers = pd.DataFrame({"value": pd.to_numeric(rows[gate.metric], errors="coerce"),
                            "other": pd.to_numeric(rows[gate.against], errors="coerce") if gate.against else math.nan})
    tested = pd.concat([rows[keys], numbers], axis=1)
    if gate.per == "group":
        tested = tested.groupby(keys, sort=False)[["value", "other"]].mean().reset_index() if keys else numbers.mean().to_frame().T
    checks = [check(gate, float(row["value"]), float(row["other"]), _condition(row, keys)) for _, row in tested.iterrows()]
    return GateResult(step, gate, tuple(checks))


def closest(check: Check) -> str:
    """A check as a gate's worst: the value (and its difference, if it has one) and where."""
    difference = f", {check.difference:+.3g} off" if not math.isnan(check.difference) else ""
    return f"{_g(check.value)}{difference} ({check.condition})"


def verdict_lines(results: Sequence[GateResult]) -> list[str]:
    """One line per gate for the terminal: its verdict, step/name, criterion and the check closest
    to the edge (``pass     sweep/delay_compensated: max_abs_delay_ms ≤ 1 (compensation improved_aic);
    1 checked, closest to the edge: 0.04424 (all runs)``), or why nothing was tested."""
    lines = []
    for result in results:
        worst = result.worst
        detail = result.problem if worst is None else f"{len(result.checks)} checked, closest to the edge: {closest(worst)}"
        lines.append(f"{result.verdict:<8} {result.step}/{result.gate.name}: {result.criterion}; {detail}")
    return lines
