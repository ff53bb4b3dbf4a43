"""Rows of "ours beside the thesis": each with the thesis's value (or bound), the difference and a verdict.

A procedure's ``compare`` returns one row per compared quantity and condition, long-form, with
where the cell sits in the thesis's table (``table``, ``row``, ``column``), so that the report can
draw each thesis table in its own shape (``rtahs.report.document``) and list every row with its
numbers. ``inputs`` names the step's other varied inputs of the row (``transport_delay_ms 30``;
"" when there are none): a comparison never averages across them. A verdict (pass / marginal /
fail, ``rtahs.acceptance``) holds ours to the thesis's value within a stated ``tolerance``, or to
a bound the thesis states (``≤ 1`` ms), which the ``thesis`` column then shows as a bound.
"""

from __future__ import annotations

import math

from rtahs.acceptance import SEVERITY, Bound, check
from rtahs.lazy import LazyModule

pd = LazyModule("pandas")  # imported when a table is judged, not to plan

COMPARISON_COLUMNS = ["table", "inputs", "row", "column", "ours", "thesis", "difference", "criterion", "verdict"]


def _g(value: float) -> str:
    return f"{value:.4g}"


def value_row(table: str, inputs: str, row: str, column: str, ours: float, thesis: float, tolerance: float) -> dict:
    """Ours against the thesis's value, within ``tolerance``."""
    result = check(Bound(reference=float(thesis), tolerance=tolerance), float(ours))
    return {"table": table, "inputs": inputs, "row": row, "column": column, "ours": float(ours), "thesis": _g(float(thesis)),
            "difference": result.difference, "criterion": f"± {_g(tolerance)}", "verdict": result.verdict}


def target_row(table: str, inputs: str, row: str, column: str, ours: float, target: float, tolerance: float, thesis: str) -> dict:
    """Ours held to the ``target`` it was meant to reach within ``tolerance`` (the difference is
    ours - target), with the thesis's own result shown beside it as ``thesis`` (text: ``0.36 uncorrected``)."""
    result = check(Bound(reference=float(target), tolerance=tolerance), float(ours))
    return {"table": table, "inputs": inputs, "row": row, "column": column, "ours": float(ours), "thesis": thesis,
            "difference": result.difference, "criterion": f"target {_g(float(target))} ± {_g(tolerance)}", "verdict": result.verdict}


def at_most_row(table: str, inputs: str, row: str, column: str, ours: float, bound: float, *, thesis_value: bool = False) -> dict:
    """Ours held to at most ``bound``: a bound the thesis states (shown as ``≤ 1``), or with
    ``thesis_value`` the thesis's own result as the value to beat (shown as the value)."""
    result = check(Bound(at_most=float(bound)), float(ours))
    return {"table": table, "inputs": inputs, "row": row, "column": column, "ours": float(ours),
            "thesis": _g(bound) if thesis_value else f"≤ {_g(bound)}", "difference": float(ours) - bound if thesis_value else math.nan,
            "criterion": "≤ thesis" if thesis_value else "bound", "verdict": result.verdict}


def range_row(table: str, inputs: str, row: str, column: str, ours: tuple[float, float], thesis: tuple[float, float], tolerance: float) -> dict:
    """A range (a lock-in) inside the thesis's widened by ``tolerance`` at each end; the worse edge's verdict."""
    widened = [thesis[0] - tolerance, thesis[1] + tolerance]
    edges = [check(Bound(within=widened), float(o)) for o in ours]
    return {"table": table, "inputs": inputs, "row": row, "column": column, "ours": f"{ours[0]:.2f}-{ours[1]:.2f}",
            "thesis": f"{thesis[0]:g}-{thesis[1]:g}", "difference": f"{ours[0] - thesis[0]:+.2f} / {ours[1] - thesis[1]:+.2f}",
            "criterion": f"inside, ± {_g(tolerance)}", "verdict": max((e.verdict for e in edges), key=SEVERITY.__getitem__)}


def frame(rows: list[dict]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)
