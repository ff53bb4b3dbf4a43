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
import struct
from collections.abc import Iterator, Mapping
from concurrent.futures import Executor
from contextlib import contextmanager, nullcontext
from pathlib import Path

import pandas as pd
import yaml

from rtahs import plots
from rtahs.acceptance import GateResult
from rtahs.config import ControllerConfig, RigConfig
from rtahs.dotted import flatten
from rtahs.interrupt import kill_pool, worker_pool
from rtahs.procedures.base import Figure, Procedure
from rtahs.procedures.registry import get_procedure
from rtahs.report import parts
from rtahs.report.gates import folder_gates
from rtahs.procedures.steps import step_results
from rtahs.results.atomic import storage_failure
from rtahs.results.identity import SETTINGS
from rtahs.results.layout import CAMPAIGN_YAML, REPORT_DIR, RUNS_TABLE, RUN_JSON, TICK_TIMING, run_dir, summary_file
from rtahs.results.store import read_json, read_tick_timing, write_bytes
from rtahs.results.tables import TimeseriesNotStored

CONTENTS_MARK = "<!--contents-->"
GATES_NOTE = ("Each gate holds a metric of the step's summary to the campaign's criterion; pass: inside the allowed band, farther than "
              "10 % of its width from the edge; marginal: inside, but within that 10 %; fail: outside, or nothing to test.")
CELL_NOTE = "Each cell: ours (bold), the thesis's value or bound, the difference (ours - thesis) and the verdict."
NO_DEFAULT = "—"
DEFAULT_RIG = "Rig and controller: the defaults (the thesis's hybrid rig and controller, docs/architecture.md)."
DEPARTURES_TITLE = "Rig and controller settings that differ from the defaults or that a grid varies"
DEPARTURES_NOTE = ("Where these runs' rig or controller is not the default one (the thesis's hybrid rig), "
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


def _anchor(name: str) -> str:
    return f"step-{name}"


def _gates_part(results: list[GateResult], title: str, *, with_step: bool) -> tuple[list[str], list[str]]:
    """A gates section: one row per gate, then (collapsed) every check with its numbers."""
    if not results:
        return [], []
    md_table, html_gates = parts.table(parts.gates_table(results, with_step=with_step))
    checks = parts.checks_table(results)
    return ([f"### {title}\n", GATES_NOTE + "\n", md_table],
            [f"<h3>{html.escape(title)}</h3>", f"<p>{html.escape(GATES_NOTE)}</p>", html_gates,
             parts.details(f"Every check ({len(checks)})", parts.html_table(checks))])


def _step_section(results_dir: Path, name: str, step_runs: pd.DataFrame, runs: pd.DataFrame, reference: dict, procedure: Procedure,
                  gates: list[GateResult], out: Path) -> tuple[list[str], list[str], list[Figure], list[str], list[str]]:
    """One step: its gates, the thesis's tables in their shape with ours, notes; its figures; then
    (collapsed) every comparison row and its summary tables. (markdown, HTML, figures, markdown
    and HTML after the figures.)"""
    results = step_results(results_dir, name, runs, reference)
    pretest_of = sorted(set(runs.loc[runs["params.pretest_step"] == name, "step"])) if "params.pretest_step" in runs else []  # VIV
    heading = (f"Step {name}: the pre-test of step {', '.join(pretest_of)} (free vibration: the damping its Scruton numbers use)"
               if pretest_of else f"Step {name}: {procedure.description}")
    md = [f"## {heading}\n"]
    body = [f'<h2 id="{_anchor(name)}">{html.escape(heading)}</h2>']
    if results.varied:
        varied = f"Varied inputs (a column of every table, a label in every figure): {', '.join(results.varied)}."
        md.append(varied + "\n")
        body.append(f"<p>{html.escape(varied)}</p>")
    gates_md, gates_html = _gates_part(gates, "Acceptance gates", with_step=False)
    md, body = md + gates_md, body + gates_html
    comparison = procedure.compare(results)
    after_md, after_html = [], []
    if not comparison.empty:
        for title, (table_md, table_html) in parts.thesis_tables(comparison):
            md += [f"### {title}: ours / thesis / difference\n", table_md]
            body += [f"<h3>{html.escape(title)}</h3>", f"<p>{html.escape(CELL_NOTE)}</p>", table_html]
        listing = parts.comparison_list(comparison)
        after_md += ["### Every comparison row\n", parts.markdown_table(listing)]
        after_html.append(parts.details(f"Every comparison row ({len(listing)})", parts.html_table(listing)))
    notes = procedure.notes(results)
    if notes:
        md += [f"- {note}" for note in notes] + [""]
        body.append("<ul>" + "".join(f"<li>{html.escape(note)}</li>" for note in notes) + "</ul>")
    for key in procedure.summarize(results):  # the files this step's summary wrote, and no other step's
        csv = summary_file(results_dir, name, key)
        if csv.is_file():
            table = pd.read_csv(csv)
            after_md += [f"### summary/{csv.name} ({len(table)} rows)\n", parts.markdown_table(parts.without_run_ids(table))]
            link = f'<p><a href="../summary/{html.escape(csv.name)}">summary/{html.escape(csv.name)}</a> (CSV, {len(table)} rows)</p>'
            after_html.append(parts.details(f"summary/{csv.name}: {len(table)} rows", link + parts.html_table(table)))
    try:
        figures = procedure.figures(results, out)
    except TimeseriesNotStored as exc:  # store: metrics: the step's tables are all there, its figures cannot be
        figures = []
        md.append(f"No figures: {exc}.\n")
        body.append(f"<p><strong>No figures</strong>: {html.escape(str(exc))}.</p>")
    timing_table, timing_figure = _realtime(results_dir, name, step_runs, out)
    if timing_figure is not None:
        after_md += ["### Real-time performance (runs paced at the wall clock)\n", parts.markdown_table(timing_table)]
        after_html.append(parts.details("Real-time performance (runs paced at the wall clock)", parts.html_table(timing_table)))
        figures.append(timing_figure)
    return md, body, figures, after_md, after_html


def _figure_parts(figure: Figure) -> tuple[str, str]:
    """The markdown and the HTML (PNG embedded, drawn at twice the dots it is shown at: sharp on
    a high-DPI screen) of a drawn figure."""
    data = figure.path.read_bytes()
    width_px = struct.unpack(">I", data[16:20])[0] // plots.PIXEL_DENSITY  # the PNG's IHDR width
    encoded = base64.b64encode(data).decode()
    return (f"![{figure.caption}]({figure.path.name})\n\n_{figure.caption}_\n",
            f'<figure><img src="data:image/png;base64,{encoded}" width="{width_px}" alt="{html.escape(figure.caption)}">'
            f"<figcaption>{html.escape(figure.caption)}</figcaption></figure>")


def _failed_step(name: str, exc: BaseException) -> tuple[list[str], list[str]]:
    problem = f"the report of step {name!r} failed: {type(exc).__name__}: {' '.join(str(exc).split())}"
    return ([f"## Step {name}\n", f"**{problem}**\n"],
            [f'<h2 id="{_anchor(name)}">Step {html.escape(name)}</h2><p><strong>{html.escape(problem)}</strong></p>'])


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
    gates = folder_gates(results_dir)
    steps = [step["name"] for step in campaign["steps"] if (runs["step"] == step["name"]).any()]
    contents = ([("gates", "Acceptance gates")] if gates else []) + [("settings", "Rig and controller")]
    md = [f"# {title}\n", f"{campaign.get('description', '')}\n", f"Runs: {len(runs)} ({status_line}).\n"]
    body = [f"<h1>{html.escape(title)}</h1>", f"<p>{html.escape(campaign.get('description', ''))}</p>",
            f"<p>Runs: {len(runs)} ({html.escape(status_line)}).</p>", CONTENTS_MARK]
    if gates:
        gates_md, gates_html = _gates_part(gates, "Acceptance gates", with_step=True)
        md += ["## " + gates_md[0].removeprefix("### "), *gates_md[1:]]
        body += ['<h2 id="gates">Acceptance gates</h2>', *gates_html[2:], gates_html[1]]

    departures = _departures(campaign)
    body.append('<h2 id="settings">Rig and controller</h2>')
    md.append("## Rig and controller\n")
    if departures.empty:
        md.append(f"{DEFAULT_RIG}\n")
        body.append(f"<p>{html.escape(DEFAULT_RIG)}</p>")
    else:
        md += [f"{DEPARTURES_TITLE}. {DEPARTURES_NOTE}\n", parts.markdown_table(departures)]
        body += [f"<p>{html.escape(DEPARTURES_TITLE)}. {html.escape(DEPARTURES_NOTE)}</p>", parts.html_table(departures)]

    if absent.any():
        table = tabled.loc[absent, ["step", "index", "run_id"]].assign(why=[missing[i] for i in tabled.loc[absent, "run_id"]])
        contents.append(("missing", MISSING_TITLE))
        md += [f"## {MISSING_TITLE}\n", f"{MISSING_NOTE}\n", parts.markdown_table(table)]
        body += [f'<h2 id="missing">{html.escape(MISSING_TITLE)}</h2>', f"<p>{html.escape(MISSING_NOTE)}</p>", parts.html_table(table)]

    failed = runs[runs["status"] != "finished"]
    if not failed.empty:
        table = failed[["step", "run_id", "status", "reason"]]
        contents.append(("unfinished", "Runs that did not finish"))
        md += ["## Runs that did not finish\n", parts.markdown_table(table)]
        body += ['<h2 id="unfinished">Runs that did not finish</h2>', parts.html_table(table)]

    sections: list[tuple[str, list[str], list[str], list[Figure], list[str], list[str], plots.FigureQueue | None]] = []
    with _figure_workers(jobs) as executor:
        for name in steps:
            step_runs = runs[runs["step"] == name]
            procedure = get_procedure(str(step_runs["procedure"].iloc[0]))
            step_gates = [g for g in gates if g.step == name]
            contents.append((_anchor(name), f"Step {name}"))
            with plots.drawn_by(executor) if executor else nullcontext() as drawing:  # every figure the step queues
                try:
                    sections.append((name, *_step_section(results_dir, name, step_runs, runs, reference, procedure, step_gates, out), drawing))
                except Exception as exc:  # one procedure's bug must not cost the other steps their report
                    if storage_failure(exc):  # the folder's failure (full, read-only), not the procedure's: no report
                        raise
                    sections.append((name, *_failed_step(name, exc), [], [], [], None))
        for name, step_md, step_body, figures, after_md, after_html, drawing in sections:
            # a figure the step had drawn in a worker that failed (returned or not) counts as if the step's figures had raised here
            error = drawing.first_error() if drawing else None
            try:
                figure_parts = [] if error is not None else [_figure_parts(figure) for figure in figures]
            except Exception as exc:  # e.g. a PNG that never reached the disk
                error = exc
            if storage_failure(error):  # the folder's failure (full, read-only), not the step's: no report
                raise error
            if error is not None:  # one step's figures must not cost the other steps their report
                (step_md, step_body), figure_parts, after_md, after_html = _failed_step(name, error), [], [], []
            md += step_md + [figure_md for figure_md, _ in figure_parts] + after_md
            body += step_body + [figure_html for _, figure_html in figure_parts] + after_html

    nav = "<nav><b>Contents</b><ul>" + "".join(f'<li><a href="#{key}">{html.escape(text)}</a></li>' for key, text in contents) + "</ul></nav>"
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><meta name='viewport' content='width=device-width, initial-scale=1'>"
            f"<title>{html.escape(title)}</title><style>{parts.STYLE}</style></head><body>"
            f"{''.join(body).replace(CONTENTS_MARK, nav, 1)}</body></html>")
    write_bytes(out / "report.md", "\n".join(md).encode())
    index = out / "index.html"
    write_bytes(index, page.encode())
    return index
