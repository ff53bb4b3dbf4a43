"""Force balance: the model held still in the wind (thesis section 3.2, Tables 3.2-3.3, Fig 3.9).

The motors hold the section at rest at each attack angle; the tunnel blows at 10 m/s (Ti < 1 %);
the load cells' drag, and the lift and moment after inertial-force removal (Eq. 2.2), are
averaged over 60 s at 500 Hz and normalised by Eq. 3.3 (B for drag and lift, B^2 for the moment,
per unit span).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field, ValidationInfo, field_validator

from rtahs import channels as ch
from rtahs.analysis.aero import force_coefficients, interpolate_coefficients
from rtahs.config import Coefficient, ControllerConfig, Model, RigConfig
from rtahs.lazy import LazyModule
from rtahs.procedures import comparison
from rtahs.procedures.base import (
    input_label,
    Figure,
    Procedure,
    ProcedureParams,
    RunAnalysis,
    StepResults,
    check_below,
    check_run_ticks,
    finished_runs,
    in_the_wind,
    with_compensation,
)
from rtahs.recording import Recording
from rtahs import plots
from rtahs.runplan import RunPlan

pd = LazyModule("pandas")  # imported when a run is analysed or a step tabulated, not to plan

COEFFICIENTS = ("cd", "cl", "cm")



class ForceBalanceParams(ProcedureParams):
    wind_speed_m_s: Annotated[float, Field(gt=0, le=23, description="wind speed of the tunnel (sets rig.tunnel.wind_speed_m_s)")] = 10.0
    attack_angle_deg: Annotated[float, Field(ge=-20, le=20, description="attack angle (sets rig.tunnel.attack_angle_deg)")] = 0.0
    duration_s: Annotated[float, Field(gt=0, le=3600, description="length of the averaged record")] = 60.0
    settle_s: Annotated[float, Field(ge=0, le=3600, description="start of the record left out of the average")] = 1.0


class CoefficientReference(Model):
    """A table of the thesis's coefficients over attack angle; each coefficient given has one value per angle."""

    attack_angle_deg: list[Annotated[float, Field(ge=-90, le=90)]]
    cd: list[Coefficient] = []
    cl: list[Coefficient] = []
    cm: list[Coefficient] = []

    @field_validator("cd", "cl", "cm")
    @classmethod
    def _one_value_per_angle(cls, values: list[float], info: ValidationInfo) -> list[float]:
        angles = info.data.get("attack_angle_deg")
        if angles is not None and len(values) != len(angles):
            raise ValueError(f"has {len(values)} values for {len(angles)} attack angles")
        return values


class ForceBalanceReference(Model):
    """The thesis's Table 3.2 (``rtahs``, measured by the RTAHS system) and 3.3 (``conventional``)."""

    rtahs: CoefficientReference | None = None
    conventional: CoefficientReference | None = None


class ForceBalance(Procedure):
    name = "force_balance"
    description = "Force balance: mean aerodynamic coefficients of the held model (Tables 3.2-3.3, Fig 3.9)"
    Params = ForceBalanceParams
    Reference = ForceBalanceReference
    INPUT_COLUMNS = {"params.attack_angle_deg": "attack_angle_deg", "params.wind_speed_m_s": "wind_speed_m_s"}

    def rig_for_run(self, params: ForceBalanceParams, rig: RigConfig) -> RigConfig:
        return in_the_wind(self.name, rig, wind_speed_m_s=params.wind_speed_m_s, attack_angle_deg=params.attack_angle_deg)

    def controller_for_run(self, params: ForceBalanceParams, controller: ControllerConfig) -> ControllerConfig:
        return with_compensation(controller, "none", f"{self.name} holds the model still and runs without compensation")

    def prepare(self, params: ForceBalanceParams, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        dt = controller.dt_s
        check_below(params, "settle_s", "duration_s")
        n_ticks = check_run_ticks("params.duration_s", params.duration_s, int(round(params.duration_s / dt)), dt)
        return RunPlan(n_ticks=n_ticks, dt_s=dt, prescribed_target=np.zeros((n_ticks + 1, ch.N_DOF)), release_tick=n_ticks + 1,
                       integrate_dof=(False, False), segments=(), force_feedback=False,
                       metadata={"width_m": rig.specimen.width_m, "span_m": rig.specimen.span_m, "air_density": rig.tunnel.air_density,
                                 "configured": dict(zip(COEFFICIENTS, _configured(rig, params.attack_angle_deg)))})

    def analyze(self, recording: Recording, params: ForceBalanceParams) -> RunAnalysis:
        meta = recording.metadata
        window = recording.time_s >= params.settle_s
        drag = float(np.mean(recording["force_drag_n"][window], dtype=np.float64))
        lift = float(np.mean(recording["wind_force_lift_n"][window], dtype=np.float64))  # Eq. 2.2
        moment = float(np.mean(recording["wind_force_moment_nm"][window], dtype=np.float64))  # Eq. 2.2
        cd, cl, cm = force_coefficients(drag, lift, moment, params.wind_speed_m_s, meta["width_m"], meta["span_m"], meta["air_density"])
        metrics: dict[str, float | str] = {"wind_speed_m_s": params.wind_speed_m_s, "attack_angle_deg": params.attack_angle_deg,
                                            "cd": float(cd), "cl": float(cl), "cm": float(cm)}
        for name in COEFFICIENTS:
            metrics[f"{name}_configured"] = float(meta["configured"][name])
        return RunAnalysis(metrics)

    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        columns = ["wind_speed_m_s", "attack_angle_deg", *COEFFICIENTS, *(f"{c}_configured" for c in COEFFICIENTS), "run_id"]
        return {"": finished_runs(step, columns).sort_values(["wind_speed_m_s", "attack_angle_deg"]).reset_index(drop=True)}

    def compare(self, step: StepResults) -> pd.DataFrame:
        """Tables 3.2 and 3.3 cell by cell (angle x coefficient), per group of the step's other varied
        inputs, each within the agreement stated below."""
        agreement = 0.05
        # the thesis's own two systems (Tables 3.2 and 3.3) differ by up to 0.045 (C_L at 6 deg), "similar"
        rows = []
        summary = self.summarize(step)[""]
        groups = summary.groupby(step.varied, sort=False) if step.varied else [((), summary)]
        for _, table in groups:
            inputs = input_label(table.iloc[0], step.varied)
            for source, title in (("rtahs", "Table 3.2 (RTAHS, hybrid rig)"), ("conventional", "Table 3.3 (conventional rig)")):
                thesis = step.reference.get(source, {})
                for name in COEFFICIENTS:
                    for angle, value in zip(thesis.get("attack_angle_deg", []), thesis.get(name, [])):
                        ours = table.loc[np.isclose(table["attack_angle_deg"], angle), name]
                        if not ours.empty:
                            rows.append(comparison.value_row(title, inputs, f"{angle:g}°", name.upper().replace("C", "C_", 1),
                                                             float(ours.mean()), value, agreement))
        return comparison.frame(rows)

    def figures(self, step: StepResults, out_dir: Path) -> list[Figure]:
        styles = ({"color": "black", "lw": 1.0, "marker": "o", "ms": 3, "zorder": 3},
                          {"color": "tab:red", "lw": 1.0, "ls": "--", "marker": "^", "ms": 6},
                          {"color": "tab:blue", "lw": 1.0, "ls": ":", "marker": "s", "ms": 9, "mfc": "none", "mew": 1.2})
        table = self.summarize(step)[""]
        if table.empty:
            return []
        panels = []
        for name in COEFFICIENTS:
            lines = {"ours (simulated hybrid rig)": (table["attack_angle_deg"].to_numpy(), table[name].to_numpy())}
            for source, label in (("rtahs", "thesis RTAHS (Table 3.2)"), ("conventional", "thesis conventional (Table 3.3)")):
                thesis = step.reference.get(source, {})
                if name in thesis:
                    lines[label] = (np.asarray(thesis["attack_angle_deg"], dtype=float), np.asarray(thesis[name], dtype=float))
            panels.append((name.upper().replace("C", "C_", 1), lines))
        path = plots.line_panels(out_dir / f"{step.name}_coefficients.png", panels, "attack angle (deg)",
                                 "Aerodynamic coefficients (cf. thesis Fig 3.9)", markers=True, styles=styles)
        return [Figure(path, "Measured aerodynamic coefficients against the thesis's (cf. Fig 3.9). The virtual tunnel carries the "
                             "thesis's conventional coefficients (Table 3.3; rig.tunnel.coefficients), so ours should fall on Table 3.3: "
                             "ours is the black line with dots, Table 3.3 the hollow blue squares, Table 3.2 the red triangles")]


def _configured(rig: RigConfig, attack_angle_deg: float) -> tuple[float, float, float]:
    """The coefficients the campaign configured for the tunnel at this angle (what we should measure)."""
    table = rig.tunnel.coefficients
    return interpolate_coefficients(table.attack_angle_deg, table.cd, table.cl, table.cm, attack_angle_deg)
