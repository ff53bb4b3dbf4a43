"""Bridge flutter: a wind-speed sweep of free vibrations of N modes of a full bridge (beyond the thesis).

The multi-mode form of ``rtahs.procedures.flutter`` (issue 16, part 2): the numerical substructure
is N still-air modes of a bridge, each with its modal mass, frequency, damping ratio and its shape
at the section, heave [m/m] and pitch [rad/m] per metre of modal coordinate q
(``rtahs.analysis.modal_flutter``):

    M q'' + C q' + K q = Phi^T F_W,   M = diag(m_i), K = diag(m_i w_i^2), C = diag(2 zeta_i m_i w_i),

and the section model in the tunnel follows the sum of the modes, ``[h, alpha] = Phi q`` (the
plan's ``rig_map``, ``rtahs.control.loop``). A spring rig cannot be such a structure (its springs
are the section's own two DOFs): ``rig.kind: conventional`` is refused at validation
(``rtahs.rig.checks.check_conventional``). On the hybrid rig the modes are numbers in the
controller, which is RTAHS's point.

Each run is one wind speed: the modes are brought to their initial modal displacements, held by
the numerical force K q_0 and released (``release.released_plan``); the tunnel's self-excited
forces (``rig.tunnel.self_excited``) couple them through the wind.

**Analysis of a run.** The measured heave and pitch from ``settle_s`` after the release (to a
trip, if the run ended in one), every ``flutter.DECIMATE`` ticks, less their mean, go to ERA
(``rtahs.analysis.modal``) for N modes (N - 1, ... when the record holds fewer oscillating ones, or
ERA's realisation of N has a mode far from every branch: above flutter a vertical mode is
overdamped within a cycle; ``identified_modes``). The identified modes are assigned to the
modal p-k branches at the same speed (``modal_flutter.pk_modes``, Theodorsen's function, each
branch tracked up from still air: ``analytic_branches``) by the
assignment of least total frequency difference; the analytic frequency and damping of each
branch are stored beside them, with ``damping_error_max_pct``, the largest |identified - p-k|
damping of the run's modes.

**The flutter speed** of a group of runs is where a mode's identified damping first crosses zero
(the lowest such speed over the modes): linear interpolation in the bracketing pair of speeds,
with the standard uncertainty of a crossing anywhere in it, (U_hi - U_lo) / sqrt(12), as the
flutter procedure's. Above it a run ends in a safety trip by design (``TRIP_IS_RESULT``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field, model_validator

from rtahs import channels as ch
from rtahs import plots
from rtahs.analysis import modal_flutter as analytic
from rtahs.analysis.modal import era_modes
from rtahs.config import IDENTIFIER, ControllerConfig, Model, RigConfig
from rtahs.lazy import LazyModule
from rtahs.procedures import comparison
from rtahs.procedures.base import (
    DampingPct,
    Figure,
    Procedure,
    ProcedureParams,
    RecordS,
    RunAnalysis,
    SpanS,
    StepResults,
    TargetFrequencyHz,
    TargetMassKg,
    check_below,
    check_inside_stroke,
    in_the_wind,
    input_label,
    rig_label,
)
from rtahs.procedures.flutter import DECIMATE, STATUS_RUNNING
from rtahs.procedures.release import check_stability, released_plan
from rtahs.recording import Recording
from rtahs.rig.registry import is_hybrid
from rtahs.runplan import RunPlan

pd = LazyModule("pandas")

ShapeValue = Annotated[float, Field(ge=-100, le=100)]
ANALYTIC_SPEEDS_M_S = np.linspace(0.25, 40.0, 160)  # the grid the p-k flutter point is bracketed on (as the flutter procedure's)
BRANCH_WINDOW = 0.2  # an identified mode more than 20 % off its p-k branch's frequency is not that mode
MODE_COLORS = ("black", "tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:olive")  # one per mode


class ModeParams(Model):
    """One still-air mode of the bridge as the section sees it (module docstring)."""

    name: Annotated[str, Field(pattern=IDENTIFIER, max_length=32, description="the mode's name in tables and figures (vertical_1)")]
    mass_kg: Annotated[TargetMassKg, Field(description="modal mass m_i on the model's span (per metre of modal coordinate squared) [kg]")]
    frequency_hz: Annotated[TargetFrequencyHz, Field(description="still-air natural frequency f_i of the mode")]
    damping_pct: Annotated[DampingPct, Field(description="structural damping ratio zeta_i of the mode")]
    heave_m_per_m: Annotated[ShapeValue, Field(description="the section's heave per metre of the modal coordinate [m/m]")] = 0.0
    pitch_rad_per_m: Annotated[ShapeValue, Field(description="the section's pitch per metre of the modal coordinate [rad/m]")] = 0.0
    initial_mm: Annotated[float, Field(ge=-1000, le=1000, description="modal displacement q_0 released from [mm]")] = 0.0

    @model_validator(mode="after")
    def _seen_at_the_section(self) -> ModeParams:
        if self.heave_m_per_m == 0 and self.pitch_rad_per_m == 0:
            raise ValueError(f"mode {self.name}: heave_m_per_m and pitch_rad_per_m are both 0 (a mode the section does not see)")
        return self


DEFAULT_MODES = [  # a deck section at a third of the span: 1st vertical bending, 1st torsion, 2nd vertical bending
    ModeParams(name="vertical_1", mass_kg=30.0, frequency_hz=0.6, damping_pct=0.5, heave_m_per_m=0.866, initial_mm=5.0),
    ModeParams(name="torsion_1", mass_kg=0.3, frequency_hz=1.5, damping_pct=0.5, pitch_rad_per_m=0.866, initial_mm=10.0),
    ModeParams(name="vertical_2", mass_kg=30.0, frequency_hz=1.1, damping_pct=0.5, heave_m_per_m=0.866, initial_mm=3.0),
]


class BridgeFlutterParams(ProcedureParams):
    modes: Annotated[list[ModeParams], Field(min_length=1, max_length=ch.N_STRUCTURE_MAX, description=(
        f"the bridge's modes (1 to {ch.N_STRUCTURE_MAX}), each with its shape at the section"))] = DEFAULT_MODES
    wind_speed_m_s: Annotated[float, Field(ge=0, le=23, description="mean wind speed U of the run")] = 0.0
    duration_s: Annotated[RecordS, Field(description="length of the free record after release")] = 60.0
    settle_s: Annotated[SpanS, Field(description="after release, not identified (the release's transient)")] = 1.0
    lead_in_s: Annotated[RecordS, Field(description="smooth move to the initial displacement")] = 2.0
    hold_s: Annotated[SpanS, Field(description="hold at the initial displacement before release")] = 0.5
    release_s: Annotated[SpanS, Field(description="time over which the holding force is let go")] = 0.04

    @model_validator(mode="after")
    def _distinct_names(self) -> BridgeFlutterParams:
        names = [mode.name for mode in self.modes]
        if len(set(names)) != len(names):
            raise ValueError(f"modes: each mode needs its own name, got {', '.join(names)}")
        return self


def modal_section(modes: list[ModeParams], span_m: float, width_m: float, air_density: float) -> analytic.ModalSection:
    """The modes as ``modal_flutter`` takes them: per unit span of a model ``span_m`` long (modal
    masses over the span, as ``flutter._section`` scales mass and inertia; ``span_m`` = 1: the
    modal masses as given, the numerical substructure's)."""
    return analytic.ModalSection(tuple(analytic.StructuralMode(m.mass_kg / span_m, m.frequency_hz, m.damping_pct / 100, m.heave_m_per_m,
                                                               m.pitch_rad_per_m) for m in modes), width_m, air_density)


def run_section(modes: list[ModeParams], metadata: dict[str, Any]) -> analytic.ModalSection:
    """A run's modes per unit span of its model (the plan's span, width and air density: ``prepare``)."""
    return modal_section(modes, metadata["span_m"], metadata["width_m"], metadata["air_density"])


def analytic_branches(structure: analytic.ModalSection, wind_speed_m_s: float) -> list:
    """Each mode's p-k estimate at ``wind_speed_m_s``, each tracked up to it from still air along
    ``ANALYTIC_SPEEDS_M_S``: started at a high speed from the still-air frequencies, a mode's
    iteration can land on a neighbour's root (a vertical mode on the torsional flutter branch)."""
    speed = max(wind_speed_m_s, 1e-3)
    track = np.append(ANALYTIC_SPEEDS_M_S[ANALYTIC_SPEEDS_M_S < speed], speed)
    return [estimates[-1] for estimates in analytic.pk_modes(structure, track)]


def assigned(identified: list, branches: list) -> list:
    """Each branch's identified mode (or None): the assignment of the identified modes to the
    analytic branches with the least total frequency difference."""
    from scipy.optimize import linear_sum_assignment  # here, not at import: validating a campaign imports no scipy

    cost = np.array([[abs(mode.frequency_hz - branch.frequency_hz) for branch in branches] for mode in identified])
    out: list = [None] * len(branches)
    for row, column in zip(*linear_sum_assignment(cost)):
        out[column] = identified[row]
    return out


def identified_modes(response: np.ndarray, dt_s: float, branches: list) -> list:
    """ERA's modes of the record on the analytic branches (``assigned``): the most modes, from
    len(branches) down to one, that ERA realises with each within ``BRANCH_WINDOW`` of its
    branch's frequency (a realisation of a higher order than the record holds adds spurious
    poles: above flutter a vertical mode is overdamped within a cycle); all None when not even
    one is found."""
    for n_modes in range(len(branches), 0, -1):
        try:
            found = assigned(era_modes(response, dt_s, n_modes), branches)
        except (ValueError, ArithmeticError):
            continue
        if all(abs(mode.frequency_hz / branch.frequency_hz - 1) <= BRANCH_WINDOW for mode, branch in zip(found, branches) if mode is not None):
            return found
    return [None] * len(branches)


def _modes_of(inputs: Any) -> list[ModeParams]:
    """A stored run's modes from its ``params.modes`` cell (canonical JSON, ``results.tables``)."""
    return [ModeParams.model_validate(mode) for mode in json.loads(inputs["params.modes"])]


class BridgeFlutter(Procedure):
    name = "bridge_flutter"
    description = "Bridge flutter: free vibrations of N bridge modes through the section over wind speed, modes by ERA"
    Params = BridgeFlutterParams
    INPUT_COLUMNS = {"params.wind_speed_m_s": "wind_speed_m_s", "params.replicate": "replicate"}
    TRIP_IS_RESULT = True  # above the flutter speed the response grows until the safety layer stops it

    def rig_for_run(self, params: BridgeFlutterParams, rig: RigConfig) -> RigConfig:
        return in_the_wind(self.name, rig, wind_speed_m_s=params.wind_speed_m_s)

    def prepare(self, params: BridgeFlutterParams, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        dt = controller.dt_s
        structure = modal_section(params.modes, 1.0, rig.specimen.width_m, rig.tunnel.air_density)  # the whole model's modes
        (mass, damping, stiffness), phi = structure.matrices(), structure.shapes
        initial = np.array([m.initial_mm for m in params.modes]) * 1e-3
        heave_m, pitch_rad = np.abs(phi) @ np.abs(initial)  # the largest excursion the sum of the modes can reach
        check_inside_stroke("params.modes", 1e3 * (heave_m + rig.specimen.support_arm_m * pitch_rad), rig)
        check_below(params, "settle_s", "duration_s")
        for k, mode in enumerate(params.modes):
            check_stability(mode.mass_kg, mode.frequency_hz, dt, f"params.modes.{k}.frequency_hz")
        plan = released_plan(mass, damping, stiffness, tuple(initial), (True,) * len(params.modes), params.lead_in_s, params.hold_s,
                             params.release_s, params.duration_s, True, dt, rig_map=phi)
        plan.metadata.update(rig_kind=rig.kind, hybrid=is_hybrid(rig.kind), span_m=rig.specimen.span_m, width_m=rig.specimen.width_m,
                             air_density=rig.tunnel.air_density)
        return plan

    def analyze(self, recording: Recording, params: BridgeFlutterParams) -> RunAnalysis:
        dt_s, meta = recording.dt_s, recording.metadata
        first = int(round((meta["release_time_s"] + params.settle_s) / dt_s))
        status = recording["status"]
        tripped = np.flatnonzero(status[first:] != STATUS_RUNNING)
        end = first + int(tripped[0]) if tripped.size else status.size
        response = np.column_stack([recording["measured_heave_m"][first:end:DECIMATE],
                                    recording["measured_pitch_rad"][first:end:DECIMATE]]).astype(float)
        response -= response.mean(axis=0) if response.size else 0.0
        structure = run_section(params.modes, meta)
        branches = analytic_branches(structure, params.wind_speed_m_s)
        metrics: dict[str, float | str] = {"wind_speed_m_s": params.wind_speed_m_s, "replicate": float(params.replicate),
                                           "identified_s": (end - first) * dt_s, "rig": rig_label(meta.get("rig_kind", "simulated"))}
        errors = []
        for spec, mode, branch in zip(params.modes, identified_modes(response, DECIMATE * dt_s, branches), branches):
            metrics[f"frequency_{spec.name}_mode_hz"] = mode.frequency_hz if mode is not None else math.nan
            metrics[f"damping_{spec.name}_mode_pct"] = 100 * mode.damping_ratio if mode is not None else math.nan
            metrics[f"frequency_{spec.name}_analytic_hz"] = branch.frequency_hz
            metrics[f"damping_{spec.name}_analytic_pct"] = 100 * branch.damping_ratio
            errors.append(abs(metrics[f"damping_{spec.name}_mode_pct"] - metrics[f"damping_{spec.name}_analytic_pct"]))
        metrics["damping_error_max_pct"] = math.nan if any(math.isnan(e) for e in errors) else max(errors)  # NaN: a mode not identified
        return RunAnalysis(metrics)

    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        rows, group_keys = self._rows(step)
        return {"": rows, "flutter": self._flutter_speeds(rows, group_keys, step)}

    @staticmethod
    def _mode_names(step: StepResults) -> list[str]:
        """The modes' names, from the step's first run (a step's runs share their modes unless the
        grid varies them; the columns are then the union, in order of appearance)."""
        names: list[str] = []
        for cell in step.runs["params.modes"].drop_duplicates():
            names += [m["name"] for m in json.loads(cell) if m["name"] not in names]
        return names

    def _rows(self, step: StepResults) -> tuple[pd.DataFrame, list[str]]:
        """The step's finished and tripped runs, sorted, and the varied inputs that group them
        (all but the wind speed)."""
        columns = ["rig", "wind_speed_m_s", "replicate", "status", "identified_s",
                   *(f"{kind}_{name}_{source}" for name in self._mode_names(step) for kind, source in
                     (("frequency", "mode_hz"), ("frequency", "analytic_hz"), ("damping", "mode_pct"), ("damping", "analytic_pct"))),
                   "damping_error_max_pct", "run_id"]
        runs = step.runs.reindex(columns=[c for c in step.varied if c not in columns] + columns)
        runs = runs[runs["status"].isin(["finished", "aborted"])]  # above flutter a run ends in a trip by design
        group_keys = [c for c in step.varied if c not in ("params.wind_speed_m_s", "wind_speed_m_s")]
        return runs.sort_values([*group_keys, "rig", "wind_speed_m_s", "replicate"]).reset_index(drop=True), group_keys

    def _flutter_speeds(self, rows: pd.DataFrame, group_keys: list[str], step: StepResults) -> pd.DataFrame:
        records = []
        for _, group in rows.groupby([*group_keys, "rig"], sort=False, dropna=False):
            record: dict[str, Any] = {key: group[key].iloc[0] for key in [*group_keys, "rig"]}
            run_id = group["run_id"].iloc[0]
            modes = _modes_of(step.runs.set_index("run_id").loc[run_id])
            crossings = []  # (speed, uncertainty, bracket, mode) of each mode whose damping crosses zero
            for mode in modes:
                means = group.groupby("wind_speed_m_s", as_index=False)[f"damping_{mode.name}_mode_pct"].mean().dropna()
                speeds, damping = means["wind_speed_m_s"].to_numpy(), means[f"damping_{mode.name}_mode_pct"].to_numpy()
                crossing = np.flatnonzero((damping[:-1] > 0) & (damping[1:] <= 0))
                if crossing.size:
                    j = int(crossing[0])
                    u_lo, u_hi = speeds[j], speeds[j + 1]
                    crossings.append((u_lo + (u_hi - u_lo) * damping[j] / (damping[j] - damping[j + 1]), (u_hi - u_lo) / math.sqrt(12),
                                      u_lo, u_hi, mode.name))
            if crossings:
                speed, uncertainty, u_lo, u_hi, name = min(crossings)
                record.update(flutter_speed_m_s=speed, flutter_speed_uncertainty_m_s=uncertainty, bracket_low_m_s=u_lo,
                              bracket_high_m_s=u_hi, flutter_mode=name)
            else:
                record.update(flutter_speed_m_s=math.nan, flutter_speed_uncertainty_m_s=math.nan, bracket_low_m_s=math.nan,
                              bracket_high_m_s=math.nan, flutter_mode="")
            point = analytic.flutter_point(run_section(modes, step.load_recording(run_id).metadata), ANALYTIC_SPEEDS_M_S)
            record.update(flutter_speed_analytic_m_s=point.wind_speed_m_s if point else math.nan,
                          flutter_frequency_analytic_hz=point.frequency_hz if point else math.nan,
                          flutter_mode_analytic=modes[point.mode].name if point else "")
            records.append(record)
        return pd.DataFrame(records)

    def compare(self, step: StepResults) -> pd.DataFrame:
        """Each group's identified flutter speed beside the modal p-k analysis's (within 5 %)."""
        table = self.summarize(step)["flutter"]
        rows = []
        for _, row in table.iterrows():
            label = input_label(row, [c for c in table.columns if c.startswith("params.")])
            if math.isfinite(row["flutter_speed_m_s"]):
                rows.append(comparison.value_row("Flutter speed (m/s)", label, row["rig"], "modal p-k analysis (Theodorsen)",
                                                 row["flutter_speed_m_s"], row["flutter_speed_analytic_m_s"],
                                                 0.05 * row["flutter_speed_analytic_m_s"]))
        return comparison.frame(rows)

    def figures(self, step: StepResults, out_dir: Path) -> list[Figure]:
        rows, _ = self._rows(step)
        if rows.empty:
            return []
        names = self._mode_names(step)
        means, first = rows.groupby("wind_speed_m_s").mean(numeric_only=True), rows.groupby("wind_speed_m_s").first()
        styles = [style for color in MODE_COLORS[: len(names)]
                  for style in ({"color": color, "ls": "none", "marker": "o"}, {"color": color, "lw": 1.0, "marker": ""})]
        panels = []
        for quantity, unit, suffix in (("damping", "%", "pct"), ("frequency", "Hz", "hz")):
            lines = {}
            for name in names:
                lines[f"{name}, identified (ERA)"] = (means.index.to_numpy(), means[f"{quantity}_{name}_mode_{suffix}"].to_numpy())
                lines[f"{name}, p-k analysis"] = (first.index.to_numpy(), first[f"{quantity}_{name}_analytic_{suffix}"].to_numpy())
            panels.append((f"{quantity} ({unit})", lines))
        path = plots.line_panels(out_dir / f"{step.name}_modes.png", panels, "wind speed (m/s)",
                                 "Bridge modes against wind speed: identified (ERA) and modal p-k analysis", styles=styles)
        return [Figure(path, "Damping ratio and frequency of each bridge mode against wind speed: dots identified by ERA from the "
                             "section's measured heave and pitch, lines the modal p-k analysis with Theodorsen's function (computed "
                             "without any simulation); the flutter speed is where a mode's damping crosses zero. Above it a run's "
                             "record ends at its trip, and a vertical mode overdamped within a few cycles is identified poorly")]
