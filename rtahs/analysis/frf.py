"""Frequency response of the actuator loop and the constant delay read from its phase.

Used by the delay-identification procedure (thesis section 3.1.1, Fig 3.3, Eq. 3.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["FrequencyResponse", "DelayFit", "frequency_response", "delay_from_phase"]


@dataclass(frozen=True)
class FrequencyResponse:
    """H1 estimate of measured/target on the one-sided Welch frequency grid.

    All arrays have the same length (``nperseg // 2 + 1``).
    ``frequency_hz`` [Hz]; ``magnitude`` [-] (|H|, measured units per target unit);
    ``phase_deg`` [deg], unwrapped along frequency, negative when the measured signal lags;
    ``coherence`` [-] in [0, 1].
    """

    frequency_hz: NDArray[np.float64]
    magnitude: NDArray[np.float64]
    phase_deg: NDArray[np.float64]
    coherence: NDArray[np.float64]


@dataclass(frozen=True)
class DelayFit:
    """Constant delay read from the phase slope.

    ``delay_ms`` [ms], positive when the measured signal lags the target;
    ``phase_slope_deg_per_hz`` [deg/Hz], the slope of the through-origin line;
    ``magnitude_mean`` [-], mean |H| over the bins used; ``n_points``, the number of bins used.
    """

    delay_ms: float
    phase_slope_deg_per_hz: float
    magnitude_mean: float
    n_points: int


def frequency_response(
    target: ArrayLike,
    measured: ArrayLike,
    fs_hz: float,
    nperseg: int,
    noverlap: int | None = None,
) -> FrequencyResponse:
    """H1 frequency response ``H = P_tm / P_tt`` of ``measured`` relative to ``target``.

    Inputs: ``target`` and ``measured`` are equal-length 1-D records sampled at ``fs_hz`` [Hz]
    (any consistent unit, e.g. m); ``nperseg`` is the Welch segment length [samples] (at most the
    record length); ``noverlap`` [samples] defaults to ``nperseg // 2``. Both spectra use the same
    Hann window, segments and ``detrend='constant'``, so H and the coherence come from one set of
    spectra: ``coherence = |P_tm|^2 / (P_tt P_mm)``.

    Output: a :class:`FrequencyResponse`. The phase is ``np.unwrap`` of ``angle(H)`` in degrees,
    anchored at 0 deg at 0 Hz (a real system's H(0) is real; the detrended DC bin carries no
    information, so its own angle would only make the unwrap start on a random branch). Bins
    where the target has no power (P_tt = 0) get magnitude, phase and coherence NaN.

    Raises ValueError for mismatched lengths, non-positive ``fs_hz`` or a bad ``nperseg``.
    """
    x = np.asarray(target, dtype=float)
    y = np.asarray(measured, dtype=float)
    if x.ndim != 1 or y.ndim != 1:
        raise ValueError("target and measured must be 1-D arrays")
    if x.shape != y.shape:
        raise ValueError(f"target and measured differ in length: {x.size} vs {y.size} samples")
    if not fs_hz > 0:
        raise ValueError(f"fs_hz must be positive, got {fs_hz}")
    if not 2 <= nperseg <= x.size:
        raise ValueError(f"nperseg must be in [2, {x.size}] (the record length), got {nperseg}")
    if noverlap is None:
        noverlap = nperseg // 2
    f, p_tt, p_mm, p_tm = _spectra(x, y, fs_hz, nperseg, noverlap)

    with np.errstate(divide="ignore", invalid="ignore"):
        good = p_tt > 0
        h = np.where(good, p_tm / np.where(good, p_tt, 1.0), np.nan)
        coherence = np.where(good & (p_mm > 0), np.abs(p_tm) ** 2 / (p_tt * p_mm), np.nan)
    angle = np.angle(h)
    angle[0] = 0.0  # anchor the unwrap at DC (see docstring)
    finite = np.isfinite(angle)
    phase = np.full_like(angle, np.nan)
    phase[finite] = np.unwrap(angle[finite])
    return FrequencyResponse(
        frequency_hz=f,
        magnitude=np.abs(h),
        phase_deg=np.degrees(phase),
        coherence=np.clip(coherence, 0.0, 1.0),
    )


SEGMENTS_PER_PIECE = 64  # Welch segments averaged at a time: a long record's spectra in bounded memory


def _spectra(x: NDArray[np.float64], y: NDArray[np.float64], fs_hz: float, nperseg: int,
             noverlap: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.complex128]]:
    """``f, P_xx, P_yy, P_xy``: ``scipy.signal.welch``/``csd`` (Hann, ``detrend='constant'``) of
    the records ``x`` and ``y``.

    A record of up to ``SEGMENTS_PER_PIECE`` segments is handed to scipy whole. A longer one is
    cut into pieces of that many of its segments (the same segments, at the same offsets), and
    the pieces' spectra are averaged weighted by their segment counts: the mean over all the
    segments, to the rounding of the sum, in memory that does not grow with the record (scipy
    holds every segment, windowed and transformed, at once: ~150 MB for 3600 s at 500 Hz).
    """
    kwargs = dict(fs=fs_hz, window="hann", nperseg=nperseg, noverlap=noverlap, detrend="constant")
    step = nperseg - noverlap
    n_segments = (x.size - noverlap) // step  # scipy's count: a partial segment at the end is dropped
    if n_segments <= SEGMENTS_PER_PIECE:
        return _welch_and_csd(x, y, kwargs)
    sums: list[NDArray] = []
    for first in range(0, n_segments, SEGMENTS_PER_PIECE):
        count = min(SEGMENTS_PER_PIECE, n_segments - first)
        part = slice(first * step, (first + count - 1) * step + nperseg)
        f, *spectra = _welch_and_csd(x[part], y[part], kwargs)
        weighted = [count * spectrum for spectrum in spectra]
        sums = [total + piece for total, piece in zip(sums, weighted)] if sums else weighted
    p_xx, p_yy, p_xy = (total / n_segments for total in sums)
    return f, p_xx, p_yy, p_xy


def _welch_and_csd(x: NDArray[np.float64], y: NDArray[np.float64], kwargs: dict) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    from scipy import signal  # imported on first use: scipy.signal costs ~1 s at start-up

    f, p_xx = signal.welch(x, **kwargs)
    _, p_yy = signal.welch(y, **kwargs)
    _, p_xy = signal.csd(x, y, **kwargs)  # scipy: P_xy = conj(X) Y, so H1 = P_xy / P_xx is y/x
    return f, p_xx, p_yy, p_xy


def delay_from_phase(
    frf: FrequencyResponse,
    f_min_hz: float,
    f_max_hz: float,
    min_coherence: float = 0.9,
) -> DelayFit:
    """Constant delay from a least-squares line through the origin fitted to phase vs frequency.

    Inputs: ``frf`` from :func:`frequency_response`; the band ``[f_min_hz, f_max_hz]`` [Hz]
    (inclusive); ``min_coherence`` [-]: only bins with coherence >= it are used.

    Fit: ``phase_deg = s * f`` minimising the squared phase error over the qualifying bins,
    ``s = sum(f * phase) / sum(f^2)`` [deg/Hz]; ``delay_ms = -s / 360 * 1000`` [ms];
    ``magnitude_mean`` = mean |H| over the same bins.

    Raises ValueError if fewer than 3 bins qualify (the message gives band, threshold and counts).
    """
    if not f_max_hz > f_min_hz:
        raise ValueError(f"f_max_hz ({f_max_hz}) must exceed f_min_hz ({f_min_hz})")
    f = frf.frequency_hz
    in_band = (f >= f_min_hz) & (f <= f_max_hz) & np.isfinite(frf.phase_deg)
    with np.errstate(invalid="ignore"):
        use = in_band & (frf.coherence >= min_coherence)
    n = int(use.sum())
    if n < 3:
        raise ValueError(
            f"only {n} frequency bins in [{f_min_hz}, {f_max_hz}] Hz have coherence >= "
            f"{min_coherence} ({int(in_band.sum())} bins in the band); at least 3 are needed: "
            "widen the band, lengthen the record or lower min_coherence"
        )
    fu = f[use]
    phase = frf.phase_deg[use]
    slope = float(np.dot(fu, phase) / np.dot(fu, fu))  # Eq. 3.1: phase = -6.578 f deg (through origin)
    return DelayFit(
        delay_ms=-slope / 360.0 * 1000.0,  # Eq. 3.1: delay = -slope / 360 s
        phase_slope_deg_per_hz=slope,
        magnitude_mean=float(np.mean(frf.magnitude[use])),
        n_points=n,
    )
