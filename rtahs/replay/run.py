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

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rtahs import channels as ch
from rtahs.config import ControllerConfig
from rtahs.execution import run_stepped
from rtahs.outcome import RunOutcome
from rtahs.procedures.base import PlanError
from rtahs.recording import UNITS
from rtahs.replay.recorded import RecordedRun, ReplayError, ReplayMismatch, load_run, validate_section
from rtahs.rig.registry import is_hybrid
from rtahs.rig.replay import ReplayRig
from rtahs.runplan import RunPlan


COMPARED_CHANNELS = tuple(c.name for c in ch.CONTROLLER_CHANNELS)


ENDED_EARLY = ("aborted", "interrupted")  # statuses of runs whose recording may stop before the plan's end


OPERATOR_STOP = "operator_stop"


OPEN_LOOP_NOTE = (
    "Open-loop replay: the controller was fed the recorded measurements, so the measured displacement does not respond "
    "to the replayed commands, and an adaptive compensator adapted to the recorded tracking error, not to its own. "
    "The metrics compare the commands each controller sent; the predicted tracking error passes each command through "
    "a pure-delay model of the rig identified from the recording (command to measured), an estimate, not a measurement."
)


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
    controller = validate_section(ControllerConfig, deep_merge(run.record["controller"], overrides), "controller", "override")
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
