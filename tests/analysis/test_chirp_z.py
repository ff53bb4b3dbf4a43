"""``rtahs.analysis.chirp_z`` computes ``scipy.signal.CZT``'s numbers, bit for bit, without scipy.signal."""

import numpy as np
import pytest
from scipy import fft, signal

from rtahs.analysis.chirp_z import ChirpZ, next_fast_len


def test_next_fast_len_is_scipys_for_complex_transforms():
    for target in [*range(1, 600), 32768 + 1180, 65535, 65537, 99991, 131072 + 19000, 1_000_003]:
        assert next_fast_len(target) == fft.next_fast_len(target, real=False), target
    with pytest.raises(ValueError, match="positive"):
        next_fast_len(0)


@pytest.mark.parametrize(("block", "n_fft", "lo", "hi"), [(32768, 2**21, 3000, 25000), (32768, 2**20, 1000, 4000), (4096, 2**18, 7, 900)])
def test_band_bins_are_scipys_to_the_bit(block, n_fft, lo, hi):
    w, a = np.exp(-2j * np.pi / n_fft), np.exp(2j * np.pi * lo / n_fft)
    ours, scipys = ChirpZ(block, hi - lo + 1, w, a), signal.CZT(block, m=hi - lo + 1, w=w, a=a)
    x = np.random.default_rng(lo).standard_normal(block)
    assert ours(x).tobytes() == scipys(x).tobytes()
    exact = np.fft.fft(x, n_fft)[lo : hi + 1]  # and it is the DFT's band, to the precision of the
    assert np.max(np.abs(ours(x) - exact)) < 1e-8 * np.max(np.abs(exact))  # chirp's powers at k^2 ~ 1e9 (4e-9 of this noise's peak)


def test_a_block_of_the_wrong_length():
    with pytest.raises(ValueError, match="blocks of 8 samples"):
        ChirpZ(8, 4, np.exp(-2j * np.pi / 64), 1.0)(np.zeros(9))
