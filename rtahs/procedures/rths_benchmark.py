"""The vRTHS benchmark (Silva, Dyke et al., MSSP 135 (2020) 106381): a frame under a ground motion,
its first storey on the benchmark's actuator (``rig.kind: vrths``). docs/rths_benchmark.md.

**The run.** The reference frame of a building case (``data/vrths/building_cases.json``: M = m I3,
C, K) is partitioned: the specimen (m_e, c_e, k_e, the benchmark's nominal values) is the first
storey's experimental part, M_N = M - diag(m_e, 0, 0) (likewise C_N, K_N) the numerical
substructure, three DOFs (the floors) mapped onto the rig's heave by Phi = [[1, 0, 0], [0, 0, 0]]:

    M_N y'' + C_N y' + K_N y = -M iota x_g''(t) + [F_W, 0, 0]^T,    iota = (1, 1, 1),

Eq. 2.5 at the controller's tick (1/4096 s), with F_W = -f_e the specimen's measured reaction
(``rtahs.rig.vrths``). The partition uses the nominal specimen even when the campaign perturbs the
plant's (``rig.vrths``): the numerical substructure is the benchmark's, the plant is uncertain.
With ``force_held`` (default) Eq. 2.5 takes the measured force as
held between samples (``rtahs.control.loop``), as the benchmark's continuous-time numerical
substructure sees its sampled force: without it J4-J9 come out 3-4 % below the published Table 3
(docs/rths_benchmark.md). The ground acceleration (``ground_motion``, times ``scale``) is interpolated linearly to the
ticks; the run lasts the record (or ``duration_s``).

**Analysis of a run.** The hybrid's floors are the numerical substructure's response to the
recorded F_W and the ground load (Eq. 2.5 again, ``cdm_response``: the loop's arithmetic, its
first floor is the recorded target); the reference is the whole frame (M, C, K) under the same
ground load by the same integrator, no plant. J1-J9 (``rtahs.analysis.rths_criteria``) over the
ticks before any trip. A run the plant's abort limits stop is a result of the benchmark (an
unstable or aborted run), not a failure: ``TRIP_IS_RESULT``. A finished run whose tracking error
is as large as the signal (J2 >= 100 %) is counted unstable.

**Summary.** One row per run; per building case, ground motion and compensation (over the
perturbed plants of a Monte-Carlo step) each criterion's mean, min and max and the number of
unstable and aborted runs; the published Table 3 (the sample controller, El Centro x 0.4, nominal
plant) beside it.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from rtahs import plots
from rtahs.analysis.rths_criteria import CRITERIA, SAMPLE_RATE_HZ, criteria
from rtahs.config import CompensationMethod, ControllerConfig, RigConfig, VrthsConfig
from rtahs.lazy import LazyModule
from rtahs.procedures.base import Figure, PlanError, Procedure, ProcedureParams, RunAnalysis, StepResults, check_run_ticks, finished_runs
from rtahs.recording import Recording
from rtahs.rig.registry import backend
from rtahs.runplan import RunPlan, StructureSegment

pd = LazyModule("pandas")
integrator = LazyModule("rtahs.control.integrator")  # compiled: imported to analyse, not to list or validate

DATA = Path(__file__).parent / "data" / "vrths"
GroundMotion = Literal["elcentro", "kobe", "morgan"]
N_FLOORS = 3
RIG_MAP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # the actuator moves the first floor (heave); no pitch
UNSTABLE_J2_PCT = 100.0
# Table 3 of the paper: the sample controller, El Centro x 0.4, nominal plant (J1 in ms, J2-J9 in %)
PUBLISHED_TABLE_3 = {
    1: (4.6, 10.4, 11.5, 36.1, 19.0, 32.3, 32.4, 14.8, 14.8),
    2: (4.6, 9.8, 11.1, 33.1, 17.1, 30.5, 30.5, 15.3, 15.2),
    3: (4.6, 9.1, 10.2, 49.9, 36.7, 49.8, 49.8, 35.5, 35.6),
    4: (4.6, 10.5, 11.3, 72.6, 35.2, 68.5, 68.7, 33.4, 33.3),
}
GROUP = ["building_case", "ground_motion", "compensation"]


class RthsBenchmarkParams(ProcedureParams):
    ground_motion: Annotated[GroundMotion, Field(description="the ground acceleration record: elcentro, kobe or morgan")] = "elcentro"
    scale: Annotated[float, Field(gt=0, le=10, description="factor on the record's acceleration (the benchmark's 0.4)")] = 0.4
    building_case: Annotated[int, Field(ge=1, le=4, description="the reference frame: building case 1-4 of the benchmark")] = 1
    compensation: Annotated[CompensationMethod, Field(description="the controller under test (controller.compensation.method)")] = "pi_lead"
    duration_s: Annotated[float | None, Field(gt=0, le=3600, description=(
        "length of the run (none: the whole record) [s]"))] = None
    force_held: Annotated[bool, Field(description=(
        "Eq. 2.5 takes the measured force as held over each sample, as the benchmark's continuous-time substructure does"))] = True


@lru_cache(maxsize=4)
def ground_record(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, acceleration m/s^2) of a ground motion as the benchmark ships it, unscaled."""
    table = np.loadtxt(DATA / f"{name}_accel.csv", delimiter=",", skiprows=1)
    return table[:, 0], table[:, 1]


def building(case: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, C, K of building case ``case`` (the reference frame, SI)."""
    frame = json.loads((DATA / "building_cases.json").read_text())[str(case)]
    return tuple(np.array(frame[key], dtype=float) for key in ("M", "C", "K"))  # type: ignore[return-value]


def numerical_substructure(case: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M_N, C_N, K_N: the frame less the nominal specimen at the first floor (module docstring)."""
    nominal = VrthsConfig()
    mass, damping, stiffness = building(case)
    first = np.zeros((N_FLOORS, N_FLOORS))
    first[0, 0] = 1.0
    return (mass - nominal.specimen_mass_kg * first, damping - nominal.specimen_damping_ns_per_m * first,
            stiffness - nominal.specimen_stiffness_n_per_m * first)


def ground_load(params: RthsBenchmarkParams, dt_s: float, n_ticks: int) -> np.ndarray:
    """-M iota x_g''(t_i) at the ticks (n_ticks x 3): the record times ``scale``, linearly interpolated."""
    time_s, accel = ground_record(params.ground_motion)
    mass, _, _ = building(params.building_case)
    accel_now = params.scale * np.interp(np.arange(n_ticks) * dt_s, time_s, accel)
    return -np.outer(accel_now, mass @ np.ones(N_FLOORS))


def run_ticks(params: RthsBenchmarkParams, dt_s: float) -> int:
    """The run's ticks: the whole record, or ``duration_s`` (PlanError beyond the record)."""
    time_s, _ = ground_record(params.ground_motion)
    if params.duration_s is not None and params.duration_s > time_s[-1]:
        raise PlanError("params.duration_s", params.duration_s, f"must be at most the {params.ground_motion} record's {time_s[-1]:g} s")
    duration_s = time_s[-1] if params.duration_s is None else params.duration_s
    return check_run_ticks("params.duration_s", duration_s, int(round(duration_s / dt_s)), dt_s)


class RthsBenchmark(Procedure):
    name = "rths_benchmark"
    description = "vRTHS benchmark: a frame under a ground motion, its first storey on the benchmark's actuator, J1-J9"
    Params = RthsBenchmarkParams
    INPUT_COLUMNS = {"params.building_case": "building_case", "params.ground_motion": "ground_motion",
                     "params.compensation": "compensation", "params.replicate": "replicate"}
    TRIP_IS_RESULT = True  # the plant's abort limits stop an unstable controller: a result of the benchmark
    METRICS = CRITERIA

    def prepare(self, params: RthsBenchmarkParams, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        if not backend(rig.kind).benchmark_plant:
            raise PlanError("rig.kind", rig.kind, "rths_benchmark needs the benchmark's actuator: kind vrths")
        dt = controller.dt_s
        if abs(dt * SAMPLE_RATE_HZ - 1.0) > 1e-12:
            raise PlanError("controller.dt_s", dt, f"must be 1/{SAMPLE_RATE_HZ:g} s = {1 / SAMPLE_RATE_HZ!r}: the benchmark's sample rate")
        n_ticks = run_ticks(params, dt)
        mass, damping, stiffness = numerical_substructure(params.building_case)
        return RunPlan(n_ticks=n_ticks, dt_s=dt, prescribed_target=np.zeros((n_ticks + 1, N_FLOORS)), release_tick=1,
                       integrate_dof=(True,) * N_FLOORS, segments=(StructureSegment(0, mass, damping, stiffness),), force_feedback=True,
                       applied_force=ground_load(params, dt, n_ticks), rig_map=RIG_MAP, force_held=params.force_held,
                       metadata={"rig_kind": rig.kind, "building_case": params.building_case, "ground_motion": params.ground_motion})

    def analyze(self, recording: Recording, params: RthsBenchmarkParams) -> RunAnalysis:
        dt = recording.dt_s
        status = recording["status"]
        stopped = np.flatnonzero(status != 0.0)
        n = int(stopped[0]) if stopped.size else status.size
        load = ground_load(params, dt, n)
        hybrid = self.hybrid_floors(recording["wind_force_lift_n"][:n], load, params, dt)
        reference = integrator.cdm_response(*building(params.building_case), load, dt)[:n]
        values = criteria(recording["measured_heave_m"][:n], recording["target_heave_m"][:n], hybrid, reference)
        metrics: dict[str, float | str] = {"building_case": float(params.building_case), "ground_motion": params.ground_motion,
                                           "compensation": params.compensation, "replicate": float(params.replicate),
                                           "evaluated_s": n * dt, **values,
                                           "peak_reference_mm": 1e3 * float(np.max(np.abs(reference[:, 0]))) if n else math.nan}
        return RunAnalysis(metrics)

    @staticmethod
    def hybrid_floors(wind_force_n: np.ndarray, load: np.ndarray, params: RthsBenchmarkParams, dt_s: float) -> np.ndarray:
        """The numerical substructure's floors y_0 .. y_{n-1} of a run: Eq. 2.5 under the ground load
        and the recorded F_W (Phi^T F_W = [F_W, 0, 0]; held: the mean of two samples), as the loop
        integrated them."""
        fed = np.asarray(wind_force_n, dtype=float)
        if params.force_held:
            fed = 0.5 * (fed + np.concatenate([[0.0], fed[:-1]]))
        force = load + np.outer(fed, RIG_MAP[0])
        return integrator.cdm_response(*numerical_substructure(params.building_case), force, dt_s)[: len(force)]

    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        runs = self._runs(step)
        return {"": runs, "statistics": self._statistics(runs)}

    @staticmethod
    def _runs(step: StepResults) -> pd.DataFrame:
        columns = [*GROUP, "replicate", "status", "evaluated_s", *CRITERIA, "run_id"]
        runs = step.runs.reindex(columns=[c for c in step.varied if c not in columns] + columns)
        runs = runs[runs["status"].isin(["finished", "aborted"])].copy()
        runs["unstable"] = (runs["status"] == "finished") & ~(runs["J2"] < UNSTABLE_J2_PCT)
        return runs.sort_values(GROUP + ["replicate"], kind="stable").reset_index(drop=True)

    @staticmethod
    def _statistics(runs: pd.DataFrame) -> pd.DataFrame:
        """Per group (``GROUP``) each criterion's mean, min and max over its runs that ended as
        designed and stayed stable, the counts, and the published Table 3 where it applies."""
        records = []
        for key, group in runs.groupby(GROUP, sort=True):
            kept = group[(group["status"] == "finished") & ~group["unstable"]]
            record = dict(zip(GROUP, key)) | {"runs": len(group), "aborted": int((group["status"] == "aborted").sum()),
                                              "unstable": int(group["unstable"].sum())}
            for name in CRITERIA:
                values = kept[name].astype(float)
                record |= {f"{name}_mean": values.mean(), f"{name}_min": values.min(), f"{name}_max": values.max()}
            published = PUBLISHED_TABLE_3.get(int(record["building_case"])) if (record["ground_motion"], record["compensation"]) == (
                "elcentro", "pi_lead") else None
            for name, value in zip(CRITERIA, published or (math.nan,) * len(CRITERIA)):
                record[f"{name}_paper"] = value
            records.append(record)
        return pd.DataFrame(records)

    def figures(self, step: StepResults, out_dir: Path) -> list[Figure]:
        runs = finished_runs(step, [*GROUP, "replicate", "run_id"])
        runs = runs.sort_values([*GROUP, "replicate"]).drop_duplicates(GROUP)  # one run per group: the first replicate
        figures = []
        for _, run in runs.iterrows():
            recording = step.load_recording(run["run_id"])
            params = RthsBenchmarkParams(building_case=int(run["building_case"]), ground_motion=run["ground_motion"],
                                         compensation=run["compensation"])
            figures += self._run_figures(recording, params, out_dir, f"{step.name}_case{params.building_case}_{params.ground_motion}"
                                                                     f"_{params.compensation}")
        return figures

    def _run_figures(self, recording: Recording, params: RthsBenchmarkParams, out_dir: Path, stem: str) -> list[Figure]:
        dt, n = recording.dt_s, recording.n_ticks
        time_s = np.arange(n) * dt
        load = ground_load(params, dt, n)
        hybrid = self.hybrid_floors(recording["wind_force_lift_n"][:n], load, params, dt)
        reference = integrator.cdm_response(*building(params.building_case), load, dt)[:n]
        what = f"building case {params.building_case}, {params.ground_motion} x {params.scale:g}, {params.compensation}"
        tracking = plots.line_panels(out_dir / f"{stem}_tracking.png", [
            ("first floor (mm)", {"desired y": (time_s, 1e3 * recording["target_heave_m"]),
                                  "measured x_m": (time_s, 1e3 * recording["measured_heave_m"])}),
            ("x_m - y (mm)", {"tracking error": (time_s, 1e3 * (recording["measured_heave_m"] - recording["target_heave_m"]))}),
        ], "time (s)", f"Tracking: {what}")
        floors = plots.line_panels(out_dir / f"{stem}_floors.png", [
            (f"floor {k + 1} (mm)", {"hybrid": (time_s, 1e3 * hybrid[:, k]), "reference (all numerical)": (time_s, 1e3 * reference[:, k])})
            for k in range(N_FLOORS)], "time (s)", f"Floors against the reference: {what}")
        return [Figure(tracking, f"The actuator's measured displacement x_m against the desired y of the numerical substructure, and "
                                 f"their difference ({what})"),
                Figure(floors, f"Each floor of the hybrid simulation against the all-numerical reference frame ({what})")]
