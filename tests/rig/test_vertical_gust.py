"""The tunnel's vertical turbulence (rig.tunnel.vertical_turbulence) and its buffeting load.

Oracles: the spectrum the gust is built to have (``rtahs.analysis.buffeting``: the fitted von
Karman spectrum through the fitted Sears admittance), the thin aerofoil's lift at the quarter
chord (moment = lift x B/4), and the same numbers whatever the blocks a run draws them in.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch

from rtahs.analysis import buffeting as b
from rtahs.config import RigConfig, SpecimenConfig, TunnelConfig, VerticalTurbulenceConfig
from rtahs.rig.tunnel import Tunnel, VerticalGust, WindLoadStream

DT_S = 0.002


def test_the_gust_has_its_spectrum_and_the_same_numbers_in_any_blocks():
    speed, sigma_w, length, half_chord = 10.0, 0.5, 0.2, 0.15
    whole = VerticalGust(speed, sigma_w, length, half_chord, DT_S, np.random.default_rng(3)).next(400_000)
    pieces = VerticalGust(speed, sigma_w, length, half_chord, DT_S, np.random.default_rng(3))
    assert np.array_equal(np.concatenate([pieces.next(7), pieces.next(0), pieces.next(399_993)]), whole)
    f, measured = welch(whole, fs=1 / DT_S, nperseg=4096)
    built = b.von_karman_fitted(f, speed, sigma_w, length) * np.abs(b.sears_fitted(np.pi * f * 2 * half_chord / speed)) ** 2
    band = (f > 0.5) & (f < 100)
    assert np.mean(measured[band] / built[band]) == pytest.approx(1.0, abs=0.01)  # 2 % per-bin scatter over ~800 bins
    assert np.var(whole) == pytest.approx(np.trapezoid(built, f), rel=0.03)  # stationary from the first tick: no start-up


def test_the_buffeting_moment_is_the_lift_at_the_quarter_chord():
    tunnel = TunnelConfig(wind_speed_m_s=10.0, turbulence_intensity=0.0, vertical_turbulence=VerticalTurbulenceConfig(intensity=0.02),
                          coefficients={"attack_angle_deg": [-6, 0, 6], "cd": [0, 0, 0], "cl": [0, 0, 0], "cm": [0, 0, 0]},
                          viv={"enabled": False, "shedding_lift_coefficient": 0.0})
    specimen = SpecimenConfig()
    load = WindLoadStream(Tunnel(tunnel, specimen), 5000, DT_S, np.random.default_rng(1)).next(5000)
    assert np.all(load[:, 0] == 0.0) and np.std(load[:, 1]) > 0.0
    assert load[:, 2] == pytest.approx(load[:, 1] * specimen.width_m / 4, rel=1e-12)


def test_off_by_default_the_wind_load_and_the_run_inputs_are_as_before():
    """Without vertical turbulence the stream draws exactly as before (the other loads' numbers
    unchanged) and the rig's inputs do not name it (run ids unchanged)."""
    tunnel = TunnelConfig(wind_speed_m_s=5.0)
    specimen = SpecimenConfig()
    plain = WindLoadStream(Tunnel(tunnel, specimen), 3000, DT_S, np.random.default_rng(9)).next(3000)
    gusty = TunnelConfig(wind_speed_m_s=5.0, vertical_turbulence=VerticalTurbulenceConfig(intensity=0.01))
    with_gust = WindLoadStream(Tunnel(gusty, specimen), 3000, DT_S, np.random.default_rng(9)).next(3000)
    assert np.array_equal(plain[:, 0], with_gust[:, 0])  # drag: the along-wind gust's draws are untouched
    assert not np.array_equal(plain[:, 1], with_gust[:, 1])
    assert "vertical_turbulence" not in RigConfig().model_dump()["tunnel"]
