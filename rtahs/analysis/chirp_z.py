"""The chirp z-transform, ``scipy.signal.CZT``'s arithmetic in numpy alone.

A long free record's spectrum is taken block by block at the band's bins (``damping.
band_spectrum_by_blocks``); ``scipy.signal`` costs ~0.5 s and ~45 MB to import, more than the
transform itself. Same steps as scipy's (Bluestein's algorithm: the chirp's powers
``w ** (k**2 / 2)``, a zero-padded FFT of ``next_fast_len(n + m - 1)`` points) with numpy's FFT,
which is the same pocketfft: the same bits (``tests/analysis/test_chirp_z.py`` compares them).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["ChirpZ", "next_fast_len"]

_FACTORS = (2, 3, 5, 7, 11)  # the radices of pocketfft's complex transforms


def next_fast_len(target: int) -> int:
    """The least n >= ``target`` whose prime factors are all in 2, 3, 5, 7, 11: the length of a
    fast complex FFT (``scipy.fft.next_fast_len(target, real=False)``)."""
    if target < 1:
        raise ValueError(f"target must be a positive length, got {target}")
    n = target
    while True:
        rest = n
        for factor in _FACTORS:
            while rest % factor == 0:
                rest //= factor
        if rest == 1:
            return n
        n += 1


class ChirpZ:
    """``m`` points of the z-transform of an ``n``-sample block at ``a * w ** -k`` (k = 0 .. m-1):
    with ``w = exp(-2 pi i / N)`` and ``a = exp(2 pi i lo / N)``, bins ``lo .. lo + m - 1`` of the
    block's ``N``-point DFT (``scipy.signal.CZT(n, m, w, a)``)."""

    def __init__(self, n: int, m: int, w: complex, a: complex) -> None:
        k = np.arange(max(m, n), dtype=np.min_scalar_type(-max(m, n) ** 2))
        chirp = w ** (k**2 / 2.0)
        self.n, self._nfft = n, next_fast_len(n + m - 1)
        self._pre = (1.0 * a) ** -k[:n] * chirp[:n]
        self._kernel = np.fft.fft(1 / np.hstack((chirp[n - 1 : 0 : -1], chirp[:m])), self._nfft)
        self._post = chirp[:m]
        self._bins = slice(n - 1, n + m - 1)

    def __call__(self, x: NDArray) -> NDArray[np.complex128]:
        if x.shape[-1] != self.n:
            raise ValueError(f"the transform is for blocks of {self.n} samples, not {x.shape[-1]}")
        y = np.fft.ifft(self._kernel * np.fft.fft(x * self._pre, self._nfft))
        return y[self._bins] * self._post
