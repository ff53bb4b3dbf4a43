"""Force balance (thesis 3.2, Eq. 3.3): the held model's mean coefficients are measured, not assumed.

Oracles: the tunnel's configured coefficient table (thesis Table 3.3 by default; at the table's
own angles PCHIP returns the table values exactly), and a user-supplied table whose lift is
linear in the attack angle, so the expected coefficient at any angle is known in closed form.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydantic import ValidationError

from rtahs.config import CoefficientTable, RigConfig, TunnelConfig
from rtahs.procedures import registry
from rtahs.procedures.base import PlanError

from .runs import prepare, run_procedure

TOLERANCE = {"cd": 0.01, "cl": 0.02, "cm": 0.005}
TABLE_3_3 = CoefficientTable()  # the rig's default = thesis Table 3.3 (conventional system)
DURATION_S = 20.0


def force_balance(angle: float, rig: RigConfig | None = None, wind: float = 10.0):
    return run_procedure("force_balance", rig, attack_angle_deg=float(angle), wind_speed_m_s=wind, duration_s=DURATION_S)


@pytest.mark.parametrize("angle", [-6.0, 0.0, 6.0])
def test_measured_coefficients_match_the_configured_tunnel(angle):
    metrics = force_balance(angle).metrics
    k = TABLE_3_3.attack_angle_deg.index(angle)
    for name in ("cd", "cl", "cm"):
        # the configured value reported is the table's own value at a table angle
        assert metrics[f"{name}_configured"] == pytest.approx(getattr(TABLE_3_3, name)[k], abs=1e-12)
        assert abs(metrics[name] - metrics[f"{name}_configured"]) <= TOLERANCE[name], (name, metrics)
    assert metrics["wind_speed_m_s"] == 10.0 and metrics["attack_angle_deg"] == angle


@pytest.mark.parametrize("wind", [5.0, 20.0])
def test_coefficients_do_not_depend_on_wind_speed(wind):
    """Eq. 3.3 divides by q = rho U^2 / 2: the coefficients at 5 and 20 m/s are those at 10 m/s."""
    metrics = force_balance(0.0, wind=wind).metrics
    for name in ("cd", "cl", "cm"):
        assert abs(metrics[name] - metrics[f"{name}_configured"]) <= TOLERANCE[name], (wind, name, metrics)


USER_TABLE = CoefficientTable(attack_angle_deg=[-6.0, 6.0], cd=[1.0, 1.0], cl=[-0.5, 0.5], cm=[0.0, 0.0])
USER_RIG = RigConfig(tunnel=TunnelConfig(coefficients=USER_TABLE))


@pytest.mark.parametrize("angle", [-6.0, -3.0, 0.0, 3.0, 6.0])
def test_measurement_follows_a_user_table(angle):
    """cd = 1, cl = 0.5 angle / 6, cm = 0: a table unlike the thesis's is what gets measured."""
    metrics = force_balance(angle, USER_RIG).metrics
    expected = {"cd": 1.0, "cl": 0.5 * angle / 6.0, "cm": 0.0}
    for name, value in expected.items():
        assert metrics[f"{name}_configured"] == pytest.approx(value, abs=1e-12)
        assert abs(metrics[name] - value) <= TOLERANCE[name], (angle, name, metrics)
    # and it is far from what the default (thesis) tunnel gives at the same angle
    assert abs(metrics["cd"] - force_balance(angle).metrics["cd"]) > 0.5


def test_analysis_reads_the_recorded_forces():
    """Doubling the recorded drag and lift doubles C_D and C_L: the coefficients come from the data."""
    done = force_balance(6.0)
    channels = dict(done.recording.channels)
    for name in ("force_drag_n", "wind_force_lift_n", "wind_force_moment_nm"):
        channels[name] = channels[name] * 2
    doubled = registry.get_procedure("force_balance").analyze(dataclasses.replace(done.recording, channels=channels),
                                                               registry.get_procedure("force_balance").Params(
                                                                   attack_angle_deg=6.0, duration_s=DURATION_S))
    for name in ("cd", "cl", "cm"):
        assert doubled.metrics[name] == pytest.approx(2 * done.metrics[name], rel=1e-6)
        assert doubled.metrics[f"{name}_configured"] == done.metrics[f"{name}_configured"]


def test_recorded_drag_is_eq_3_3_force():
    """Mean recorded drag = q B C_D span (the load cells see the wind force; the model is held)."""
    done = force_balance(0.0)
    rig = done.rig
    q = 0.5 * rig.tunnel.air_density * 10.0**2
    window = done.recording.time_s >= 1.0
    drag = float(np.mean(done.recording["force_drag_n"][window], dtype=np.float64))
    assert drag == pytest.approx(q * rig.specimen.width_m * TABLE_3_3.cd[2] * rig.specimen.span_m, rel=0.01 / TABLE_3_3.cd[2])


@pytest.mark.parametrize("wind", [0.0, -1.0])
def test_zero_wind_is_a_validation_error(wind):
    """No wind, no coefficient: the parameters are refused before any run (U must be > 0)."""
    with pytest.raises(ValidationError) as info:
        prepare("force_balance", wind_speed_m_s=wind, duration_s=DURATION_S)
    assert info.value.errors()[0]["loc"] == ("wind_speed_m_s",)


def test_settle_longer_than_the_run_is_a_plan_error():
    with pytest.raises(PlanError) as info:
        prepare("force_balance", duration_s=2.0, settle_s=2.0)
    assert info.value.field == "params.settle_s"
