"""The ``rtahs`` command line (DESIGN.md section 4).

    rtahs campaign PATH [--out DIR] [--jobs N] [--resume/--fresh] [--dry-run] [--set KEY=VALUE ...] [--realtime]
    rtahs validate PATH [--set KEY=VALUE ...]
    rtahs report DIR
    rtahs procedures

Exit codes: 0 all runs finished; 1 some run failed or aborted; 2 invalid input (one line on
stderr, nothing written: every run is validated and prepared before any folder is created);
130 interrupted (what finished is kept).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, NoReturn

import typer
from rich.console import Console
from rich.table import Table

from rtahs.campaign.definitions import PROCEDURES_DIR, REQUIRED, load_all, parameter_rows
from rtahs.campaign.errors import CampaignError, format_value
from rtahs.campaign.plan import Campaign, Run, load_campaign, plan_runs
from rtahs.campaign.runner import EXIT_FAILED, run_campaign
from rtahs.campaign.tables import RUNS_TABLE, rebuild_from_store

EXIT_INVALID = 2

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Real-time aeroelastic hybrid simulation: run and report test campaigns.")
console = Console(highlight=False)

Sets = Annotated[list[str] | None, typer.Option("--set", metavar="KEY=VALUE",
                                                   help="Override a campaign field by dotted path (repeatable), e.g. rig.motor.stroke_mm=30.")]
ProceduresDir = Annotated[Path | None, typer.Option("--procedures", help="Procedures directory (default: <campaign dir>/../procedures, else ./procedures).")]


def _invalid(error: CampaignError | str) -> NoReturn:
    typer.echo(str(error), err=True)
    raise typer.Exit(EXIT_INVALID)


def _plan(path: str, sets: list[str] | None, procedures: Path | None) -> tuple[Campaign, list[Run]]:
    """The campaign and all its runs, validated and prepared; invalid input exits 2."""
    try:
        campaign = load_campaign(path, sets=sets or [], procedures_dir=procedures)
        return campaign, plan_runs(campaign)
    except CampaignError as error:
        _invalid(error)


def _varied(run: Run) -> str:
    return ", ".join(f"{key.removeprefix('params.')}={format_value(value)}" for key, value in run.grid.items())


def _print_runs(campaign: Campaign, runs: list[Run]) -> None:
    table = Table(title=f"{campaign.spec.name}: {len(runs)} runs in {len(campaign.spec.steps)} steps")
    for column in ("step", "#", "run_id", "procedure", "varied"):
        table.add_column(column, overflow="fold")
    for run in runs:
        table.add_row(run.step, str(run.index), run.run_id, run.procedure, _varied(run))
    console.print(table)


@app.command("campaign")
def campaign_command(
    path: Annotated[str, typer.Argument(help="Campaign file (a bare name is also looked up in campaigns/).")],
    out: Annotated[Path, typer.Option(help="Results root: the campaign writes into <out>/<campaign name>/.")] = Path("results"),
    jobs: Annotated[int, typer.Option(min=1, help="Parallel runs in processes (simulated rigs; 1 in real time). Same bytes as 1.")] = 1,
    resume: Annotated[bool, typer.Option("--resume/--fresh", help="Keep finished runs, or delete the campaign's results first.")] = True,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Validate and print the run table; run nothing.")] = False,
    sets: Sets = None,
    realtime: Annotated[bool, typer.Option(help="Pace every tick at the wall clock (dt_s).")] = False,
    procedures: ProceduresDir = None,
) -> None:
    """Run a campaign: every run validated first, then run, stored, analyzed, summarized, reported."""
    campaign, runs = _plan(path, sets, procedures)
    if dry_run:
        _print_runs(campaign, runs)
        return
    result = run_campaign(campaign, runs, out / campaign.spec.name, resume=resume, realtime=realtime, jobs=jobs)
    counts = {s: list(result.statuses.values()).count(s) for s in ("finished", "aborted", "failed")}
    console.print(f"{campaign.spec.name}: {counts['finished']} finished ({result.skipped} kept from before), "
                  f"{counts['aborted']} aborted, {counts['failed']} failed"
                  f"{', interrupted' if result.interrupted else ''} -> {result.out_dir}")
    raise typer.Exit(result.exit_code)


@app.command()
def validate(
    path: Annotated[str, typer.Argument(help="Campaign file (a bare name is also looked up in campaigns/).")],
    sets: Sets = None,
    procedures: ProceduresDir = None,
) -> None:
    """Check a campaign (down to each run's prepare) and print its runs; writes nothing."""
    _print_runs(*_plan(path, sets, procedures))


@app.command()
def report(directory: Annotated[Path, typer.Argument(help="A campaign's results folder, e.g. results/sine_sweep.")]) -> None:
    """Rebuild the summary tables and the report of a results folder from its stored data."""
    if not (directory / RUNS_TABLE).is_file():
        _invalid(f"{directory}: not a campaign results folder (no {RUNS_TABLE})")
    problems = rebuild_from_store(directory)
    for problem in problems:
        typer.echo(problem, err=True)
    try:
        from rtahs.report import build_report
    except ImportError:
        typer.echo("rtahs.report.build_report is not available: tables rebuilt, no report", err=True)
        raise typer.Exit(EXIT_FAILED) from None
    console.print(str(build_report(directory)))
    if problems:
        raise typer.Exit(EXIT_FAILED)


@app.command("procedures")
def procedures_command(
    directory: Annotated[Path, typer.Option("--dir", help="Procedures directory.")] = Path(PROCEDURES_DIR),
) -> None:
    """List the procedures with their parameters, units and defaults."""
    try:
        definitions = load_all(directory)
    except CampaignError as error:
        _invalid(error)
    for definition in definitions:
        console.print(f"\n{definition.name} (kind {definition.spec.procedure}): "
                      f"{definition.spec.description or definition.procedure.description}", markup=False)
        table = Table("parameter", "unit", "default", "description")
        for row in parameter_rows(definition):
            table.add_row(row.name, row.unit, row.default if row.default is REQUIRED else format_value(row.default), row.description)
        console.print(table)


if __name__ == "__main__":
    app()
