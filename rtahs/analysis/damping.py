"""Apparent frequency and damping of a free-vibration record, and the damping added by sensor skew.

Thesis section 4.1: "The apparent frequency of the vibration was achieved through the FFT of the
measured time-series data, and the apparent damping ratio was calculated by the logarithmic
decrement using measured displacement data from 90% to 20% of the initial displacement."
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtahs.analysis.chirp_z import ChirpZ
from rtahs.analysis.peaks import find_peaks

__all__ = ["DecayFit", "peak_frequency_hz", "band_spectrum_by_blocks", "log_decrement", "equivalent_damping_ratio", "searchsorted_multiples"]

_MIN_FFT_POINTS = 2**17
_SPECTRUM_BLOCK_SAMPLES = 2**15  # a long record's blocks (band_spectrum_by_blocks): ~1 MB of transform each
_PEAK_TOP_FRACTION = 0.9  # bins within 10 % of the spectral peak refine its frequency
# Half-width of the least-squares parabola that refines each peak, as a fraction of a period.
# One sixteenth of a period (+-22.5 deg) keeps cos(theta) close to a parabola (the residual
# quartic term is < 1e-3 of the amplitude and nearly the same fraction at every peak, so it
# cancels in the amplitude ratios) while averaging the sensor noise over ~2/16 of the samples.
_REFINE_HALF_PERIOD_FRACTION = 1.0 / 16.0


@dataclass(frozen=True)
class DecayFit:
    """Logarithmic-decrement damping of a free decay.

    ``damping_ratio`` [-] and ``damping_pct`` [%] (the same number x 100);
    ``log_decrement`` [-] per cycle; ``n_cycles``: whole cycles between the first and last peak
    used; ``amplitude_start`` / ``amplitude_end``: refined amplitudes of those peaks (unit of x);
    ``t_start_s`` / ``t_end_s`` [s]: their (refined) times; ``frequency_hz`` [Hz]: the damped
    frequency from a least-squares line through the peak times vs cycle number (a cross-check
    on the FFT peak, free of spectral leakage).
    """

    damping_ratio: float
    damping_pct: float
    log_decrement: float
    n_cycles: int
    amplitude_start: float
    amplitude_end: float
    t_start_s: float
    t_end_s: float
    frequency_hz: float


def peak_frequency_hz(
    x: ArrayLike,
    fs_hz: float,
    f_min_hz: float = 0.2,
    f_max_hz: float | None = None,
    window: str = "hann",
) -> float:
    """Frequency [Hz] of the largest spectral peak of ``x`` in ``[f_min_hz, f_max_hz]``.

    Inputs: 1-D real record ``x`` (any unit; computed in float64, a float32 record widened
    exactly) sampled at ``fs_hz`` [Hz]; band limits [Hz] (``f_max_hz`` defaults to Nyquist);
    ``window``: a ``scipy.signal.get_window`` name.
    Method: remove the mean, apply the window, ``rfft`` zero-padded to at least 2^17 points
    (0.0038 Hz bins at 500 Hz), then refine the largest bin by a least-squares parabola through
    the log-magnitudes of the bins around it that stay within 10 % of the peak (at least the bin
    and its two neighbours; a 3-bin parabola on the broad peak of a well-damped decay is at the
    mercy of the noise). A steady sine in a 60 s record at 500 Hz comes out within ~1e-5 Hz.
    Memory: a record of up to 2^17 samples takes one float64 copy and one FFT (~4 MB); a longer
    one is transformed by blocks (``band_spectrum_by_blocks``: the same bins to ~1e-12 of the
    peak, in memory that does not grow with the record), then the band's magnitudes only.

    Window: Hann (default) suits steady responses. A free decay that dies out within the record
    is self-windowing, and a Hann window over the whole record multiplies its first seconds --
    where all the energy is -- by ~0, so that with 2 % damping at 5 Hz and 0.1 % noise the peak
    wanders by ~0.01 Hz: pass ``window="boxcar"`` for decays. The boxcar peak of a decay with
    damping ratio zeta lies within ~0.6 f zeta^2 of the damped frequency f sqrt(1 - zeta^2)
    (between resonance and natural frequency, depending on the initial phase): 1e-3 Hz at 5 Hz
    and 2 %.
    Raises ValueError for fewer than 4 samples, a bad band or a record with no power in the band.
    """
    record = np.asarray(x)
    if record.ndim != 1 or record.size < 4:
        raise ValueError("x must be a 1-D record of at least 4 samples")
    if not fs_hz > 0:
        raise ValueError(f"fs_hz must be positive, got {fs_hz}")
    nyquist = fs_hz / 2.0
    f_hi = nyquist if f_max_hz is None else f_max_hz
    if not 0 <= f_min_hz < f_hi <= nyquist:
        raise ValueError(f"need 0 <= f_min_hz < f_max_hz <= {nyquist} Hz, got [{f_min_hz}, {f_hi}]")
    n_fft = max(_MIN_FFT_POINTS, 1 << int(np.ceil(np.log2(record.size))))
    bin_hz = 1.0 / (n_fft * (1.0 / fs_hz))  # rfftfreq's spacing: bin k is at k * bin_hz, to the bit
    lo = searchsorted_multiples(bin_hz, f_min_hz, "left")
    hi = min(n_fft // 2, searchsorted_multiples(bin_hz, f_hi, "right") - 1)
    if n_fft == _MIN_FFT_POINTS:  # a record of up to 2^17 samples (262 s at 500 Hz): one FFT
        spectrum = np.fft.rfft(_centred(record, window), n=n_fft)  # zero-padded by rfft: numpy's, see _centred
        magnitude = np.abs(spectrum[lo : hi + 1])  # the band alone: nothing outside it is looked at
        del spectrum
    else:
        magnitude = np.abs(band_spectrum_by_blocks(record, window, n_fft, lo, hi))
    if magnitude.size == 0 or not np.any(magnitude > 0):
        raise ValueError(f"x has no spectral power in [{f_min_hz}, {f_hi}] Hz")
    return _refined_peak_hz(magnitude, lo, bin_hz, fs_hz, n_fft)


def searchsorted_multiples(step: float, value: float, side: Literal["left", "right"] = "left") -> int:
    """``np.searchsorted(np.arange(n) * step, value, side)`` for any long enough ``n``, without
    the array: the least k >= 0 with ``k * step >= value`` ("left") or ``> value`` ("right"), in
    the same float64 products (``step`` > 0). A tick's time (``time_s = tick * dt_s``) and an
    ``rfftfreq`` bin are such products."""
    if side == "left":
        def before(k: int) -> bool:
            return k * step < value
    else:
        def before(k: int) -> bool:
            return k * step <= value
    k = max(0, math.ceil(value / step))  # within a step or two of the answer: rounding
    while k > 0 and not before(k - 1):
        k -= 1
    while before(k):
        k += 1
    return k


def _centred(record: NDArray, window: str) -> NDArray[np.float64]:
    """``record`` as a float64 copy less its mean, times ``window`` (a float32 record is widened
    exactly, with no other copy: a long record's copies are its memory).

    Its spectrum is numpy's ``rfft``: the same pocketfft and the same numbers as ``scipy.fft.rfft``
    (``tests/analysis``), but it pads inside its output and keeps no plan, where scipy's takes a
    padded input, one more work array of that size during the call and keeps the plan's twiddles
    after it (~16 MB each at 2^21 points)."""
    centred = np.array(record, dtype=np.float64)
    centred -= centred.mean()
    if window != "boxcar":  # a boxcar is ones: multiplying by it changes no bit
        centred *= _window(window, record.size)
    return centred


def _window(window: str, n: int) -> NDArray[np.float64]:
    """``scipy.signal.get_window(window, n, fftbins=True)``, scipy.signal imported only here: a
    decay's boxcar needs none (importing it costs ~0.5 s and ~45 MB in each process)."""
    from scipy import signal

    return signal.get_window(window, n, fftbins=True)


def band_spectrum_by_blocks(record: NDArray, window: str, n_fft: int, lo: int, hi: int,
                            block_samples: int = _SPECTRUM_BLOCK_SAMPLES) -> NDArray[np.complex128]:
    """Bins ``lo..hi`` of the ``n_fft``-point DFT of ``record`` less its mean, times ``window``
    (what ``np.fft.rfft(_centred(record, window), n=n_fft)[lo:hi + 1]`` computes), by blocks.

    Each block of ``block_samples`` samples is widened to float64 alone and its DFT at the band's
    bins is a chirp z-transform (``chirp_z.ChirpZ``: ``scipy.signal.CZT``'s, exact on the DFT's grid):
    ``X[k] = sum_b exp(-2 pi i k s_b / n_fft) CZT_b[k]`` for blocks starting at sample ``s_b``,
    the phase taken from the integer ``k s_b mod n_fft``, so it stays exact for any record.
    Memory: one block, its transform and the band's bins; a window other than the boxcar is
    built once over the record (float64, as ``_centred`` does). Agrees with the one-FFT form to
    ~1e-12 of the peak magnitude (``tests/analysis``).
    """
    bins = np.arange(lo, hi + 1, dtype=np.int64)
    chirp = ChirpZ(block_samples, bins.size, np.exp(-2j * np.pi / n_fft), np.exp(2j * np.pi * lo / n_fft))
    weights = None if window == "boxcar" else _window(window, record.size)
    mean = np.mean(record, dtype=np.float64)
    spectrum = np.zeros(bins.size, dtype=np.complex128)
    block = np.empty(block_samples)
    for start in range(0, record.size, block_samples):
        part = record[start : start + block_samples]
        block[: part.size] = part
        block[: part.size] -= mean
        block[part.size :] = 0.0  # the last block's zero padding
        if weights is not None:
            block[: part.size] *= weights[start : start + part.size]
        spectrum += np.exp(-2j * np.pi * ((bins * start) % n_fft) / n_fft) * chirp(block)
    return spectrum


def _refined_peak_hz(magnitude: NDArray[np.float64], lo: int, bin_hz: float, fs_hz: float, n_fft: int) -> float:
    """Frequency [Hz] of the largest of the band's bin magnitudes ``magnitude`` (bins ``lo``,
    ``lo + 1``, ... of an ``n_fft``-point spectrum at ``fs_hz``, ``bin_hz`` apart), refined by the
    parabola of ``peak_frequency_hz``."""
    peak = int(np.argmax(magnitude))
    k, last = lo + peak, magnitude.size - 1
    if not 0 < peak < last:
        return float(k * bin_hz)  # peak on the band edge: nothing to interpolate
    top = magnitude >= _PEAK_TOP_FRACTION * magnitude[peak]
    left = peak - 1
    while left > 0 and top[left - 1]:
        left -= 1
    right = peak + 1
    while right < last and top[right + 1]:
        right += 1
    half = min(peak - left, right - peak)  # symmetric about the peak bin
    offsets = np.arange(-half, half + 1)
    values = magnitude[peak + offsets]
    if np.any(values <= 0):
        return float(k * bin_hz)
    c2, c1, _ = np.polyfit(offsets, np.log(values), 2)
    if not c2 < 0:
        return float(k * bin_hz)
    shift = float(np.clip(-c1 / (2.0 * c2), -half, half))  # vertex of the parabola, in bins
    return float((k + shift) * fs_hz / n_fft)


def _refine_peaks(x: NDArray[np.float64], idx: NDArray[np.intp], half: int) -> tuple[NDArray, NDArray]:
    """Least-squares parabola over samples idx-half..idx+half: (amplitude, offset in samples)."""
    offsets = np.arange(-half, half + 1)
    vandermonde = np.column_stack([np.ones(offsets.size), offsets, offsets**2]).astype(float)
    pinv = np.linalg.pinv(vandermonde)  # the same on every peak: one solve for all of them
    c0, c1, c2 = pinv @ x[idx[:, None] + offsets[None, :]].T
    amplitude = x[idx].astype(float)
    shift = np.zeros(idx.size)
    ok = c2 < 0
    vertex = np.where(ok, -c1 / (2.0 * np.where(ok, c2, -1.0)), 0.0)
    ok &= np.abs(vertex) <= half  # a vertex outside the window is not a refinement: keep the sample
    amplitude[ok] = c0[ok] - c1[ok] ** 2 / (4.0 * c2[ok])  # only where the parabola opens downwards
    shift[ok] = vertex[ok]
    return amplitude, shift


def log_decrement(
    t_s: ArrayLike,
    x: ArrayLike,
    frequency_hz: float | None = None,
    start_fraction: float = 0.9,
    end_fraction: float = 0.2,
) -> DecayFit:
    """Damping ratio of a free decay by the logarithmic decrement between two amplitude fractions.

    Inputs: uniformly sampled times ``t_s`` [s] and displacement ``x`` (any unit, decaying about
    zero: remove any sensor offset first; computed in float64, a float32 record widened exactly); ``frequency_hz`` [Hz] sets the peak spacing (default:
    :func:`peak_frequency_hz` of ``x`` with a boxcar window; only the peak spacing
    depends on it); ``0 < end_fraction < start_fraction <= 1``.

    Method:
      1. initial amplitude A0 = the largest |x| sample within the first period;
      2. positive peaks by ``find_peaks`` (``rtahs.analysis.peaks``: ``scipy.signal.find_peaks``'s
         peaks, in numpy) with a minimum spacing of 0.7 period, each
         refined by a least-squares parabola over +-1/16 period of samples (at least the 3 samples
         around it) -- wider than a 3-point parabola so the sensor noise averages out;
      3. the peaks used run from the first one at or below ``start_fraction * A0`` to the first
         one at or below ``end_fraction * A0`` (inclusive);
      4. each gets a cycle number ``round((t_k - t_first) / T)`` (T = median peak spacing, so a
         missed peak does not shift the count), and ``ln A`` is fitted against the cycle number by
         least squares: ``delta = -slope`` (with two peaks this is ``ln(A_i / A_{i+n}) / n``);
      5. ``zeta = delta / sqrt(4 pi^2 + delta^2)``, exact for viscous damping.

    Output: a :class:`DecayFit`.
    Raises ValueError (naming the fractions) if no peak falls to ``start_fraction`` or
    ``end_fraction`` of A0 (e.g. an undamped record), or if fewer than two peaks qualify.
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(x, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"t_s and x must be 1-D and equal in length: {t.shape} vs {y.shape}")
    if not 0 < end_fraction < start_fraction <= 1:
        raise ValueError(
            f"need 0 < end_fraction < start_fraction <= 1, got start_fraction={start_fraction}, "
            f"end_fraction={end_fraction}"
        )
    if y.size < 8:
        raise ValueError(f"x is too short for a decay analysis ({y.size} samples)")
    dt = float(np.median(np.diff(t), overwrite_input=True))  # the differences are ours to reorder: no copy
    if not dt > 0:
        raise ValueError("t_s must be increasing")
    fs_hz = 1.0 / dt
    # a decay is self-windowing: see peak_frequency_hz
    f_hz = peak_frequency_hz(y, fs_hz, window="boxcar") if frequency_hz is None else float(frequency_hz)
    if not 0 < f_hz < fs_hz / 2:
        raise ValueError(f"frequency_hz must be in (0, {fs_hz / 2}) Hz, got {f_hz}")
    period_samples = fs_hz / f_hz

    first_cycle = np.abs(y[: int(np.ceil(period_samples)) + 1])
    i0 = int(np.argmax(first_cycle))
    a0 = float(first_cycle[i0])
    if a0 == 0.0:
        raise ValueError("x is zero over its first cycle: no initial amplitude")

    half = max(1, int(round(period_samples * _REFINE_HALF_PERIOD_FRACTION)))
    peaks = find_peaks(y, height=0.0, distance=max(1, int(0.7 * period_samples)))  # scipy.signal's, without its import
    peaks = peaks[(peaks >= i0) & (peaks >= half) & (peaks < y.size - half)]
    amplitude, shift = _refine_peaks(y, peaks, half)
    times = t[peaks] + shift * dt

    def first_at_or_below(fraction: float, name: str) -> int:
        hits = np.flatnonzero(amplitude <= fraction * a0)
        if hits.size == 0:
            raise ValueError(
                f"the signal never decays to {name}={fraction} of its initial amplitude {a0:.6g} "
                f"(start_fraction={start_fraction}, end_fraction={end_fraction}): "
                "undamped, too short, or growing"
            )
        return int(hits[0])

    i_start = first_at_or_below(start_fraction, "start_fraction")
    i_end = first_at_or_below(end_fraction, "end_fraction")
    if i_end <= i_start:
        raise ValueError(
            f"fewer than two peaks between start_fraction={start_fraction} and "
            f"end_fraction={end_fraction} of the initial amplitude: the decay is too fast"
        )
    used_t = times[i_start : i_end + 1]
    used_a = amplitude[i_start : i_end + 1]
    period_s = float(np.median(np.diff(used_t)))
    cycles = np.round((used_t - used_t[0]) / period_s)
    if np.any(np.diff(cycles) <= 0):
        raise ValueError("two peaks fall in the same cycle: the record is too noisy to count cycles")
    slope = np.polyfit(cycles, np.log(used_a), 1)[0]
    period_fit_s = np.polyfit(cycles, used_t, 1)[0]
    delta = float(-slope)  # logarithmic decrement per cycle, delta = ln(A_i / A_{i+n}) / n
    zeta = delta / np.sqrt(4.0 * np.pi**2 + delta**2)
    return DecayFit(
        damping_ratio=float(zeta),
        damping_pct=float(100.0 * zeta),
        log_decrement=delta,
        n_cycles=int(cycles[-1]),
        amplitude_start=float(used_a[0]),
        amplitude_end=float(used_a[-1]),
        t_start_s=float(used_t[0]),
        t_end_s=float(used_t[-1]),
        frequency_hz=float(1.0 / period_fit_s),
    )


def equivalent_damping_ratio(
    frequency_hz: float,
    load_cell_delay_s: float,
    accelerometer_delay_s: float,
    experimental_mass_kg: float,
    target_mass_kg: float,
) -> float:
    """Damping ratio [-] added by the load-cell and accelerometer delays (thesis Eq. 4.7).

    Inputs: vibration frequency [Hz]; delays [s] of the measured force and acceleration behind
    the target displacement; the experimental (physical) mass M_E [kg] and the target mass M [kg].
    Output: ``0.5 * (sin(w t_load) - sin(w t_acc)) * M_E / M`` as a fraction (x100 for %);
    positive (added damping) when the load cell lags more than the accelerometer.
    """
    if not target_mass_kg > 0:
        raise ValueError(f"target_mass_kg must be positive, got {target_mass_kg}")
    omega = 2.0 * np.pi * frequency_hz
    return float(  # Eq. 4.7
        0.5 * (np.sin(omega * load_cell_delay_s) - np.sin(omega * accelerometer_delay_s))
        * experimental_mass_kg / target_mass_kg
    )
