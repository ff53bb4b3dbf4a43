"""Vortex-induced vibration: the VA curve on the hybrid and the conventional rig (thesis 4.2, Fig 4.7).

One run per rig, damping and wind speed: the 15 kg, 3 Hz heave model is given a small initial
displacement (to seed the oscillation, as a tunnel's turbulence would), the tunnel blows at the
run's speed, and the amplitude is the largest |displacement| over the last ``measure_s``. On the
hybrid rig, ``correct_sensor_skew`` lowers the target damping by the sensor skew's Eq. 4.7 so that
its apparent damping, identified in the free-vibration pre-test, is the intended one: like is
compared with like. The Scruton number Sc = 2 pi m zeta / (rho B D) (Eq. 4.9 with the mass per
unit span, DESIGN.md section 6) uses the damping identified by that pre-test.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field, field_validator

from rtahs.analysis.aero import scruton_number, va_curve
from rtahs.analysis.damping import peak_frequency_hz
from rtahs.config import (
    CompensationMethod,
    ControllerConfig,
    Model,
    RigConfig,
    SpecimenConfig,
    TunnelConfig,
)
from rtahs.lazy import LazyModule
from rtahs.procedures import comparison
from rtahs.procedures.base import (
    CONVENTIONAL,
    HYBRID,
    DampingPct,
    DisplacementMm,
    Figure,
    Procedure,
    ProcedureParams,
    RunAnalysis,
    RecordS,
    StepResults,
    TargetFrequencyHz,
    TargetMassKg,
    check_below,
    check_inside_stroke,
    condition_key,
    finished_runs,
    in_the_wind,
    rig_label,
)
from rtahs.procedures.release import (
    check_stability,
    released_heave_plan,
    structural_damping_pct,
)
from rtahs.recording import Recording
from rtahs import plots
from rtahs.runplan import RunPlan

pd = LazyModule("pandas")  # imported when a run is analysed or a step tabulated, not to plan



class VivParams(ProcedureParams):
    mass_kg: TargetMassKg = 15.0
    frequency_hz: Annotated[TargetFrequencyHz, Field(description="target heave frequency")] = 3.0
    damping_pct: Annotated[DampingPct, Field(description="intended damping ratio")] = 1.2
    wind_speed_m_s: Annotated[float, Field(ge=0, le=23, description="wind speed of this run (sets rig.tunnel.wind_speed_m_s)")] = 1.8
    initial_displacement_mm: Annotated[DisplacementMm, Field(description="small release displacement that seeds the oscillation")] = 1.0
    duration_s: Annotated[RecordS, Field(description="length of the run")] = 90.0
    measure_s: Annotated[RecordS, Field(description="last part of the run the amplitude is taken from")] = 20.0
    correct_sensor_skew: Annotated[bool, Field(description="hybrid rig: lower the target damping by Eq. 4.7 so both rigs have the same damping")] = True
    compensation: Annotated[CompensationMethod, Field(description="delay compensation")] = "improved_aic"
    pretest_step: Annotated[str, Field(pattern=r"^[a-z0-9_]+$", max_length=64,  # a step name
                                       description="step whose free-vibration runs identified the damping (Scruton number)")] = "viv_pretest"


class VivReference(Model):
    """The thesis's Table 4.2 Scruton numbers per target damping and its lock-in range (m/s)."""

    scruton: dict[Annotated[str, condition_key("pct")], Annotated[float, Field(gt=0, le=100_000)]] = {}
    lock_in_m_s: Annotated[list[Annotated[float, Field(ge=0, le=23)]], Field(min_length=2, max_length=2)] | None = None

    @field_validator("lock_in_m_s")
    @classmethod
    def _lock_in_increases(cls, lock_in_m_s: list[float] | None) -> list[float] | None:
        if lock_in_m_s is not None and lock_in_m_s[0] > lock_in_m_s[1]:
            raise ValueError("must be [lowest, highest] wind speed")
        return lock_in_m_s


class Viv(Procedure):
    name = "viv"
    description = "Vortex-induced vibration: wind-speed sweep and VA curve, hybrid and conventional (Fig 4.7, Table 4.2)"
    Params = VivParams
    Reference = VivReference
    INPUT_COLUMNS = {"rig.kind": "rig", "params.damping_pct": "damping_target_pct", "params.wind_speed_m_s": "wind_speed_m_s"}

    def rig_for_run(self, params: VivParams, rig: RigConfig) -> RigConfig:
        return in_the_wind(self.name, rig, wind_speed_m_s=params.wind_speed_m_s)

    def prepare(self, params: VivParams, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        check_below(params, "measure_s", "duration_s")
        check_inside_stroke("params.initial_displacement_mm", params.initial_displacement_mm, rig)
        check_stability(params.mass_kg, params.frequency_hz, controller.dt_s)
        structural_pct = structural_damping_pct(params.damping_pct, params.frequency_hz, params.mass_kg, rig, params.correct_sensor_skew)
        plan = released_heave_plan(params.mass_kg, params.frequency_hz, structural_pct, params.initial_displacement_mm, 1.0, 0.2, 0.04,
                                   params.duration_s, True, controller.dt_s)
        plan.metadata.update(rig_kind=rig.kind, span_m=rig.specimen.span_m, width_m=rig.specimen.width_m,
                             depth_m=rig.specimen.depth_m, air_density=rig.tunnel.air_density)
        return plan

    def analyze(self, recording: Recording, params: VivParams) -> RunAnalysis:
        t = recording.time_s
        window = t >= t[-1] - params.measure_s
        heave = recording["measured_heave_m"][window].astype(float)
        amplitude_mm = float(np.abs(heave - heave.mean()).max() * 1e3)
        try:
            frequency = peak_frequency_hz(heave, 1.0 / recording.dt_s, f_min_hz=0.3 * params.frequency_hz, f_max_hz=3 * params.frequency_hz)
        except ValueError:  # the model is at rest to the sensor's resolution: no frequency to tell
            frequency = math.nan
        metrics: dict[str, float | str] = {
            "rig": rig_label(recording.metadata["rig_kind"]), "damping_target_pct": params.damping_pct,
            "wind_speed_m_s": params.wind_speed_m_s, "amplitude_max_mm": amplitude_mm, "frequency_hz": frequency,
        }
        return RunAnalysis(metrics)

    def _identified_damping(self, step: StepResults) -> dict[tuple[str, float], float]:
        """Damping identified by the free-vibration pre-test, per (rig label, intended damping)."""
        runs = step.campaign_runs
        if runs is None or runs.empty or "step" not in runs:
            return {}
        pretest = step.runs["params.pretest_step"].iloc[0] if "params.pretest_step" in step.runs else "viv_pretest"
        tests = runs[(runs["step"] == pretest) & (runs["status"] == "finished")]
        if tests.empty or "rig_kind" not in tests:
            return {}
        return {(rig_label(kind), float(target)): float(group["damping_measured_pct"].mean())
                for (kind, target), group in tests.groupby(["rig_kind", "damping_target_pct"])}

    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        finished = finished_runs(step, ["run_id", "rig", "damping_target_pct", "wind_speed_m_s", "amplitude_max_mm", "frequency_hz", "params.mass_kg"])
        identified = self._identified_damping(step)
        geometry = {"span_m": SpecimenConfig().span_m, "width_m": SpecimenConfig().width_m, "depth_m": SpecimenConfig().depth_m,
                    "air_density": TunnelConfig().air_density}
        if not finished.empty:  # the geometry of the section that was actually tested
            metadata = step.load_recording(finished["run_id"].iloc[0]).metadata
            geometry = {key: metadata[key] for key in geometry}
        finished["damping_identified_pct"] = [identified.get((rig, float(z)), math.nan) for rig, z in zip(finished["rig"], finished["damping_target_pct"])]
        finished["scruton"] = [scruton_number(mass / geometry["span_m"], zeta / 100, geometry["air_density"], geometry["width_m"], geometry["depth_m"])
                               for mass, zeta in zip(finished["params.mass_kg"].fillna(VivParams().mass_kg), finished["damping_identified_pct"])]
        columns = ["rig", "damping_target_pct", "damping_identified_pct", "scruton", "wind_speed_m_s", "amplitude_max_mm", "frequency_hz", "run_id"]
        table = finished[columns].sort_values(["rig", "damping_target_pct", "wind_speed_m_s"]).reset_index(drop=True)
        curves = []
        for (rig, damping), group in table.groupby(["rig", "damping_target_pct"]):
            row = {"rig": rig, "damping_target_pct": damping, "scruton": float(group["scruton"].iloc[0])}
            try:
                curve = va_curve(group["wind_speed_m_s"].to_numpy(), group["amplitude_max_mm"].to_numpy())
            except ValueError:  # no amplitude at any speed: no VA curve to tell
                curves.append(row)
                continue
            curves.append(row | {"peak_amplitude_mm": curve.peak_amplitude, "wind_speed_at_peak_m_s": curve.wind_speed_at_peak_m_s,
                                 "lock_in_lower_m_s": curve.lock_in_lower_m_s, "lock_in_upper_m_s": curve.lock_in_upper_m_s,
                                 "lock_in_closed": curve.lock_in_closed})
        va_columns = ["rig", "damping_target_pct", "scruton", "peak_amplitude_mm", "wind_speed_at_peak_m_s", "lock_in_lower_m_s",
                      "lock_in_upper_m_s", "lock_in_closed"]
        return {"": table, "va": pd.DataFrame(curves, columns=va_columns)}

    def compare(self, step: StepResults) -> pd.DataFrame:
        """Table 4.2 (Sc per damping and rig), the lock-in range of section 4.2.2, and the two rigs
        against each other (the thesis: the same range, amplitudes alike)."""
        scruton_agreement = 0.05  # Sc within 5 % of Table 4.2's (it follows the identified damping)
        lock_in_agreement_ms = 0.1  # the spacing of the sweep's wind speeds near lock-in
        rig_amplitude_agreement = 0.1  # hybrid and conventional peak amplitudes within 10 % of each other
        va = self.summarize(step)["va"]
        rows = []
        lock_in = step.reference.get("lock_in_m_s")
        for _, row in va.iterrows():
            damping = f"ζ {row['damping_target_pct']:g} %"
            thesis_sc = step.reference.get("scruton", {}).get(f"{row['damping_target_pct']:g}pct")
            if thesis_sc is not None:
                rows.append(comparison.value_row("Table 4.2: Scruton number", "", damping, row["rig"], row["scruton"], thesis_sc,
                                                 scruton_agreement * thesis_sc))
            if lock_in:
                rows.append(comparison.range_row("Lock-in range (m/s), section 4.2.2", "", damping, row["rig"],
                                                 (row["lock_in_lower_m_s"], row["lock_in_upper_m_s"]), tuple(lock_in), lock_in_agreement_ms))
        for damping, group in va.groupby("damping_target_pct"):
            by_rig = group.set_index("rig")
            if {HYBRID, CONVENTIONAL} <= set(by_rig.index):
                h, c = by_rig.loc[HYBRID], by_rig.loc[CONVENTIONAL]
                rows.append(comparison.value_row("Hybrid against conventional rig", "", f"ζ {damping:g} %", "peak amplitude ratio",
                                                 h["peak_amplitude_mm"] / c["peak_amplitude_mm"], 1.0, rig_amplitude_agreement))
                edges = max(abs(h["lock_in_lower_m_s"] - c["lock_in_lower_m_s"]), abs(h["lock_in_upper_m_s"] - c["lock_in_upper_m_s"]))
                rows.append(comparison.value_row("Hybrid against conventional rig", "", f"ζ {damping:g} %", "lock-in edges apart (m/s)",
                                                 edges, 0.0, lock_in_agreement_ms))
        return comparison.frame(rows)

    def notes(self, step: StepResults) -> list[str]:
        """Where the hybrid and the conventional rig differ, by how much, and what it is due to."""
        va = self.summarize(step)["va"]
        lines = []
        for damping, group in va.groupby("damping_target_pct"):
            by_rig = group.set_index("rig")
            if {HYBRID, CONVENTIONAL} <= set(by_rig.index):
                h, c = by_rig.loc[HYBRID], by_rig.loc[CONVENTIONAL]
                ratio = h["peak_amplitude_mm"] / c["peak_amplitude_mm"] - 1
                edges = max(abs(h["lock_in_lower_m_s"] - c["lock_in_lower_m_s"]), abs(h["lock_in_upper_m_s"] - c["lock_in_upper_m_s"]))
                verdict = "agree" if abs(ratio) <= 0.10 and edges <= 0.1 else "differ"
                lines.append(f"zeta {damping:g} %: the rigs {verdict}: peak amplitude {100 * ratio:+.1f} % (hybrid against conventional), "
                             f"lock-in edges within {edges:.2f} m/s; Sc {h['scruton']:.0f} against {c['scruton']:.0f} "
                             "(the pre-test's identified damping: residual sensor skew and tracking error of the hybrid loop).")
        return lines

    def figures(self, step: StepResults, out_dir: Path) -> list[Figure]:
        table = self.summarize(step)[""]
        if table.empty:
            return []
        lines, styles = {}, []
        colours = ("black", "tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple")
        for (damping, rig), group in table.groupby(["damping_target_pct", "rig"]):  # one colour a damping, a line style a rig
            lines[f"{rig}, Sc {group['scruton'].iloc[0]:.0f} (ζ {damping:g} %)"] = (group["wind_speed_m_s"].to_numpy(), group["amplitude_max_mm"].to_numpy())
            colour = colours[sorted(table["damping_target_pct"].unique()).index(damping) % len(colours)]
            styles.append({"color": colour, "lw": 1.0, "ls": "-" if rig == CONVENTIONAL else "--"})
        lock_in = step.reference.get("lock_in_m_s")
        bands = [(lock_in[0], lock_in[1], f"thesis lock-in {lock_in[0]:g}-{lock_in[1]:g} m/s")] if lock_in else []
        path = plots.line_panels(out_dir / f"{step.name}_va_curve.png", [("max amplitude (mm)", lines)], "wind speed (m/s)",
                                 "VA curve (cf. thesis Fig 4.7)", markers=True, styles=styles, bands=bands)
        return [Figure(path, "Maximum amplitude against wind speed, hybrid (dashed) and conventional (solid) rigs, one colour a Scruton number, "
                                  "the thesis's lock-in range shaded (cf. Fig 4.7)")]
