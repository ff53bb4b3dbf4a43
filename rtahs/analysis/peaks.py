"""Peaks of a record: ``scipy.signal.find_peaks(x, height=..., distance=...)`` in numpy alone.

The free-vibration analysis needs only these two of find_peaks's conditions, and importing
``scipy.signal`` costs ~0.5 s in every process that analyses a run (the rest of the analysis
needs numpy and ``scipy.linalg``, which the rig has imported already). The result is find_peaks's,
index for index (``tests/analysis/test_peaks.py`` compares the two on plateaus, ties, noise and
decays).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["find_peaks"]


def _local_maxima(x: NDArray[np.float64]) -> NDArray[np.intp]:
    """Every local maximum of ``x``: a sample, or a run of equal samples (a plateau), with a
    smaller sample on either side; a plateau's index is its middle one, rounded down. The
    first and last samples are never maxima; NaN compares false, as in scipy's loop."""
    step = np.diff(x)
    changes = np.flatnonzero(step != 0)  # where x changes (NaN counts as a change): plateaus collapse
    rising = step[changes[:-1]] > 0
    falling = step[changes[1:]] < 0
    at = np.flatnonzero(rising & falling)  # a rise into a (plateau of) sample(s), then a fall
    left = changes[at] + 1  # the plateau's first sample
    right = changes[at + 1]  # its last one
    return (left + right) // 2


def _apart(peaks: NDArray[np.intp], priority: NDArray[np.float64], distance: float) -> NDArray[np.bool_]:
    """Which of ``peaks`` (ascending) to keep so that kept ones are at least ``distance`` samples
    apart: from the highest ``priority`` down (ties in ``np.argsort``'s order, as scipy's), each
    peak not yet removed removes every peak closer than ``distance`` to it."""
    reach = math.ceil(distance)
    keep = np.ones(peaks.size, dtype=bool)
    first = np.searchsorted(peaks, peaks - reach + 1, side="left")  # the nearest peak within reach on the left
    end = np.searchsorted(peaks, peaks + reach, side="left")  # one past the farthest within reach on the right
    crowded = (first < np.arange(peaks.size)) | (end > np.arange(peaks.size) + 1)  # a peak alone in its reach removes nothing
    for j in np.argsort(priority)[::-1]:
        if keep[j] and crowded[j]:
            keep[first[j] : j] = False
            keep[j + 1 : end[j]] = False
    return keep


def find_peaks(x: ArrayLike, height: float | None = None, distance: float | None = None) -> NDArray[np.intp]:
    """Indices of the peaks of the 1-D record ``x`` (computed in float64): every local maximum
    (``_local_maxima``) whose value is at least ``height``, then thinned to peaks at least
    ``distance`` (>= 1) samples apart, the higher kept (``_apart``): the ``peaks`` that
    ``scipy.signal.find_peaks(x, height=height, distance=distance)`` returns."""
    record = np.ascontiguousarray(x, dtype=np.float64)
    if record.ndim != 1:
        raise ValueError(f"x must be a 1-D record, got {record.ndim} dimensions")
    if distance is not None and not distance >= 1:
        raise ValueError(f"distance must be at least 1 sample, got {distance}")
    peaks = _local_maxima(record)
    if height is not None:
        peaks = peaks[record[peaks] >= height]
    if distance is not None:
        peaks = peaks[_apart(peaks, record[peaks], distance)]
    return peaks
