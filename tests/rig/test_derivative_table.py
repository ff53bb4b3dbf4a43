"""The tunnel's self-excited forces from a user's flutter-derivative table
(``tunnel.self_excited.model: table``) and Roger's approximation of it.

Oracles: the flat plate's own derivatives (Theodorsen, closed form) written as a table, whose
p-k flutter speed the fit must reproduce within the fit's stated error; the fit's own frequency
response, which the time-domain forces must have; the conventional rig's identified damping
against the p-k analysis (0.2 points, the flutter test's criterion); and tables that must be
refused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from pydantic import ValidationError

from rtahs.analysis import flutter as fl
from rtahs.analysis.modal import era_modes
from rtahs.config import RigConfig, SelfExcitedConfig
from rtahs.rig.tunnel import Tunnel, self_excited_load

from .test_self_excited import CHORD_M, FLAT, SECTION, SPAN_M, _free_decay

REDUCED_VELOCITY = np.geomspace(2.0, 60.0, 40)  # the test section's flutter is at U/(fB) = 26


def _flat_plate_table() -> dict:
    columns = fl.flat_plate_derivatives(2 * np.pi / REDUCED_VELOCITY)
    return {"reduced_velocity": REDUCED_VELOCITY.tolist(), **{name: column.tolist() for name, column in zip(fl.DERIVATIVE_NAMES, columns)}}


def _table_rig(speed_m_s: float) -> RigConfig:
    return RigConfig.model_validate({"kind": "conventional", "tunnel": {
        "wind_speed_m_s": speed_m_s, "turbulence_intensity": 0.0, "coefficients": FLAT,
        "viv": {"enabled": False, "shedding_lift_coefficient": 0.0}, "self_excited": {"model": "table", "table": _flat_plate_table()}}})


def test_the_fit_of_the_flat_plate_table_reproduces_its_flutter_speed_within_the_fit_error():
    fit = fl.fit_roger(REDUCED_VELOCITY, fl.flat_plate_derivatives(2 * np.pi / REDUCED_VELOCITY), 3)
    assert fit.error < 0.02  # 1.6 % for this table and 3 lags
    speeds = np.linspace(0.5, 23.0, 46)
    exact, fitted = fl.flutter_point(SECTION, speeds), fl.flutter_point(SECTION, speeds, fit.derivatives)
    assert fitted.wind_speed_m_s == pytest.approx(exact.wind_speed_m_s, rel=fit.error)
    assert fitted.frequency_hz == pytest.approx(exact.frequency_hz, rel=fit.error)
    table = fl.table_derivatives(REDUCED_VELOCITY, fl.flat_plate_derivatives(2 * np.pi / REDUCED_VELOCITY))
    assert table(0.7) == pytest.approx(fl.flat_plate_derivatives(0.7), rel=1e-3)  # the interpolated table is the plate's


def test_the_time_domain_table_has_the_frequency_response_of_its_fit():
    """Driven harmonically, the compiled table forces settle to the fit's Q(iK) (Scanlan's form,
    heave made positive down), to the lags' hold error."""
    speed, frequency, dt = 10.0, 2.0, 1e-5
    config = _table_rig(speed)
    tunnel = Tunnel(config.tunnel, config.specimen)
    state, omega = tunnel.viv_state(), 2 * np.pi * frequency
    t = np.arange(round(3.0 / dt)) * dt
    h, a = 0.004 * np.sin(omega * t), 0.01 * np.cos(omega * t)
    forces = np.array([self_excited_load(state, speed, h[i], 0.004 * omega * np.cos(omega * t[i]), a[i],
                                         -0.01 * omega * np.sin(omega * t[i]), -omega**2 * h[i], -omega**2 * a[i], dt)
                       for i in range(t.size)])
    last = t >= 2.0
    basis = np.exp(1j * omega * t[last])
    lift, moment = (2 * np.mean(f[last] * basis.conj()) for f in forces.T)
    K = CHORD_M * omega / speed
    q = tunnel.roger_fit().transfer(K)[:, :, 0] @ np.array([(-0.004 / 1j) / CHORD_M, 0.01])  # [h/B, alpha], heave down
    pressure = 0.5 * 1.225 * speed**2 * CHORD_M
    assert lift / SPAN_M == pytest.approx(-pressure * q[0], rel=2e-3)
    assert moment / SPAN_M == pytest.approx(pressure * CHORD_M * q[1], rel=2e-3)


@pytest.mark.slow
@pytest.mark.parametrize("speed_m_s", [8.0, 12.0])
def test_below_flutter_the_table_gives_the_flat_plates_damping(speed_m_s, monkeypatch):
    import tests.rig.test_self_excited as plate

    monkeypatch.setattr(plate, "_rig_config", _table_rig)
    modes = era_modes(_free_decay(speed_m_s)[1000::5], 5 * plate.DT_S, 2)
    for mode, analytic in zip(modes, (track[0] for track in fl.pk_modes(SECTION, [speed_m_s]))):
        assert 100 * mode.damping_ratio == pytest.approx(100 * analytic.damping_ratio, abs=0.2)


def _table_error(table) -> str:
    with pytest.raises(ValidationError) as caught:
        SelfExcitedConfig.model_validate({"model": "table", "table": table})
    return str(caught.value)


def test_bad_tables_are_refused(tmp_path):
    good = _flat_plate_table()
    assert "increase strictly" in _table_error({**good, "reduced_velocity": good["reduced_velocity"][::-1]})
    assert "finite" in _table_error({**good, "H1": [math.nan, *good["H1"][1:]]})
    assert "A4" in _table_error({key: value for key, value in good.items() if key != "A4"})
    assert "one value per reduced velocity" in _table_error({**good, "H2": good["H2"][:-1]})
    assert "needs a table" in str(pytest.raises(ValidationError, SelfExcitedConfig, model="table").value)
    csv_file = tmp_path / "table.csv"
    csv_file.write_text("reduced_velocity,H1,H2,H3,H4,A1,A2,A3,A4\n" + "\n".join(
        ",".join(str(good[name][i]) for name in ("reduced_velocity", *fl.DERIVATIVE_NAMES)) for i in range(len(REDUCED_VELOCITY))))
    from_csv = SelfExcitedConfig.model_validate({"model": "table", "table": str(csv_file)}).table
    assert from_csv.H3 == pytest.approx(good["H3"]) and from_csv.reduced_velocity == pytest.approx(good["reduced_velocity"])
    yaml_file = tmp_path / "table.yaml"
    yaml_file.write_text(yaml.safe_dump(good))
    assert SelfExcitedConfig.model_validate({"model": "table", "table": str(yaml_file)}).table == from_csv
    csv_file.write_text("reduced_velocity,H1\n1,x\n")
    assert "must be a number" in _table_error(str(csv_file))
    assert "cannot read" in _table_error(str(tmp_path / "missing.csv"))
    assert ".csv or .yaml" in _table_error(str(tmp_path))


@pytest.mark.slow
def test_the_time_domain_flutter_speed_of_the_table_is_the_flat_plates(monkeypatch):
    """The flat plate's derivatives as a table, on the conventional rig: the pitch-like damping
    crosses zero within 3 % of the flat plate's p-k flutter speed, as the flat-plate model's does."""
    import tests.rig.test_self_excited as plate

    monkeypatch.setattr(plate, "_rig_config", _table_rig)
    point = fl.flutter_point(SECTION, np.linspace(0.5, 23.0, 46))
    below, above = (era_modes(_free_decay(u)[1000::5], 5 * plate.DT_S, 2) for u in (0.97 * point.wind_speed_m_s,
                                                                                  1.03 * point.wind_speed_m_s))
    assert below[1].damping_ratio > 0 > above[1].damping_ratio
    assert above[1].frequency_hz == pytest.approx(point.frequency_hz, rel=0.03)


def test_a_campaign_with_a_bad_table_file_is_one_line_and_exit_2(tmp_path):
    from typer.testing import CliRunner

    from rtahs.cli import app

    table = tmp_path / "deck.yaml"
    table.write_text(yaml.safe_dump({**_flat_plate_table(), "A3": [math.inf] * len(REDUCED_VELOCITY)}))
    campaign = tmp_path / "deck_flutter.yaml"
    campaign.write_text(f"name: deck\nseed: 1\nrig:\n  tunnel:\n    self_excited: {{model: table, table: {table}}}\n"
                        "steps:\n  - name: f\n    procedure: flutter\n    params: {wind_speed_m_s: 8.0}\n")
    result = CliRunner().invoke(app, ["validate", str(campaign)])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "rig.tunnel.self_excited.table" in lines[0] and "A3" in lines[0], result.output
