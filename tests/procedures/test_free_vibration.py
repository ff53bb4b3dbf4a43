"""Free vibration with force feedback (thesis 4.1, Eq. 4.7): frequency, damping and the sensor skew.

Oracle: Eq. 4.7 computed here from the rig's sensor delays (load cell 2 ms, accelerometer 1 ms)
and the specimen's mass M_E = 2.974 kg,
zeta_eq = 0.5 (sin(w t_load) - sin(w t_acc)) M_E / M,
so the apparent damping of the hybrid rig is the target plus zeta_eq, proportional to 1/M; with no
skew (equal delays), with the skew corrected, or on the conventional rig (physical springs and
dampers, no sensors in the loop) it is the target itself.
"""

from __future__ import annotations

import math

import pytest

from rtahs.config import LoadCellConfig, MotorConfig, RigConfig
from rtahs.procedures.base import PlanError

from .runs import CONVENTIONAL, prepare, run_procedure

DURATION_S = 60.0  # 0.2 % at 3 Hz needs ~43 s to decay from 90 % to 20 %
DEFAULT = RigConfig()
NO_SKEW = RigConfig(load_cell=LoadCellConfig(delay_ms=DEFAULT.accelerometer.delay_ms))


def eq_4_7_pct(frequency_hz: float, mass_kg: float, load_cell_ms: float = 2.0, accelerometer_ms: float = 1.0,
               specimen_kg: float = 2.974, residual_ms: float = 0.0) -> float:
    """Eq. 4.7 with the delays behind the target: the motors' residual lag plus each sensor's own."""
    w = 2 * math.pi * frequency_hz
    return 100 * 0.5 * (math.sin(w * (residual_ms + load_cell_ms) * 1e-3) - math.sin(w * (residual_ms + accelerometer_ms) * 1e-3)) * specimen_kg / mass_kg


def free_vibration(mass: float, rig: RigConfig | None = None, frequency: float = 3.0, damping: float = 0.2, **params):
    return run_procedure("free_vibration", rig, mass_kg=mass, frequency_hz=frequency, damping_pct=damping,
                         duration_s=DURATION_S, **params).metrics


def test_rig_defaults_are_the_ones_eq_4_7_is_evaluated_with():
    assert (DEFAULT.load_cell.delay_ms, DEFAULT.accelerometer.delay_ms, DEFAULT.specimen.mass_kg) == (2.0, 1.0, 2.974)


@pytest.mark.parametrize("mass", [15.0, 60.0])
def test_hybrid_damping_is_target_plus_eq_4_7(mass):
    m = free_vibration(mass)
    assert m["rig_kind"] == "simulated"
    assert abs(m["frequency_measured_hz"] - 3.0) <= 0.01, m
    assert abs(m["residual_delay_ms"]) < 0.2  # Improved AIC: the motors are on the target
    assert m["damping_predicted_pct"] == pytest.approx(0.2 + eq_4_7_pct(3.0, mass, residual_ms=m["residual_delay_ms"]), abs=1e-9)
    assert abs(m["damping_measured_pct"] - m["damping_predicted_pct"]) <= 0.03, m
    assert m["damping_additional_pct"] == pytest.approx(m["damping_measured_pct"] - 0.2, abs=1e-12)


def test_additional_damping_scales_as_one_over_mass():
    """Eq. 4.7 is proportional to 1/M: 15 kg gets ~4 times the added damping of 60 kg."""
    light, heavy = free_vibration(15.0), free_vibration(60.0)
    assert light["damping_additional_pct"] > heavy["damping_additional_pct"] > 0
    ratio = light["damping_additional_pct"] / heavy["damping_additional_pct"]
    assert ratio == pytest.approx(4.0, rel=0.15), ratio


@pytest.mark.parametrize("mass", [15.0, 60.0])
def test_without_sensor_skew_the_damping_is_the_target(mass):
    m = free_vibration(mass, NO_SKEW)
    assert m["damping_predicted_pct"] == pytest.approx(0.2, abs=1e-12)
    assert abs(m["damping_measured_pct"] - 0.2) <= 0.03, m
    assert abs(m["frequency_measured_hz"] - 3.0) <= 0.01, m


@pytest.mark.parametrize("mass", [15.0, 60.0])
def test_correct_sensor_skew_gives_the_target_damping(mass):
    m = free_vibration(mass, correct_sensor_skew=True)
    # the target was lowered by the zero-lag prediction; the prediction uses the identified lag
    corrected = 0.2 - eq_4_7_pct(3.0, mass) + eq_4_7_pct(3.0, mass, residual_ms=m["residual_delay_ms"])
    assert m["damping_predicted_pct"] == pytest.approx(corrected, abs=1e-9)
    assert abs(m["damping_measured_pct"] - 0.2) <= 0.03, m
    assert abs(m["frequency_measured_hz"] - 3.0) <= 0.01, m


@pytest.mark.parametrize("mass", [15.0, 60.0])
def test_conventional_rig_damping_is_the_target(mass):
    m = free_vibration(mass, CONVENTIONAL)
    assert m["rig_kind"] == "conventional"
    assert m["damping_predicted_pct"] == pytest.approx(0.2, abs=1e-12)
    assert abs(m["damping_measured_pct"] - 0.2) <= 0.01, m
    assert abs(m["frequency_measured_hz"] - 3.0) <= 0.01, m


def test_a_larger_skew_adds_more_damping():
    """A 3 ms load-cell lag (2 ms skew) on 60 kg: Eq. 4.7 roughly doubles; it is measured, not assumed.

    (60 kg: with 15 kg a skew beyond ~1.25 ms makes the force-feedback loop with Improved AIC
    oscillate at ~131 Hz, which the safety layer stops; see the test report.)
    """
    skewed = RigConfig(load_cell=LoadCellConfig(delay_ms=3.0))
    m = free_vibration(60.0, skewed)
    expected = 0.2 + eq_4_7_pct(3.0, 60.0, load_cell_ms=3.0, residual_ms=m["residual_delay_ms"])
    assert m["damping_predicted_pct"] == pytest.approx(expected, abs=1e-9)
    assert abs(m["damping_measured_pct"] - expected) <= 0.03, m
    assert m["damping_additional_pct"] > 1.8 * free_vibration(60.0)["damping_additional_pct"]


@pytest.mark.parametrize("mass", [15.0, 60.0])
def test_five_hertz_from_five_millimetres(mass):
    m = free_vibration(mass, frequency=5.0, initial_displacement_mm=5.0)
    assert abs(m["frequency_measured_hz"] - 5.0) <= 0.01, m
    assert m["damping_predicted_pct"] == pytest.approx(0.2 + eq_4_7_pct(5.0, mass, residual_ms=m["residual_delay_ms"]), abs=1e-9)
    assert abs(m["damping_measured_pct"] - m["damping_predicted_pct"]) <= 0.03, m


@pytest.mark.parametrize("initial, stroke", [(40.0, 40.0), (45.0, 40.0), (25.0, 20.0)])
def test_initial_displacement_beyond_the_stroke_is_a_plan_error(initial, stroke):
    rig = RigConfig(motor=MotorConfig(stroke_mm=stroke))
    with pytest.raises(PlanError) as info:
        prepare("free_vibration", rig, initial_displacement_mm=initial)
    assert info.value.field == "params.initial_displacement_mm"
    assert info.value.value == initial
    assert "params.initial_displacement_mm" in str(info.value) and f"{stroke}" in str(info.value)


def test_initial_displacement_inside_the_stroke_prepares():
    plan = prepare("free_vibration", initial_displacement_mm=39.0)[3]
    assert plan.prescribed_target[:, 0].max() == pytest.approx(0.039)


def test_cdm_stability_limit_is_a_plan_error():
    """dt/T_n >= 1/pi (Eq. 2.6) with dt = 2 ms: f >= 159.15 Hz is refused; just below prepares."""
    limit_hz = 1 / (math.pi * 0.002)
    with pytest.raises(PlanError) as info:
        prepare("free_vibration", frequency_hz=limit_hz * 1.001)
    assert info.value.field == "params.frequency_hz"
    prepare("free_vibration", frequency_hz=limit_hz * 0.99)


def test_skew_correction_larger_than_the_target_is_a_plan_error():
    """correct_sensor_skew would need a negative structural damping (15 kg, 5 Hz: Eq. 4.7 ~ 0.31 %)."""
    with pytest.raises(PlanError) as info:
        prepare("free_vibration", mass_kg=15.0, frequency_hz=5.0, damping_pct=0.2, initial_displacement_mm=5.0, correct_sensor_skew=True)
    assert info.value.field == "params.damping_pct"


def test_without_compensation_the_prediction_includes_the_motors_lag():
    """Eq. 4.7 wants the delays behind the target (section 4.1.2): uncompensated, the motors lag
    ~18 ms, cos(w 18 ms) = 0.94 at 3 Hz shrinks the skew's damping, and the prediction follows."""
    m = free_vibration(15.0, compensation="none")
    assert 17.0 < m["residual_delay_ms"] < 19.0
    assert m["damping_predicted_pct"] == pytest.approx(0.2 + eq_4_7_pct(3.0, 15.0, residual_ms=m["residual_delay_ms"]), abs=1e-9)
    assert abs(m["damping_measured_pct"] - m["damping_predicted_pct"]) <= 0.005, m
    assert m["damping_predicted_pct"] < 0.2 + 0.97 * eq_4_7_pct(3.0, 15.0)  # visibly below the zero-lag prediction



def test_the_controllers_skew_correction_and_the_target_lowering_are_not_both_allowed():
    from rtahs.config import ControllerConfig
    from rtahs.procedures.registry import get_procedure

    procedure = get_procedure("free_vibration")
    params = procedure.Params(mass_kg=15.0, correct_sensor_skew=True)
    controller = ControllerConfig.model_validate({"skew_correction": {"enabled": True, "skew_ms": 1.0}})
    with pytest.raises(PlanError, match="corrected twice"):
        procedure.prepare(params, DEFAULT, controller)


def test_with_the_skew_corrected_eq_4_7_predicts_no_added_damping():
    """The controller delays the accelerometer by the skew: Eq. 4.7 then sees equal delays."""
    from rtahs.config import ControllerConfig
    from rtahs.procedures.free_vibration import predicted_damping_pct
    from rtahs.procedures.registry import get_procedure

    procedure = get_procedure("free_vibration")
    controller = ControllerConfig.model_validate({"skew_correction": {"enabled": True, "skew_ms": 1.0}})
    plan = procedure.prepare(procedure.Params(mass_kg=15.0), DEFAULT, controller)
    assert plan.metadata["accelerometer_delay_s"] == pytest.approx(plan.metadata["load_cell_delay_s"]) == pytest.approx(2e-3)
    assert predicted_damping_pct(0.2, 3.0, 15.0, 0.0, plan.metadata) == pytest.approx(0.2, abs=1e-12)
