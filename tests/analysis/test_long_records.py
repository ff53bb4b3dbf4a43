"""Analyses of records longer than 2^17 samples, done by blocks in bounded memory, against the
one-piece computations they replace (``rtahs.memory``: a 3600 s run's memory is not its length's).

Records up to 2^17 samples (every thesis record) take the one-piece path unchanged; these tests
check that the long path computes the same quantity, with a tolerance stated for each.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import linalg, signal

from rtahs.analysis import frf, nrms, sine_fit
from rtahs.analysis.damping import _centred, band_spectrum_by_blocks, log_decrement, peak_frequency_hz
from rtahs.procedures import free_vibration
from rtahs.signals import DIRECT_SYNTHESIS_SAMPLES, band_limited_random

FS_HZ = 500.0
N_LONG = 300_001  # > 2^17 samples: the block paths


def _decay(n: int, frequency_hz: float = 1.5, zeta: float = 0.003, noise: float = 1e-4) -> np.ndarray:
    t = np.arange(n) / FS_HZ
    omega = 2 * np.pi * frequency_hz
    x = np.exp(-zeta * omega * t) * np.cos(omega * np.sqrt(1 - zeta**2) * t)
    return (x + noise * np.random.default_rng(0).standard_normal(n)).astype(np.float32)


@pytest.mark.parametrize("window", ["boxcar", "hann"])
def test_the_band_spectrum_by_blocks_is_the_zero_padded_fft_of_the_record(window):
    """The chirp z-transform of each block is exact on the DFT grid up to the rounding of its
    chirp phases (eps x (block + bins)^2 / n_fft rad, ~1e-11): 1e-8 of the peak bounds it."""
    x = _decay(N_LONG)
    n_fft, lo, hi = 1 << 19, 786, 3146
    one_piece = np.fft.rfft(_centred(x, window), n=n_fft)[lo : hi + 1]
    by_blocks = band_spectrum_by_blocks(x, window, n_fft, lo, hi)
    assert np.max(np.abs(by_blocks - one_piece)) <= 1e-8 * np.max(np.abs(one_piece))


def test_a_long_records_peak_frequency_is_its_sine_frequency():
    t = np.arange(N_LONG) / FS_HZ
    x = np.sin(2 * np.pi * 2.345 * t).astype(np.float32)
    assert peak_frequency_hz(x, FS_HZ, 1.0, 4.0) == pytest.approx(2.345, abs=1e-5)


def test_the_decay_on_a_prefix_is_the_whole_records():
    """A 600 s decay that reaches 20 % within a minute: the prefix's fit is the whole record's."""
    x = _decay(300_000)
    t = np.arange(x.size) / FS_HZ
    params = free_vibration.FreeVibrationParams(mass_kg=10.0, frequency_hz=1.5, damping_pct=0.3)
    whole = log_decrement(t, x, 1.5, params.start_fraction, params.end_fraction)
    prefix = free_vibration._decay(x, 0, 1.0 / FS_HZ, 0.0, 1.5, params)
    assert prefix.n_cycles == whole.n_cycles
    for name in ("damping_ratio", "amplitude_start", "amplitude_end", "t_start_s", "t_end_s", "frequency_hz"):
        assert getattr(prefix, name) == pytest.approx(getattr(whole, name), rel=1e-12), name
    assert prefix.damping_pct == pytest.approx(0.3, abs=0.01)


def test_welch_spectra_by_pieces_are_scipys_over_all_segments():
    """The mean over the same segments, summed in another order: rounding only (1e-12)."""
    rng = np.random.default_rng(3)
    x = rng.standard_normal(N_LONG)
    y = np.roll(x, 9) + 0.1 * rng.standard_normal(N_LONG)
    kwargs = dict(fs=FS_HZ, window="hann", nperseg=4096, noverlap=2048, detrend="constant")
    f, p_xx = signal.welch(x, **kwargs)
    _, p_xy = signal.csd(x, y, **kwargs)
    g, q_xx, _, q_xy = frf._spectra(x, y, FS_HZ, 4096, 2048)
    assert np.array_equal(f, g)
    np.testing.assert_allclose(q_xx, p_xx, rtol=1e-12)
    assert np.max(np.abs(q_xy - p_xy)) <= 1e-12 * np.max(np.abs(p_xy))


def test_a_short_records_welch_spectra_are_scipys_to_the_bit():
    rng = np.random.default_rng(4)
    x, y = rng.standard_normal(30_001), rng.standard_normal(30_001)
    _, p_xx = signal.welch(x, fs=FS_HZ, window="hann", nperseg=4096, noverlap=2048, detrend="constant")
    assert frf._spectra(x, y, FS_HZ, 4096, 2048)[1].tobytes() == p_xx.tobytes()


def test_a_long_pure_delays_nrms_is_2_sin_pi_f_tau():
    """Eq. 3.2 over whole periods of a delayed sine: 2|sin(pi f tau)|, summed chunk by chunk."""
    f_hz, delay_ticks = 1.0, 9
    t = np.arange(N_LONG - 1) / FS_HZ  # 600 whole periods
    target = np.sin(2 * np.pi * f_hz * t)
    measured = np.sin(2 * np.pi * f_hz * (t - delay_ticks / FS_HZ))
    expected = 100 * nrms.pure_delay_nrms(f_hz, delay_ticks / FS_HZ)
    assert nrms.nrms_pct(target.astype(np.float32), measured.astype(np.float32)) == pytest.approx(expected, rel=1e-5)
    assert nrms.nrms_pct(target, measured) == pytest.approx(expected, rel=1e-9)


def test_a_long_sine_fit_by_chunks_is_the_least_squares_fit():
    rng = np.random.default_rng(1)
    t = np.arange(N_LONG) / FS_HZ
    x = 0.01 * np.sin(2 * np.pi * 2.0 * t + 0.3) + 1e-4 + 1e-5 * rng.standard_normal(N_LONG)
    (a, b, c), *_ = linalg.lstsq(sine_fit._design(t, 2.0), x)
    fit = sine_fit.fit_sine(t, x, 2.0)
    assert fit.amplitude == pytest.approx(np.hypot(a, b), rel=1e-12)
    assert fit.phase_rad == pytest.approx(np.arctan2(b, a), rel=1e-12)
    assert fit.offset == pytest.approx(c, rel=1e-9)


def test_a_long_random_signal_keeps_its_band_peak_and_tapers():
    n = DIRECT_SYNTHESIS_SAMPLES + 12_345
    dt_s, peak = 1.0 / FS_HZ, 1e-3
    x = band_limited_random(n, dt_s, 0.1, 10.0, peak, 1.0, np.random.default_rng(1))
    assert x.shape == (n,) and np.max(np.abs(x)) == pytest.approx(peak, rel=1e-15)
    assert x[0] == 0.0 and abs(x[-1]) < 1e-3 * peak  # the half-cosine tapers
    power = np.abs(np.fft.rfft(x)) ** 2
    frequency = np.fft.rfftfreq(n, dt_s)
    assert power[frequency > 11.0].sum() < 1e-3 * power.sum()  # flat band, nothing far outside it
