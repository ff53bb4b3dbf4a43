"""Re-running the controller on a recorded run: regression check and offline compensator study.

``replay_run(run_dir)`` reads a run folder as the campaign runner left it (``run.json`` with the
run's procedure, parameters, rig, controller and seed; ``timeseries.parquet``), prepares the same
plan with the procedure, and steps the controller through ``execution.run_stepped`` on a
``ReplayRig`` that plays the recorded measurements. The replayed controller channels
(``channels.CONTROLLER_CHANNELS``), rounded to float32 as the recording stores them, are compared
with the recorded ones: unchanged code gives every channel exactly equal, so any difference means
the controller (or the plan the procedure prepares) behaves differently, and ``ReplayResult``
says where it first shows (channel, tick, both values).

A run that a safety trip stopped early replays the same number of ticks: the replayed controller
trips at the same tick, ramps to rest and stops where the recording stops. An operator stop
(an ``interrupted`` run) is not in the measurements: the replay requests it at the tick the
recorded status shows it took effect.

``controller_overrides`` (``--compensation``, ``--set controller.x=y``) replays with another
compensator or other parameters. The replay is open loop: the rig's measurements are the recorded
ones, so the measured displacement does not respond to the new commands, and an adaptive
compensator adapts to the recorded tracking error, not to its own. ``write_comparison`` stores the
commands and targets each controller sent and the tracking metrics that can be computed offline
(``summary.json`` says ``closed_loop: false``).

A conventional-rig run (springs, no controller loop) has nothing to replay: ``ReplayError``.
"""

from __future__ import annotations

import copy
import dataclasses
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import typer
from pydantic import BaseModel, ValidationError
from rich.console import Console
from rich.table import Table

from rtahs import channels as ch
from rtahs.analysis.nrms import nrms_pct
from rtahs.campaign.errors import describe, fields_at, format_value, loc_path
from rtahs.campaign.loader import parse_value
from rtahs.config import ControllerConfig, Model, RigConfig
from rtahs.execution import run_stepped
from rtahs.exits import EXIT_FAILED, EXIT_INVALID, EXIT_OK
from rtahs.outcome import RunOutcome
from rtahs.procedures.base import PlanError, Procedure
from rtahs.procedures.registry import PROCEDURES
from rtahs.recording import UNITS, Recording
from rtahs.results.layout import REPLAY_DIR, RUN_JSON, TIMESERIES
from rtahs.results.store import read_json, read_timeseries, write_bytes, write_json
from rtahs.rig.registry import is_hybrid
from rtahs.rig.replay import ReplayRig
from rtahs.runplan import RunPlan

COMPARISON = "comparison.parquet"
SUMMARY = "summary.json"
EXIT_DIFFERENT = EXIT_FAILED  # a replay whose commands differ from the recording's
COMPARED_CHANNELS = tuple(c.name for c in ch.CONTROLLER_CHANNELS)
ENDED_EARLY = ("aborted", "interrupted")  # statuses of runs whose recording may stop before the plan's end
OPERATOR_STOP = "operator_stop"
OPEN_LOOP_NOTE = (
    "Open-loop replay: the controller was fed the recorded measurements, so the measured displacement does not respond "
    "to the replayed commands, and an adaptive compensator adapted to the recorded tracking error, not to its own. "
    "The metrics compare the commands each controller sent; the predicted tracking error passes each command through "
    "a pure-delay model of the rig identified from the recording (command to measured), an estimate, not a measurement."
)


class ReplayError(ValueError):
    """A run folder that cannot be replayed (or overrides that cannot apply): one line saying why."""


class ReplayMismatch(AssertionError):
    """The replayed controller channels differ from the recorded ones; the message says where."""


@dataclass(frozen=True)
class RecordedRun:
    """A run folder read back: its run.json, its recording and the inputs they describe."""

    directory: Path
    record: dict[str, Any]
    recording: Recording
    procedure: Procedure
    params: Model
    rig: RigConfig
    controller: ControllerConfig
    seed: int


@dataclass(frozen=True)
class ChannelDifference:
    """How one controller channel of the replay differs from the recording (over their common ticks).

    ``largest`` is the largest absolute difference (0.0 if equal; inf where only one is NaN), at
    ``largest_tick``; ``first_tick`` is the first tick where they differ (None if nowhere), with the
    recorded and replayed values there.
    """

    channel: str
    unit: str
    largest: float
    largest_tick: int | None
    first_tick: int | None
    recorded: float | None
    replayed: float | None

    @property
    def equal(self) -> bool:
        return self.first_tick is None


@dataclass
class ReplayResult:
    """A replay and its comparison with the recording.

    ``replayed`` holds the replayed controller channels rounded to float32 (as stored);
    ``differences`` one ``ChannelDifference`` per controller channel, in ``channels`` order;
    ``problems`` what differs beyond the channels (tick counts, how the run ended).
    """

    run: RecordedRun
    controller: ControllerConfig
    overrides: dict[str, Any]
    outcome: RunOutcome
    replayed: dict[str, np.ndarray]
    differences: dict[str, ChannelDifference]
    plan_ticks: int
    problems: list[str] = field(default_factory=list)

    @property
    def n_recorded(self) -> int:
        return self.run.recording.n_ticks

    @property
    def n_replayed(self) -> int:
        return int(self.outcome.record.shape[0])

    @property
    def largest_difference(self) -> float:
        return max(d.largest for d in self.differences.values())

    @property
    def identical(self) -> bool:
        """Every controller channel equal at every tick, over the same ticks, ending the same way."""
        return not self.problems and all(d.equal for d in self.differences.values())

    @property
    def first_difference(self) -> ChannelDifference | None:
        """The channel that differs earliest (ties: in ``channels`` order), or None."""
        differing = [d for d in self.differences.values() if not d.equal]
        return min(differing, key=lambda d: d.first_tick) if differing else None

    def describe(self) -> str:
        """What changed, in words: the first differing channel with its tick and values, then the rest."""
        if self.identical:
            return (f"replay identical to the recording: {len(self.differences)} controller channels equal at all "
                    f"{self.n_replayed} ticks (largest difference 0)")
        lines = [f"replay of {self.run.directory} differs from the recording:"]
        first = self.first_difference
        if first is not None:
            unit = f" {first.unit}" if first.unit not in ("", "1") else ""
            lines.append(f"  first at tick {first.first_tick} (t = {first.first_tick * self.run.recording.dt_s:.3f} s) in {first.channel}: "
                         f"recorded {first.recorded:.9g}{unit}, replayed {first.replayed:.9g}{unit} "
                         f"(difference {abs(first.replayed - first.recorded):.3g}{unit})")
            others = [d for d in self.differences.values() if not d.equal]
            lines.append("  channels that differ: " + ", ".join(
                f"{d.channel} (from tick {d.first_tick}, largest {d.largest:.3g} at tick {d.largest_tick})" for d in others))
        lines += [f"  {problem}" for problem in self.problems]
        return "\n".join(lines)

    def check(self) -> None:
        """Raise ``ReplayMismatch`` (an AssertionError whose message is ``describe()``) unless identical."""
        if not self.identical:
            raise ReplayMismatch(self.describe())


# --- reading a run folder -------------------------------------------------------------------

def _validation_line(exc: ValidationError, model: type[BaseModel], section: str) -> str:
    error = exc.errors()[0]
    loc = loc_path(error["loc"])
    allowed = describe(error, fields_at(model, loc[:-1]) if error["type"] == "extra_forbidden" else None)
    value = "" if error["type"] in ("missing", "extra_forbidden") else f" = {format_value(error['input'])}"
    return f"{'.'.join((section, *loc))}{value}: {allowed}"


def _validate(model: type[BaseModel], data: Any, section: str, where: str) -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ReplayError(f"{where}: {_validation_line(exc, model, section)}") from None


def load_run(run_dir: str | Path) -> RecordedRun:
    """The run stored in ``run_dir`` (a folder with run.json and timeseries.parquet)."""
    directory = Path(run_dir)
    if directory.name == RUN_JSON and directory.is_file():
        directory = directory.parent
    if not directory.is_dir():
        raise ReplayError(f"{directory}: no such run folder")
    run_json, timeseries = directory / RUN_JSON, directory / TIMESERIES
    for path in (run_json, timeseries):
        if not path.is_file():
            raise ReplayError(f"{directory}: not a run folder (no {path.name})")
    try:
        record = read_json(run_json)
    except ValueError as exc:
        raise ReplayError(f"{run_json}: not valid JSON: {exc}") from None
    missing = [key for key in ("procedure", "params", "rig", "controller", "seed") if key not in record]
    if missing:
        raise ReplayError(f"{run_json}: missing {', '.join(missing)}: not a run record written by the campaign runner")
    kind = record["procedure"]
    if kind not in PROCEDURES:
        raise ReplayError(f"{run_json}: procedure = {kind!r}: unknown; known: {', '.join(sorted(PROCEDURES))}")
    procedure = PROCEDURES[kind]
    params = _validate(procedure.Params, record["params"], "params", str(run_json))
    rig = _validate(RigConfig, record["rig"], "rig", str(run_json))
    controller = _validate(ControllerConfig, record["controller"], "controller", str(run_json))
    try:
        recording = read_timeseries(timeseries)
    except Exception as exc:  # noqa: BLE001 -- a damaged file, whatever pyarrow raises: say so in one line
        raise ReplayError(f"{timeseries}: cannot be read: {type(exc).__name__}: {' '.join(str(exc).split())}") from None
    return RecordedRun(directory, record, recording, procedure, params, rig, controller, int(record["seed"]))


# --- replaying --------------------------------------------------------------------------------

def deep_merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in: mappings key by key, anything else replaced."""
    merged = copy.deepcopy(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _replay_controller(run: RecordedRun, overrides: dict[str, Any]) -> ControllerConfig:
    if not overrides:
        return run.controller
    controller = _validate(ControllerConfig, deep_merge(run.record["controller"], overrides), "controller", "override")
    if controller.dt_s != run.controller.dt_s:
        raise ReplayError(f"override: controller.dt_s = {controller.dt_s!r}: the recording ticks every {run.controller.dt_s!r} s; "
                          "a replay cannot change the tick")
    return controller


def operator_stop_tick(run: RecordedRun) -> int | None:
    """The tick an operator stop took effect in ``run`` (an ``interrupted`` run), else None.

    The stop is not in the measurements, so the replay must be told: it is the first tick whose
    recorded status is not 0 (running) in a run whose trip rule is ``operator_stop``.
    """
    if run.record.get("trip_rule") != OPERATOR_STOP:
        return None
    stopped = np.flatnonzero(run.recording["status"] != 0)
    return int(stopped[0]) if stopped.size else None


def _truncated(plan: RunPlan, n_ticks: int) -> RunPlan:
    """The first ``n_ticks`` of ``plan`` (a recording that a trip ended early)."""
    applied = None if plan.applied_force is None else plan.applied_force_array()[:n_ticks]
    return dataclasses.replace(plan, n_ticks=n_ticks, prescribed_target=plan.prescribed_target[: n_ticks + 1], applied_force=applied)


def _difference(channel: str, recorded: np.ndarray, replayed: np.ndarray) -> ChannelDifference:
    a = np.asarray(recorded, dtype=np.float64)
    b = np.asarray(replayed, dtype=np.float64)
    both_nan = np.isnan(a) & np.isnan(b)
    with np.errstate(invalid="ignore"):
        gap = np.where(both_nan, 0.0, np.abs(a - b))
    gap = np.where(np.isnan(gap), np.inf, gap)  # NaN on one side only
    unit = UNITS.get(channel, "")
    if gap.size == 0 or not np.any(gap > 0):
        return ChannelDifference(channel, unit, 0.0, None, None, None, None)
    first = int(np.flatnonzero(gap > 0)[0])
    largest = int(np.argmax(gap))
    return ChannelDifference(channel, unit, float(gap[largest]), largest, first, float(a[first]), float(b[first]))


def replay_run(run_dir: str | Path, *, controller_overrides: dict[str, Any] | None = None) -> ReplayResult:
    """Replay the run in ``run_dir`` through the controller and compare it with the recording.

    ``controller_overrides`` are deep-merged into the run's stored controller configuration
    (e.g. ``{"compensation": {"method": "inverse"}}``). Raises ``ReplayError`` for a folder that is
    not a replayable run or overrides that are not a valid controller.
    """
    run = load_run(run_dir)
    if not is_hybrid(run.rig.kind):
        raise ReplayError(f"{run.directory}: a {run.rig.kind}-rig run (the model on springs, no controller loop) has no controller "
                          "to replay; only hybrid runs can be replayed")
    overrides = copy.deepcopy(controller_overrides or {})
    controller = _replay_controller(run, overrides)
    recording = run.recording
    if not math.isclose(recording.dt_s, controller.dt_s, rel_tol=0, abs_tol=1e-15):
        raise ReplayError(f"{run.directory}: the recording ticks every {recording.dt_s!r} s but run.json's controller.dt_s is {controller.dt_s!r}")
    try:
        plan = run.procedure.prepare(run.params, run.rig, controller)
    except PlanError as exc:
        raise ReplayError(f"{run.directory}: the procedure refuses the stored inputs: {exc}") from None
    problems = []
    n_recorded = recording.n_ticks
    recorded_status = run.record.get("status")
    if n_recorded > plan.n_ticks:
        problems.append(f"the recording has {n_recorded} ticks but {run.procedure.name} now prepares {plan.n_ticks} "
                        "for these parameters: the procedure's plan changed")
    elif n_recorded < plan.n_ticks and recorded_status not in ENDED_EARLY:
        problems.append(f"the recording has {n_recorded} ticks, the plan {plan.n_ticks}, though the run is "
                        f"{recorded_status!r}, not aborted or interrupted: the procedure's plan changed")
    replay_plan = _truncated(plan, n_recorded) if n_recorded < plan.n_ticks else plan
    stop_tick = operator_stop_tick(run)
    stop_requested = None if stop_tick is None else (lambda: rig.tick >= stop_tick)
    rig = ReplayRig(recording, run.rig)
    outcome = run_stepped(replay_plan, rig, controller, run.seed, stop_requested=stop_requested)

    n = min(n_recorded, outcome.record.shape[0])
    replayed = {name: outcome.record[:, ch.N_MEAS + k].astype(np.float32) for k, name in enumerate(COMPARED_CHANNELS)}
    differences = {name: _difference(name, recording[name][:n], replayed[name][:n]) for name in COMPARED_CHANNELS}
    if outcome.record.shape[0] != n_recorded:
        problems.append(f"the replay ran {outcome.record.shape[0]} ticks, the recording has {n_recorded} "
                        f"(replay {outcome.status}{': ' + outcome.reason if outcome.reason else ''})")
    if recorded_status in ("finished", *ENDED_EARLY):  # a "failed" run's status says nothing about how the loop ended
        recorded_reason = run.record.get("reason", "") if recorded_status in ENDED_EARLY else ""
        if (outcome.status, outcome.reason) != (recorded_status, recorded_reason):
            problems.append(f"the run ended {recorded_status!r}{' (' + recorded_reason + ')' if recorded_reason else ''}, "
                            f"the replay {outcome.status!r}{' (' + outcome.reason + ')' if outcome.reason else ''}")
    return ReplayResult(run, controller, overrides, outcome, replayed, differences, plan.n_ticks, problems)


# --- offline comparison -----------------------------------------------------------------------

_DOF_CHANNELS = {dof: (f"target_{dof}_{unit}", f"command_{dof}_{unit}", f"measured_{dof}_{unit}", unit)
                 for dof, unit in zip(ch.DOF_NAMES, ("m", "rad"))}
_MAX_DELAY_S = 0.1


def _nrms_or_none(target: np.ndarray, other: np.ndarray) -> float | None:
    try:
        return nrms_pct(target, other)
    except ValueError:  # a DOF that did not move (zero target) or a non-finite record
        return None


def _delayed(command: np.ndarray, dt_s: float, delay_s: float) -> np.ndarray:
    """The rig's pure-delay response to ``command``: command row i is the set point for t_{i+1}."""
    times = (np.arange(command.size) + 1) * dt_s
    return np.interp(np.arange(command.size) * dt_s - delay_s, times, command)


def identify_delay_s(command: np.ndarray, measured: np.ndarray, dt_s: float) -> float | None:
    """The pure delay tau (s) that best maps the command onto the measured displacement (least squares).

    Searched over [0, 100 ms] in tenths of a tick; None when the command does not move.
    """
    c = np.asarray(command, dtype=np.float64)
    m = np.asarray(measured, dtype=np.float64)
    if c.size < 4 or not np.all(np.isfinite(c)) or not np.all(np.isfinite(m)) or np.ptp(c) == 0.0:
        return None
    skip = math.ceil(_MAX_DELAY_S / dt_s) + 1  # the first ticks have no delayed command yet
    if c.size <= 2 * skip:
        return None
    candidates = np.arange(0.0, _MAX_DELAY_S + 1e-12, dt_s / 10)
    errors = [float(np.sum((m[skip:] - _delayed(c, dt_s, tau)[skip:]) ** 2)) for tau in candidates]
    return float(candidates[int(np.argmin(errors))])


def offline_metrics(result: ReplayResult) -> dict[str, Any]:
    """Per DOF: how the replayed commands differ from the recorded, and the tracking each implies."""
    recording, dt = result.run.recording, result.run.recording.dt_s
    n = min(result.n_recorded, result.n_replayed)
    metrics: dict[str, Any] = {}
    for dof, (target_name, command_name, measured_name, unit) in _DOF_CHANNELS.items():
        target_rec = recording[target_name][:n].astype(np.float64)
        target_rep = result.replayed[target_name][:n].astype(np.float64)
        command_rec = recording[command_name][:n].astype(np.float64)
        command_rep = result.replayed[command_name][:n].astype(np.float64)
        measured = recording[measured_name][:n].astype(np.float64)
        delay = identify_delay_s(command_rec, measured, dt)
        entry: dict[str, Any] = {
            "unit": unit,
            "command_nrms_pct": _nrms_or_none(command_rec, command_rep),
            "command_max_abs_difference": float(np.max(np.abs(command_rep - command_rec))) if n else 0.0,
            "target_max_abs_difference": float(np.max(np.abs(target_rep - target_rec))) if n else 0.0,
            "tracking_nrms_pct_recorded": _nrms_or_none(target_rec, measured),
            "rig_delay_ms": None if delay is None else round(1e3 * delay, 6),
            "rig_model_nrms_pct": None, "tracking_nrms_pct_predicted_recorded": None, "tracking_nrms_pct_predicted_replayed": None,
        }
        if delay is not None:
            entry["rig_model_nrms_pct"] = _nrms_or_none(measured, _delayed(command_rec, dt, delay))
            entry["tracking_nrms_pct_predicted_recorded"] = _nrms_or_none(target_rec, _delayed(command_rec, dt, delay))
            entry["tracking_nrms_pct_predicted_replayed"] = _nrms_or_none(target_rep, _delayed(command_rep, dt, delay))
        metrics[dof] = entry
    return metrics


def _flat(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        out.update(_flat(value, name) if isinstance(value, dict) and value else {name: value})
    return out


def override_label(overrides: dict[str, Any]) -> str:
    """A folder name for a set of overrides: ``compensation.method-inverse+compensation.kp-0.5``."""
    parts = [f"{key}-{value}" for key, value in _flat(overrides).items()]
    label = re.sub(r"[^A-Za-z0-9._+-]", "_", "+".join(parts)) or "recorded"
    return label[:120]


def comparison_table(result: ReplayResult) -> pa.Table:
    """Tick by tick: the recorded and the replayed target and command of each DOF, and the measured."""
    recording = result.run.recording
    n = min(result.n_recorded, result.n_replayed)
    columns: dict[str, tuple[np.ndarray, str]] = {
        "tick": (np.arange(n, dtype=np.int64), ""), "time_s": (recording.time_s[:n].astype(np.float64), "s")}
    for target_name, command_name, measured_name, unit in _DOF_CHANNELS.values():
        for name in (command_name, target_name):
            columns[f"recorded_{name}"] = (np.asarray(recording[name][:n], dtype=np.float32), unit)
            columns[f"replayed_{name}"] = (result.replayed[name][:n], unit)
        columns[f"recorded_{measured_name}"] = (np.asarray(recording[measured_name][:n], dtype=np.float32), unit)
    fields = [pa.field(name, pa.from_numpy_dtype(values.dtype), metadata={"unit": unit}) for name, (values, unit) in columns.items()]
    schema = pa.schema(fields, metadata={"dt_s": repr(float(recording.dt_s)), "closed_loop": "false"})
    return pa.Table.from_arrays([pa.array(values) for values, _ in columns.values()], schema=schema)


def summary(result: ReplayResult, label: str) -> dict[str, Any]:
    """summary.json: what was replayed with what, how it ended, and the offline metrics."""
    record = result.run.record
    recorded_flat, replayed_flat = _flat(record["controller"]), _flat(result.controller.model_dump(mode="json"))
    changed = {key: {"recorded": recorded_flat.get(key), "replayed": value} for key, value in replayed_flat.items()
               if recorded_flat.get(key) != value}
    return {
        "run_dir": str(result.run.directory), "run_id": record.get("run_id"), "procedure": result.run.procedure.name,
        "label": label, "closed_loop": False, "note": OPEN_LOOP_NOTE,
        "overrides": result.overrides, "changed": changed, "controller": result.controller.model_dump(mode="json"),
        "ticks_recorded": result.n_recorded, "ticks_replayed": result.n_replayed,
        "recorded_status": record.get("status"), "recorded_reason": record.get("reason", ""),
        "replayed_status": result.outcome.status, "replayed_reason": result.outcome.reason,
        "identical": result.identical, "largest_difference": {name: d.largest for name, d in result.differences.items()},
        "first_difference": None if result.first_difference is None else dataclasses.asdict(result.first_difference),
        "dof": offline_metrics(result),
    }


def write_comparison(result: ReplayResult, label: str | None = None) -> Path:
    """Write ``<run_dir>/replay/<label>/comparison.parquet`` and ``summary.json``; returns the folder."""
    label = label or override_label(result.overrides)
    if not re.fullmatch(r"[A-Za-z0-9._+-]+", label) or label in (".", ".."):
        raise ReplayError(f"label = {label!r}: must be a folder name of letters, digits and . _ + -")
    folder = result.run.directory / REPLAY_DIR / label
    sink = io.BytesIO()
    pq.write_table(comparison_table(result), sink, compression="zstd")
    write_bytes(folder / COMPARISON, sink.getvalue())
    write_json(folder / SUMMARY, summary(result, label))
    return folder


# --- command line -----------------------------------------------------------------------------

def parse_sets(sets: list[str]) -> dict[str, Any]:
    """``controller.a.b=VALUE`` entries (VALUE as YAML) as a nested override mapping."""
    overrides: dict[str, Any] = {}
    for entry in sets:
        key, sep, text = entry.partition("=")
        parts = key.strip().split(".")
        if not sep or len(parts) < 2 or not all(parts):
            raise ReplayError(f"--set {entry}: expected controller.FIELD=VALUE (e.g. controller.compensation.kp=0.5)")
        if parts[0] != "controller":
            raise ReplayError(f"--set {entry}: {parts[0]}: only controller.* can change in a replay "
                              "(the rig's measurements and the plan are the recording's)")
        try:
            value = parse_value(text)
        except ValueError as exc:
            raise ReplayError(f"--set {entry}: invalid YAML value: {exc}") from None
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
