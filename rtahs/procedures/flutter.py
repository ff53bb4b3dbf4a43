"""Flutter: a wind-speed sweep of coupled heave-pitch free vibrations (beyond the thesis).

Each run is one wind speed. The target is a 2-DOF section (mass M and inertia I on the span, heave
and pitch frequencies and damping ratios, no static coupling); the model is brought to an initial
heave and pitch and released (``rtahs.procedures.release.released_plan``), and the coupled decay
is measured. The tunnel's self-excited forces (``rig.tunnel.self_excited``: the flat plate's, by
default in ``campaigns/flutter.yaml``) couple the modes through the wind, as on a real deck.

**Analysis of a run.** The measured heave and pitch from ``settle_s`` after the release (to the
first tick of a safety trip or a catch, if the run ended so), every ``DECIMATE`` ticks, less their
mean, go to ERA (``rtahs.analysis.modal``) for two modes. Each identified mode is assigned to the
heave-like or the pitch-like branch of the frequency-domain analysis at the same speed
(``rtahs.analysis.flutter.pk_modes``, Theodorsen's function), whichever assignment is closer in
frequency; the analytic frequencies and damping ratios are stored beside them.

**The hybrid rig's shift.** On the hybrid rig the self-excited forces reach the numerical
structure late: through the load cells (``rig.load_cell.delay_ms``) and the motors' residual lag
behind the target, which each run measures at its pitch-like frequency (``residual_delay_pitch_ms``,
a sine fit of target and measured pitch). The step's flutter table adds, for the hybrid rig, the
loop delay (their sum, the median lag of the runs below flutter) and the p-k flutter speed with
the forces that much late (``rtahs.analysis.flutter.Section.aerodynamic``), so the shift it
predicts stands beside the measured one.

**The flutter speed** of a group of runs (a rig, and whatever else the step varies) is where the
pitch-like mode's identified damping first crosses zero: linear interpolation between the two
wind speeds that bracket the crossing, with the standard uncertainty of a crossing anywhere in
that bracket ((U_hi - U_lo) / sqrt(12)). Above it the response grows until the safety layer trips
(a hybrid rig) or the catch takes the model (the conventional rig): such a run is *aborted* by
design, with its trip recorded, and its record up to the trip is still analysed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field

from rtahs import plots
from rtahs.analysis import flutter as analytic
from rtahs.analysis.modal import era_modes
from rtahs.analysis.sine_fit import delay_and_ratio
from rtahs.config import ControllerConfig, RigConfig
from rtahs.lazy import LazyModule
from rtahs.procedures import comparison
from rtahs.procedures.base import (
    CONVENTIONAL,
    HYBRID,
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
from rtahs.procedures.release import check_stability, released_plan
from rtahs.recording import Recording
from rtahs.rig.registry import is_hybrid
from rtahs.runplan import RunPlan

pd = LazyModule("pandas")

DECIMATE = 5  # ERA on every 5th tick (10 ms at 2 ms): the Hankel matrix then spans several periods
MODES = ("heave", "pitch")
STATUS_RUNNING = 0.0  # the record's status channel before any trip


class SectionParams(ProcedureParams):
    """The 2-DOF target section on the span (no static coupling), shared by flutter and buffeting."""

    mass_kg: TargetMassKg = 30.0
    inertia_kgm2: Annotated[float, Field(gt=0, le=10_000, description="target mass moment of inertia I (pitch) on the span [kg m^2]")] = 0.3
    frequency_heave_hz: TargetFrequencyHz = 0.75
    frequency_pitch_hz: TargetFrequencyHz = 1.5
    damping_heave_pct: Annotated[DampingPct, Field(description="target heave damping ratio")] = 0.5
    damping_pitch_pct: Annotated[DampingPct, Field(description="target pitch damping ratio")] = 0.5

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mass, damping and stiffness of ``[heave, pitch]`` on the span."""
        omega = 2 * np.pi * np.array([self.frequency_heave_hz, self.frequency_pitch_hz])
        mass = np.diag([self.mass_kg, self.inertia_kgm2])
        damping = np.diag(2 * np.array([self.damping_heave_pct, self.damping_pitch_pct]) / 100 * omega) @ mass
        return mass, damping, np.diag(omega**2) @ mass

    def check(self, dt_s: float) -> None:
        """PlanError unless the CDM is stable for both modes (Eq. 2.6)."""
        check_stability(self.mass_kg, self.frequency_heave_hz, dt_s, "params.frequency_heave_hz")
        check_stability(self.inertia_kgm2, self.frequency_pitch_hz, dt_s, "params.frequency_pitch_hz")


class FlutterParams(SectionParams):
    wind_speed_m_s: Annotated[float, Field(ge=0, le=23, description="mean wind speed U of the run")] = 0.0
    initial_heave_mm: Annotated[float, Field(ge=0, le=1000, description="heave released from")] = 5.0
    initial_pitch_deg: Annotated[float, Field(ge=0, le=20, description="pitch released from")] = 0.5
    duration_s: Annotated[RecordS, Field(description="length of the free record after release")] = 60.0
    settle_s: Annotated[SpanS, Field(description="after release, not identified (the release's transient)")] = 1.0
    lead_in_s: Annotated[RecordS, Field(description="smooth move to the initial displacement")] = 2.0
    hold_s: Annotated[SpanS, Field(description="hold at the initial displacement before release")] = 0.5
    release_s: Annotated[SpanS, Field(description="time over which the holding force is let go")] = 0.04


STRUCTURE = ("mass_kg", "inertia_kgm2", "frequency_heave_hz", "frequency_pitch_hz", "damping_heave_pct", "damping_pitch_pct")


def target_section(structure: Mapping[str, float], metadata: Mapping[str, float]) -> analytic.Section:
    """The run's target as the frequency-domain analysis takes it, per unit span of the model:
    ``structure`` holds the ``STRUCTURE`` parameters, ``metadata`` the plan's span, width and air
    density (``prepare``)."""
    span = metadata["span_m"]
    return analytic.Section(structure["mass_kg"] / span, structure["inertia_kgm2"] / span, structure["frequency_heave_hz"],
                            structure["frequency_pitch_hz"], structure["damping_heave_pct"] / 100, structure["damping_pitch_pct"] / 100,
                            metadata["width_m"], metadata["air_density"])


def self_excited_metadata(rig: RigConfig) -> dict:
    """What a run's analysis needs of the tunnel's self-excited forces (``derivatives_of``): the
    model, and a table's numbers and lag count."""
    settings = rig.tunnel.self_excited
    metadata: dict = {"self_excited": settings.model}
    if settings.table is not None:
        metadata.update(derivative_table=settings.table.model_dump(), roger_lags=settings.lags)
    return metadata


def derivatives_of(metadata: Mapping) -> tuple[analytic.Derivatives, analytic.Derivatives, float]:
    """The frequency-domain self-excited forces of a run (``self_excited_metadata``): the exact
    ones (Theodorsen's flat plate; the table, interpolated), those the time domain realises
    (Jones's flat plate; Roger's fit of the table), and the latter's fit error (NaN for the flat
    plate, whose Jones error is stated in ``rtahs.analysis.flutter``; 0 without forces). A run
    without the record (before it was kept) is the flat plate's."""
    model = metadata.get("self_excited", "flat_plate")
    if model == "flat_plate":
        return analytic.flat_plate_derivatives, lambda K: analytic.flat_plate_derivatives(K, analytic.jones_theodorsen), math.nan
    if model == "table":
        table = metadata["derivative_table"]
        columns = [table[name] for name in analytic.DERIVATIVE_NAMES]
        fit = analytic.fit_roger(table["reduced_velocity"], columns, metadata["roger_lags"])
        return analytic.table_derivatives(table["reduced_velocity"], columns), fit.derivatives, fit.error
    return (lambda K: np.zeros((8, *np.shape(K))),) * 2 + (0.0,)


def _assigned(identified: list, analytic_modes: list) -> list:
    """The identified modes in the analytic branches' order (heave-like, pitch-like): the pairing
    closer in frequency."""
    straight = sum(abs(m.frequency_hz - a.frequency_hz) for m, a in zip(identified, analytic_modes))
    crossed = sum(abs(m.frequency_hz - a.frequency_hz) for m, a in zip(identified[::-1], analytic_modes))
    return identified if straight <= crossed else identified[::-1]


class Flutter(Procedure):
    name = "flutter"
    description = "Flutter: coupled heave-pitch free vibrations over wind speed, modes by ERA, flutter speed"
    Params = FlutterParams
    INPUT_COLUMNS = {"params.wind_speed_m_s": "wind_speed_m_s", "params.replicate": "replicate"}
    TRIP_IS_RESULT = True  # above the flutter speed the response grows until the safety layer or the catch stops it

    def rig_for_run(self, params: FlutterParams, rig: RigConfig) -> RigConfig:
        return in_the_wind(self.name, rig, wind_speed_m_s=params.wind_speed_m_s)

    def prepare(self, params: FlutterParams, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        dt = controller.dt_s
        pitch_rad = math.radians(params.initial_pitch_deg)
        check_inside_stroke("params.initial_heave_mm", params.initial_heave_mm + 1e3 * rig.specimen.support_arm_m * pitch_rad, rig)
        check_below(params, "settle_s", "duration_s")
        params.check(dt)
        mass, damping, stiffness = params.matrices()
        plan = released_plan(mass, damping, stiffness, (params.initial_heave_mm * 1e-3, pitch_rad), (True, True), params.lead_in_s,
                             params.hold_s, params.release_s, params.duration_s, True, dt)
        plan.metadata.update(rig_kind=rig.kind, hybrid=is_hybrid(rig.kind), span_m=rig.specimen.span_m, width_m=rig.specimen.width_m,
                             air_density=rig.tunnel.air_density, load_cell_delay_ms=rig.load_cell.delay_ms, **self_excited_metadata(rig))
        return plan

    def analyze(self, recording: Recording, params: FlutterParams) -> RunAnalysis:
        dt_s, meta = recording.dt_s, recording.metadata
        first = int(round((meta["release_time_s"] + params.settle_s) / dt_s))
        status = recording["status"]
        tripped = np.flatnonzero(status[first:] != STATUS_RUNNING)
        end = first + int(tripped[0]) if tripped.size else status.size
        response = np.column_stack([recording["measured_heave_m"][first:end:DECIMATE],
                                    recording["measured_pitch_rad"][first:end:DECIMATE]]).astype(float)
        response -= response.mean(axis=0) if response.size else 0.0
        section = target_section({name: getattr(params, name) for name in STRUCTURE}, meta)
        exact, _, fit_error = derivatives_of(meta)
        branches = [track[0] for track in analytic.pk_modes(section, [max(params.wind_speed_m_s, 1e-3)], exact)]
        metrics: dict[str, float | str] = {"wind_speed_m_s": params.wind_speed_m_s, "replicate": float(params.replicate),
                                           "identified_s": (end - first) * dt_s, "rig": rig_label(meta.get("rig_kind", "simulated"))}
        if meta.get("self_excited") == "table":  # the time domain's Roger fit of the table
            metrics["roger_fit_error_pct"] = 100 * fit_error
        identified = self._identified(response, DECIMATE * dt_s, branches)
        for name, mode, branch in zip(MODES, identified, branches):
            metrics[f"frequency_{name}_mode_hz"] = mode.frequency_hz if mode is not None else math.nan
            metrics[f"damping_{name}_mode_pct"] = 100 * mode.damping_ratio if mode is not None else math.nan
            metrics[f"frequency_{name}_analytic_hz"] = branch.frequency_hz
            metrics[f"damping_{name}_analytic_pct"] = 100 * branch.damping_ratio
        metrics["residual_delay_pitch_ms"] = self._residual_delay_ms(recording, first, end, identified[1]) if meta.get("hybrid") else math.nan
        return RunAnalysis(metrics)

    @staticmethod
    def _residual_delay_ms(recording: Recording, first: int, end: int, pitch_mode) -> float:
        """The motors' lag [ms] behind the target in pitch at the pitch-like mode's frequency (a sine
        fit of both over the analysed ticks); NaN without that mode or a pitch to fit."""
        if pitch_mode is None or end - first <= 2 * DECIMATE:
            return math.nan
        try:
            return delay_and_ratio(np.arange(end - first) * recording.dt_s, recording["target_pitch_rad"][first:end],
                                   recording["measured_pitch_rad"][first:end], pitch_mode.frequency_hz)[0]
        except ValueError:  # no pitch at that frequency in the target
            return math.nan

    @staticmethod
    def _identified(response: np.ndarray, dt_s: float, branches: list) -> list:
        """Two modes in the branches' order; where the record holds only one oscillating mode (far
        above flutter the heave-like mode is overdamped within a cycle), that one, on the branch
        nearer in frequency, and None for the other; [None, None] when not even one is found."""
        try:
            return _assigned(era_modes(response, dt_s, 2), branches)
        except (ValueError, ArithmeticError):
            pass
        try:
            (mode,) = era_modes(response, dt_s, 1)
        except (ValueError, ArithmeticError):
            return [None, None]
        nearer = int(np.argmin([abs(mode.frequency_hz - branch.frequency_hz) for branch in branches]))
        return [mode if k == nearer else None for k in range(len(branches))]

    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        rows, group_keys = self._rows(step)
        return {"": rows, "flutter": self._flutter_speeds(rows, group_keys, step)}

    @staticmethod
    def _rows(step: StepResults) -> tuple[pd.DataFrame, list[str]]:
        """The step's finished and tripped runs, sorted, and the varied inputs that group them
        (all but the wind speed)."""
        columns = ["rig", "wind_speed_m_s", "replicate", "status", "identified_s",
                   *(f"{kind}_{name}_{source}" for name in MODES for kind, source in
                     (("frequency", "mode_hz"), ("frequency", "analytic_hz"), ("damping", "mode_pct"), ("damping", "analytic_pct"))),
                   "residual_delay_pitch_ms", *(["roger_fit_error_pct"] if "roger_fit_error_pct" in step.runs.columns else []), "run_id"]
        runs = step.runs.reindex(columns=[c for c in step.varied if c not in columns] + columns)
        runs = runs[runs["status"].isin(["finished", "aborted"])]  # above flutter a run ends in a trip by design
        group_keys = [c for c in step.varied if c not in ("params.wind_speed_m_s", "wind_speed_m_s")]
        return runs.sort_values([*group_keys, "rig", "wind_speed_m_s", "replicate"]).reset_index(drop=True), group_keys

    def _flutter_speeds(self, rows: pd.DataFrame, group_keys: list[str], step: StepResults) -> pd.DataFrame:
        records = []
        for _, group in rows.groupby([*group_keys, "rig"], sort=False, dropna=False):
            means = group.groupby("wind_speed_m_s", as_index=False)["damping_pitch_mode_pct"].mean().dropna()
            speeds, damping = means["wind_speed_m_s"].to_numpy(), means["damping_pitch_mode_pct"].to_numpy()
            crossing = np.flatnonzero((damping[:-1] > 0) & (damping[1:] <= 0))
            record = {key: group[key].iloc[0] for key in [*group_keys, "rig"]}
            if crossing.size:
                j = int(crossing[0])
                u_lo, u_hi = speeds[j], speeds[j + 1]
                speed = u_lo + (u_hi - u_lo) * damping[j] / (damping[j] - damping[j + 1])
                record.update(flutter_speed_m_s=speed, flutter_speed_uncertainty_m_s=(u_hi - u_lo) / math.sqrt(12),
                              bracket_low_m_s=u_lo, bracket_high_m_s=u_hi)
            else:
                record.update(flutter_speed_m_s=math.nan, flutter_speed_uncertainty_m_s=math.nan, bracket_low_m_s=math.nan,
                              bracket_high_m_s=math.nan)
            if "roger_fit_error_pct" in group.columns:  # a derivative table: the time domain's fit of it
                record["roger_fit_error_pct"] = float(group["roger_fit_error_pct"].iloc[0])
            point = self._analytic_point(step, group)
            record.update(flutter_speed_analytic_m_s=point.wind_speed_m_s if point else math.nan,
                          flutter_frequency_analytic_hz=point.frequency_hz if point else math.nan)
            record.update(self._delayed_point(step, group, point))
            records.append(record)
        return pd.DataFrame(records)

    @staticmethod
    def _analytic_point(step: StepResults, group: pd.DataFrame, delay_s: float = 0.0) -> analytic.FlutterPoint | None:
        """The p-k flutter point of the group's structure (from its first run's stored inputs), its
        self-excited forces ``delay_s`` late."""
        run_id = group["run_id"].iloc[0]
        inputs = step.runs.set_index("run_id").loc[run_id]
        metadata = step.load_recording(run_id).metadata
        section = target_section({name: inputs[f"params.{name}"] for name in STRUCTURE}, metadata)
        return analytic.flutter_point(section, np.linspace(0.25, 40.0, 160), derivatives_of(metadata)[0], delay_s)

    def _delayed_point(self, step: StepResults, group: pd.DataFrame, point: analytic.FlutterPoint | None) -> dict[str, float]:
        """A hybrid group's loop delay and the p-k flutter speed with it (NaN for the conventional
        rig): the load cells' delay plus the motors' residual lag behind the target (the median of
        ``residual_delay_pitch_ms`` over the group's runs below the analytic flutter speed), by
        which the self-excited forces the load cells measure reach the numerical structure late."""
        lags = group.loc[group["wind_speed_m_s"] < (point.wind_speed_m_s if point else math.inf), "residual_delay_pitch_ms"].dropna()
        if group["rig"].iloc[0] != HYBRID or lags.empty or point is None:
            return {"loop_delay_ms": math.nan, "flutter_speed_delayed_m_s": math.nan, "flutter_shift_predicted_m_s": math.nan}
        metadata = step.load_recording(group["run_id"].iloc[0]).metadata
        delay_ms = metadata["load_cell_delay_ms"] + float(lags.median())
        delayed = self._analytic_point(step, group, 1e-3 * delay_ms)
        speed = delayed.wind_speed_m_s if delayed else math.nan
        return {"loop_delay_ms": delay_ms, "flutter_speed_delayed_m_s": speed, "flutter_shift_predicted_m_s": speed - point.wind_speed_m_s}

    def compare(self, step: StepResults) -> pd.DataFrame:
        """Each rig's flutter speed beside the analytic one (within 3 %), and the hybrid's beside the
        conventional's (within 5 %)."""
        table = self.summarize(step)["flutter"]
        rows = []
        for _, row in table.iterrows():
            label = input_label(row, [c for c in table.columns if c.startswith("params.")])
            if math.isfinite(row["flutter_speed_m_s"]):
                rows.append(comparison.value_row("Flutter speed (m/s)", label, row["rig"], "p-k analysis (Theodorsen)",
                                                 row["flutter_speed_m_s"], row["flutter_speed_analytic_m_s"],
                                                 0.03 * row["flutter_speed_analytic_m_s"]))
        conventional = table[table["rig"] == CONVENTIONAL].dropna(subset=["flutter_speed_m_s"])
        hybrid = table[table["rig"] == HYBRID].dropna(subset=["flutter_speed_m_s"])
        if len(conventional) == 1 and len(hybrid) == 1:
            c, h = conventional.iloc[0], hybrid.iloc[0]
            rows.append(comparison.value_row("Flutter speed (m/s)", "", HYBRID, "conventional rig", h["flutter_speed_m_s"],
                                             c["flutter_speed_m_s"], 0.05 * c["flutter_speed_m_s"]))
            if math.isfinite(h["flutter_shift_predicted_m_s"]):  # the measured shift within its uncertainty of the delayed p-k's
                rows.append(comparison.value_row("Flutter speed shift, hybrid - conventional (m/s)", f"loop delay {h['loop_delay_ms']:.3g} ms",
                                                 HYBRID, "p-k with the loop's delay", h["flutter_speed_m_s"] - c["flutter_speed_m_s"],
                                                 h["flutter_shift_predicted_m_s"],
                                                 math.hypot(h["flutter_speed_uncertainty_m_s"], c["flutter_speed_uncertainty_m_s"])))
        return comparison.frame(rows)

    def figures(self, step: StepResults, out_dir: Path) -> list[Figure]:
        rows, _ = self._rows(step)  # the per-run table only: the flutter speeds' p-k analyses are not needed here
        if rows.empty:
            return []
        panels = []
        for quantity, unit in (("damping", "%"), ("frequency", "Hz")):
            lines = {}
            for rig, group in rows.groupby("rig", sort=False):
                means = group.groupby("wind_speed_m_s").mean(numeric_only=True)
                for mode in MODES:
                    lines[f"{rig}, {mode}-like mode"] = (means.index.to_numpy(), means[f"{quantity}_{mode}_mode_{'pct' if unit == '%' else 'hz'}"].to_numpy())
            first = rows.groupby("wind_speed_m_s").first()
            for mode in MODES:
                lines[f"p-k analysis, {mode}-like"] = (first.index.to_numpy(),
                                                       first[f"{quantity}_{mode}_analytic_{'pct' if unit == '%' else 'hz'}"].to_numpy())
            panels.append((f"{quantity} ({unit})", lines))
        path = plots.line_panels(out_dir / f"{step.name}_modes.png", panels, "wind speed (m/s)",
                                 "Coupled modes against wind speed: identified (ERA) and p-k analysis", markers=True)
        return [Figure(path, "Damping ratio and frequency of the heave-like and pitch-like modes against wind speed; the flutter "
                             "speed is where the pitch-like damping crosses zero. The p-k lines are the frequency-domain analysis "
                             "with Theodorsen's function at each speed of the sweep, computed without any simulation")]
