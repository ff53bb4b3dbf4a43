"""Normalised root-mean-square tracking error (thesis Eq. 3.2, Table 3.1)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["nrms_pct", "pure_delay_nrms"]


NRMS_CHUNK_SAMPLES = 2**17  # samples widened and summed at a time: a long record's NRMS in bounded memory


def nrms_pct(target: ArrayLike, measured: ArrayLike) -> float:
    """NRMS of ``measured`` against ``target`` in percent, normalised by the target.

    Inputs: equal-length 1-D records in the same unit (e.g. m), sample by sample (float32 records
    are widened to float64 exactly, ``NRMS_CHUNK_SAMPLES`` at a time: the sums of a longer record
    are the sums of its chunks' sums, to their rounding, in memory that does not grow with it).
    Output: ``100 * sqrt(sum((x_t - x_m)^2) / sum(x_t^2))`` [%]; 0 for identical records.
    Raises ValueError for mismatched lengths, empty or non-finite input, or an all-zero target.
    """
    target_all, measured_all = np.asarray(target), np.asarray(measured)
    if target_all.shape != measured_all.shape:
        raise ValueError(f"target and measured differ in shape: {target_all.shape} vs {measured_all.shape}")
    if target_all.size == 0:
        raise ValueError("target and measured are empty")
    denominator = error = 0.0
    for start in range(0, target_all.size, NRMS_CHUNK_SAMPLES):
        xt = np.asarray(target_all[start : start + NRMS_CHUNK_SAMPLES], dtype=float)
        xm = np.asarray(measured_all[start : start + NRMS_CHUNK_SAMPLES], dtype=float)
        if not (np.all(np.isfinite(xt)) and np.all(np.isfinite(xm))):
            raise ValueError("target and measured must be finite (no NaN or inf)")
        denominator += float(np.sum(xt**2))
        error += float(np.sum((xt - xm) ** 2))
    if denominator == 0.0:
        raise ValueError("target is zero everywhere: NRMS (normalised by the target) is undefined")
    return 100.0 * float(np.sqrt(error / denominator))  # Eq. 3.2


def pure_delay_nrms(frequency_hz: float, delay_s: float) -> float:
    """Analytic NRMS (as a fraction, not %) of a sine at ``frequency_hz`` [Hz] delayed by ``delay_s`` [s].

    ``sin(wt) - sin(w(t - tau)) = 2 sin(w tau / 2) cos(w (t - tau/2))``, so over whole periods
    the ratio of RMS values is ``2 |sin(pi f tau)|`` (e.g. 0.114 at 1 Hz and 18.27 ms).
    """
    return 2.0 * abs(float(np.sin(np.pi * frequency_hz * delay_s)))
