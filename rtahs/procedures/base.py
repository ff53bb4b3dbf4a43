"""What every procedure is: parameters, prepare (no rig), analyze (no rig), summary, figures.

The ARTIQ contract (DESIGN.md section 8): ``prepare`` turns parameters into a ``RunPlan``
without touching a rig; the runner executes the plan on the rig; ``analyze`` reads only the
``Recording`` (stored data) and returns the run's metrics; ``summarize`` turns a step's runs into
the thesis-shaped tables; ``figures`` draws them. All of it is deterministic.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
import re
from typing import Annotated, Any, ClassVar

from pydantic import AfterValidator, Field

from rtahs.config import ConfigError, ControllerConfig, Model, RigConfig, TunnelConfig
from rtahs.lazy import LazyModule
from rtahs.recording import Recording
from rtahs.rig.registry import is_hybrid
from rtahs.runplan import RunPlan

pd = LazyModule("pandas")  # imported when a run is analysed or a step tabulated, not to plan

HYBRID, CONVENTIONAL = "hybrid", "conventional"  # a run's rig label: the two rigs the thesis compares


def rig_label(kind: str) -> str:
    """A run's ``rig`` label: hybrid for a rig kind with a controller loop, conventional otherwise."""
    return HYBRID if is_hybrid(kind) else CONVENTIONAL


MAX_RUN_TICKS = 2**24
"""The longest run a plan may hold: 16,777,216 ticks (9.3 h at 2 ms, 68 min at 4096 Hz). A plan
holds about 32 bytes a tick (target and holding force per DOF), so this bounds one run's plan
near 0.5 GB, and a typo (a 1e-5 s tick for an hour: 3.6e8 ticks, 11 GB) is refused before
anything is allocated."""


class PlanError(ConfigError):
    """A parameter set that cannot run: names the field, its value and what is allowed."""


def check_run_ticks(field: str, value: float, n_ticks: int, dt_s: float) -> int:
    """``n_ticks``, or PlanError (on ``field`` = ``value``, what makes the run that long) when the run
    would be longer than ``MAX_RUN_TICKS``: called before any array of the plan exists."""
    if n_ticks > MAX_RUN_TICKS:
        raise PlanError(field, value, f"makes a run of {n_ticks} ticks at dt_s = {dt_s:g} s; "
                                      f"allowed: at most {MAX_RUN_TICKS} ticks ({MAX_RUN_TICKS * dt_s:.6g} s at this dt_s)")
    return n_ticks


def random_record_ticks(params: Model, dt_s: float) -> int:
    """The ticks of a random-signal record (``duration_s``) whose band is [``f_min_hz``,
    ``f_max_hz``] and whose frequency response is averaged over Welch segments of
    ``segment_ticks`` (delay identification, sensor calibration); PlanError unless the band is
    below the Nyquist frequency and in order, the run not too long (``check_run_ticks``), and the
    record holds at least two segments."""
    if params.f_max_hz >= 0.5 / dt_s:
        raise PlanError("params.f_max_hz", params.f_max_hz, f"must be below the Nyquist frequency {0.5 / dt_s:g} Hz")
    check_below(params, "f_min_hz", "f_max_hz")
    n_ticks = check_run_ticks("params.duration_s", params.duration_s, int(round(params.duration_s / dt_s)), dt_s)
    if n_ticks < 2 * params.segment_ticks:
        raise PlanError("params.duration_s", params.duration_s, f"must hold at least two FRF segments ({2 * params.segment_ticks * dt_s:g} s)")
    return n_ticks


def check_inside_stroke(field: str, displacement_mm: float, rig: RigConfig) -> None:
    """PlanError unless a displacement the procedure will command stays inside the motors' stroke."""
    if displacement_mm >= rig.motor.stroke_mm:
        raise PlanError(field, displacement_mm, f"must be inside the motors' stroke (< {rig.motor.stroke_mm} mm)")


def in_the_wind(procedure: str, rig: RigConfig, **settings: float) -> RigConfig:
    """``rig`` with its tunnel set as ``procedure``'s parameters say (e.g. ``wind_speed_m_s=10.0``).

    The procedure owns those tunnel fields: a campaign that also sets one of them in
    ``rig.tunnel`` (to anything but its default) gets a PlanError pointing at that setting, not a
    value silently replaced.
    """
    defaults = TunnelConfig()
    for name, value in settings.items():
        _refuse_replaced(f"rig.tunnel.{name}", getattr(rig.tunnel, name), getattr(defaults, name), value,
                         f"{procedure} sets the tunnel from params.{name} (here {value:g}); set that instead")
    return rig.model_copy(update={"tunnel": rig.tunnel.model_copy(update=settings)})


def _refuse_replaced(field: str, configured: Any, default: Any, value: Any, why: str) -> None:
    """PlanError if the campaign set ``field`` to ``configured`` (not its default), which the
    procedure replaces with ``value``: a setting silently replaced is refused, ``why`` says by whom."""
    if configured != default and configured != value:
        raise PlanError(field, configured, f"is ignored: {why}")


def check_below(params: Model, name: str, limit_name: str) -> None:
    """PlanError unless parameter ``name`` is below parameter ``limit_name`` (e.g. settle_s < duration_s)."""
    value, limit = getattr(params, name), getattr(params, limit_name)
    if value >= limit:
        raise PlanError(f"params.{name}", value, f"must be below {limit_name} = {limit}")


class ProcedureParams(Model):
    """What every procedure's parameters have: the replicate index a campaign's ``replicates`` sets."""

    replicate: Annotated[int, Field(ge=0, le=10_000, description="replicate index (set by the campaign)")] = 0


# Bounds shared by the procedures' parameters (every number is finite: ``Model`` refuses .nan/.inf).
TargetMassKg = Annotated[float, Field(gt=0, le=10_000, description="target mass M")]
TargetFrequencyHz = Annotated[float, Field(gt=0, le=250, description="target natural frequency f_t")]
DampingPct = Annotated[float, Field(ge=0, lt=100)]
RecordS = Annotated[float, Field(gt=0, le=3600)]
DisplacementMm = Annotated[float, Field(gt=0, le=1000)]
SpanS = Annotated[float, Field(ge=0, le=3600)]

_NUMBER_G = r"(?:0|[1-9][0-9]*)(?:\.[0-9]*[1-9])?"  # a number as the report writes it (format g: 0.2, 60, 2.25)


def condition_key(*units: str) -> AfterValidator:
    """A reference key naming a test condition as the procedure's ``compare`` spells it, numbers
    followed by their units and joined by ``_`` (``condition_key("Hz", "pct", "kg")``: 3Hz_0.2pct_60kg)."""
    pattern = re.compile("_".join(_NUMBER_G + re.escape(unit) for unit in units))
    example = "_".join(f"{n}{unit}" for n, unit in zip(("3", "0.2", "60", "1"), units))

    def check(key: str) -> str:
        if not pattern.fullmatch(key):
            raise ValueError(f"a condition like {example} (numbers as the report writes them: 60, not 60.0)")
        return key

    return AfterValidator(check)


class NoReference(Model):
    """The reference of a procedure that compares nothing with the thesis: nothing is allowed."""


def with_compensation(controller: ControllerConfig, method: str, why: str) -> ControllerConfig:
    """``controller`` with its delay-compensation method replaced by ``method``; ``why`` says who
    decides it, for the error below (``"free_vibration sets it from params.compensation ..."``).

    A campaign that also sets ``controller.compensation.method`` (to anything but its default)
    gets a PlanError pointing at that setting, not a value silently replaced (as ``in_the_wind``).
    """
    _refuse_replaced("controller.compensation.method", controller.compensation.method, ControllerConfig().compensation.method, method, why)
    return controller.model_copy(update={"compensation": controller.compensation.model_copy(update={"method": method})})


@dataclass
class RunAnalysis:
    """A run's scalar metrics (one row of runs.parquet) and its per-run tables (e.g. an FRF)."""

    metrics: dict[str, float | str]
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)


@dataclass
class StepResults:
    """Everything the summary and figures of one step may use, all read from stored data."""

    name: str
    runs: pd.DataFrame  # one row per run: run_id, status, parameters (params.*), metrics
    tables: dict[str, dict[str, pd.DataFrame]]  # run_id -> table name -> table
    load_recording: Any  # callable run_id -> Recording
    reference: dict[str, Any] = field(default_factory=dict)  # the thesis's values, if given
    campaign_runs: pd.DataFrame | None = None  # every run of the campaign, for tables that join steps
    varied: list[str] = field(default_factory=list)  # columns of ``runs`` of the inputs the step varies that no metric holds


def input_label(row: Any, columns: list[str]) -> str:
    """A run's or group's varied inputs as a legend label: ``compensation none, transport_delay_ms 30``
    (the last part of a dotted key; numbers as %g)."""
    parts = []
    for column in columns:
        value = row[column]
        parts.append(f"{column.rsplit('.', 1)[-1]} {value:g}" if isinstance(value, float) else f"{column.rsplit('.', 1)[-1]} {value}")
    return ", ".join(parts)


def finished_runs(step: "StepResults", columns: list[str]) -> pd.DataFrame:
    """The step's finished runs with the step's ``varied`` inputs first, then these columns (a
    metric no finished run has is NaN): a table never hides what its runs differ in.

    Aborted and interrupted runs are stored and listed in runs.parquet, but never enter a table
    shaped like the thesis's.
    """
    runs = step.runs[step.runs["status"] == "finished"] if "status" in step.runs else step.runs.iloc[0:0]
    return runs.reindex(columns=[c for c in step.varied if c not in columns] + columns).reset_index(drop=True)


def run_tables(step: "StepResults", name: str, columns: list[str]) -> pd.DataFrame:
    """The per-run table ``name`` of every finished run, stacked, with its run_id and the step's
    ``varied`` inputs first (empty: the columns)."""
    runs = finished_runs(step, ["run_id"]).set_index("run_id")
    keep = set(runs.index)
    parts = [tables[name].assign(run_id=run_id) for run_id, tables in step.tables.items() if name in tables and run_id in keep]
    stacked = pd.concat(parts, ignore_index=True).reindex(columns=columns) if parts else pd.DataFrame(columns=columns)
    for k, column in enumerate(c for c in step.varied if c not in columns):
        stacked.insert(k, column, stacked["run_id"].map(runs[column]))
    return stacked


@dataclass(frozen=True)
class Figure:
    path: Path
    caption: str


class Procedure(ABC):
    """A thesis test protocol. Subclasses set ``name``, ``description`` and ``Params``."""

    name: ClassVar[str]
    description: ClassVar[str]
    Params: ClassVar[type[Model]]
    Reference: ClassVar[type[Model]] = NoReference  # what ``compare`` reads from the campaign's reference for a step
    INPUT_COLUMNS: ClassVar[dict[str, str]] = {}  # a varied input (params.mass_kg) -> the metric column that holds it (mass_kg)
    # a safety trip ends a run of this procedure as a measurement, not as a failure (flutter: above the
    # flutter speed the response grows until a limit stops it): such an aborted run is kept on resume,
    # is not counted by the failure policy and leaves the exit code 0 (``registry.ended_as_designed``)
    TRIP_IS_RESULT: ClassVar[bool] = False
    METRICS: ClassVar[tuple[str, ...]] = ()  # the metrics of ``analyze`` a later step may take ({from: step.metric}); none by default

    def rig_for_run(self, params: Model, rig: RigConfig) -> RigConfig:
        """The rig configuration this run needs (e.g. the tunnel's wind speed); default unchanged."""
        return rig

    def controller_for_run(self, params: Model, controller: ControllerConfig) -> ControllerConfig:
        """The controller configuration this run needs: by default the ``compensation`` method the
        procedure's parameters name (the protocols say which compensation they run with)."""
        method = getattr(params, "compensation", None)
        return controller if method is None else with_compensation(
            controller, method, f"{self.name} sets it from params.compensation (here {method}); set that instead")

    @abstractmethod
    def prepare(self, params: Model, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        """The run's plan. Raises ``PlanError`` for parameters that cannot run on this rig."""

    @abstractmethod
    def analyze(self, recording: Recording, params: Model) -> RunAnalysis:
        """Metrics of one run from its recording alone."""

    @abstractmethod
    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        """Tables of a step: the key ``""`` is ``summary/<step>.csv``; others ``<step>_<key>.csv``."""

    def compare(self, step: StepResults) -> pd.DataFrame:
        """Ours beside the thesis from ``step.reference``: ``rtahs.procedures.comparison`` rows (none by default)."""
        return pd.DataFrame()

    def notes(self, step: StepResults) -> list[str]:
        """Sentences for the report: where ours and the thesis's differ, and why, with the numbers."""
        return []

    def figures(self, step: StepResults, out_dir: Path) -> list[Figure]:
        """PNG figures of a step written into ``out_dir``; none by default."""
        return []
