"""The ``rtahs`` command line (DESIGN.md section 4).

    rtahs campaign PATH [--out DIR] [--jobs N] [--resume/--fresh] [--dry-run] [--set KEY=VALUE ...] [--realtime]
                        [--keep-going/--fail-fast] [--max-failures N] [--procedures DIR]
    rtahs validate PATH [--set KEY=VALUE ...] [--procedures DIR]
    rtahs report DIR
    rtahs verify DIR
    rtahs procedures [--procedures DIR]
    rtahs settings
    rtahs schema [--out FILE] [--procedures DIR]
    rtahs replay RUN_DIR [--check] [--compensation METHOD] [--set controller.KEY=VALUE ...] [--label NAME]
    rtahs rig-server [--kind simulated] [--host 127.0.0.1] [--port 47800] [--lockstep | --realtime] [--drop-fraction F --seed S]

Exit codes (the README lists them too): 0 all runs finished; 1 some run failed or aborted (or
did not run: the failure limit stopped the campaign); 2 invalid input (one line on stderr, nothing
written: every run is validated and prepared before any folder is created), the results folder is
in use by another process, or ``--fresh`` found a file rtahs did not write (nothing deleted);
3 a file-system error (full, read-only, a file where a folder should be, a name too long, a
symbolic link where the journal or lock should be: one line naming the path; what finished is
kept, the journal holds whole lines, the same command resumes once the cause is gone); 130
interrupted (what finished is kept; the first Ctrl-C or SIGTERM lets the run in flight end
safely, a second stops at once; Ctrl-C while starting up exits quietly); 141 standard output was
closed (``| head``: one line on stderr; a campaign stops where it was, and resumes).

Each command imports what it needs when it runs (``rtahs --help`` imports no numba, pandas, scipy
or matplotlib; ``replay`` is imported only to run it: ``_Commands.lazy``).

``campaign`` resumes by default: finished runs whose folder is intact and whose code is this
code are kept, runs whose analysis code alone changed are re-analysed, the others run
(``--dry-run`` says which and why, and lists stored runs the campaign no longer has as
``stale``). It ends with a status table and, unless everything finished, the command that
resumes it. ``verify`` and ``report`` exit 1 when a stored run is not intact (one line per
problem; ``rtahs.results.verify``).
"""

from __future__ import annotations

import errno
import importlib
import os
import shlex
import signal
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, NoReturn

import typer
import typer.main
import typer.models
from typer.core import TyperCommand, TyperGroup

import rtahs

from rtahs.exits import EXIT_FAILED, EXIT_FILESYSTEM, EXIT_INTERRUPTED, EXIT_INVALID, EXIT_OUTPUT_CLOSED
from rtahs.interrupt import OutputClosed, OutputConsole
from rtahs.results import manifest
from rtahs.results.journal import ABORTED, FAILED, FINISHED, INTERRUPTED
from rtahs.results.layout import LOCK, RUNS_TABLE
from rtahs.results.lock import CampaignLock, LockHeld, is_held, read_lock
from rtahs.rig.registry import DEFAULT_KIND, servable

if TYPE_CHECKING:  # the commands import what they use when they run: ``rtahs --help`` and ``validate`` start at once
    from rtahs.campaign.errors import CampaignError
    from rtahs.campaign.executors import DaskSettings
    from rtahs.campaign.plan import Campaign, Planned, Run
    from rtahs.campaign.result import CampaignResult

MAX_JOBS = 256  # worker processes: far more than any workstation's cores, far fewer than a typo's 10**9
OUTPUT_CLOSED = "rtahs: standard output is closed (a pipe whose reader left, e.g. | head): stopped; what finished is kept"


CLICK_ERROR = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")
"""click's base of usage errors (typer vendors click; ``typer.BadParameter`` is its public subclass)."""


class _Commands(TyperGroup):
    """The command group: a command writing into a closed pipe stops with ``OutputClosed`` (exit
    141), not with click's silent exit 1; a usage error (an unknown option, ``--jobs abc``) is one
    line on stderr naming the command, exit 2, like every other bad input, not click's box.

    A command in ``lazy`` (name -> module, function, one-line help) is imported only when it runs:
    ``rtahs --help`` lists it from its one-line help alone.
    """

    lazy: ClassVar[dict[str, tuple[str, str, str]]] = {}

    def list_commands(self, ctx: typer.Context) -> list[str]:
        return [*super().list_commands(ctx), *(name for name in self.lazy if name not in self.commands)]

    def get_command(self, ctx: typer.Context, cmd_name: str) -> Any:
        if cmd_name in self.lazy and cmd_name not in self.commands:
            return TyperCommand(cmd_name, help=self.lazy[cmd_name][2])  # for the listing; resolve_command loads it
        return super().get_command(ctx, cmd_name)

    def resolve_command(self, ctx: typer.Context, args: list[str]) -> Any:
        name, command, rest = super().resolve_command(ctx, args)
        if name in self.lazy and name not in self.commands:
            module, function, _ = self.lazy[name]
            callback = getattr(importlib.import_module(module), function)
            command = typer.main.get_command_from_info(typer.models.CommandInfo(name=name, callback=callback),
                                                       pretty_exceptions_short=True, rich_markup_mode=typer.core.DEFAULT_MARKUP_MODE)
            self.commands[name] = command
        return name, command, rest

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        try:
            result = super().main(*args, standalone_mode=False, **kwargs)
        except CLICK_ERROR as error:
            if not standalone_mode:
                raise
            command = error.ctx.command_path if getattr(error, "ctx", None) else "rtahs"
            typer.echo(f"{command}: {' '.join(error.format_message().split())} (see {command} --help)", err=True)
            sys.exit(error.exit_code)
        if not standalone_mode:
            return result
        sys.exit(result if type(result) is int else 0)  # a command's typer.Exit(code) comes back as its code

    def invoke(self, ctx: typer.Context) -> object:
        try:
            return super().invoke(ctx)
        except BrokenPipeError:
            raise OutputClosed from None


app = typer.Typer(cls=_Commands, add_completion=False, no_args_is_help=True,
                  help="Real-time aeroelastic hybrid simulation: run and report test campaigns.")
console = OutputConsole(highlight=False)

Sets = Annotated[list[str] | None, typer.Option("--set", metavar="KEY=VALUE",
                                                   help="Override a campaign field by dotted path (repeatable), e.g. rig.motor.stroke_mm=30.")]
Strict = Annotated[bool, typer.Option("--strict", help="Exit 1 when an acceptance gate of the campaign fails (docs/report.md).")]
ProceduresDir = Annotated[Path | None, typer.Option("--procedures", metavar="DIR", help=(
    "Procedures directory (default: <campaign dir>/../procedures, else ./procedures, else the built-in ones)."))]


def _invalid(error: CampaignError | str) -> NoReturn:
    typer.echo(str(error), err=True)
    raise typer.Exit(EXIT_INVALID)


def _jobs_in_range(value: int) -> int:
    """The ``--jobs`` value, or one line and exit 2 when it is not 1 to ``MAX_JOBS`` processes."""
    if not 1 <= value <= MAX_JOBS:
        _invalid(f"--jobs {value}: must be from 1 to {MAX_JOBS} processes")
    return value


def _plan(path: str, sets: list[str] | None, procedures: Path | None, out: Path | None = None, resume: bool = True) -> tuple[Campaign, Planned]:
    """The campaign and all its runs, validated and prepared; invalid input exits 2. With ``out``
    (the results root), the values later steps take from earlier ones are those stored there."""
    from rtahs.campaign.errors import CampaignError
    from rtahs.campaign.plan import load_campaign, plan_campaign

    try:
        campaign = load_campaign(path, sets=sets or [], procedures_dir=procedures)
        if out is None:
            return campaign, plan_campaign(campaign)
        from rtahs.campaign.stages import plan_stored

        return campaign, plan_stored(campaign, out / campaign.spec.name, resume=resume)
    except CampaignError as error:
        _invalid(error)


def _count(n: int, thing: str) -> str:
    """``1 step``, ``2 steps``."""
    return f"{n} {thing}" + ("" if n == 1 else "s")


def _varied(run: Run) -> str:
    from rtahs.campaign.plan import varied_text

    return varied_text(run)


def _plan_title(campaign: Campaign, runs: list[Run]) -> str:
    """``name: N runs in M steps``, the first line of ``validate``'s and ``--dry-run``'s listings."""
    return f"{campaign.spec.name}: {_count(len(runs), 'run')} in {_count(len(campaign.spec.steps), 'step')}"


def _print_runs(campaign: Campaign, planned: Planned) -> None:
    """Every run, one plain line each (greppable, never wrapped, as ``--dry-run`` lists them), then
    one per step that waits for an earlier step's result."""
    from rtahs.campaign.plan import run_name, waiting_lines

    runs = planned.runs
    lines = [_plan_title(campaign, runs)]
    lines += [f"  {run_name(run)}  {run.procedure}  {_varied(run)}".rstrip() for run in runs]
    lines += [f"  {line}" for line in waiting_lines(planned)]  # validated too, with the values they take at their defaults
    console.print("\n".join(lines), markup=False, soft_wrap=True, highlight=False)


def _print_actions(campaign: Campaign, planned: Planned, out_dir: Path, resume: bool) -> None:
    """What a run of the command would do, one plain line per run (greppable, never wrapped), then
    one per step that waits for an earlier step's result; with ``--fresh`` first whether it may
    delete at all (a foreign file exits 2 before anything is listed)."""
    from rtahs.campaign.actions import plan_actions, stale_runs
    from rtahs.campaign.plan import run_name, waiting_lines

    runs = planned.runs
    deletion = None if resume else _fresh_deletion(out_dir)
    actions = plan_actions(out_dir, runs, resume=resume)
    stale = stale_runs(out_dir, runs)

    def say(text: str) -> None:
        console.print(text, markup=False, soft_wrap=True)

    say(f"{_plan_title(campaign, runs)} -> {out_dir}")
    note = _lock_note(out_dir)
    if note:
        say(note)
    width = max([len(str(a)) for a in actions] + [len("stale")])
    for action in actions:
        run = action.run
        say(f"  {action!s:<{width}}  {run_name(run)}  {_varied(run)}".rstrip())
    for line in waiting_lines(planned):
        say(f"  {line}")
    note = "(deleted by --fresh)" if not resume else "(stored, no longer in the campaign: kept, not in the tables)"
    for run in stale:
        say(f"  {'stale':<{width}}  {run}  {note}")
    kinds = Counter(action.tally for action in actions)
    say(", ".join(f"{n} {kind}" for kind, n in kinds.items()) + (f", {len(planned.waiting)} waiting" if planned.waiting else "")
        + (f", {len(stale)} stale" if stale else ""))
    if deletion is not None:
        _print_deletion(out_dir, deletion, say)


def _fresh_deletion(out_dir: Path) -> manifest.Deletion:
    """What ``--fresh`` would delete in ``out_dir``; a foreign file exits 2, as ``--fresh`` would."""
    try:
        return manifest.fresh_deletion(out_dir)
    except manifest.ForeignFile as error:
        _invalid(str(error))


def _print_deletion(out_dir: Path, deletion: manifest.Deletion, say: Callable[[str], None]) -> None:
    """What ``--fresh`` would delete in ``out_dir``, one path a line."""
    paths = deletion.listing()
    say(f"--fresh deletes {_count(len(paths), 'path')} in {out_dir} (what rtahs wrote there; the lock stays while held)")
    for path in paths:
        say(f"  delete  {path}")


def _dask_settings(executor: str, scheduler: str | None, jobs: int, realtime: bool) -> DaskSettings | None:
    """``--executor``/``--scheduler`` as the runner's Dask settings (None: local); a contradiction exits 2."""
    from rtahs.campaign.executors import DASK, EXECUTORS, DaskSettings

    if executor not in EXECUTORS:
        _invalid(f"--executor {executor}: unknown; allowed: {', '.join(EXECUTORS)}")
    if executor != DASK:
        if scheduler is not None:
            _invalid(f"--scheduler {scheduler}: only with --executor dask")
        return None
    if realtime:
        _invalid("--executor dask: --realtime paces runs at this machine's clock; use --executor local")
    if scheduler is not None and jobs != 1:
        _invalid(f"--jobs {jobs} with --scheduler: the scheduler's workers take the runs; leave --jobs out")
    return DaskSettings(scheduler, jobs)


def _parallel_safe(kind: str) -> bool:
    from rtahs.rig.registry import backend

    return backend(kind).parallel_safe


def _command(path: str, out: Path, jobs: int, sets: list[str] | None, realtime: bool, procedures: Path | None,
             fail_fast: bool, max_failures: int | None, executor: str = "local", scheduler: str | None = None) -> str:
    """The ``rtahs campaign`` command with these options, as a shell line (without --fresh and --dry-run)."""
    args = ["rtahs", "campaign", path, "--out", str(out)]
    if jobs != 1:
        args += ["--jobs", str(jobs)]
    for entry in sets or []:
        args += ["--set", entry]
    if realtime:
        args.append("--realtime")
    if procedures is not None:
        args += ["--procedures", str(procedures)]
    if fail_fast:
        args.append("--fail-fast")
    elif max_failures is not None:
        args += ["--max-failures", str(max_failures)]
    if executor != "local":
        args += ["--executor", executor] + (["--scheduler", scheduler] if scheduler else [])
    return shlex.join(args)


def _gates(out_dir: Path) -> bool:
    """One line per acceptance gate of the results in ``out_dir`` (its verdict and numbers); whether one failed."""
    from rtahs.acceptance import FAIL, verdict_lines
    from rtahs.report.gates import folder_gates

    results = folder_gates(out_dir)
    for line in verdict_lines(results):
        console.print(line, markup=False, soft_wrap=True)
    return any(result.verdict == FAIL for result in results)


def _summary(name: str, result: CampaignResult) -> str:
    """One line: the counts, why it stopped early (if it did), where the results are."""
    from rtahs.campaign.result import NOT_RUN, STOPPED_FAILURES

    again = f", {len(result.reanalysed)} re-analysed" if result.reanalysed else ""
    line = (f"{name}: {result.count(FINISHED)} finished ({result.skipped} kept from before{again}), {result.count(ABORTED)} aborted, "
            f"{result.count(FAILED)} failed")
    for status in (INTERRUPTED, NOT_RUN):
        if result.count(status):
            line += f", {result.count(status)} {status}"
    if result.interrupted:
        line += f"; stopped by {result.stopped_by or 'Ctrl-C'}"
    elif result.stopped == STOPPED_FAILURES:
        line += "; stopped at the failure limit"
    return f"{line} -> {result.out_dir}"


@app.command("campaign")
def campaign_command(
    path: Annotated[str, typer.Argument(help="Campaign file (a bare name is also looked up in campaigns/).")],
    out: Annotated[Path, typer.Option(help="Results root: the campaign writes into <out>/<campaign name>/.")] = Path("results"),
    jobs: Annotated[int, typer.Option(callback=_jobs_in_range, metavar="N", help="Parallel runs in N processes, 1 to 256 (simulated and "
                                      "conventional rigs; 1 in real time). Same bytes as 1.")] = 1,
    resume: Annotated[bool, typer.Option("--resume/--fresh", help="Keep finished runs, or delete the campaign's results first.")] = True,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Validate and say per run what would happen (keep / run and why); run nothing.")] = False,
    sets: Sets = None,
    realtime: Annotated[bool, typer.Option(help="Pace every tick at the wall clock (dt_s).")] = False,
    procedures: ProceduresDir = None,
    keep_going: Annotated[bool, typer.Option("--keep-going/--fail-fast",
                                             help="Go on after a failed or aborted run (default), or stop at the first one (exit 1).")] = True,
    max_failures: Annotated[int | None, typer.Option("--max-failures", min=1, metavar="N",
                                                     help="Stop after N failed or aborted runs (exit 1).")] = None,
    strict: Strict = False,
    executor: Annotated[str, typer.Option(metavar="local|dask", help="Where runs run: local (this machine: one after another, "
                                          "or --jobs processes) or dask (Dask workers: a LocalCluster of --jobs processes, or "
                                          "--scheduler's; needs pip install 'rtahs[dask]'). Same bytes either way.")] = "local",
    scheduler: Annotated[str | None, typer.Option(metavar="tcp://HOST:PORT", help="With --executor dask: the running Dask "
                                                  "scheduler whose workers take the runs (rtahs installed there; no shared "
                                                  "file system needed: this process writes the results).")] = None,
) -> None:
    """Run a campaign: every run validated first, then run, stored, analyzed, summarized, reported; resumable."""
    if not keep_going and max_failures not in (None, 1):
        _invalid(f"--fail-fast stops at the first failed or aborted run; it contradicts --max-failures {max_failures}")
    dask = _dask_settings(executor, scheduler, jobs, realtime)
    limit = 1 if not keep_going else max_failures
    try:
        from rtahs.campaign.display import status_tables
        from rtahs.campaign.executors import DaskUnavailable
        from rtahs.campaign.stages import run_in_stages

        campaign, planned = _plan(path, sets, procedures, out, resume)
    except KeyboardInterrupt:
        typer.echo("interrupted while checking the campaign: nothing was run or written", err=True)
        raise typer.Exit(rtahs.EXIT_INTERRUPTED) from None
    out_dir = out / campaign.spec.name
    if dry_run:
        _print_actions(campaign, planned, out_dir, resume)
        return
    command = _command(path, out, jobs, sets, realtime, procedures, not keep_going, max_failures, executor, scheduler)
    if dask is not None and not all(_parallel_safe(run.rig.kind) for run in [*planned.runs, *planned.waiting]):
        _invalid("--executor dask: a rig of this campaign cannot be owned by a worker process (it runs here only): use --executor local")
    from rtahs.campaign.errors import CampaignError
    from rtahs.campaign.plan import waiting_lines

    try:
        result, planned = run_in_stages(campaign, planned, out_dir, resume=resume, realtime=realtime, jobs=jobs, max_failures=limit,
                                        command=command + ("" if resume else " --fresh"), dask=dask)
    except (LockHeld, manifest.ForeignFile, CampaignError, DaskUnavailable) as error:  # CampaignError: a value taken from an earlier step
        _invalid(str(error))
    except KeyboardInterrupt as stop:  # the second Ctrl-C or SIGTERM; its message is the reason
        typer.echo(f"{campaign.spec.name}: {str(stop) or 'stopped at once'}; finished runs are intact; resume with: {command}", err=True)
        raise typer.Exit(rtahs.EXIT_INTERRUPTED) from None
    for table in status_tables(result, campaign.spec.name):
        console.print(table)
    console.print(_summary(campaign.spec.name, result), markup=False, soft_wrap=True)
    for line in waiting_lines(planned):  # not run: a run they wait for did not finish
        console.print(f"not run, {line}", markup=False, soft_wrap=True)
    gate_failed = False
    if not result.stopped and (out_dir / RUNS_TABLE).is_file():  # the session ended with its tables and report
        console.print(f"report: {out_dir / 'report' / 'index.html'}", markup=False, soft_wrap=True)
        gate_failed = _gates(out_dir)
    if result.stopped or planned.waiting or any(status != FINISHED for status in result.statuses.values()):
        console.print(f"resume with: {command}", markup=False, soft_wrap=True)
    exit_code = EXIT_FAILED if result.exit_code == 0 and planned.waiting else result.exit_code
    raise typer.Exit(EXIT_FAILED if strict and gate_failed and exit_code == 0 else exit_code)


@app.command()
def validate(
    path: Annotated[str, typer.Argument(help="Campaign file (a bare name is also looked up in campaigns/).")],
    sets: Sets = None,
    procedures: ProceduresDir = None,
) -> None:
    """Check a campaign (down to each run's prepare) and print its runs; writes nothing."""
    _print_runs(*_plan(path, sets, procedures))


@app.command()
def report(
    directory: Annotated[Path, typer.Argument(help="A campaign's results folder, e.g. results/sine_sweep.")],
    jobs: Annotated[int, typer.Option(callback=_jobs_in_range, metavar="N", help="Draw the figures in N processes, 1 to 256. Same bytes as 1.")] = 1,
    strict: Strict = False,
) -> None:
    """Rebuild the summary tables and the report of a results folder from its stored data.

    Takes the folder's lock like a campaign: a folder a live campaign is writing is refused (exit 2).

    A run that is not intact (rtahs verify) is left out of the summaries and the report, which lists it and why; exit 1.
    With --strict, exit 1 as well when an acceptance gate fails.
    """
    from rtahs.campaign.summaries import rebuild_from_store
    from rtahs.results.verify import check_folder
    from rtahs.report.document import build_report

    _results_folder(directory)
    try:
        lock = CampaignLock(directory, shlex.join(["rtahs", "report", str(directory), "--jobs", str(jobs)])).acquire()
    except LockHeld as error:
        _invalid(str(error))
    try:
        check = check_folder(directory, run_ids=_tabled(directory))
        problems = check.problems() + rebuild_from_store(directory, intact={run.run_id for run in check.runs if run.intact})
        for problem in problems:
            typer.echo(problem, err=True)
        console.print(str(build_report(directory, jobs, missing=check.missing)))
        gate_failed = _gates(directory)
    finally:
        lock.release()
    if problems or (strict and gate_failed):
        raise typer.Exit(EXIT_FAILED)


def _lock_note(out_dir: Path, in_use: str = "") -> str:
    """A note on ``out_dir``'s lock: held by a running process (then ``in_use`` added: what that
    means for the command), or left behind by one that ended (free); "" without one."""
    holder = read_lock(out_dir)
    if holder is None:
        return ""
    held = f"pid {holder.get('pid')} on host {holder.get('host')}, started {holder.get('started')}"
    if is_held(out_dir / LOCK):
        return f"note: {out_dir} is in use (lock: {held}){in_use}"
    return f"note: {out_dir} has a lock left by {held}, which has ended: the campaign takes it"


def _results_folder(directory: Path, *, runs_table: bool = True) -> None:
    """Exit 2 unless ``directory`` holds a campaign's results: campaign.yaml and (``runs_table``) runs.parquet."""
    from rtahs.results.layout import CAMPAIGN_YAML, RUNS_TABLE

    for name in (RUNS_TABLE, CAMPAIGN_YAML) if runs_table else (CAMPAIGN_YAML,):
        if not (directory / name).is_file():
            _invalid(f"{directory}: not a campaign results folder (no {name})")


def _tabled(directory: Path) -> list[str]:
    """The run ids of ``directory``'s runs.parquet, in order; an unreadable one exits 2."""
    from rtahs.results.layout import RUNS_TABLE
    from rtahs.results.verify import stored_run_ids

    try:
        return stored_run_ids(directory, folders=False)
    except (OSError, ValueError, KeyError) as error:
        _invalid(f"{directory / RUNS_TABLE}: unreadable ({type(error).__name__}); run the campaign again to rebuild it")


@app.command()
def verify(
    directory: Annotated[Path, typer.Argument(help="A campaign's results folder, e.g. results/free_vibration.")],
) -> None:
    """Check every stored run of a results folder: run ids, inputs, run.json against the journal, file hashes.

    One line per problem and exit 1 if any run is not intact; exit 0 if all are. Writes nothing.
    """
    from rtahs.results.verify import check_folder

    _results_folder(directory, runs_table=False)  # runs.parquet may be gone: that is one of the problems verify names
    note = _lock_note(directory, in_use=": runs being written may show as not intact")
    if note:
        console.print(note, markup=False, soft_wrap=True)
    check = check_folder(directory)
    problems = check.problems()
    for problem in problems:
        console.print(problem, markup=False, soft_wrap=True)
    intact = sum(run.intact for run in check.runs)
    console.print(f"{directory}: {intact} of {_count(len(check.runs), 'run')} intact", markup=False, soft_wrap=True)
    if problems:
        raise typer.Exit(EXIT_FAILED)


@app.command("procedures")
def procedures_command(
    procedures: ProceduresDir = None,
    old_dir: Annotated[Path | None, typer.Option("--dir", hidden=True)] = None,
) -> None:
    """List the procedures with their parameters, units and defaults."""
    from rich.table import Table

    from rtahs.campaign.definitions import REQUIRED, find_procedures_dir, load_all, parameter_rows
    from rtahs.campaign.errors import CampaignError, format_value

    if old_dir is not None:
        _invalid(f"--dir {old_dir}: renamed --procedures, as on every command (rtahs procedures --procedures {old_dir})")
    try:
        definitions = load_all(find_procedures_dir(override=procedures))
    except CampaignError as error:
        _invalid(error)
    for definition in definitions:
        console.print(f"\n{definition.name} (kind {definition.spec.procedure}): "
                      f"{definition.spec.description or definition.procedure.description}", markup=False)
        table = Table("parameter", "unit", "default", "allowed", "description")
        for row in parameter_rows(definition):
            table.add_row(row.name, row.unit, row.default if row.default is REQUIRED else format_value(row.default), row.allowed,
                          row.description)
        console.print(table)


@app.command()
def settings() -> None:
    """List every rig and controller setting: unit, default, allowed range and meaning."""
    from rich.padding import Padding
    from rich.text import Text

    from rtahs.campaign.settings import setting_rows

    console.print("Every setting of a campaign's (or a step's) rig: and controller: blocks, e.g. --set rig.motor.transport_delay_ms=20:",
                  markup=False)
    for row in setting_rows():
        unit = f" {row.unit}" if row.unit else ""
        console.print(f"\n{row.path} = {row.default}{unit}" + (f"   allowed: {row.allowed}" if row.allowed else ""), markup=False,
                      soft_wrap=True)
        console.print(Padding(Text(row.description), (0, 0, 0, 4)))


@app.command()
def schema(
    out: Annotated[Path | None, typer.Option(metavar="FILE", help="Write the schema here (default: standard output).")] = None,
    procedures: ProceduresDir = None,
) -> None:
    """Write a JSON Schema of campaign files, for editors (the YAML language server) to complete and check them."""
    import json

    from rtahs.results.atomic import write_bytes
    from rtahs.campaign.definitions import find_procedures_dir, load_all
    from rtahs.campaign.errors import CampaignError
    from rtahs.campaign.schema import campaign_json_schema

    try:
        definitions = load_all(find_procedures_dir(override=procedures))
    except CampaignError as error:
        _invalid(error)
    text = json.dumps(campaign_json_schema({d.name: d.procedure.Params for d in definitions}), indent=2, sort_keys=True) + "\n"
    if out is None:
        console.out(text, end="", highlight=False)
    else:
        write_bytes(out, text.encode())
        console.print(f"wrote {out}", markup=False, soft_wrap=True)


_Commands.lazy["replay"] = ("rtahs.replay.command", "replay_command", "Re-run the controller on a recorded run: check it reproduces the "
                             "recording, or compare another compensator offline.")


def campaign_argv(campaign: Path, out: Path, jobs: int, *extra: str) -> list[str]:
    """The command line of ``rtahs campaign`` in a new process of this interpreter (for the tools
    that time it or kill it: ``rtahs.bench``, ``rtahs.crashtest``)."""
    return [sys.executable, "-m", "rtahs.cli", "campaign", str(campaign), "--out", str(out), "--jobs", str(jobs), *extra]


def _open_standard_streams() -> bool:
    """Put ``/dev/null`` on any of file descriptors 0-2 that is closed (else the next file opened,
    the journal say, would become the process's stdout); returns whether stdout was open."""
    stdout_open = True
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            stdout_open = stdout_open and fd != 1
            devnull = os.open(os.devnull, os.O_RDWR)  # the lowest free descriptor: ``fd`` itself
            if devnull != fd:
                os.dup2(devnull, fd)
                os.close(devnull)
    return stdout_open


FILE_SYSTEM_HINTS = {errno.ENOSPC: "free some space", errno.EDQUOT: "free some space", errno.EROFS: "make the folder writable (or choose another --out)",
                     errno.EACCES: "make the folder writable (or choose another --out)", errno.ENAMETOOLONG: "choose a shorter path or name"}


@app.command("rig-server")
def rig_server_command(
    host: Annotated[str, typer.Option(help="Address to listen on (UDP).")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="UDP port, 1 to 65535 (0: any free port, printed).")] = 47_800,
    realtime: Annotated[bool, typer.Option("--realtime/--lockstep", help="Take the OS's real-time means and ramp at the wall clock, "
                                           "or step only when told (default).")] = False,
    drop_fraction: Annotated[float, typer.Option(help="Drop this fraction of tick datagrams, in [0, 0.5] (tests the client's resends).")] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of the dropped datagrams' generator.")] = 0,
    ramp_to_rest_s: Annotated[float, typer.Option(help="The watchdog's ramp of the motors to rest, in (0, 60] s.")] = 1.0,
    kind: Annotated[str, typer.Option(help="The local rig kind to serve: one stepped tick by tick (today: simulated).")] = DEFAULT_KIND,
) -> None:
    """Serve a local rig (the simulated one) over UDP to a campaign with rig.kind: remote (docs/remote-rig.md); Ctrl-C stops."""
    if not 0 <= port <= 65_535:
        _invalid(f"--port {port}: must be from 1 to 65535 (0: any free port)")
    if not 0 <= drop_fraction <= 0.5:
        _invalid(f"--drop-fraction {drop_fraction:g}: must be in [0, 0.5]")
    if not 0 < ramp_to_rest_s <= 60:
        _invalid(f"--ramp-to-rest-s {ramp_to_rest_s:g}: must be in (0, 60] s")
    if not 0 <= seed < 2**63:
        _invalid(f"--seed {seed}: must be from 0 to 2**63 - 1")
    try:
        servable(kind)
    except ValueError as error:
        _invalid(f"--kind {error}")
    from rtahs.rig import server as rig_server

    try:
        sock = rig_server.bind(host, port)
    except OSError as error:
        _invalid(f"--host {host} --port {port}: cannot listen there: {error.strerror or error}")
    rig_server.warm_up(kind)
    bound_host, bound_port = sock.getsockname()[:2]
    mode = "real time" if realtime else "lock-step"
    console.print(f"rtahs rig-server: serving a {kind} rig on udp {bound_host}:{bound_port} ({mode}); Ctrl-C stops", markup=False,
                  soft_wrap=True)
    sys.stdout.flush()
    try:
        rig_server.RigServer(sock, kind=kind, realtime=realtime, drop_fraction=drop_fraction, seed=seed, ramp_to_rest_s=ramp_to_rest_s).serve()
    except KeyboardInterrupt:
        raise typer.Exit(EXIT_INTERRUPTED) from None
    finally:
        sock.close()


def file_system_error(error: OSError) -> str:
    """The one line an ``OSError`` that ended a command is told with: the path(s), what went wrong, what to do."""
    paths = " -> ".join(str(p) for p in (error.filename, error.filename2) if p is not None)
    hint = FILE_SYSTEM_HINTS.get(error.errno or 0, "fix the cause")
    return (f"rtahs: file system error: {paths + ': ' if paths else ''}{error.strerror or error}; what finished is kept: "
            f"{hint} and run the same command again")


def main() -> NoReturn:
    """The ``rtahs`` console script: run ``app``, then leave without the interpreter's teardown.

    When a command returns, everything it wrote is complete and closed: files are written whole
    (``rtahs.results.atomic``), the journal is closed, the lock released and worker pools shut down. What
    teardown would still do is free every module and object one by one, 0.3-0.5 s after a
    campaign on the bench machine, which nobody waits for gladly. So the console streams are
    flushed and the process exits with the command's code.

    No traceback reaches the user from the file system: an ``OSError`` that ends a command is one
    line and exit 3 (``EXIT_FILESYSTEM``); a closed standard output one line and exit 141 (also
    when it was closed from the start: then nothing runs). Ctrl-C exits 130 quietly (typer; the
    campaign command says what it kept). Any other exception is a bug and keeps its traceback, as
    does a non-integer ``SystemExit``.
    """
    if signal.getsignal(signal.SIGINT) is rtahs._leave_at_start_up:  # start-up is over: Ctrl-C is the commands' again
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if not _open_standard_streams():
        rtahs.stderr_line(OUTPUT_CLOSED)
        os._exit(EXIT_OUTPUT_CLOSED)
    try:
        app()
    except SystemExit as exit_:
        code = 0 if exit_.code is None else exit_.code
        if not isinstance(code, int):
            raise
    except BrokenPipeError:  # outside a command (typer turns one inside into OutputClosed)
        code = EXIT_OUTPUT_CLOSED
    except OSError as error:
        code = EXIT_FILESYSTEM
        rtahs.stderr_line(file_system_error(error))
    else:
        code = 0
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:
        code = EXIT_OUTPUT_CLOSED
    if code == EXIT_OUTPUT_CLOSED:
        rtahs.stderr_line(OUTPUT_CLOSED)
    os._exit(code)


if __name__ == "__main__":
    main()
