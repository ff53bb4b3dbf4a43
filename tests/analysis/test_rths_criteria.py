"""J1-J9 of the vRTHS benchmark on signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from rtahs.analysis.rths_criteria import MAX_LAG_SAMPLES, SAMPLE_RATE_HZ, criteria, lag_samples, peak_error_pct, rms_error_pct

T_S = np.arange(int(4 * SAMPLE_RATE_HZ)) / SAMPLE_RATE_HZ
DESIRED = np.sin(2 * np.pi * 1.3 * T_S) + 0.4 * np.sin(2 * np.pi * 3.7 * T_S + 0.3)


def _delayed(signal: np.ndarray, k: int) -> np.ndarray:
    return np.concatenate([np.zeros(k), signal[: signal.size - k]])


@pytest.mark.parametrize("k", [0, 1, 19, MAX_LAG_SAMPLES])
def test_a_pure_delay_of_k_samples_gives_j1_of_k_samples(k: int) -> None:
    floors = np.column_stack([DESIRED] * 3)
    assert criteria(_delayed(DESIRED, k), DESIRED, floors, floors)["J1"] == pytest.approx(1e3 * k / SAMPLE_RATE_HZ, abs=1e-12)


def test_a_longer_delay_saturates_and_a_lead_reads_zero() -> None:
    assert lag_samples(_delayed(DESIRED, 80), DESIRED) == MAX_LAG_SAMPLES
    assert lag_samples(DESIRED[5:], DESIRED[:-5]) == 0


def test_a_gain_error_gives_j2_and_j3_of_the_error() -> None:
    assert rms_error_pct(1.1 * DESIRED, DESIRED) == pytest.approx(10.0, rel=1e-12)
    assert peak_error_pct(0.95 * DESIRED, DESIRED) == pytest.approx(5.0, rel=1e-12)


def test_a_small_delay_of_a_sine_gives_the_phase_error() -> None:
    """x_m = sin(w (t - tau)): |x_m - y| = 2 |sin(w tau / 2)| of the amplitude, std and peak alike."""
    w, k = 2 * np.pi * 2.0, 8
    desired = np.sin(w * T_S)
    expected = 100 * 2 * np.sin(w * k / SAMPLE_RATE_HZ / 2)
    assert rms_error_pct(np.sin(w * (T_S - k / SAMPLE_RATE_HZ)), desired) == pytest.approx(expected, rel=1e-3)


def test_j4_to_j9_compare_the_hybrid_with_the_reference() -> None:
    reference = np.column_stack([DESIRED, 2 * DESIRED, 3 * DESIRED])
    hybrid = reference * np.array([1.0, 1.2, 0.7])
    j = criteria(1.05 * DESIRED, DESIRED, hybrid, reference)
    assert (j["J4"], j["J5"]) == (pytest.approx(5.0), pytest.approx(5.0))
    assert (j["J6"], j["J7"], j["J8"], j["J9"]) == (pytest.approx(20.0), pytest.approx(30.0), pytest.approx(20.0), pytest.approx(30.0))
