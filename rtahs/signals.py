"""Excitation signals and initial conditions, as arrays sampled at the controller's tick.

Pure functions of their arguments (a ``numpy.random.Generator`` where randomness is needed), so
a seed fixes every signal.
"""

from __future__ import annotations

import numpy as np

DIRECT_SYNTHESIS_SAMPLES = 2**17  # longer random signals are synthesised on a fast FFT length (band_limited_random)


def band_limited_random(n_samples: int, dt_s: float, f_min_hz: float, f_max_hz: float, peak: float,
                        taper_s: float, rng: np.random.Generator) -> np.ndarray:
    """Random signal with a flat spectrum between ``f_min_hz`` and ``f_max_hz`` (thesis Fig 3.1).

    Synthesised in the frequency domain (unit magnitude, uniformly random phase in the band, zero
    outside), scaled so that its largest absolute value is ``peak``, with half-cosine tapers of
    ``taper_s`` at both ends so that the motors start and end at rest.

    The spectrum's bins are those of ``n_samples`` points when ``n_samples`` is at most
    ``DIRECT_SYNTHESIS_SAMPLES`` (2^17, 262 s at 2 ms: the thesis's records); a longer signal is
    synthesised on the next length the FFT factors into 2, 3 and 5 and cut to ``n_samples``. A
    length with a large prime factor (a 3600 s record's 1800001 = 7 x 29 x 8867) sends the FFT to
    Bluestein's algorithm, whose work arrays are ~250 MB at that length; the cut signal has the
    same flat band, ``n_fft / n_samples - 1`` < 1e-3 finer in its bins.
    """
    n_fft = n_samples
    if n_samples > DIRECT_SYNTHESIS_SAMPLES:
        from scipy.fft import next_fast_len  # only a long signal needs it: scipy stays out of start-up

        n_fft = next_fast_len(n_samples, real=True)
    frequency = np.fft.rfftfreq(n_fft, dt_s)
    band = (frequency >= f_min_hz) & (frequency <= f_max_hz)
    if not band.any():
        raise ValueError(f"no frequency bin between {f_min_hz} and {f_max_hz} Hz for {n_samples} samples")
    spectrum = np.zeros(frequency.size, dtype=complex)
    spectrum[band] = np.exp(2j * np.pi * rng.random(int(band.sum())))
    signal = np.fft.irfft(spectrum, n_fft)[:n_samples]
    del spectrum
    signal *= taper(n_samples, dt_s, taper_s)
    signal *= peak / np.abs(signal).max()
    return signal


def taper(n_samples: int, dt_s: float, taper_s: float) -> np.ndarray:
    """Window rising from 0 to 1 over ``taper_s`` (half cosine) and falling likewise at the end."""
    window = np.ones(n_samples)
    n_taper = min(int(round(taper_s / dt_s)), n_samples // 2)
    if n_taper > 0:
        rise = 0.5 - 0.5 * np.cos(np.pi * np.arange(n_taper) / n_taper)
        window[:n_taper] = rise
        window[n_samples - n_taper :] = rise[::-1]
    return window


def smooth_ramp(n_samples: int, start: float, end: float) -> np.ndarray:
    """Half-cosine move from ``start`` to ``end`` over ``n_samples`` with zero end velocities."""
    if n_samples <= 1:
        return np.full(max(n_samples, 0), end, dtype=float)
    shape = 0.5 - 0.5 * np.cos(np.pi * np.arange(n_samples) / (n_samples - 1))
    return start + (end - start) * shape
