"""Running one procedure in-process, the way the campaign runner does, for the procedure tests.

``run_procedure(kind, rig, **params)``: Params -> rig_for_run -> controller_for_run -> prepare ->
execute (the rig backend of ``rig.kind``) -> Recording -> analyze. Results are
cached per (kind, rig, params, seed), so tests that share a run pay for it once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rtahs.config import ControllerConfig, RigConfig
from rtahs.execution import execute
from rtahs.outcome import RunOutcome
from rtahs.procedures import registry
from rtahs.procedures.base import RunAnalysis
from rtahs.recording import Recording
from rtahs.rig.registry import build_rig
from rtahs.runplan import RunPlan

SEED = 2021
CONVENTIONAL = RigConfig(kind="conventional")


@dataclass(frozen=True)
class Done:
    plan: RunPlan
    rig: RigConfig
    outcome: RunOutcome
    recording: Recording
    analysis: RunAnalysis

    @property
    def metrics(self) -> dict[str, Any]:
        return self.analysis.metrics


_CACHE: dict[tuple, Done] = {}


def prepare(kind: str, rig: RigConfig | None = None, **params: Any) -> tuple[Any, RigConfig, ControllerConfig, RunPlan]:
    procedure = registry.get_procedure(kind)
    p = procedure.Params(**params)
    run_rig = procedure.rig_for_run(p, rig or RigConfig())
    controller = procedure.controller_for_run(p, ControllerConfig())
    return p, run_rig, controller, procedure.prepare(p, run_rig, controller)


def run_procedure(kind: str, rig: RigConfig | None = None, *, seed: int = SEED, **params: Any) -> Done:
    """One run of procedure ``kind`` on ``rig`` (default RigConfig()) with ``params``; cached."""
    rig = rig or RigConfig()
    key = (kind, rig.model_dump_json(), seed, tuple(sorted(params.items())))
    if key not in _CACHE:
        p, run_rig, controller, plan = prepare(kind, rig, **params)
        outcome = execute(plan, build_rig(run_rig, controller.dt_s), controller, seed)
        assert outcome.status == "finished", f"{kind} {params}: {outcome.status} {outcome.reason}"
        recording = Recording.from_outcome(outcome, plan.metadata)
        _CACHE[key] = Done(plan, run_rig, outcome, recording, registry.get_procedure(kind).analyze(recording, p))
    return _CACHE[key]
