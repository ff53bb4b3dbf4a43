"""A tiny fake procedure (free vibration of a few hundred ticks) and a project folder around it.

``project`` is a temporary project root (the cwd of the test) with ``procedures/fake.yaml``
(kind ``fake``, with a ``replicate`` parameter) and ``procedures/plain.yaml`` (kind ``plain``,
without one), and an empty ``campaigns/``; ``write_campaign`` puts a campaign there and
``basic`` is a small two-step campaign.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Annotated

import numpy as np
import pandas as pd
import pytest
from pydantic import Field

from rtahs import channels as ch
from rtahs.config import ControllerConfig, Model, RigConfig
from rtahs.procedures import registry
from rtahs.procedures.base import PlanError, Procedure, RunAnalysis, StepResults
from rtahs.recording import Recording
from rtahs.runplan import RunPlan, StructureSegment, sdof_structure


class PlainParams(Model):
    mass_kg: Annotated[float, Field(gt=0)] = 15.0
    frequency_hz: Annotated[float, Field(gt=0)] = 3.0
    damping_pct: Annotated[float, Field(ge=0)] = 1.0
    initial_mm: float = 5.0
    duration_s: Annotated[float, Field(gt=0, le=2)] = 0.4
    fail_analysis: bool = False


class FakeParams(PlainParams):
    replicate: Annotated[int, Field(ge=0)] = 0


class FakeReference(Model):
    """What the fake procedures take as a reference (their ``compare`` shows nothing)."""

    value: Annotated[float, Field(ge=0, le=100)] = 0.0


class PlainProcedure(Procedure):
    """Free vibration from ``initial_mm``; PlanErrors for CDM stability and the stroke."""

    name = "plain"
    description = "free vibration for tests"
    Params = PlainParams
    Reference = FakeReference

    def prepare(self, params: PlainParams, rig: RigConfig, controller: ControllerConfig) -> RunPlan:
        dt = controller.dt_s
        if params.frequency_hz * dt >= 1 / math.pi:
            raise PlanError("params.frequency_hz", params.frequency_hz, "dt/T_n must be < 1/pi (Eq. 2.6)")
        if abs(params.initial_mm) >= rig.motor.stroke_mm:
            raise PlanError("initial_mm", params.initial_mm, f"must be inside the stroke (< {rig.motor.stroke_mm} mm)")
        n = int(round(params.duration_s / dt))
        target = np.zeros((n + 1, ch.N_DOF))
        target[:, ch.HEAVE] = params.initial_mm * 1e-3
        structure = sdof_structure(params.mass_kg, params.frequency_hz, params.damping_pct / 100)
        return RunPlan(n_ticks=n, dt_s=dt, prescribed_target=target, release_tick=1, integrate_dof=(True, False),
                       segments=(StructureSegment(0, *structure),), force_feedback=True,
                       metadata={"initial_mm": params.initial_mm, "note": "fake"})

    def analyze(self, recording: Recording, params: PlainParams) -> RunAnalysis:
        if params.fail_analysis:
            raise RuntimeError("analysis exploded [on purpose]")
        heave_mm = recording["target_heave_m"].astype(float) * 1e3
        trace = pd.DataFrame({"time_s": recording.time_s[:5], "heave_mm": heave_mm[:5]})
        return RunAnalysis({"peak_mm": float(np.abs(heave_mm).max()), "label": "fake"}, {"trace": trace})

    def summarize(self, step: StepResults) -> dict[str, pd.DataFrame]:
        traces = pd.concat([t["trace"].assign(run_id=run_id) for run_id, t in step.tables.items() if "trace" in t], ignore_index=True)
        return {"": step.runs[["run_id", "status", "params.mass_kg", "peak_mm"]], "traces": traces}


class FakeProcedure(PlainProcedure):
    name = "fake"
    Params = FakeParams


PROCEDURE_FILES = {
    "fake": """\
        procedure: fake
        description: fake free vibration
        params:
          mass_kg: 15.0
          duration_s: 0.4
    """,
    "plain": """\
        procedure: plain
        params: {}
    """,
}


@pytest.fixture(autouse=True)
def fake_procedures(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(registry.PROCEDURES, "fake", FakeProcedure())
    monkeypatch.setitem(registry.PROCEDURES, "plain", PlainProcedure())


def write_procedures(directory: Path) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    for name, text in PROCEDURE_FILES.items():
        (directory / f"{name}.yaml").write_text(textwrap.dedent(text))
    return directory


@pytest.fixture(scope="session")
def procedures_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A procedures directory with fake.yaml and plain.yaml, shared by the session (read only)."""
    return write_procedures(tmp_path_factory.mktemp("shared") / "procedures")


@pytest.fixture
def project(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    write_procedures(tmp_path / "procedures")
    (tmp_path / "campaigns").mkdir()
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def write_campaign(project: Path):
    """Writes ``campaigns/<name>`` with ``text`` (dedented); returns the path relative to the project."""

    def write(text: str, name: str = "test.yaml") -> Path:
        path = Path("campaigns") / name
        (project / path).write_text(textwrap.dedent(text))
        return path

    return write


@pytest.fixture
def basic() -> str:
    """Two steps: ``free`` (kind fake, a 2 x 2 grid over a parameter and a rig field) and ``other``."""
    return BASIC


BASIC = """\
    name: basic
    seed: 7
    rig:
      motor:
        stroke_mm: 35.0
    steps:
      - name: free
        procedure: fake
        params:
          frequency_hz: 2.0
        grid:
          product:
            mass_kg: [10.0, 20.0]
            rig.load_cell.noise_n: [0.02, 0.01]
      - name: other
        procedure: plain
"""
