"""Free-decay frequency and damping (thesis section 4.1) and the skew damping of Eq. 4.7."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import fft, signal

from rtahs.analysis import equivalent_damping_ratio, log_decrement, peak_frequency_hz
from rtahs.analysis.damping import searchsorted_multiples

FS_HZ = 500.0
T_S = np.arange(0.0, 60.0, 1.0 / FS_HZ)  # the thesis's records: 60 s at 500 Hz
CASES = [(f, z) for f in (3.0, 4.0, 5.0) for z in (0.002, 0.005, 0.02)]


def free_decay(frequency_hz: float, damping_ratio: float, amplitude: float = 0.01) -> tuple[np.ndarray, float]:
    """x = A exp(-zeta w t) cos(w_d t), and its damped frequency f_d [Hz]."""
    w = 2 * np.pi * frequency_hz
    w_d = w * np.sqrt(1.0 - damping_ratio**2)
    return amplitude * np.exp(-damping_ratio * w * T_S) * np.cos(w_d * T_S), w_d / (2 * np.pi)


@pytest.mark.parametrize(("frequency_hz", "damping_ratio"), CASES)
def test_noise_free_decay(frequency_hz, damping_ratio):
    x, f_d = free_decay(frequency_hz, damping_ratio)
    fit = log_decrement(T_S, x)
    assert fit.damping_pct == pytest.approx(100 * damping_ratio, abs=0.002)
    assert fit.damping_ratio == pytest.approx(fit.damping_pct / 100)
    # delta = 2 pi zeta / sqrt(1 - zeta^2), and the cycles span ln(0.9 / 0.2) / delta
    assert fit.log_decrement == pytest.approx(2 * np.pi * damping_ratio / np.sqrt(1 - damping_ratio**2), rel=1e-3)
    assert fit.n_cycles == pytest.approx(np.log(0.9 / 0.2) / fit.log_decrement, abs=1.0)
    assert 0.9 * 0.01 * np.exp(-fit.log_decrement) < fit.amplitude_start <= 0.9 * 0.01
    assert 0.2 * 0.01 * np.exp(-fit.log_decrement) < fit.amplitude_end <= 0.2 * 0.01
    assert fit.t_end_s - fit.t_start_s == pytest.approx(fit.n_cycles / f_d, abs=1e-4)
    assert peak_frequency_hz(x, FS_HZ, window="boxcar") == pytest.approx(f_d, abs=0.002)
    assert peak_frequency_hz(x, FS_HZ) == pytest.approx(f_d, abs=0.002)  # Hann, noise-free
    assert fit.frequency_hz == pytest.approx(f_d, abs=1e-5)


@pytest.mark.parametrize(("frequency_hz", "damping_ratio"), CASES)
def test_noisy_decay(frequency_hz, damping_ratio):
    x, f_d = free_decay(frequency_hz, damping_ratio)
    rng = np.random.default_rng(int(frequency_hz * 1000 + damping_ratio * 1e4))
    noisy = x + 1e-3 * 0.01 * rng.standard_normal(x.size)  # white noise, 1e-3 of the amplitude
    fit = log_decrement(T_S, noisy)
    assert fit.damping_pct == pytest.approx(100 * damping_ratio, abs=0.01)
    # a decay is self-windowing: a Hann window would bury its first seconds (see the docstring)
    assert peak_frequency_hz(noisy, FS_HZ, window="boxcar") == pytest.approx(f_d, abs=0.002)
    assert fit.frequency_hz == pytest.approx(f_d, abs=0.002)  # std 3.4e-4 Hz at 5 Hz, 2 % (12 peaks)


def test_given_frequency_gives_the_same_answer():
    x, f_d = free_decay(3.0, 0.005)
    assert log_decrement(T_S, x, frequency_hz=3.0).damping_pct == pytest.approx(
        log_decrement(T_S, x).damping_pct, abs=1e-9
    )


def test_least_squares_is_better_than_two_points_with_noise():
    # the fit over all peaks between 90 % and 20 % averages noise that a two-peak ratio keeps
    errors_fit, errors_two = [], []
    x, _ = free_decay(3.0, 0.02)
    for seed in range(10):
        noisy = x + 3e-3 * 0.01 * np.random.default_rng(seed).standard_normal(x.size)
        fit = log_decrement(T_S, noisy)
        delta_two = np.log(fit.amplitude_start / fit.amplitude_end) / fit.n_cycles
        errors_two.append(100 * delta_two / np.sqrt(4 * np.pi**2 + delta_two**2) - 2.0)
        errors_fit.append(fit.damping_pct - 2.0)
    assert np.sqrt(np.mean(np.square(errors_fit))) < 0.7 * np.sqrt(np.mean(np.square(errors_two)))


def test_sine_start_and_offset_thresholds():
    # released from rest at zero crossing with a sine: the first-cycle peak sets A0 at ~1/4 period
    w = 2 * np.pi * 4.0
    x = np.exp(-0.01 * w * T_S) * np.sin(w * np.sqrt(1 - 1e-4) * T_S)
    fit = log_decrement(T_S, x, start_fraction=0.8, end_fraction=0.3)
    assert fit.damping_pct == pytest.approx(1.0, abs=0.002)
    a0 = np.exp(-0.01 * w / (4 * 4.0))  # first crest at a quarter period
    assert fit.amplitude_start <= 0.8 * a0 < fit.amplitude_start * np.exp(fit.log_decrement)
    assert fit.amplitude_end <= 0.3 * a0 < fit.amplitude_end * np.exp(fit.log_decrement)


def test_undamped_raises_naming_the_fractions():
    x = 0.01 * np.cos(2 * np.pi * 3.0 * T_S)
    with pytest.raises(ValueError, match=r"start_fraction=0\.9.*end_fraction=0\.2"):
        log_decrement(T_S, x)


def test_too_little_decay_raises_on_end_fraction():
    x, _ = free_decay(3.0, 0.0002)  # 60 s only falls to 80 %
    with pytest.raises(ValueError, match=r"never decays to end_fraction=0\.2"):
        log_decrement(T_S, x, start_fraction=0.95)


def test_bad_fractions_raise():
    x, _ = free_decay(3.0, 0.01)
    with pytest.raises(ValueError, match="end_fraction < start_fraction"):
        log_decrement(T_S, x, start_fraction=0.2, end_fraction=0.9)


def test_peak_frequency_of_a_steady_sine_between_bins():
    # 3.0007 Hz lies between 2^18-point bins (0.0019 Hz): the parabola puts it back
    x = np.sin(2 * np.pi * 3.0007 * T_S + 0.3) + 0.5
    assert peak_frequency_hz(x, FS_HZ) == pytest.approx(3.0007, abs=2e-5)


def test_peak_frequency_band_limits():
    x = np.sin(2 * np.pi * 3.0 * T_S) + 0.5 * np.sin(2 * np.pi * 7.0 * T_S)
    assert peak_frequency_hz(x, FS_HZ) == pytest.approx(3.0, abs=1e-3)
    assert peak_frequency_hz(x, FS_HZ, f_min_hz=5.0) == pytest.approx(7.0, abs=1e-3)
    assert peak_frequency_hz(x, FS_HZ, f_max_hz=5.0) == pytest.approx(3.0, abs=1e-3)


def test_equivalent_damping_hand_calculation():
    # Eq. 4.7: 0.5 * (sin(2 pi 3 0.001) - sin(0)) * 2.974 / 15
    #   sin(0.0188496) = 0.0188485;  x 0.5 = 0.00942424;  x 0.198267 = 0.00186852 -> 0.1869 %
    zeta = equivalent_damping_ratio(3.0, 0.001, 0.0, 2.974, 15.0)
    assert 100 * zeta == pytest.approx(0.18685, abs=5e-5)
    # only the skew matters to first order; the accelerometer's own lag removes damping
    assert equivalent_damping_ratio(3.0, 0.002, 0.001, 2.974, 15.0) == pytest.approx(zeta, rel=1e-3)
    assert equivalent_damping_ratio(3.0, 0.0, 0.001, 2.974, 15.0) == pytest.approx(-zeta)
    assert equivalent_damping_ratio(5.0, 0.001, 0.001, 2.974, 15.0) == 0.0


def whole_spectrum_peak_hz(x, fs_hz, f_min_hz, f_max_hz, window):
    """The peak as computed on whole arrays (scipy's rfft of the padded record, every bin's
    magnitude and rfftfreq, a band mask): what peak_frequency_hz must give, bit for bit."""
    y = np.asarray(x, dtype=float)
    n_fft = max(2**17, 1 << int(np.ceil(np.log2(y.size))))
    centred = (y - y.mean()) * (1.0 if window == "boxcar" else signal.get_window(window, y.size, fftbins=True))
    magnitude, freqs = np.abs(fft.rfft(centred, n=n_fft)), fft.rfftfreq(n_fft, d=1.0 / fs_hz)
    band = np.flatnonzero((freqs >= f_min_hz) & (freqs <= f_max_hz))
    k = int(band[np.argmax(magnitude[band])])
    if not band[0] < k < band[-1]:
        return float(freqs[k])
    top = magnitude >= 0.9 * magnitude[k]
    left, right = k - 1, k + 1
    while left > band[0] and top[left - 1]:
        left -= 1
    while right < band[-1] and top[right + 1]:
        right += 1
    half = min(k - left, right - k)
    offsets = np.arange(-half, half + 1)
    c2, c1, _ = np.polyfit(offsets, np.log(magnitude[k + offsets]), 2)
    return float((k + np.clip(-c1 / (2.0 * c2), -half, half)) * fs_hz / n_fft) if c2 < 0 else float(freqs[k])


RECORDS = {
    "decay, 60 s": free_decay(3.0, 0.005)[0],
    "noisy sine, 3 min": np.sin(2 * np.pi * 3.0007 * np.arange(0.0, 180.0, 1 / FS_HZ) + 0.3)
    + 1e-3 * np.random.default_rng(7).standard_normal(90_000),
}


BIN_HZ = fft.rfftfreq(2**17, d=1.0 / FS_HZ)  # the 60 s records' bins; 3 Hz is between bins 786 and 787
BANDS = [(1.5, 6.0), (0.2, 250.0), (3.0008, 6.0), (1.0, 2.999), (BIN_HZ[786], BIN_HZ[787]), (BIN_HZ[785], BIN_HZ[788])]


@pytest.mark.parametrize("name", RECORDS)
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("window", ["boxcar", "hann"])
@pytest.mark.parametrize(("f_min_hz", "f_max_hz"), BANDS)
def test_peak_frequency_is_the_whole_spectrum_computation_to_the_bit(name, dtype, window, f_min_hz, f_max_hz):
    # the band alone, numpy's rfft, a float32 record widened inside: the same numbers, also with
    # the peak on a band edge (bands 3 and 4 cut the 3 Hz peak off) and band edges on bins (5, 6)
    x = RECORDS[name].astype(dtype)
    expected = whole_spectrum_peak_hz(x, FS_HZ, f_min_hz, f_max_hz, window)
    assert peak_frequency_hz(x, FS_HZ, f_min_hz, f_max_hz, window) == expected


def test_peak_frequency_does_not_change_its_input():
    x = RECORDS["decay, 60 s"].copy()
    peak_frequency_hz(x, FS_HZ, window="hann")
    assert np.array_equal(x, RECORDS["decay, 60 s"])


@settings(max_examples=300, deadline=None)
@given(step=st.floats(1e-4, 10.0), k=st.integers(0, 10**6), ulps=st.integers(-3, 3), side=st.sampled_from(["left", "right"]))
def test_searchsorted_multiples_is_searchsorted_on_the_products(step, k, ulps, side):
    # values on, and a few ulps either side of, a product k * step: where rounding decides
    value = float(k * step)
    for _ in range(abs(ulps)):
        value = float(np.nextafter(value, np.inf if ulps > 0 else -np.inf))
    products = np.arange(k + 8) * step
    assert searchsorted_multiples(step, value, side) == int(np.searchsorted(products, value, side))
