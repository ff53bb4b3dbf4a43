"""Buffeting: the 2-DOF section's RMS response to vertical turbulence against its frequency-domain
prediction (beyond the thesis; docs/buffeting.md).

Each run is one wind speed. The target is the flutter procedure's 2-DOF section
(``rtahs.procedures.flutter.SectionParams``); the model starts at rest and the structure is let
go at once, in a tunnel whose vertical turbulence (``rig.tunnel.vertical_turbulence``) buffets it
through Sears's admittance while the self-excited forces (``rig.tunnel.self_excited``) act on its
motion. The record from ``transient_s`` after the release (the response's start-up) for
``duration_s`` is analysed.

**Analysis of a run.** The RMS of the measured heave [mm] and pitch [deg] about their means,
beside the frequency-domain prediction (``rtahs.analysis.buffeting.buffeting_response``) of the
same structure, wind and turbulence with the exact Theodorsen, Sears and von Karman functions
(``*_predicted``), their ratios, and the prediction with the time domain's own approximations
(Jones's C(k), the fitted Sears and von Karman filters: ``*_model``), which separates what the
approximations move from what the simulation does. The RMS's own statistical uncertainty (``*_uncertainty_pct``, one standard deviation) is
``rms_relative_uncertainty`` of the measured record's spectrum (Welch, ``SEGMENT_S`` segments)
over its length; ``*_uncertainty_predicted_pct`` is the same of the predicted spectrum.

**Seeds.** The ``seeds`` table holds, for each group with at least ``MIN_REPLICATES`` replicates
(the same inputs but the seed), the scatter of the RMS over the replicates (sample standard
deviation over the mean) beside the mean predicted uncertainty, and their ratio's distance from 1
in standard errors of a sample standard deviation, 1/sqrt(2 (n - 1)): the check of the
uncertainty formula against repeated seeds.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from rtahs.analysis import buffeting as predicted
from rtahs.config import ControllerConfig, RigConfig
from rtahs.lazy import LazyModule
from rtahs.procedures import comparison
from rtahs.procedures.base import (
    PlanError,
    Procedure,
    RecordS,
    RunAnalysis,
    SpanS,
    StepResults,
    in_the_wind,
    input_label,
    rig_label,
)
from rtahs.procedures.flutter import STATUS_RUNNING, STRUCTURE, SectionParams, derivatives_of, self_excited_metadata, target_section
from rtahs.procedures.release import released_plan
from rtahs.recording import Recording
from rtahs.rig.registry import is_hybrid
from rtahs.runplan import RunPlan

pd = LazyModule("pandas")

START_S = 0.1  # the release plan's lead-in from rest to rest: the structure is let go at once
SEGMENT_S = 64.0  # Welch segments of the measured spectrum (0.016 Hz resolution: a few bins across a 1 % resonance at 1 Hz)
MIN_REPLICATES = 3
MODES = (("heave", "mm", "measured_heave_m", 1e3), ("pitch", "deg", "measured_pitch_rad", 180 / math.pi))


class BuffetingParams(SectionParams):
    wind_speed_m_s: Annotated[float, Field(gt=0, le=23, description="mean wind speed U of the run")] = 10.0
    duration_s: Annotated[RecordS, Field(description="length of the analysed record")] = 2400.0
    transient_s: Annotated[SpanS, Field(description="after release, not analysed (the response's start-up)")] = 30.0


class Buffeting(Procedure):
    name = "buffeting"
    description = "Buffeting: RMS heave and pitch under vertical turbulence against the frequency-domain prediction"
    Params = BuffetingParams
    INPUT_COLUMNS = {"params.wind_speed_m_s": "wind_speed_m_s", "params.replicate": "replicate"}

    def rig_for_run(self, params: BuffetingParams, rig: RigConfig) -> RigConfig:
        return in_the_wind(self.name, rig, wind_speed_m_s=params.wind_speed_m_s)

    def prepare(self, params: BuffetingParams, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        dt = controller.dt_s
        turbulence = rig.tunnel.vertical_turbulence
        if turbulence.intensity <= 0:
            raise PlanError("rig.tunnel.vertical_turbulence.intensity", turbulence.intensity,
                            "must be > 0: buffeting needs the tunnel's vertical turbulence")
        params.check(dt)
        mass, damping, stiffness = params.matrices()
        plan = released_plan(mass, damping, stiffness, (0.0, 0.0), (True, True), START_S, 0.0, 0.0,
                             params.transient_s + params.duration_s, True, dt)
        plan.metadata.update(rig_kind=rig.kind, hybrid=is_hybrid(rig.kind), span_m=rig.specimen.span_m, width_m=rig.specimen.width_m,
                             air_density=rig.tunnel.air_density, turbulence_intensity=turbulence.intensity,
                             turbulence_length_scale_m=turbulence.length_scale_m, **self_excited_metadata(rig))
        return plan

    def analyze(self, recording: Recording, params: BuffetingParams) -> RunAnalysis:
        from scipy.signal import welch

        dt_s, meta = recording.dt_s, recording.metadata
        first = int(round((meta["release_time_s"] + params.transient_s) / dt_s))
        status = recording["status"]
        tripped = np.flatnonzero(status[first:] != STATUS_RUNNING)
        end = first + int(tripped[0]) if tripped.size else status.size
        record_s = (end - first) * dt_s
        section = target_section({name: getattr(params, name) for name in STRUCTURE}, meta)
        speed = params.wind_speed_m_s
        sigma_w, length = meta["turbulence_intensity"] * speed, meta["turbulence_length_scale_m"]
        top_hz = max(10.0, 5 * max(params.frequency_heave_hz, params.frequency_pitch_hz))
        exact, approximated, _ = derivatives_of(meta)
        reference = predicted.buffeting_response(section, speed, sigma_w, length, top_hz, exact)
        model = predicted.buffeting_response(section, speed, sigma_w, length, top_hz, approximated, predicted.sears_fitted,
                                             predicted.von_karman_fitted)
        metrics: dict[str, float | str] = {"wind_speed_m_s": speed, "replicate": float(params.replicate), "record_s": record_s,
                                           "rig": rig_label(meta.get("rig_kind", "simulated"))}
        for name, unit, channel, scale in MODES:
            x = recording[channel][first:end].astype(float)
            x -= x.mean() if x.size else 0.0
            spectrum = getattr(reference, f"{name}_{'m2' if name == 'heave' else 'rad2'}_hz")
            rms_predicted = scale * getattr(reference, f"rms_{name}_{'m' if name == 'heave' else 'rad'}")
            rms = scale * float(np.sqrt(np.mean(x**2))) if x.size else math.nan
            metrics[f"rms_{name}_{unit}"] = rms
            metrics[f"rms_{name}_predicted_{unit}"] = rms_predicted
            metrics[f"rms_{name}_model_{unit}"] = scale * getattr(model, f"rms_{name}_{'m' if name == 'heave' else 'rad'}")
            metrics[f"rms_{name}_ratio"] = rms / rms_predicted
            if x.size >= 2 * int(round(SEGMENT_S / dt_s)):
                f, g = welch(x, fs=1 / dt_s, nperseg=int(round(SEGMENT_S / dt_s)))
                metrics[f"rms_{name}_uncertainty_pct"] = 100 * predicted.rms_relative_uncertainty(f, g, record_s)
            else:
                metrics[f"rms_{name}_uncertainty_pct"] = math.nan
            metrics[f"rms_{name}_uncertainty_predicted_pct"] = 100 * predicted.rms_relative_uncertainty(reference.frequency_hz, spectrum,
                                                                                                        record_s)
        return RunAnalysis(metrics)

    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        runs = step.runs[step.runs["status"] == "finished"]
        group_keys = [c for c in step.varied if c not in ("params.replicate", "replicate", "params.wind_speed_m_s", "wind_speed_m_s")]
        columns = ["rig", "wind_speed_m_s", "replicate", "record_s",
                   *(f"rms_{name}_{kind}" for name, unit, _, _ in MODES
                     for kind in (unit, f"predicted_{unit}", f"model_{unit}", "ratio", "uncertainty_pct", "uncertainty_predicted_pct")),
                   "run_id"]
        rows = runs.reindex(columns=[c for c in group_keys if c not in columns] + columns)
        rows = rows.sort_values([*[c for c in group_keys if c not in columns], "rig", "wind_speed_m_s", "replicate"]).reset_index(drop=True)
        return {"": rows, "seeds": self._seeds(rows, [c for c in group_keys if c not in columns])}

    @staticmethod
    def _seeds(rows: pd.DataFrame, group_keys: list[str]) -> pd.DataFrame:
        records = []
        for _, group in rows.groupby([*group_keys, "rig", "wind_speed_m_s"], sort=False, dropna=False):
            n = len(group)
            if n < MIN_REPLICATES:
                continue
            record = {key: group[key].iloc[0] for key in [*group_keys, "rig", "wind_speed_m_s"]}
            record["replicates"] = n
            for name, unit, _, _ in MODES:
                values = group[f"rms_{name}_{unit}"]
                scatter = 100 * float(values.std(ddof=1) / values.mean())
                expected = float(group[f"rms_{name}_uncertainty_predicted_pct"].mean())
                record[f"rms_{name}_scatter_pct"] = scatter
                record[f"rms_{name}_uncertainty_predicted_pct"] = expected
                record[f"rms_{name}_scatter_z"] = (scatter / expected - 1.0) * math.sqrt(2 * (n - 1))
            records.append(record)
        return pd.DataFrame(records)

    def compare(self, step: StepResults) -> pd.DataFrame:
        """Each run's RMS heave and pitch beside the prediction (within 10 %)."""
        table = self.summarize(step)[""]
        rows = []
        for _, row in table.iterrows():
            label = input_label(row, [c for c in table.columns if c.startswith("params.")] + ["wind_speed_m_s", "replicate"])
            for name, unit, _, _ in MODES:
                rows.append(comparison.value_row(f"RMS {name} ({unit})", label, row["rig"], "frequency-domain prediction",
                                                 row[f"rms_{name}_{unit}"], row[f"rms_{name}_predicted_{unit}"],
                                                 0.1 * row[f"rms_{name}_predicted_{unit}"]))
        return comparison.frame(rows)
