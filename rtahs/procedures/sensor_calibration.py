"""Sensor calibration: the load-cell/accelerometer skew and the moving mass M_E, measured.

The model is moved without wind by band-limited random targets in heave and pitch (independent
signals, as the delay identification's, thesis section 3.1.1), without compensation. With no
wind the load cells carry only the model's inertia (Eq. 2.2 with F_W = 0), so -F_M against the
accelerometer's a_M is M_E exp(-i 2 pi f s): its phase slope is the skew s between the two
sensors (what adds damping in free vibration, Eq. 4.7) and its magnitude the mass M_E that
Eq. 2.2 removes; the moment against the pitch acceleration gives I_E
(``rtahs.analysis.calibration``). Nothing is assumed: change a sensor's delay or the specimen's
mass and the identified values follow. A later step may take them (``{from: step.skew_ms}``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field

from rtahs import channels as ch
from rtahs.analysis.calibration import Calibration, identify
from rtahs.config import CompensationMethod, ControllerConfig, Model, RigConfig
from rtahs.lazy import LazyModule
from rtahs.procedures import comparison
from rtahs.procedures.base import (
    Figure,
    Procedure,
    ProcedureParams,
    RunAnalysis,
    StepResults,
    check_inside_stroke,
    finished_runs,
    in_the_wind,
    input_label,
    random_record_ticks,
    run_tables,
)
from rtahs.recording import Recording
from rtahs import plots
from rtahs.runplan import RunPlan
from rtahs.signals import band_limited_random

pd = LazyModule("pandas")  # imported when a run is analysed or a step tabulated, not to plan

FRF_COLUMNS = ["dof", "frequency_hz", "magnitude", "phase_deg", "coherence", "used"]
SUMMARY_COLUMNS = ["skew_ms", "skew_uncertainty_ms", "mass_kg", "mass_uncertainty_kg", "inertia_kgm2", "inertia_uncertainty_kgm2"]
# what the rig's configuration says (its sensor delays' difference, its specimen), set beside the
# identified values as force_balance sets the configured coefficients: an oracle for gates, never
# offered to later steps (METRICS), which take what was measured
CONFIGURED = ("skew_configured_ms", "mass_configured_kg", "inertia_configured_kgm2")


class SensorCalibrationParams(ProcedureParams):
    duration_s: Annotated[float, Field(gt=0, le=3600, description="length of the random motion")] = 30.0
    f_min_hz: Annotated[float, Field(gt=0, le=1000, description="lowest frequency of the motion and of the fit")] = 2.0
    f_max_hz: Annotated[float, Field(gt=0, le=1000, description="highest frequency of the motion and of the fit")] = 20.0
    peak_amplitude_mm: Annotated[float, Field(gt=0, le=1000, description="largest |target| at the supports, each DOF")] = 0.5
    taper_s: Annotated[float, Field(ge=0, le=3600, description="half-cosine fade-in and fade-out")] = 1.0
    signal_seed: Annotated[int, Field(ge=0, le=2**32 - 1, description="seed of the random signals (the rig noise has the run seed)")] = 1
    compensation: Annotated[CompensationMethod, Field(description="delay compensation during the motion (none: the targets as they are)")] = "none"
    segment_ticks: Annotated[int, Field(ge=64, le=2**20, description="Welch segment length of the H1 estimate")] = 2048
    min_coherence: Annotated[float, Field(gt=0, lt=1, description="bins below this coherence are left out of the fits")] = 0.9


class SensorCalibrationReference(Model):
    """Values to set beside the identified ones (e.g. a rig's known sensor delays)."""

    skew_ms: Annotated[float, Field(ge=-1000, le=1000)] | None = None
    mass_kg: Annotated[float, Field(gt=0, le=1000)] | None = None
    inertia_kgm2: Annotated[float, Field(gt=0, le=100)] | None = None


class SensorCalibration(Procedure):
    name = "sensor_calibration"
    description = "Sensor calibration without wind: load-cell/accelerometer skew and moving mass M_E, I_E (Eq. 2.2, 4.7)"
    Params = SensorCalibrationParams
    Reference = SensorCalibrationReference
    METRICS = ("skew_ms", "skew_uncertainty_ms", "mass_kg", "mass_uncertainty_kg", "inertia_kgm2", "inertia_uncertainty_kgm2",
               "pitch_skew_ms", "coherent_bins")

    def rig_for_run(self, params: SensorCalibrationParams, rig: RigConfig) -> RigConfig:
        """No wind: the load cells then carry the model's inertia alone."""
        return in_the_wind(self.name, rig, wind_speed_m_s=0.0)

    def prepare(self, params: SensorCalibrationParams, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        dt = controller.dt_s
        n_ticks = random_record_ticks(params, dt)
        check_inside_stroke("params.peak_amplitude_mm", 2 * params.peak_amplitude_mm, rig)  # heave and pitch add at a support
        rng = np.random.default_rng(params.signal_seed)
        target = np.zeros((n_ticks + 1, ch.N_DOF))
        for dof, unit in ((ch.HEAVE, 1e-3), (ch.PITCH, 1e-3 / rig.specimen.support_arm_m)):  # mm at the supports
            target[:, dof] = band_limited_random(n_ticks + 1, dt, params.f_min_hz, params.f_max_hz, params.peak_amplitude_mm * unit,
                                                 params.taper_s, rng)
        configured = {"skew_configured_ms": rig.load_cell.delay_ms - rig.accelerometer.delay_ms,
                      "mass_configured_kg": rig.specimen.mass_kg, "inertia_configured_kgm2": rig.specimen.inertia_kgm2}
        return RunPlan(n_ticks=n_ticks, dt_s=dt, prescribed_target=target, release_tick=n_ticks + 1,
                       integrate_dof=(False, False), segments=(), force_feedback=False, metadata=configured)

    def analyze(self, recording: Recording, params: SensorCalibrationParams) -> RunAnalysis:
        heave = self._identify(recording, params, "force_lift_n", "accel_heave_ms2")
        pitch = self._identify(recording, params, "force_moment_nm", "accel_pitch_rads2")
        metrics = {
            "skew_ms": heave.skew_ms, "skew_uncertainty_ms": heave.skew_uncertainty_ms,
            "mass_kg": heave.gain, "mass_uncertainty_kg": heave.gain_uncertainty,
            "inertia_kgm2": pitch.gain, "inertia_uncertainty_kgm2": pitch.gain_uncertainty,
            "pitch_skew_ms": pitch.skew_ms, "coherent_bins": float(heave.n_points),
        } | {name: float(recording.metadata[name]) for name in CONFIGURED}
        tables = pd.concat([_frf_table("heave", heave, params), _frf_table("pitch", pitch, params)], ignore_index=True)
        return RunAnalysis(metrics, {"frf": tables})

    @staticmethod
    def _identify(recording: Recording, params: SensorCalibrationParams, force: str, acceleration: str) -> Calibration:
        return identify(recording[acceleration].astype(float), recording[force].astype(float), 1.0 / recording.dt_s,
                        params.segment_ticks, params.f_min_hz, params.f_max_hz, params.min_coherence)

    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        return {"": finished_runs(step, ["run_id", *SUMMARY_COLUMNS, *CONFIGURED]), "frf": run_tables(step, "frf", FRF_COLUMNS + ["run_id"])}

    def compare(self, step: StepResults) -> pd.DataFrame:
        """Each identified value beside the reference's, within three standard uncertainties (or,
        without one, the calibration's stated accuracy: 0.05 ms, 0.5 %)."""
        quantities = {"skew_ms": ("skew (ms)", "skew_uncertainty_ms", lambda v: 0.05),
                      "mass_kg": ("M_E (kg)", "mass_uncertainty_kg", lambda v: 0.005 * v),
                      "inertia_kgm2": ("I_E (kg m^2)", "inertia_uncertainty_kgm2", lambda v: 0.005 * v)}
        finished = finished_runs(step, list(self.METRICS))
        groups = finished.groupby(step.varied, sort=False) if step.varied else [((), finished)]
        rows = [comparison.value_row("Calibration (Eq. 2.2, 4.7)", input_label(group.iloc[0], step.varied), label, "without wind",
                                     float(group[quantity].mean()), step.reference[quantity],
                                     max(accuracy(step.reference[quantity]), 3 * float(group[uncertainty].mean())))
                for _, group in groups for quantity, (label, uncertainty, accuracy) in quantities.items()
                if step.reference.get(quantity) is not None and not group.empty]
        return comparison.frame(rows)

    def figures(self, step: StepResults, out_dir: Path) -> list[Figure]:
        finished = step.runs[step.runs["status"] == "finished"]
        if finished.empty:
            return []
        run = finished.iloc[0]
        frf = step.tables[run["run_id"]]["frf"]
        heave = frf[frf["dof"] == "heave"]
        pitch = frf[frf["dof"] == "pitch"]
        f = heave["frequency_hz"].to_numpy()
        used = heave["used"].to_numpy(dtype=bool)
        skew = float(run["skew_ms"])
        path = plots.line_panels(out_dir / f"{step.name}_frf.png", [
            ("phase of -F_M / a_M (deg)", {"measured": (f, heave["phase_deg"].to_numpy()),
                                            "used in the fit": (f[used], heave["phase_deg"].to_numpy()[used]),
                                            f"fit: skew {skew:.3f} ms": (f, -360.0 * f * skew * 1e-3)}),
            ("|-F_M / a_M| (kg)", {"measured": (f, heave["magnitude"].to_numpy()),
                                   "used in the fit": (f[used], heave["magnitude"].to_numpy()[used]),
                                   f"M_E {float(run['mass_kg']):.4g} kg": (f, np.full(f.size, float(run["mass_kg"])))}),
            ("|-M_M / theta''_M| (kg m^2)", {"measured": (pitch["frequency_hz"].to_numpy(), pitch["magnitude"].to_numpy()),
                                             f"I_E {float(run['inertia_kgm2']):.4g} kg m^2":
                                                 (pitch["frequency_hz"].to_numpy(), np.full(len(pitch), float(run["inertia_kgm2"])))}),
        ], "frequency (Hz)", "Load cell against accelerometer without wind: skew (phase slope) and moving mass (magnitude)")
        caption = (f"Calibration: skew {skew:.3f} ± {float(run['skew_uncertainty_ms']):.3f} ms, "
                   f"M_E {float(run['mass_kg']):.4f} ± {float(run['mass_uncertainty_kg']):.4f} kg, "
                   f"I_E {float(run['inertia_kgm2']):.5f} kg m^2 (one standard uncertainty)")
        return [Figure(path, caption)]


def _frf_table(dof: str, fit: Calibration, params: SensorCalibrationParams) -> pd.DataFrame:
    """The estimate over the excited band (outside it H is noise), with the bins the fit used."""
    shown = (fit.frf.frequency_hz >= params.f_min_hz) & (fit.frf.frequency_hz <= params.f_max_hz)
    return pd.DataFrame({"dof": dof, "frequency_hz": fit.frf.frequency_hz[shown], "magnitude": fit.frf.magnitude[shown],
                         "phase_deg": fit.phase_deg[shown], "coherence": fit.frf.coherence[shown], "used": fit.used[shown]})
