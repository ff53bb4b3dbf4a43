"""Force coefficients (Eq. 3.3), Scruton number (Eq. 4.9 with the mass) and the V-A curve."""

import numpy as np
import pytest

from rtahs.analysis import force_coefficients, scruton_number, va_curve


def test_force_coefficients_hand_values():
    # q = 0.5 * 1.225 * 10^2 = 61.25 Pa; B = 0.3 m, span 1.0 m: q B = 18.375 N/m, q B^2 = 5.5125 N
    cd, cl, cm = force_coefficients(3.675, -1.8375, 0.55125, 10.0, 0.3, 1.0)
    assert (cd, cl, cm) == pytest.approx((0.2, -0.1, 0.1), rel=1e-12)


def test_force_coefficients_divide_by_span():
    # the same per-unit-length forces on a model twice as long give the same coefficients
    one = force_coefficients(3.675, -1.8375, 0.55125, 10.0, 0.3, 1.0)
    two = force_coefficients(2 * 3.675, 2 * -1.8375, 2 * 0.55125, 10.0, 0.3, 2.0)
    assert two == pytest.approx(one, rel=1e-12)


def test_force_coefficients_drag_on_width_not_depth():
    # Eq. 3.3 divides drag by B (0.3 m), not D (0.06 m): C_D(B) = C_D(D) * D / B
    cd, _, _ = force_coefficients(1.0, 0.0, 0.0, 5.0, 0.3, 0.9)
    assert cd == pytest.approx(1.0 / 0.9 / (0.5 * 1.225 * 25.0 * 0.3))


def test_force_coefficients_air_density_and_arrays():
    cd, cl, cm = force_coefficients(np.array([1.0, 4.0]), np.array([0.0, 0.0]), np.array([0.1, 0.4]),
                                    np.array([5.0, 10.0]), 0.3, 1.0, air_density=1.2)
    assert isinstance(cd, np.ndarray) and cd.shape == (2,)
    # four times the force at twice the speed: the same coefficient
    assert cd[0] == pytest.approx(cd[1]) == pytest.approx(1.0 / (0.5 * 1.2 * 25.0 * 0.3))
    assert cm[0] == pytest.approx(0.1 / (0.5 * 1.2 * 25.0 * 0.09))
    np.testing.assert_array_equal(cl, [0.0, 0.0])


def test_force_coefficients_reject_zero_wind():
    with pytest.raises(ValueError, match="wind_speed_m_s"):
        force_coefficients(1.0, 1.0, 1.0, 0.0, 0.3, 1.0)


@pytest.mark.parametrize(("damping_ratio", "thesis_sc"), [(0.012, 68), (0.0225, 128), (0.0375, 214)])
def test_scruton_reproduces_table_4_2(damping_ratio, thesis_sc):
    # m / (rho B D) = 906 (DESIGN.md section 5): with rho = 1.225, B = 0.3, D = 0.06, m = 19.98 kg/m
    m = 906 * 1.225 * 0.3 * 0.06
    sc = scruton_number(m, damping_ratio, 1.225, 0.3, 0.06)
    assert sc == pytest.approx(2 * np.pi * 906 * damping_ratio, rel=1e-12)
    # 906 is itself rounded (Table 4.2's three values imply 902-908), hence 0.6 rather than 0.5
    assert sc == pytest.approx(thesis_sc, abs=0.6)


def test_scruton_hand_value():
    # 2 pi * 10 kg/m * 0.01 / (1.2 * 0.5 * 0.1) = 0.6283 / 0.06 = 10.472
    assert scruton_number(10.0, 0.01, 1.2, 0.5, 0.1) == pytest.approx(10.47198, abs=1e-5)


def test_va_curve_triangle():
    u = np.array([1.0, 1.5, 2.0, 2.5, 3.0])
    a = np.array([0.0, 5.0, 10.0, 5.0, 0.0])  # peak 10 mm at 2.0 m/s; 20 % = 2 mm
    curve = va_curve(u, a)
    assert curve.peak_amplitude == 10.0
    assert curve.wind_speed_at_peak_m_s == 2.0
    # crossing of 2 mm between (1.0, 0) and (1.5, 5): 1.0 + 0.5 * 2 / 5 = 1.2
    assert curve.lock_in_lower_m_s == pytest.approx(1.2)
    assert curve.lock_in_upper_m_s == pytest.approx(2.8)
    assert curve.lock_in_closed
    half = va_curve(u, a, threshold_fraction=0.5)
    assert (half.lock_in_lower_m_s, half.lock_in_upper_m_s) == pytest.approx((1.5, 2.5))


def test_va_curve_unsorted_and_repeated_speeds():
    u = np.array([2.5, 1.0, 2.0, 1.5, 3.0, 2.0])
    a = np.array([4.0, 0.5, 12.0, 6.0, 1.0, 8.0])  # 2.0 m/s averages to 10
    curve = va_curve(u, a)
    assert curve.peak_amplitude == pytest.approx(10.0)
    assert curve.wind_speed_at_peak_m_s == 2.0
    assert curve.lock_in_lower_m_s == pytest.approx(1.0 + 0.5 * (2.0 - 0.5) / (6.0 - 0.5))
    assert curve.lock_in_upper_m_s == pytest.approx(2.5 + 0.5 * (4.0 - 2.0) / (4.0 - 1.0))


def test_va_curve_secondary_hump_beyond_a_gap_is_not_lock_in():
    u = np.arange(1.0, 4.01, 0.25)
    a = np.array([0, 1, 6, 10, 6, 1, 0, 0, 0, 3, 3, 0, 0], dtype=float)
    curve = va_curve(u, a)
    assert curve.lock_in_upper_m_s < 2.5


def test_va_curve_open_range_is_flagged():
    curve = va_curve([1.0, 2.0, 3.0], [5.0, 10.0, 9.0])
    assert not curve.lock_in_closed
    assert curve.lock_in_lower_m_s == 1.0
    assert curve.lock_in_upper_m_s == 3.0


def test_va_curve_rejects_bad_input():
    with pytest.raises(ValueError, match="never positive"):
        va_curve([1.0, 2.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="equal length"):
        va_curve([1.0, 2.0], [1.0])
