"""Free vibration with force feedback, no wind (thesis section 4.1, Table 4.1, Figs 4.2-4.4).

The model is brought smoothly to the initial displacement and released
(``rtahs.procedures.release``); from then on the numerical substructure (target M, zeta_t, f_t in heave) is driven by the measured force
after inertial-force removal (Eq. 2.2), with Improved AIC on the motors. There is no wind, so
the net force is only what the sensors' skew leaves of the specimen's inertia: the load cell lags
the accelerometer, the residual is in phase with the velocity and adds the damping of Eq. 4.7,
zeta_eq = 0.5 (sin(w t_load) - sin(w t_acc)) M_E / M. With ``correct_sensor_skew`` the target
damping is lowered by that prediction, as the thesis recommends after a preliminary test
(section 4.1.2), so that the apparent damping is the intended one. On the conventional rig the
same plan runs on physical springs and dampers. Frequency from the FFT peak, damping from
the logarithmic decrement between 90 % and 20 % of the initial amplitude (section 4.1.1).

Thesis erratum (DESIGN.md section 6): the initial displacements "0.01 mm" and "0.005 mm" are
10 mm and 5 mm.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field

from rtahs.analysis.damping import (
    DecayFit,
    equivalent_damping_ratio,
    log_decrement,
    peak_frequency_hz,
    searchsorted_multiples,
)
from rtahs.analysis.sine_fit import delay_and_ratio
from rtahs.config import CompensationMethod, ControllerConfig, Model, RigConfig
from rtahs.lazy import LazyModule
from rtahs.procedures import comparison
from rtahs.procedures.base import (
    PlanError,
    input_label,
    DampingPct,
    DisplacementMm,
    Figure,
    Procedure,
    ProcedureParams,
    RunAnalysis,
    RecordS,
    SpanS,
    StepResults,
    TargetFrequencyHz,
    TargetMassKg,
    check_below,
    check_inside_stroke,
    condition_key,
    finished_runs,
)
from rtahs.procedures.release import (
    check_stability,
    released_heave_plan,
    structural_damping_pct,
)
from rtahs.recording import Recording
from rtahs import plots
from rtahs.rig.registry import is_hybrid
from rtahs.runplan import RunPlan

pd = LazyModule("pandas")  # imported when a run is analysed or a step tabulated, not to plan


class FreeVibrationParams(ProcedureParams):
    mass_kg: TargetMassKg = 60.0
    frequency_hz: TargetFrequencyHz = 3.0
    damping_pct: Annotated[DampingPct, Field(description="target damping ratio zeta_t")] = 0.2
    initial_displacement_mm: Annotated[DisplacementMm, Field(description="displacement released from (10 mm; 5 mm at 5 Hz)")] = 10.0
    duration_s: Annotated[RecordS, Field(description="length of the free decay")] = 60.0
    lead_in_s: Annotated[RecordS, Field(description="smooth move to the initial displacement")] = 2.0
    hold_s: Annotated[SpanS, Field(description="hold at the initial displacement before release")] = 0.5
    release_s: Annotated[SpanS, Field(description="time over which the holding force is let go")] = 0.04
    force_feedback: Annotated[bool, Field(description="feed the measured force back (Eq. 2.2)")] = True
    compensation: Annotated[CompensationMethod, Field(description="delay compensation")] = "improved_aic"
    correct_sensor_skew: Annotated[bool, Field(description="lower the target damping by the sensor skew of Eq. 4.7")] = False
    start_fraction: Annotated[float, Field(gt=0, le=1, description="log decrement from this fraction of the initial amplitude")] = 0.9
    end_fraction: Annotated[float, Field(gt=0, lt=1, description="log decrement to this fraction of the initial amplitude")] = 0.2


def predicted_damping_pct(damping_pct: float, frequency_hz: float, mass_kg: float, residual_delay_s: float, metadata: dict) -> float:
    """The damping the run should show (thesis section 4.1.2): the target, less any correction the
    run applied, plus Eq. 4.7 with the delays behind the *target* of the measured force and
    acceleration: the motors' residual lag (identified from the run) plus each sensor's own delay."""
    if not metadata["hybrid"]:
        return damping_pct
    added = equivalent_damping_ratio(frequency_hz, residual_delay_s + metadata["load_cell_delay_s"],
                                     residual_delay_s + metadata["accelerometer_delay_s"], metadata["experimental_mass_kg"], mass_kg)
    return damping_pct - metadata["skew_correction_pct"] + 100 * added


def _parse_key(key: str, frequency_hz: float) -> tuple[float | None, float]:
    """(zeta_t, M) of a reference key like '3Hz_0.2pct_60kg' at this frequency, else (None, 0)."""
    parts = key.split("_")
    if len(parts) != 3 or float(parts[0].removesuffix("Hz")) != float(frequency_hz):
        return None, 0.0
    return float(parts[1].removesuffix("pct")), float(parts[2].removesuffix("kg"))


class FreeVibrationReference(Model):
    """The thesis's Table 4.1: measured damping per (f_t, zeta_t, M), measured frequency per (f_t, M).

    ``damping_uncorrected_pct`` holds the same cells for a campaign that corrects the sensor skew
    (campaigns/free_vibration_corrected.yaml): the thesis's values are then set beside ours and
    the target, and ours is held to the target, not to them.
    """

    damping_measured_pct: dict[Annotated[str, condition_key("Hz", "pct", "kg")], DampingPct] = {}
    damping_uncorrected_pct: dict[Annotated[str, condition_key("Hz", "pct", "kg")], DampingPct] = {}
    frequency_measured_hz: dict[Annotated[str, condition_key("Hz", "kg")], Annotated[float, Field(gt=0, le=1000)]] = {}


RESIDUAL_WINDOW_S = (0.2, 5.0)  # after release: where the motors' residual lag behind the target is fitted
DECAY_PREFIX_TICKS = 2**17  # the first prefix of a free record the decay is analysed on (262 s at 2 ms)


def _free_times(first: int, n_ticks: int, dt_s: float, release_s: float) -> np.ndarray:
    """``time_s[first:first + n_ticks] - release_s`` as the store's ``time_s`` (tick x dt_s) gives it, to the bit."""
    t_free = np.arange(first, first + n_ticks, dtype=float)  # whole numbers: exact, as the ticks are
    t_free *= dt_s
    t_free -= release_s
    return t_free


def _decay(measured: np.ndarray, first: int, dt_s: float, release_s: float, frequency_hz: float,
           params: FreeVibrationParams) -> DecayFit:
    """Log decrement (``log_decrement``) of the free record ``measured`` (from tick ``first``).

    Analysed on the shortest prefix of ``DECAY_PREFIX_TICKS`` x 2^k ticks (or the whole record,
    which a record of up to ``DECAY_PREFIX_TICKS`` ticks always is) whose last used peak lies at
    least two periods before the prefix ends: the peaks of a decay before that point do not
    depend on what follows it, so the fit is the whole record's while its memory stays that of
    the prefix. A prefix that does not decay far enough is doubled; the whole record's error is
    the one raised.
    """
    n_ticks = min(measured.size, DECAY_PREFIX_TICKS)
    while True:
        t_free = _free_times(first, n_ticks, dt_s, release_s)
        try:
            decay = log_decrement(t_free, measured[:n_ticks], frequency_hz, params.start_fraction, params.end_fraction)
        except ValueError:
            if n_ticks == measured.size:
                raise
        else:
            if n_ticks == measured.size or decay.t_end_s <= t_free[-1] - 2.0 / frequency_hz:
                return decay
        n_ticks = min(measured.size, 2 * n_ticks)


class FreeVibration(Procedure):
    name = "free_vibration"
    description = "Free vibration with force feedback and inertial-force removal (Table 4.1, Figs 4.2-4.4)"
    Params = FreeVibrationParams
    Reference = FreeVibrationReference
    INPUT_COLUMNS = {"params.mass_kg": "mass_kg", "params.frequency_hz": "frequency_target_hz", "params.damping_pct": "damping_target_pct",
                     "params.replicate": "replicate"}

    def prepare(self, params: FreeVibrationParams, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        dt = controller.dt_s
        check_inside_stroke("params.initial_displacement_mm", params.initial_displacement_mm, rig)
        check_below(params, "end_fraction", "start_fraction")
        check_stability(params.mass_kg, params.frequency_hz, dt)
        correction = controller.skew_correction
        if params.correct_sensor_skew and correction.enabled and correction.skew_ms != 0:
            raise PlanError("params.correct_sensor_skew", True, "must be false when controller.skew_correction aligns the sensors "
                                                                "(skew_ms != 0): the skew would be corrected twice (target lowered and sensors aligned)")
        structural_pct = structural_damping_pct(params.damping_pct, params.frequency_hz, params.mass_kg, rig, params.correct_sensor_skew)
        plan = released_heave_plan(params.mass_kg, params.frequency_hz, structural_pct, params.initial_displacement_mm, params.lead_in_s,
                                   params.hold_s, params.release_s, params.duration_s, params.force_feedback, dt)
        load_cell_s, accelerometer_s = rig.load_cell.delay_ms * 1e-3, rig.accelerometer.delay_ms * 1e-3
        if correction.enabled:  # Eq. 2.2 then sees the sensors aligned by skew_ms: the later one's delay is what remains
            if correction.skew_ms >= 0:
                accelerometer_s += correction.skew_ms * 1e-3
            else:
                load_cell_s -= correction.skew_ms * 1e-3
        plan.metadata.update(rig_kind=rig.kind, hybrid=is_hybrid(rig.kind) and params.force_feedback,
                             skew_correction_pct=params.damping_pct - structural_pct, experimental_mass_kg=rig.specimen.mass_kg,
                             load_cell_delay_s=load_cell_s, accelerometer_delay_s=accelerometer_s)
        return plan

    def analyze(self, recording: Recording, params: FreeVibrationParams) -> RunAnalysis:
        """Frequency (FFT peak) and damping (log decrement) of the free record, from the release on,
        and the motors' residual lag over ``RESIDUAL_WINDOW_S`` after it.

        Times come from the tick index (``time_s`` is tick x dt_s, as the store writes it), so the
        time channel is never read; the float32 channels are widened only inside each step. The
        FFT peak is taken over the whole free record (by blocks when it is long); the decay is
        analysed on a prefix of it (``_decay``): memory does not grow with the record's length.
        """
        release_s, dt_s = recording.metadata["release_time_s"], recording.dt_s
        measured_all = recording["measured_heave_m"]  # float32, as stored
        first = min(searchsorted_multiples(dt_s, release_s), measured_all.size)  # searchsorted(time_s, release_s)
        measured = measured_all[first:]  # t - release >= 0: a view, not a copy
        frequency = peak_frequency_hz(measured, 1.0 / dt_s, f_min_hz=0.5 * params.frequency_hz, f_max_hz=2.0 * params.frequency_hz,
                                      window="boxcar")
        decay = _decay(measured, first, dt_s, release_s, frequency, params)
        t_early = _free_times(first, min(measured.size, DECAY_PREFIX_TICKS), dt_s, release_s)
        early = slice(int(np.searchsorted(t_early, RESIDUAL_WINDOW_S[0], "left")), int(np.searchsorted(t_early, RESIDUAL_WINDOW_S[1], "right")))
        target = recording["target_heave_m"][first:]
        residual_ms, _ = delay_and_ratio(t_early[early], target[early].astype(float), measured[early].astype(float), frequency)
        metrics = {
            "mass_kg": params.mass_kg, "frequency_target_hz": params.frequency_hz, "damping_target_pct": params.damping_pct,
            "replicate": float(params.replicate), "frequency_measured_hz": frequency, "damping_measured_pct": decay.damping_pct,
            "damping_predicted_pct": predicted_damping_pct(params.damping_pct, params.frequency_hz, params.mass_kg, residual_ms * 1e-3,
                                                           recording.metadata),
            "residual_delay_ms": residual_ms,
            "damping_additional_pct": decay.damping_pct - params.damping_pct, "decay_cycles": float(decay.n_cycles),
            "rig_kind": recording.metadata.get("rig_kind", "simulated"),
        }
        return RunAnalysis(metrics)

    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        columns = ["mass_kg", "frequency_target_hz", "damping_target_pct", "replicate", "frequency_measured_hz",
                   "damping_measured_pct", "damping_predicted_pct", "damping_additional_pct", "run_id"]
        rows = finished_runs(step, columns).sort_values([*columns[:4], *step.varied], ascending=[False, True, True, True, *(True for _ in step.varied)])
        cell = ["frequency_target_hz", "damping_target_pct", "mass_kg"]  # a cell of Table 4.1: replicates averaged, nothing else
        means = rows.groupby([*step.varied, *cell], as_index=False)[["frequency_measured_hz", "damping_measured_pct", "damping_predicted_pct"]].mean()
        return {"": rows.reset_index(drop=True),
                "table_4_1": means.sort_values([*cell, *step.varied], ascending=[True, True, False, *(True for _ in step.varied)]).reset_index(drop=True)}

    def compare(self, step: StepResults) -> pd.DataFrame:
        """Table 4.1 in its shape: zeta_m per target damping (rows) and (f_t, M) (columns), f_m per
        (f_t, M), means of replicates, per group of the step's other varied inputs."""
        damping_agreement_pct = 0.05  # zeta_m agrees with Table 4.1's within 0.05 points (its values vary 0.01-0.08 between masses)
        corrected_agreement_pct = 0.02  # corrected, zeta_m is within 0.02 points of zeta_t (issue 14)
        frequency_agreement_hz = 0.02  # f_m within 0.02 Hz (Table 4.1 gives 3.00-3.01)
        damping = step.reference.get("damping_measured_pct", {})
        uncorrected = step.reference.get("damping_uncorrected_pct", {})
        frequency = step.reference.get("frequency_measured_hz", {})
        means = self.summarize(step)["table_4_1"]
        rows = []
        for _, row in means.iterrows():
            f_t, zeta_t, mass = row["frequency_target_hz"], row["damping_target_pct"], row["mass_kg"]
            key, inputs, column = f"{f_t:g}Hz_{zeta_t:g}pct_{mass:g}kg", input_label(row, step.varied), f"{f_t:g} Hz, {mass:g} kg"
            if key in damping:
                rows.append(comparison.value_row("Table 4.1: ζ_m (%)", inputs, f"ζ_t {zeta_t:g} %", column, row["damping_measured_pct"],
                                                 damping[key], damping_agreement_pct))
            if key in uncorrected:
                rows.append(comparison.target_row("Table 4.1 corrected: ζ_m (%) against ζ_t, the thesis's uncorrected beside it", inputs,
                                                  f"ζ_t {zeta_t:g} %", column, row["damping_measured_pct"], zeta_t, corrected_agreement_pct,
                                                  f"{uncorrected[key]:g} uncorrected"))
        for _, group in means.groupby([*step.varied, "frequency_target_hz", "mass_kg"], sort=False):
            f_t, mass = group["frequency_target_hz"].iloc[0], group["mass_kg"].iloc[0]
            key = f"{f_t:g}Hz_{mass:g}kg"
            if key in frequency:
                rows.append(comparison.value_row("Table 4.1: f_m (Hz)", input_label(group.iloc[0], step.varied), "f_m (Hz)",
                                                 f"{f_t:g} Hz, {mass:g} kg", group["frequency_measured_hz"].mean(), frequency[key],
                                                 frequency_agreement_hz))
        return comparison.frame(rows)

    def notes(self, step: StepResults) -> list[str]:
        """The sensor skew each frequency's added damping implies, ours against the thesis's (Eq. 4.7 inverted)."""
        thesis = step.reference.get("damping_measured_pct", {})
        finished = finished_runs(step, ["run_id", "rig_kind", "params.correct_sensor_skew", "frequency_target_hz",
                                        "damping_measured_pct", "damping_target_pct", "mass_kg"])
        skewed = finished["rig_kind"].map(is_hybrid).astype(bool) & (finished["params.correct_sensor_skew"] != True)  # noqa: E712 (NaN-safe)
        finished = finished[skewed]  # only hybrid runs whose target was not lowered by the prediction
        if finished.empty or not thesis:
            return []
        recording = step.load_recording(finished["run_id"].iloc[0])
        mass_e = float(recording.metadata.get("experimental_mass_kg", 2.974))
        lines = []
        for f_t, group in finished.groupby("frequency_target_hz"):
            omega = 2 * math.pi * float(f_t)
            ours = [2 * (z_m - z_t) / 100 * m / (mass_e * omega) for z_m, z_t, m in
                    zip(group["damping_measured_pct"], group["damping_target_pct"], group["mass_kg"])]
            theirs = [2 * (value - z_t) / 100 * m / (mass_e * omega) for key, value in thesis.items()
                      for z_t, m in [_parse_key(key, f_t)] if z_t is not None]
            if theirs:
                lines.append(f"At f_t = {f_t:g} Hz the added damping implies a load-cell lag behind the accelerometer of "
                             f"{1e3 * float(np.mean(ours)):.2f} ms on this rig and {1e3 * float(np.mean(theirs)):.2f} ms on the thesis's (Eq. 4.7 inverted).")
        lines.append("The simulated rig has one configured skew (rig.load_cell.delay_ms - rig.accelerometer.delay_ms), so its added damping "
                     "grows in proportion to f_t; the thesis identified its delays per test (section 4.1.2) and they varied with frequency. "
                     "The 3 Hz column, the one the thesis plots (Fig 4.3), is the one calibrated.")
        return lines

    def figures(self, step: StepResults, out_dir: Path) -> list[Figure]:
        envelope_s = 0.5  # Fig 4.2 (a): the decay's envelope over half-second windows, not 30 000 samples
        finished = finished_runs(step, [*step.runs.columns])
        if finished.empty:
            return []
        figures = []
        pick = finished.sort_values(["mass_kg", "damping_target_pct", "frequency_target_hz", "replicate"], ascending=[False, True, True, True]).iloc[0]
        recording = step.load_recording(pick["run_id"])
        replicates = finished["replicate"].nunique()
        replicate = f", replicate {int(pick['replicate']) + 1} of {replicates}" if replicates > 1 else ""
        t = recording.time_s - recording.metadata["release_time_s"]
        path = plots.timeseries_with_zooms(out_dir / f"{step.name}_timeseries.png", t,
                                           {"target": recording["target_heave_m"] * 1e3,
                                            "measured" + (f", {input_label(pick, step.varied)}" if step.varied else ""): recording["measured_heave_m"] * 1e3},
                                           [(0.0, 2.0)], f"Free vibration, M = {pick['mass_kg']:g} kg, ζ_t = {pick['damping_target_pct']:g} %, "
                                           f"f_t = {pick['frequency_target_hz']:g} Hz{replicate} (cf. thesis Fig 4.2)",
                                           "heave (mm)", envelope_s=envelope_s)
        figures.append(Figure(path, "Free-vibration time series (cf. Fig 4.2); time from the release: before it the model is ramped "
                                    "to the initial displacement and held"))
        if finished["params.correct_sensor_skew"].eq(True).all():  # the prediction was subtracted: Figs 4.3, 4.4 would sit at 0
            return figures
        means = self.summarize(step)["table_4_1"]
        lowest = means[means["frequency_target_hz"] == means["frequency_target_hz"].min()]
        if not lowest.empty:
            lines = {input_label(g.iloc[0], step.varied + ["mass_kg"]): (g["damping_target_pct"].to_numpy(),
                                                                         (g["damping_measured_pct"] - g["damping_target_pct"]).to_numpy())
                     for _, g in lowest.groupby([*step.varied, "mass_kg"], sort=False)}
            f_low = lowest["frequency_target_hz"].iloc[0]
            path = plots.line_panels(out_dir / f"{step.name}_additional_damping.png", [("additional damping (%)", lines)],
                                     "target damping ratio (%)", f"Additional damping at {f_low:g} Hz (cf. thesis Fig 4.3)", markers=True,
                                     y_from_zero=True)
            figures.append(Figure(path, f"Additional damping ratio of the {f_low:g} Hz tests (cf. Fig 4.3)"))
        measured = (finished["damping_measured_pct"] - finished["damping_target_pct"]).to_numpy()
        predicted = (finished["damping_predicted_pct"] - finished["damping_target_pct"]).to_numpy()
        top = float(max(measured.max(), predicted.max(), 0.01)) * 1.1
        path = plots.scatter_with_identity(out_dir / f"{step.name}_apparent_vs_predicted.png", predicted, measured,
                                           "additional damping predicted by Eq. 4.7 (%)", "apparent additional damping (%)",
                                           "Apparent vs calculated additional damping (cf. thesis Fig 4.4)", top)
        figures.append(Figure(path, "Apparent additional damping against Eq. 4.7 with the rig's sensor delays (cf. Fig 4.4)"))
        return figures
