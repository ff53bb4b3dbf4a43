"""Sine fit at a known frequency, and the delay and gain between two sines (thesis Fig 3.6)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["SineFit", "fit_sine", "delay_and_ratio"]


@dataclass(frozen=True)
class SineFit:
    """``x(t) ~ amplitude * sin(2 pi f t + phase_rad) + offset``.

    ``amplitude`` >= 0 and ``offset`` in the unit of x; ``phase_rad`` [rad] in (-pi, pi].
    """

    amplitude: float
    phase_rad: float
    offset: float


FIT_CHUNK_SAMPLES = 2**17  # a longer record is fitted chunk by chunk (fit_sine): bounded memory


def fit_sine(t_s: ArrayLike, x: ArrayLike, frequency_hz: float) -> SineFit:
    """Least-squares fit of ``a sin(wt) + b cos(wt) + c`` to ``x`` at the known ``frequency_hz``.

    Inputs: sample times ``t_s`` [s] (any spacing), samples ``x`` (any unit; float32 widened
    exactly), ``frequency_hz`` > 0.
    Output: amplitude ``hypot(a, b)``, phase ``atan2(b, a)`` [rad] and offset ``c``.
    Exact (to rounding) for a noise-free sine at that frequency.
    Method: ``scipy.linalg.lstsq`` on the design matrix; a record longer than
    ``FIT_CHUNK_SAMPLES`` is fitted from the R factor of its rows' QR, accumulated chunk by chunk
    (``_fit_by_chunks``): the same least-squares solution, in memory that does not grow with it.
    Raises ValueError for mismatched lengths, fewer than 3 samples or a non-positive frequency.
    """
    t, y = np.asarray(t_s), np.asarray(x)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"t_s and x must be 1-D and equal in length: {t.shape} vs {y.shape}")
    if t.size < 3:
        raise ValueError(f"need at least 3 samples to fit a sine, got {t.size}")
    if not frequency_hz > 0:
        raise ValueError(f"frequency_hz must be positive, got {frequency_hz}")
    from scipy import linalg  # here, not at the top: listing or planning procedures needs no scipy

    if t.size > FIT_CHUNK_SAMPLES:
        a, b, c = _fit_by_chunks(t, y, frequency_hz)
    else:
        (a, b, c), *_ = linalg.lstsq(_design(np.asarray(t, dtype=float), frequency_hz), np.asarray(y, dtype=float))
    return SineFit(amplitude=float(np.hypot(a, b)), phase_rad=float(np.arctan2(b, a)), offset=float(c))


def _design(t: np.ndarray, frequency_hz: float) -> np.ndarray:
    """The fit's columns at times ``t`` [s]: sin(wt), cos(wt), 1."""
    wt = 2.0 * np.pi * frequency_hz * t
    return np.column_stack([np.sin(wt), np.cos(wt), np.ones_like(wt)])


def _fit_by_chunks(t: np.ndarray, y: np.ndarray, frequency_hz: float) -> np.ndarray:
    """``(a, b, c)`` of ``fit_sine`` by a running QR (tall-skinny QR): the 4 x 4 R factor of the
    rows ``[design | y]`` seen so far, stacked on each next chunk's rows and factored again, is the
    R of all the rows; its first three columns and the last solve the least-squares problem."""
    r = np.empty((0, 4))
    for start in range(0, t.size, FIT_CHUNK_SAMPLES):
        part = slice(start, start + FIT_CHUNK_SAMPLES)
        rows = np.column_stack([_design(np.asarray(t[part], dtype=float), frequency_hz), np.asarray(y[part], dtype=float)])
        r = np.linalg.qr(np.vstack([r, rows]), mode="r")
    from scipy import linalg  # see fit_sine

    return linalg.solve_triangular(r[:3, :3], r[:3, 3])


def delay_and_ratio(
    t_s: ArrayLike, target: ArrayLike, measured: ArrayLike, frequency_hz: float
) -> tuple[float, float]:
    """Delay [ms] and magnitude ratio [-] of ``measured`` relative to ``target`` at ``frequency_hz``.

    Both records are fitted with :func:`fit_sine` at the same known frequency [Hz] on the same
    times ``t_s`` [s]. ``delay_ms = (phase_t - phase_m) / (2 pi f) * 1000``, positive when the
    measured sine lags the target, wrapped to (-T/2, T/2] with T = 1/f (a delay is only known
    modulo one period). ``magnitude_ratio = A_m / A_t``.
    Raises ValueError if the target has no component at ``frequency_hz``.
    """
    fit_t = fit_sine(t_s, target, frequency_hz)
    fit_m = fit_sine(t_s, measured, frequency_hz)
    if fit_t.amplitude == 0.0:
        raise ValueError(f"target has no sine component at {frequency_hz} Hz: the ratio is undefined")
    lag_rad = fit_t.phase_rad - fit_m.phase_rad
    lag_rad = np.pi - np.mod(np.pi - lag_rad, 2.0 * np.pi)  # wrap to (-pi, pi]
    delay_ms = float(lag_rad / (2.0 * np.pi * frequency_hz) * 1000.0)
    return delay_ms, fit_m.amplitude / fit_t.amplitude
