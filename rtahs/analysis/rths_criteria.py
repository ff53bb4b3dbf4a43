"""The vRTHS benchmark's evaluation criteria J1-J9 (Silva, Dyke et al., MSSP 135 (2020) 106381).

As the benchmark package's evaluation script computes them, from sampled signals at 4096 Hz:

* J1 = the lag k in 0 .. ``MAX_LAG_SAMPLES`` (49) samples that maximises the correlation
  coefficient of the desired displacement y[n] with the measured one x_m[n + k] over their
  overlap, in ms (k/4096 s):
  at most 11.96 ms; a larger delay saturates there, a lead reads 0;
* J2 = 100 std(x_m - y)/std(y), J3 = 100 max|x_m - y|/max|y| (tracking);
* J4, J5: the same with the reference (all-numerical) first floor in place of y (the hybrid
  simulation's accuracy);
* J6, J7: J2-style errors of floors 2 and 3, hybrid against reference; J8, J9: their peak
  errors (J3-style). The paper's equations number J5-J7 differently; its Table 3 follows the code.

Pure functions of numpy arrays: no rtahs import.
"""

from __future__ import annotations

import numpy as np

SAMPLE_RATE_HZ = 4096.0
MAX_LAG_SAMPLES = 49
CRITERIA = ("J1", "J2", "J3", "J4", "J5", "J6", "J7", "J8", "J9")


def lag_samples(measured: np.ndarray, desired: np.ndarray, max_lag: int = MAX_LAG_SAMPLES) -> int:
    """The lag 0 .. ``max_lag`` (samples) of ``measured`` behind ``desired`` with the largest
    correlation coefficient of desired[n] and measured[n + k] over their overlap (the first of
    equal maxima). Normalised per lag: a raw sum over fewer terms would favour short lags."""
    measured, desired = np.asarray(measured, dtype=float), np.asarray(desired, dtype=float)
    n = min(measured.size, desired.size)
    correlation = [float(np.corrcoef(desired[: n - k], measured[k:n])[0, 1]) for k in range(max_lag + 1)]
    return int(np.argmax(correlation))


def rms_error_pct(actual: np.ndarray, reference: np.ndarray) -> float:
    """100 std(actual - reference)/std(reference) [%] (J2, J4, J6, J7)."""
    actual, reference = np.asarray(actual, dtype=float), np.asarray(reference, dtype=float)
    return float(100.0 * np.std(actual - reference) / np.std(reference))


def peak_error_pct(actual: np.ndarray, reference: np.ndarray) -> float:
    """100 max|actual - reference|/max|reference| [%] (J3, J5, J8, J9)."""
    actual, reference = np.asarray(actual, dtype=float), np.asarray(reference, dtype=float)
    return float(100.0 * np.max(np.abs(actual - reference)) / np.max(np.abs(reference)))


def criteria(measured: np.ndarray, desired: np.ndarray, hybrid_floors: np.ndarray, reference_floors: np.ndarray,
             sample_rate_hz: float = SAMPLE_RATE_HZ) -> dict[str, float]:
    """J1 [ms] and J2-J9 [%] of a run (module docstring).

    ``measured``: x_m, the measured first-floor displacement; ``desired``: y, the numerical
    substructure's first floor (the controller's target); ``hybrid_floors`` and
    ``reference_floors``: (samples x 3) the hybrid's and the all-numerical frame's floors. All
    sampled at ``sample_rate_hz`` over the same ticks.
    """
    hybrid_floors, reference_floors = np.asarray(hybrid_floors, dtype=float), np.asarray(reference_floors, dtype=float)
    return {
        "J1": 1e3 * lag_samples(measured, desired) / sample_rate_hz,
        "J2": rms_error_pct(measured, desired),
        "J3": peak_error_pct(measured, desired),
        "J4": rms_error_pct(measured, reference_floors[:, 0]),
        "J5": peak_error_pct(measured, reference_floors[:, 0]),
        "J6": rms_error_pct(hybrid_floors[:, 1], reference_floors[:, 1]),
        "J7": rms_error_pct(hybrid_floors[:, 2], reference_floors[:, 2]),
        "J8": peak_error_pct(hybrid_floors[:, 1], reference_floors[:, 1]),
        "J9": peak_error_pct(hybrid_floors[:, 2], reference_floors[:, 2]),
    }
