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


def fit_sine(t_s: ArrayLike, x: ArrayLike, frequency_hz: float) -> SineFit:
    """Least-squares fit of ``a sin(wt) + b cos(wt) + c`` to ``x`` at the known ``frequency_hz``.

    Inputs: sample times ``t_s`` [s] (any spacing), samples ``x`` (any unit), ``frequency_hz`` > 0.
    Output: amplitude ``hypot(a, b)``, phase ``atan2(b, a)`` [rad] and offset ``c``.
    Exact (to rounding) for a noise-free sine at that frequency.
    Raises ValueError for mismatched lengths, fewer than 3 samples or a non-positive frequency.
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(x, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"t_s and x must be 1-D and equal in length: {t.shape} vs {y.shape}")
    if t.size < 3:
        raise ValueError(f"need at least 3 samples to fit a sine, got {t.size}")
    if not frequency_hz > 0:
        raise ValueError(f"frequency_hz must be positive, got {frequency_hz}")
    wt = 2.0 * np.pi * frequency_hz * t
    design = np.column_stack([np.sin(wt), np.cos(wt), np.ones_like(wt)])
    from scipy import linalg  # here, not at the top: listing or planning procedures needs no scipy

    (a, b, c), *_ = linalg.lstsq(design, y)
    return SineFit(amplitude=float(np.hypot(a, b)), phase_rad=float(np.arctan2(b, a)), offset=float(c))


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
