"""H1 frequency response and the delay read from its phase slope (thesis Eq. 3.1)."""

import numpy as np
import pytest
from scipy import fft

from rtahs.analysis import delay_from_phase, frequency_response

FS_HZ = 500.0
N = 2**15  # 65.5 s at 500 Hz
NPERSEG = 4096  # 0.122 Hz bins


def band_limited_spectrum(f_lo_hz: float, f_hi_hz: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """rfft of a periodic random signal of N samples with power only in [f_lo, f_hi]."""
    rng = np.random.default_rng(seed)
    spectrum = fft.rfft(rng.standard_normal(N))
    f = fft.rfftfreq(N, 1.0 / FS_HZ)
    spectrum[(f < f_lo_hz) | (f > f_hi_hz)] = 0.0
    return spectrum, f


def delayed(spectrum: np.ndarray, f: np.ndarray, delay_s: float, gain: float = 1.0) -> np.ndarray:
    """Exact (circular) delay of the periodic signal, any fraction of a sample."""
    return fft.irfft(gain * spectrum * np.exp(-2j * np.pi * f * delay_s), n=N)


def test_integer_sample_delay_is_recovered():
    spectrum, f = band_limited_spectrum(0.1, 20.0, seed=1)
    s = fft.irfft(spectrum, n=N)
    k = 9  # 18 ms at 500 Hz; a plain (non-circular) shift: measured[n] = target[n - k]
    target, measured = s[k:], s[:-k]
    fit = delay_from_phase(frequency_response(target, measured, FS_HZ, NPERSEG), 0.5, 15.0)
    assert fit.delay_ms == pytest.approx(18.0, abs=0.05)
    assert fit.magnitude_mean == pytest.approx(1.0, abs=0.005)
    assert fit.n_points > 100


@pytest.mark.parametrize("delay_ms", [18.27, 3.3, 0.7])
def test_fractional_sample_delay_is_recovered(delay_ms):
    spectrum, f = band_limited_spectrum(0.1, 20.0, seed=2)
    target = fft.irfft(spectrum, n=N)
    measured = delayed(spectrum, f, delay_ms / 1000.0)
    fit = delay_from_phase(frequency_response(target, measured, FS_HZ, NPERSEG), 0.5, 15.0)
    assert fit.delay_ms == pytest.approx(delay_ms, abs=0.05)
    assert fit.magnitude_mean == pytest.approx(1.0, abs=0.005)
    # Eq. 3.1: phase = -360 tau f; the thesis's 18.27 ms is -6.578 deg/Hz
    assert fit.phase_slope_deg_per_hz == pytest.approx(-0.36 * delay_ms, abs=0.02)


def test_frf_arrays_match_a_pure_delay():
    spectrum, f = band_limited_spectrum(0.1, 20.0, seed=3)
    target = fft.irfft(spectrum, n=N)
    frf = frequency_response(target, delayed(spectrum, f, 0.01827), FS_HZ, NPERSEG)
    assert frf.frequency_hz.shape == frf.magnitude.shape == frf.phase_deg.shape == frf.coherence.shape
    assert frf.frequency_hz[1] == pytest.approx(FS_HZ / NPERSEG)
    band = (frf.frequency_hz >= 0.5) & (frf.frequency_hz <= 15.0)
    # unwrapped: at 15 Hz the phase is -98.7 deg and must follow the line, not jump by 360
    np.testing.assert_allclose(frf.phase_deg[band], -6.5772 * frf.frequency_hz[band], atol=0.5)
    np.testing.assert_allclose(frf.magnitude[band], 1.0, atol=0.01)
    assert np.all(frf.coherence[band] > 0.999)


def test_large_phase_is_unwrapped():
    # 100 ms at 15 Hz is -540 deg: only an unwrapped phase gives the delay back
    spectrum, f = band_limited_spectrum(0.1, 20.0, seed=4)
    target = fft.irfft(spectrum, n=N)
    fit = delay_from_phase(frequency_response(target, delayed(spectrum, f, 0.1), FS_HZ, NPERSEG), 0.5, 15.0)
    assert fit.delay_ms == pytest.approx(100.0, abs=0.05)


def test_gain_is_the_mean_magnitude():
    spectrum, f = band_limited_spectrum(0.1, 20.0, seed=5)
    target = fft.irfft(spectrum, n=N)
    fit = delay_from_phase(frequency_response(target, delayed(spectrum, f, 0.012, gain=0.9), FS_HZ, NPERSEG), 0.5, 15.0)
    assert fit.magnitude_mean == pytest.approx(0.9, abs=0.005)
    assert fit.delay_ms == pytest.approx(12.0, abs=0.05)


def test_noisy_bins_are_excluded():
    # broadband signal; strong noise only in 11-20 Hz: there the coherence drops below 0.9 and
    # those bins must be left out of the fit (the fit band 0.5-15 Hz straddles the noise edge)
    spectrum, f = band_limited_spectrum(0.1, 20.0, seed=0)
    target = fft.irfft(spectrum, n=N)
    noise_spectrum, _ = band_limited_spectrum(11.0, 20.0, seed=100)
    measured = delayed(spectrum, f, 0.01827) + 3.0 * fft.irfft(noise_spectrum, n=N)
    frf = frequency_response(target, measured, FS_HZ, NPERSEG)
    f_bins = frf.frequency_hz
    assert np.all(frf.coherence[(f_bins >= 11.5) & (f_bins <= 15.0)] < 0.5)
    assert np.all(frf.coherence[(f_bins >= 0.5) & (f_bins <= 10.5)] > 0.99)

    fit = delay_from_phase(frf, 0.5, 15.0, min_coherence=0.9)
    n_clean_bins = int(np.sum((f_bins >= 0.5) & (f_bins <= 11.0)))
    assert n_clean_bins - 3 <= fit.n_points <= n_clean_bins
    assert fit.delay_ms == pytest.approx(18.27, abs=0.05)
    assert fit.magnitude_mean == pytest.approx(1.0, abs=0.005)
    # the same fit without the coherence screen is spoilt by the noise-only bins
    unscreened = delay_from_phase(frf, 0.5, 15.0, min_coherence=0.0)
    assert unscreened.n_points > fit.n_points + 30
    assert abs(unscreened.delay_ms - 18.27) > 0.5
    assert unscreened.magnitude_mean > 1.02


def test_too_few_coherent_bins_raise():
    spectrum, f = band_limited_spectrum(0.1, 20.0, seed=8)
    target = fft.irfft(spectrum, n=N)
    frf = frequency_response(target, delayed(spectrum, f, 0.01), FS_HZ, NPERSEG)
    with pytest.raises(ValueError, match="at least 3"):
        delay_from_phase(frf, 0.5, 0.6)  # one bin wide
    with pytest.raises(ValueError, match="coherence >= 1.5"):
        delay_from_phase(frf, 0.5, 15.0, min_coherence=1.5)


def test_length_mismatch_raises():
    with pytest.raises(ValueError, match="differ in length"):
        frequency_response(np.zeros(5000), np.zeros(4999), FS_HZ, 1024)
