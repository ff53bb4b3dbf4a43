"""The campaign report, rebuilt from a results folder alone: report.md and a self-contained index.html.

Reads only what the runner stored (DESIGN.md section 4): ``campaign.yaml`` (resolved),
``runs.parquet``, ``summary/*.csv``, ``runs/<run_id>/*.csv`` and the Parquet time series (and
compares the stored rig and controller with this code's defaults: ``_departures``). For each
step it shows the thesis's values beside ours (``Procedure.compare``), the step's tables and the
procedure's figures. Deterministic: same folder, same bytes.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Iterator, Mapping
from concurrent.futures import Executor
from contextlib import contextmanager, nullcontext
from pathlib import Path

import pandas as pd
import yaml

from rtahs import plots
from rtahs.config import ControllerConfig, RigConfig
from rtahs.dotted import flatten
from rtahs.interrupt import kill_pool, worker_pool
from rtahs.procedures.base import Figure, Procedure
from rtahs.procedures.registry import get_procedure
from rtahs.procedures.steps import step_results
from rtahs.results.atomic import storage_failure
from rtahs.results.identity import SETTINGS
from rtahs.results.layout import CAMPAIGN_YAML, REPORT_DIR, RUNS_TABLE, RUN_JSON, TICK_TIMING, run_dir, summary_file
from rtahs.results.store import read_json, read_tick_timing, write_bytes

FLOAT_FORMAT = "{:.4g}".format
NO_DEFAULT = "—"
DEFAULT_RIG = "Rig and controller: the defaults (the thesis's rig, DESIGN.md section 5)."
DEPARTURES_TITLE = "Rig and controller settings that differ from the defaults or that a grid varies"
DEPARTURES_NOTE = ("Where these runs' rig or controller is not the default one (the thesis's hybrid rig, DESIGN.md section 5), "
                   "or a grid varies it: read the thesis's values beside ours with that in mind.")
MISSING_TITLE = "Runs missing from this report"
MISSING_NOTE = ("These runs' stored files are not what their run.json and the journal recorded (rtahs verify): they are left out "
                "of every table and figure below. Running the campaign again re-runs them.")
MAX_FIGURE_WORKERS = 8  # a report has a handful of figures per step: more processes only cost forks


def _realtime(results_dir: Path, step: str, runs: pd.DataFrame, out: Path) -> tuple[pd.DataFrame, Figure | None]:
    """Compute time and lateness of every tick of the step's paced runs: a table and histograms."""
    rows, compute, late = [], {}, {}
    for run_id in runs["run_id"]:
        path = run_dir(results_dir, run_id) / TICK_TIMING
        if not path.is_file():
            continue
        timing = read_tick_timing(path)
        dt_us = 1e6 * float(read_json(run_dir(results_dir, run_id) / RUN_JSON)["controller"]["dt_s"])
        missed = int(((timing["late_us"] + timing["compute_us"]) > dt_us).sum())
        rows.append({"run_id": run_id, "ticks": len(timing), "compute_p50_us": timing["compute_us"].quantile(0.5),
                     "compute_p99_us": timing["compute_us"].quantile(0.99), "compute_max_us": timing["compute_us"].max(),
                     "late_p99_us": timing["late_us"].quantile(0.99), "late_max_us": timing["late_us"].max(), "missed_deadlines": missed})
        compute[run_id] = timing["compute_us"].to_numpy()
        late[run_id] = timing["late_us"].to_numpy()
    if not rows:
        return pd.DataFrame(), None
    path = plots.histograms(out / f"{step}_realtime.png", [("compute time per tick (us)", compute), ("lateness against the 2 ms schedule (us)", late)],
                            "Tick compute time and lateness (this machine is not a real-time system)")
    return pd.DataFrame(rows), Figure(path, "Distribution of each tick's compute time and lateness; a tick whose lateness plus compute time exceeds dt missed its deadline")


def _cell(text: str) -> str:
    """A markdown table cell: a ``|`` in it (``max |delay|``) would end the cell, a line break the row."""
    return " ".join(text.splitlines()).replace("|", "\\|")


def _leaves(tree: dict, prefix: str) -> dict[str, object]:
    """A nested mapping as ``{"rig.motor.stroke_mm": 40.0, ...}`` (an empty mapping sets nothing)."""
    return flatten(tree, prefix, keep_empty=False)


class _InlineDumper(yaml.SafeDumper):
    """Flow YAML that writes a repeated object out again instead of as an alias (``*id001``)."""

    def ignore_aliases(self, data: object) -> bool:
        return True


def _inline(value: object) -> str:
    """A setting's value on one line, as flow YAML (``14.0``, ``[conventional, simulated]``)."""
    text = yaml.dump(value, Dumper=_InlineDumper, default_flow_style=True, width=float("inf"), allow_unicode=True)
    return " ".join(line.strip() for line in text.removesuffix("...\n").splitlines() if line.strip())


def _departures(campaign: dict) -> pd.DataFrame:
    """Each step's rig and controller settings that differ from the defaults, the thesis's rig
    (DESIGN.md section 5), and the ones its grid varies: step, setting, value, default.

    The defaults are this code's (``RigConfig()``, ``ControllerConfig()``): a folder rebuilt after
    a default changed is compared with the new one, as its tables are with the new analysis.
    """
    defaults = _leaves(RigConfig().model_dump(mode="json"), "rig") | _leaves(ControllerConfig().model_dump(mode="json"), "controller")

    def row(step: dict, key: str, value: str) -> dict[str, str]:
        return {"step": step["name"], "setting": key, "value": value, "default": _inline(defaults[key]) if key in defaults else NO_DEFAULT}

    rows = []
    for step in campaign["steps"]:
        settings = {key: value for section in SETTINGS  # the campaign's, then what the step changes
                    for key, value in (_leaves(campaign.get(section) or {}, section) | _leaves(step.get(section) or {}, section)).items()}
        rows += [row(step, key, _inline(value)) for key, value in settings.items() if key not in defaults or defaults[key] != value]
        rows += [row(step, key, f"varied by the grid: {_inline(values)}") for axes in (step.get("grid") or {}).values()
                 for key, values in axes.items() if key.partition(".")[0] in SETTINGS]
    return pd.DataFrame(rows, columns=["step", "setting", "value", "default"])


def _markdown_table(df: pd.DataFrame) -> str:
    if df.empty:
        return "_(no rows)_\n"
    cells = [[_cell(FLOAT_FORMAT(v) if isinstance(v, float) else str(v)) for v in row] for row in df.itertuples(index=False)]
    lines = ["| " + " | ".join(_cell(str(c)) for c in df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(row) + " |" for row in cells]
    return "\n".join(lines) + "\n"


def _html_table(df: pd.DataFrame) -> str:
    return df.to_html(index=False, float_format=FLOAT_FORMAT, border=0, classes="t") if not df.empty else "<p><em>(no rows)</em></p>"


def _step_section(results_dir: Path, name: str, step_runs: pd.DataFrame, runs: pd.DataFrame, reference: dict, procedure: Procedure,
                  out: Path) -> tuple[list[str], list[str], list[Figure]]:
    """Markdown and HTML of one step (ours beside the thesis, notes, its summary tables) and its figures."""
    results = step_results(results_dir, name, runs, reference)
    md = [f"## Step `{name}`: {procedure.description}\n"]
    body = [f"<h2>Step <code>{html.escape(name)}</code>: {html.escape(procedure.description)}</h2>"]
    comparison = procedure.compare(results)
    if not comparison.empty:
        md += ["### Ours beside the thesis\n", _markdown_table(comparison)]
        body += ["<h3>Ours beside the thesis</h3>", _html_table(comparison)]
    notes = procedure.notes(results)
    if notes:
        md += [f"- {note}" for note in notes] + [""]
        body.append("<ul>" + "".join(f"<li>{html.escape(note)}</li>" for note in notes) + "</ul>")
    for key in procedure.summarize(results):  # the files this step's summary wrote, and no other step's
        csv = summary_file(results_dir, name, key)
        if csv.is_file():
            table = pd.read_csv(csv)
            md += [f"### summary/{csv.name}\n", _markdown_table(table.head(200))]
            body += [f"<h3>summary/{html.escape(csv.name)}</h3>", _html_table(table.head(200))]
    figures = procedure.figures(results, out)
    timing_table, timing_figure = _realtime(results_dir, name, step_runs, out)
    if timing_figure is not None:
        md += ["### Real-time performance (runs paced at the wall clock)\n", _markdown_table(timing_table)]
        body += ["<h3>Real-time performance (runs paced at the wall clock)</h3>", _html_table(timing_table)]
        figures.append(timing_figure)
    return md, body, figures


def _figure_parts(figure: Figure) -> tuple[str, str]:
    """The markdown and the HTML (PNG embedded) of a drawn figure."""
    encoded = base64.b64encode(figure.path.read_bytes()).decode()
    return (f"![{figure.caption}]({figure.path.name})\n\n_{figure.caption}_\n",
            f'<figure><img src="data:image/png;base64,{encoded}" alt="{html.escape(figure.caption)}">'
            f"<figcaption>{html.escape(figure.caption)}</figcaption></figure>")


def _failed_step(name: str, exc: BaseException) -> tuple[list[str], list[str]]:
    problem = f"the report of step {name!r} failed: {type(exc).__name__}: {' '.join(str(exc).split())}"
    return [f"## Step `{name}`\n", f"**{problem}**\n"], [f"<h2>Step <code>{html.escape(name)}</code></h2><p><strong>{html.escape(problem)}</strong></p>"]


@contextmanager
def _figure_workers(jobs: int) -> Iterator[Executor | None]:
    """``jobs`` forked processes to draw the figures (None: drawn in this process, one after another).

    Forked after pyplot is imported here, so that no worker imports it again; like the campaign's
    workers they leave Ctrl-C and SIGTERM to this process.
    """
    if jobs <= 1:
        yield None
        return
    plots.preload()
    executor = worker_pool(min(jobs, MAX_FIGURE_WORKERS))
    try:
        yield executor
        executor.shutdown(wait=True)  # figures of a step that failed may still be drawing
    except BaseException:  # a bug, or a second Ctrl-C: drop the drawings, do not wait for them
        kill_pool(executor)
        raise


def build_report(results_dir: Path, jobs: int = 1, missing: Mapping[str, str] | None = None) -> Path:
    """Write ``report/report.md``, ``report/index.html`` and the figures; returns index.html.

    ``jobs`` > 1 draws the figures in that many forked processes; the files are the same bytes.
    ``missing`` (run_id -> why: runs whose stored folder is not intact, ``rtahs.results.verify``)
    are left out of everything and listed, with why, in a section of their own.
    """
    results_dir = Path(results_dir)
    campaign = yaml.safe_load((results_dir / CAMPAIGN_YAML).read_text())
    missing = dict(missing or {})
    tabled = pd.read_parquet(results_dir / RUNS_TABLE)
    absent = tabled["run_id"].isin(list(missing))
    runs = tabled[~absent].reset_index(drop=True)
    reference = campaign.get("reference") or {}
    out = results_dir / REPORT_DIR
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob("*.png"):  # figures of steps or runs no longer in the campaign
        stale.unlink()

    title = f"rtahs campaign: {campaign['name']}"
    counts = runs["status"].value_counts().to_dict()
    status_line = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    md = [f"# {title}\n", f"{campaign.get('description', '')}\n", f"Runs: {len(runs)} ({status_line}).\n"]
    body = [f"<h1>{html.escape(title)}</h1>", f"<p>{html.escape(campaign.get('description', ''))}</p>",
            f"<p>Runs: {len(runs)} ({html.escape(status_line)}).</p>"]

    departures = _departures(campaign)
    if departures.empty:
        md.append(f"{DEFAULT_RIG}\n")
        body.append(f"<p>{html.escape(DEFAULT_RIG)}</p>")
    else:
        md += [f"## {DEPARTURES_TITLE}\n", f"{DEPARTURES_NOTE}\n", _markdown_table(departures)]
        body += [f"<h2>{html.escape(DEPARTURES_TITLE)}</h2>", f"<p>{html.escape(DEPARTURES_NOTE)}</p>", _html_table(departures)]

    if absent.any():
        table = tabled.loc[absent, ["step", "index", "run_id"]].assign(why=[missing[i] for i in tabled.loc[absent, "run_id"]])
        md += [f"## {MISSING_TITLE}\n", f"{MISSING_NOTE}\n", _markdown_table(table)]
        body += [f"<h2>{html.escape(MISSING_TITLE)}</h2>", f"<p>{html.escape(MISSING_NOTE)}</p>", _html_table(table)]

    failed = runs[runs["status"] != "finished"]
    if not failed.empty:
        table = failed[["step", "run_id", "status", "reason"]]
        md += ["## Runs that did not finish\n", _markdown_table(table)]
        body += ["<h2>Runs that did not finish</h2>", _html_table(table)]

    sections: list[tuple[str, list[str], list[str], list[Figure], plots.FigureQueue | None]] = []
    with _figure_workers(jobs) as executor:
        for step in campaign["steps"]:
            name = step["name"]
            step_runs = runs[runs["step"] == name]
            if step_runs.empty:
                continue
            procedure = get_procedure(str(step_runs["procedure"].iloc[0]))
            with plots.drawn_by(executor) if executor else nullcontext() as drawing:  # every figure the step queues
                try:
                    sections.append((name, *_step_section(results_dir, name, step_runs, runs, reference, procedure, out), drawing))
                except Exception as exc:  # one procedure's bug must not cost the other steps their report
                    if storage_failure(exc):  # the folder's failure (full, read-only), not the procedure's: no report
                        raise
                    sections.append((name, *_failed_step(name, exc), [], None))
        for name, step_md, step_body, figures, drawing in sections:
            # a figure the step had drawn in a worker that failed (returned or not) counts as if the step's figures had raised here
            error = drawing.first_error() if drawing else None
            try:
                parts = [] if error is not None else [_figure_parts(figure) for figure in figures]
            except Exception as exc:  # e.g. a PNG that never reached the disk
                error = exc
            if storage_failure(error):  # the folder's failure (full, read-only), not the step's: no report
                raise error
            if error is not None:  # one step's figures must not cost the other steps their report
                step_md, step_body, parts = *_failed_step(name, error), []
            md += step_md + [figure_md for figure_md, _ in parts]
            body += step_body + [figure_html for _, figure_html in parts]

    style = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em}"
             "table.t{border-collapse:collapse;margin:0.5em 0}table.t td,table.t th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
             "img{max-width:100%}figcaption{font-size:90%;color:#444}")
    page = f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>{style}</style></head><body>{''.join(body)}</body></html>"
    write_bytes(out / "report.md", "\n".join(md).encode())
    index = out / "index.html"
    write_bytes(index, page.encode())
    return index
