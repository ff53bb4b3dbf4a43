"""The pieces a report is made of, each as (markdown, HTML): tables that scroll inside their box,
run ids as links to the run, thesis tables in the thesis's shape, and the acceptance gates.

Pure functions of their tables (no I/O); ``rtahs.report.document`` puts them in order.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence

import pandas as pd

from rtahs.acceptance import GateResult, closest

FLOAT_FORMAT = "{:.4g}".format
Part = tuple[str, str]  # (markdown, HTML)
STYLE = ("body{font-family:sans-serif;max-width:72em;margin:1em auto;padding:0 1em;line-height:1.35}"
         ".scroll{overflow-x:auto;max-width:100%}"
         "table.t{border-collapse:collapse;margin:0.5em 0}table.t td,table.t th{border:1px solid #ccc;padding:2px 6px;text-align:left;"
         "vertical-align:top;font-size:95%}td.n{text-align:right}table.t th{background:#f4f4f4}"
         "img{max-width:100%;height:auto}figure{margin:1em 0}figcaption{font-size:90%;color:#444}"
         ".pass{color:#176c1d}.marginal{color:#8a5a00}.fail{color:#b00020;font-weight:bold}"
         "td small{color:#555}details{margin:0.5em 0}summary{cursor:pointer}"
         "nav ul{list-style:none;padding:0;margin:0.3em 0}nav li{display:inline;margin-right:1.2em}"
         "h1{margin:0.3em 0;font-size:1.6em}code{overflow-wrap:anywhere}")


def _cell(text: str) -> str:
    """A markdown table cell: a ``|`` in it (``max |delay|``) would end the cell, a line break the row."""
    return " ".join(text.splitlines()).replace("|", "\\|")


def _text(value: object) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else FLOAT_FORMAT(value)
    return str(value)


def markdown_table(df: pd.DataFrame) -> str:
    if df.empty:
        return "_(no rows)_\n"
    lines = ["| " + " | ".join(_cell(str(c)) for c in df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(_cell(_text(v)) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def _html_cell(column: str, value: object) -> str:
    """A cell's HTML: a run id links to its run.json, a verdict is coloured."""
    text = html.escape(_text(value))
    if column == "run_id" and text:
        return f'<a href="../runs/{text}/run.json">{text}</a>'
    if column == "verdict" and text in ("pass", "marginal", "fail"):
        return f'<span class="{text}">{text}</span>'
    return text


def html_table(df: pd.DataFrame, *, raw: bool = False) -> str:
    """A table inside a box that scrolls sideways when it is wider than the page; ``raw``: the
    cells are HTML already."""
    if df.empty:
        return "<p><em>(no rows)</em></p>"
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    def td(column: object, value: object) -> str:
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        return f"<td{' class=n' if number else ''}>{value if raw else _html_cell(str(column), value)}</td>"

    rows = "".join("<tr>" + "".join(td(c, value) for c, value in zip(df.columns, row)) + "</tr>" for row in df.itertuples(index=False))
    return f'<div class="scroll"><table class="t"><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table></div>'


def table(df: pd.DataFrame) -> Part:
    return markdown_table(df), html_table(df)


def without_run_ids(df: pd.DataFrame) -> pd.DataFrame:
    """The markdown has no links: a run id is left out of its tables (the HTML links it)."""
    return df.drop(columns=[c for c in ("run_id",) if c in df.columns])


def _difference(value: object) -> str:
    return f"{value:+.3g}" if isinstance(value, float) and not math.isnan(value) else ("" if isinstance(value, float) else str(value))


def thesis_tables(comparison: pd.DataFrame) -> list[tuple[str, Part]]:
    """Each thesis table of a comparison (``rtahs.procedures.comparison`` rows) in its shape: its
    rows and columns, each cell ours, the thesis's value (or bound) and the difference with the
    verdict; the step's other varied inputs lead each row's name (one row per delay, say). (title, part) each."""
    tables = []
    for heading, rows in comparison.groupby("table", sort=False):
        rows = rows.assign(row=[f"{i}: {r}" if i else r for i, r in zip(rows["inputs"], rows["row"])])
        row_names, column_names = list(dict.fromkeys(rows["row"])), list(dict.fromkeys(rows["column"]))
        md_cells = pd.DataFrame("", index=row_names, columns=column_names)
        html_cells = pd.DataFrame("", index=row_names, columns=column_names)
        for _, r in rows.iterrows():
            ours, difference = _text(r["ours"]), _difference(r["difference"])
            md_cells.loc[r["row"], r["column"]] = f"{ours} / {r['thesis']} / {difference} {r['verdict']}".replace("/  ", "/ ")
            html_cells.loc[r["row"], r["column"]] = (
                f"<b>{html.escape(ours)}</b><br><small>thesis {html.escape(str(r['thesis']))}</small><br>"
                f'<small>{html.escape(difference)}</small> <span class="{html.escape(r["verdict"])}">{html.escape(r["verdict"])}</span>')
        md = md_cells.reset_index(names="").pipe(markdown_table)
        body = html_cells.reset_index(names="").pipe(lambda df: html_table(df.assign(**{"": [f"<b>{html.escape(str(v))}</b>" for v in df[""]]}),
                                                                        raw=True))
        tables.append((str(heading), (md, body)))
    return tables


def comparison_list(comparison: pd.DataFrame) -> pd.DataFrame:
    """Every comparison row, in words: where, ours, the thesis's, the difference, the criterion, the verdict."""
    columns = ["table", *(["inputs"] if comparison["inputs"].astype(bool).any() else []), "row", "column", "ours", "thesis", "difference",
               "criterion", "verdict"]
    return comparison[columns].assign(difference=[_difference(v) for v in comparison["difference"]])


def gates_table(results: Sequence[GateResult], *, with_step: bool) -> pd.DataFrame:
    """One row per gate: verdict, gate, what it asks, its closest value to the edge and where, its source."""
    rows = []
    for result in results:
        worst = result.worst
        rows.append({"verdict": result.verdict, "gate": f"{result.step}/{result.gate.name}" if with_step else result.gate.name,
                     "criterion": result.criterion, "checks": len(result.checks),
                     "closest to the edge": result.problem if worst is None else closest(worst),
                     "source": result.gate.source})
    return pd.DataFrame(rows)


def checks_table(results: Sequence[GateResult]) -> pd.DataFrame:
    """Every check of these gates: gate, condition, ours, allowed, difference, verdict."""
    rows = [{"gate": result.gate.name, "condition": c.condition, "ours": c.value, "allowed": c.allowed, "difference": _difference(c.difference),
             "verdict": c.verdict} for result in results for c in result.checks]
    return pd.DataFrame(rows, columns=["gate", "condition", "ours", "allowed", "difference", "verdict"])


def details(summary: str, inner_html: str) -> str:
    return f"<details><summary>{html.escape(summary)}</summary>{inner_html}</details>"
