"""Random-signal delay identification (thesis section 3.1.1, Figs 3.1-3.2, Eq. 3.1).

A band-limited random target (0.1-10 Hz, 1 mm peak, 60 s at 500 Hz) drives the motors without
compensation. The frequency response measured/target comes from the H1 estimator with its
coherence; the delay is the least-squares phase slope through the origin over the coherent band
(Eq. 3.1: phase = -6.578 f deg, ~18 ms). The delay is measured, never assumed: change the motor
and the identified delay follows.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from rtahs import channels as ch
from rtahs.analysis.frf import delay_from_phase, frequency_response
from rtahs.config import CompensationMethod, ControllerConfig, Model, RigConfig
from rtahs.lazy import LazyModule
from rtahs.procedures.base import (
    input_label,
    random_record_ticks,
    Figure,
    Procedure,
    ProcedureParams,
    RunAnalysis,
    StepResults,
    check_inside_stroke,
    finished_runs,
    run_tables,
)
from rtahs.procedures import comparison
from rtahs.recording import Recording
from rtahs import plots
from rtahs.runplan import RunPlan
from rtahs.signals import band_limited_random

pd = LazyModule("pandas")  # imported when a run is analysed or a step tabulated, not to plan


class DelayIdentificationParams(ProcedureParams):
    duration_s: Annotated[float, Field(gt=0, le=3600, description="length of the random-signal record")] = 60.0
    f_min_hz: Annotated[float, Field(gt=0, le=1000, description="lowest frequency of the signal and of the phase fit")] = 0.1
    f_max_hz: Annotated[float, Field(gt=0, le=1000, description="highest frequency of the signal and of the phase fit")] = 10.0
    peak_amplitude_mm: Annotated[float, Field(gt=0, le=1000, description="largest |target| (1 mm in the thesis)")] = 1.0
    taper_s: Annotated[float, Field(ge=0, le=3600, description="half-cosine fade-in and fade-out")] = 1.0
    signal_seed: Annotated[int, Field(ge=0, le=2**32 - 1, description="seed of the random signal (the rig noise has the run seed)")] = 1
    dof: Annotated[Literal["heave", "pitch"], Field(description="degree of freedom driven")] = "heave"
    compensation: Annotated[CompensationMethod, Field(description="delay compensation during the test (none: identify the raw rig)")] = "none"
    segment_ticks: Annotated[int, Field(ge=64, le=2**20, description="Welch segment length of the H1 estimate")] = 4096
    min_coherence: Annotated[float, Field(gt=0, lt=1, description="bins below this coherence are left out of the fit")] = 0.9


class DelayIdentificationReference(Model):
    """The thesis's identified delay (Eq. 3.1): what ``compare`` sets beside the runs' means."""

    delay_ms: Annotated[float, Field(ge=0, le=1000)] | None = None
    phase_slope_deg_per_hz: Annotated[float, Field(ge=-1000, le=1000)] | None = None
    magnitude_mean: Annotated[float, Field(gt=0, le=10)] | None = None


class DelayIdentification(Procedure):
    name = "delay_identification"
    description = "Random-signal delay identification: H1 frequency response and phase-slope delay (Eq. 3.1)"
    Params = DelayIdentificationParams
    Reference = DelayIdentificationReference
    METRICS = ("delay_ms", "phase_slope_deg_per_hz", "magnitude_mean", "coherent_bins")

    def prepare(self, params: DelayIdentificationParams, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        dt = controller.dt_s
        n_ticks = random_record_ticks(params, dt)
        check_inside_stroke("params.peak_amplitude_mm", params.peak_amplitude_mm, rig)
        dof = ch.DOF_NAMES.index(params.dof)
        unit = 1e-3 if dof == ch.HEAVE else 1e-3 / rig.specimen.support_arm_m  # mm at the supports
        target = np.zeros((n_ticks + 1, ch.N_DOF))
        rng = np.random.default_rng(params.signal_seed)
        target[:, dof] = band_limited_random(n_ticks + 1, dt, params.f_min_hz, params.f_max_hz, params.peak_amplitude_mm * unit, params.taper_s, rng)
        return RunPlan(
            n_ticks=n_ticks, dt_s=dt, prescribed_target=target, release_tick=n_ticks + 1,
            integrate_dof=(False, False), segments=(), force_feedback=False,
            metadata={"dof": params.dof},
        )

    def analyze(self, recording: Recording, params: DelayIdentificationParams) -> RunAnalysis:
        dof = params.dof
        unit = "m" if dof == "heave" else "rad"
        target = recording[f"target_{dof}_{unit}"].astype(float)
        measured = recording[f"measured_{dof}_{unit}"].astype(float)
        frf = frequency_response(target, measured, 1.0 / recording.dt_s, params.segment_ticks)
        fit = delay_from_phase(frf, params.f_min_hz, params.f_max_hz, params.min_coherence)
        shown = frf.frequency_hz <= params.f_max_hz  # the excited band; outside it H is noise
        table = pd.DataFrame({
            "frequency_hz": frf.frequency_hz[shown], "magnitude": frf.magnitude[shown],
            "phase_deg": frf.phase_deg[shown], "coherence": frf.coherence[shown],
        })
        metrics = {
            "delay_ms": fit.delay_ms, "phase_slope_deg_per_hz": fit.phase_slope_deg_per_hz,
            "magnitude_mean": fit.magnitude_mean, "coherent_bins": float(fit.n_points),
        }
        return RunAnalysis(metrics, {"frf": table})

    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        columns = ["run_id", "delay_ms", "phase_slope_deg_per_hz", "magnitude_mean"]
        return {"": finished_runs(step, columns), "frf": run_tables(step, "frf", ["frequency_hz", "magnitude", "phase_deg", "coherence", "run_id"])}

    def compare(self, step: StepResults) -> pd.DataFrame:
        """Eq. 3.1 and Fig 3.2: each quantity per group of the step's varied inputs, within the agreement stated below."""
        quantities = {"delay_ms": "delay (ms)", "phase_slope_deg_per_hz": "phase slope (deg/Hz)", "magnitude_mean": "mean magnitude ratio"}
        agreement = {"delay_ms": 1.0, "phase_slope_deg_per_hz": 0.36, "magnitude_mean": 0.05}
        # ours agrees with the thesis's within 1 ms of delay (its "approximately 18 ms"), the same 1 ms as a
        # phase slope (0.36 deg/Hz), 5 % of magnitude ("almost 1")
        finished = finished_runs(step, ["delay_ms", "phase_slope_deg_per_hz", "magnitude_mean"])
        groups = finished.groupby(step.varied, sort=False) if step.varied else [((), finished)]
        rows = [comparison.value_row("Eq. 3.1 and Fig 3.2", input_label(group.iloc[0], step.varied), label, "random signal, no compensation",
                                     float(group[quantity].mean()), step.reference[quantity], agreement[quantity])
                for _, group in groups for quantity, label in quantities.items() if quantity in step.reference and not group.empty]
        return comparison.frame(rows)

    def figures(self, step: StepResults, out_dir: Path) -> list[Figure]:
        finished = step.runs[step.runs["status"] == "finished"]
        if finished.empty:
            return []
        run_id = finished["run_id"].iloc[0]
        recording = step.load_recording(run_id)
        dof = recording.metadata.get("dof", "heave")
        unit, scale = ("m", 1e3) if dof == "heave" else ("rad", 1e3)
        t = recording.time_s
        series = {"target": recording[f"target_{dof}_{unit}"] * scale, "measured": recording[f"measured_{dof}_{unit}"] * scale}
        zoom = (10.0, 12.0) if t[-1] > 12 else (t[-1] / 2, t[-1] / 2 + 2)
        fig1 = plots.timeseries_with_zooms(out_dir / f"{step.name}_timeseries.png", t, series, [zoom],
                                           "Target and measured displacement without compensation (cf. thesis Fig 3.1)",
                                           "heave (mm)" if dof == "heave" else "pitch (mrad)")
        frf = step.tables[run_id]["frf"]
        slope = float(finished["phase_slope_deg_per_hz"].iloc[0])
        f = frf["frequency_hz"].to_numpy()
        fig2 = plots.line_panels(out_dir / f"{step.name}_bode.png", [
            ("phase (deg)", {"measured": (f, frf["phase_deg"].to_numpy()), f"fit: {slope:.3f} f": (f, slope * f),
                             "thesis Eq. 3.1: -6.578 f": (f, -6.578 * f)}),
            ("magnitude", {"measured": (f, frf["magnitude"].to_numpy())}),
        ], "frequency (Hz)", "Bode plot of the rig, target to measured (cf. thesis Fig 3.2)")
        return [Figure(fig1, "Target and measured displacement of the random-signal test (cf. Fig 3.1)"),
                Figure(fig2, f"Bode plot; identified delay {finished['delay_ms'].iloc[0]:.2f} ms (cf. Fig 3.2, Eq. 3.1)")]
