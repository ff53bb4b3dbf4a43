"""How closely results made on another machine must match the golden recordings, and why.

Byte identity is promised on one machine only (``--jobs 1`` = ``--jobs 2``, resume = uninterrupted,
``rtahs replay --check``). The golden recordings in ``tests/data/recordings`` were made on one CPU
and are checked on every other, so they are compared with the tolerances below. Each is stated
with what it allows and what it was measured to need (``docs/architecture.md``, "What is
bit-identical across machines"):

* ``ANALYSIS_RTOL`` -- a metric or table value computed *from the same stored file*: only the
  float64 arithmetic differs between machines (OpenBLAS picks its kernels by CPU, numpy its SIMD
  loops). Measured: at most 6e-13 relative, between an AMD EPYC and the CPU that made the files, and
  across ``OPENBLAS_CORETYPE`` = Haswell, Sandybridge, Prescott. 1e-9 leaves three orders of margin
  and is still 1e7 times finer than a 1 % change.
* ``SERIES_FLOAT32_ULPS`` -- a time series *simulated again*: the rig's float64 state differs in
  its last bits (its exact discretisation is a matrix exponential computed through BLAS), so a
  reading rounded to float32 can land one float32 step away. Each channel may differ by at most
  this many float32 spacings of the channel's largest |value| (so a near-zero sample's own last bit
  does not count more than a peak's). Measured: one sample of one channel one step apart in a whole
  recording, 8e-14 of the channel's peak. A 1 % compensator-gain change moves the commands by
  ~1e5 such spacings.
* ``REGENERATED_RTOL`` -- a metric computed from a time series simulated again: its input may
  differ by the series tolerance (4 float32 spacings, 2.4e-7 of the peak), so the metric may move
  by about as much. Measured: at most 6e-13. 1e-6 is still 1e4 times finer than a 1 % change.
* ``ABS_FLOOR`` -- an absolute floor, in each value's own unit, for values that are zero in exact
  arithmetic (a phase error of 1e-17 one day, 3e-17 the next); every metric compared is O(1e-4) or
  more where it is not zero.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

ANALYSIS_RTOL = 1e-9
REGENERATED_RTOL = 1e-6
SERIES_FLOAT32_ULPS = 4
ABS_FLOOR = 1e-12


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def values_close(stored: Any, now: Any, rtol: float) -> bool:
    """``stored`` and ``now`` equal, numbers within ``rtol`` (relative) or ``ABS_FLOOR`` (absolute),
    recursively through lists and mappings; None (a stored NaN) equals only None."""
    if _is_number(stored) and _is_number(now):
        return math.isclose(stored, now, rel_tol=rtol, abs_tol=ABS_FLOOR)
    if isinstance(stored, list) and isinstance(now, list):
        return len(stored) == len(now) and all(values_close(a, b, rtol) for a, b in zip(stored, now))
    if isinstance(stored, dict) and isinstance(now, dict):
        return stored.keys() == now.keys() and all(values_close(stored[k], now[k], rtol) for k in stored)
    return stored == now


def changed_fields(stored: dict[str, Any], now: dict[str, Any], rtol: float) -> list[str]:
    """``key: stored X, now Y`` for each key of two flat mappings whose values are not close."""
    absent = "<absent>"
    return [f"{key}: stored {stored.get(key, absent)!r}, now {now.get(key, absent)!r}"
            for key in dict.fromkeys([*stored, *now])
            if key not in stored or key not in now or not values_close(stored[key], now[key], rtol)]


def table_changes(stored: pd.DataFrame, now: pd.DataFrame, rtol: float) -> list[str]:
    """What differs between two tables read from CSV: columns and rows exactly, numeric cells
    within ``rtol`` / ``ABS_FLOOR``, other cells exactly."""
    if list(stored.columns) != list(now.columns) or len(stored) != len(now):
        return [f"shape: stored {list(stored.columns)} x {len(stored)}, now {list(now.columns)} x {len(now)}"]
    changes = []
    for column in stored.columns:
        a, b = stored[column], now[column]
        if pd.api.types.is_numeric_dtype(a) and pd.api.types.is_numeric_dtype(b):
            far = ~np.isclose(a.to_numpy(float), b.to_numpy(float), rtol=rtol, atol=ABS_FLOOR, equal_nan=True)
        else:
            far = (a.astype(str) != b.astype(str)).to_numpy()
        if far.any():
            row = int(np.flatnonzero(far)[0])
            changes.append(f"{column} from row {row}: stored {a.iloc[row]!r}, now {b.iloc[row]!r}")
    return changes


def series_tolerance(stored: np.ndarray) -> float:
    """The largest difference allowed from the stored float32 channel ``stored``:
    ``SERIES_FLOAT32_ULPS`` float32 spacings of its largest finite |value| (0 for an all-zero channel)."""
    finite = np.abs(stored[np.isfinite(stored)])
    peak = np.float32(finite.max()) if finite.size else np.float32(0.0)
    return SERIES_FLOAT32_ULPS * float(np.spacing(peak)) if peak > 0 else 0.0


def series_change(name: str, stored: np.ndarray, now: np.ndarray) -> str | None:
    """Why channel ``name`` simulated again (``now``) is not within tolerance of ``stored``, or None.

    Both must have the same length and NaN at the same ticks; elsewhere every sample must lie within
    ``series_tolerance(stored)``.
    """
    if stored.size != now.size:
        return f"{name}: {stored.size} ticks stored, {now.size} now"
    a, b = stored.astype(np.float64), now.astype(np.float64)
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    if (nan_a != nan_b).any():
        tick = int(np.flatnonzero(nan_a != nan_b)[0])
        return f"{name}: NaN at tick {tick} in only one of stored {a[tick]:.9g} and now {b[tick]:.9g}"
    difference = np.where(nan_a, 0.0, np.abs(a - b))
    allowed = series_tolerance(stored)
    if (difference > allowed).any():
        tick = int(np.argmax(difference))
        return (f"{name}: largest difference {difference[tick]:.3g} at tick {tick} (stored {a[tick]:.9g}, now {b[tick]:.9g}) "
                f"beyond {SERIES_FLOAT32_ULPS} float32 spacings of its peak ({allowed:.3g})")
    return None
