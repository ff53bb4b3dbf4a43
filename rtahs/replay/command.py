"""``rtahs replay RUN_DIR [--check] [--compensation METHOD] [--set controller.KEY=VALUE]``."""

from __future__ import annotations

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from rtahs.campaign.errors import CampaignError
from rtahs.campaign.overrides import parse_entry
from rtahs.exits import EXIT_FAILED, EXIT_INVALID, EXIT_OK
from rtahs.replay.metrics import offline_metrics
from rtahs.replay.output import write_comparison
from rtahs.replay.recorded import ReplayError
from rtahs.replay.run import ReplayResult, deep_merge, replay_run


EXIT_DIFFERENT = EXIT_FAILED  # a replay whose commands differ from the recording's


def parse_sets(sets: list[str]) -> dict[str, Any]:
    """``controller.a.b=VALUE`` entries (the grammar of ``campaign.overrides.parse_entry``) as a
    nested override mapping."""
    overrides: dict[str, Any] = {}
    for entry in sets:
        try:
            parts, value = parse_entry(entry)
        except CampaignError as exc:
            raise ReplayError(f"{exc}; a replay takes controller.FIELD=VALUE (e.g. controller.compensation.kp=0.5)") from None
        if len(parts) < 2:
            raise ReplayError(f"--set {entry}: expected controller.FIELD=VALUE (e.g. controller.compensation.kp=0.5)")
        if parts[0] != "controller":
            raise ReplayError(f"--set {entry}: {parts[0]}: only controller.* can change in a replay "
                              "(the rig's measurements and the plan are the recording's)")
        key = ".".join(parts)
        node = overrides
        for part in parts[1:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ReplayError(f"--set {entry}: {key}: conflicts with an earlier --set")
        node[parts[-1]] = value
    return overrides


def _difference_table(result: ReplayResult) -> Table:
    table = Table(title=f"replay of {result.run.directory} ({result.run.procedure.name}, {result.n_replayed} ticks)")
    for column in ("channel", "unit", "largest |difference|", "first differing tick"):
        table.add_column(column)
    for d in result.differences.values():
        table.add_row(d.channel, d.unit, f"{d.largest:.9g}" if d.largest else "0", "" if d.first_tick is None else str(d.first_tick))
    return table


def replay_command(
    run_dir: Annotated[Path, typer.Argument(help="A run folder: results/<campaign>/runs/<run_id> (with run.json and timeseries.parquet).")],
    check: Annotated[bool, typer.Option("--check", help="Exit 0 only if every replayed controller channel equals the recorded one exactly.")] = False,
    compensation: Annotated[str | None, typer.Option(metavar="METHOD", help="Replay with this compensation method (none, inverse, aic, improved_aic).")] = None,
    sets: Annotated[list[str] | None, typer.Option("--set", metavar="controller.KEY=VALUE",
                                                   help="Replay with a controller field changed (repeatable), e.g. controller.compensation.kp=0.5.")] = None,
    label: Annotated[str | None, typer.Option(help="Folder name under <run_dir>/replay/ for the comparison (default: from the overrides).")] = None,
) -> None:
    """Re-run the controller on a recorded run: check it reproduces the recording, or compare another compensator offline."""
    console = Console(highlight=False)
    try:
        overrides = parse_sets(sets or [])
        if compensation is not None:
            overrides = deep_merge(overrides, {"compensation": {"method": compensation}})
        result = replay_run(run_dir, controller_overrides=overrides)
        folder = write_comparison(result, label) if overrides else None
    except ReplayError as error:
        typer.echo(str(error), err=True)
        raise typer.Exit(EXIT_INVALID) from None
    console.print(_difference_table(result))
    console.print(f"largest difference: {result.largest_difference:.9g}" if result.largest_difference else "largest difference: 0")
    if folder is not None:
        metrics = offline_metrics(result)
        for dof, entry in metrics.items():
            if entry["command_nrms_pct"] is not None:
                console.print(f"{dof}: command NRMS against the recorded {entry['command_nrms_pct']:.4g} %; predicted tracking NRMS "
                              f"{_pct(entry['tracking_nrms_pct_predicted_replayed'])} replayed, {_pct(entry['tracking_nrms_pct_predicted_recorded'])} "
                              f"recorded (open loop, pure-delay rig model of {_ms(entry['rig_delay_ms'])})", markup=False, soft_wrap=True)
        console.print(f"comparison written to {folder} (open loop: the measured displacement does not respond to replayed commands)",
                      markup=False, soft_wrap=True)
    console.print(result.describe(), markup=False, soft_wrap=True)
    if check:
        raise typer.Exit(EXIT_OK if result.identical else EXIT_DIFFERENT)


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.4g} %"


def _ms(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1f} ms"
