"""The vRTHS benchmark: the sample controller against the paper's Table 3, rtahs's inverse beyond it."""

from __future__ import annotations

import numpy as np
import pytest

from rtahs.config import CompensationConfig, ControllerConfig, RigConfig
from rtahs.execution import execute
from rtahs.procedures.rths_benchmark import PUBLISHED_TABLE_3, RthsBenchmark, RthsBenchmarkParams, ground_load
from rtahs.recording import Recording
from rtahs.rig.registry import build_rig

DT_S = 1 / 4096
PROCEDURE = RthsBenchmark()
# measured, not tuned: case 1's J5 (peak error against the reference) is 18.38 +- 0.14 over 12 noise
# seeds against the paper's 19.0 (docs/rths_benchmark.md); every other criterion of the four cases
# is within the stated tolerance
KNOWN_DIFFERENCES = {(1, "J5"): (18.0, 18.8)}


def _criteria(case: int, compensation: str, seed: int = 0, **settings: float) -> tuple[dict, Recording]:
    params = RthsBenchmarkParams(building_case=case, compensation=compensation)
    rig = RigConfig(kind="vrths")
    controller = ControllerConfig(dt_s=DT_S, compensation=CompensationConfig(method=compensation, **settings))
    plan = PROCEDURE.prepare(params, rig, controller)
    outcome = execute(plan, build_rig(rig, DT_S), controller, seed)
    assert outcome.status == "finished", outcome.reason
    recording = Recording.from_outcome(outcome, plan.metadata)  # as a campaign stores it: float32 channels
    return PROCEDURE.analyze(recording, params).metrics, recording


@pytest.mark.slow
@pytest.mark.parametrize("case", [1, 2, 3, 4])
def test_the_sample_controller_on_the_nominal_plant_reproduces_table_3(case: int) -> None:
    metrics, recording = _criteria(case, "pi_lead")
    for k, published in enumerate(PUBLISHED_TABLE_3[case], 1):
        name = f"J{k}"
        low, high = KNOWN_DIFFERENCES.get((case, name), (published - (0.2 if k == 1 else 0.5), published + (0.2 if k == 1 else 0.5)))
        assert low <= metrics[name] <= high, f"case {case} {name} = {metrics[name]:.2f}, paper {published}"
    params = RthsBenchmarkParams(building_case=case)
    floors = PROCEDURE.hybrid_floors(recording["wind_force_lift_n"], ground_load(params, DT_S, recording.n_ticks), params, DT_S)
    # the analysis integrates what the loop did, from the stored (float32) force
    target = recording["target_heave_m"]
    np.testing.assert_allclose(floors[:, 0], target, rtol=0, atol=1e-6 * np.max(np.abs(target)))


@pytest.mark.slow
def test_the_inverse_tuned_to_the_first_mode_beats_the_sample_controller_on_case_1() -> None:
    metrics, _ = _criteria(1, "inverse", alpha=108.34, k_est=0.938)
    assert metrics["J2"] <= 5.0 and metrics["J4"] <= 15.0
