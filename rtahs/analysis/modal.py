"""Modal parameters of a multi-mode free decay: the Eigensystem Realization Algorithm (ERA).

Juang & Pappa (1985): the free response ``y_k`` (n_channels per sample) of a linear system is
``C A^k x_0``; the block Hankel matrices of the samples, ``H0[i, j] = y_{i+j}`` and
``H1[i, j] = y_{i+j+1}``, give, from the truncated SVD ``H0 ~ U S V^T`` of the system's order,
the state matrix ``A = S^-1/2 U^T H1 V S^-1/2`` of a balanced realisation. Each complex pair of
A's eigenvalues z is one mode: ``s = ln z / dt``, frequency ``|s| / 2 pi``, damping ratio
``-Re s / |s|``. A free decay is the impulse response from its initial state, so ERA applies to it
directly. Channels of different units (m, rad) are scaled to unit RMS first, so that each weighs
the same in the SVD; the modes do not depend on that scaling.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["IdentifiedMode", "era_modes"]


@dataclass(frozen=True)
class IdentifiedMode:
    """One identified mode: frequency [Hz], damping ratio [-], and its shape (complex, one value
    per channel, in the channels' own units, the largest entry 1)."""

    frequency_hz: float
    damping_ratio: float
    shape: tuple[complex, ...]


def era_modes(response: ArrayLike, dt_s: float, n_modes: int, n_block_rows: int | None = None) -> list[IdentifiedMode]:
    """The ``n_modes`` oscillating modes of a free decay ``response`` (n_samples x n_channels, or
    n_samples for one channel) sampled every ``dt_s`` [s], by ERA, sorted by frequency.

    ``n_block_rows``: the Hankel matrix's block rows (default: a third of the samples, at most
    200); its columns take the rest. Decimate a finely sampled record first: the Hankel matrix
    must span a few periods of the slowest mode. Raises ``ValueError`` when the record is too short
    for the order or has a flat channel, and ``ArithmeticError`` when the realised system has fewer
    oscillating modes than asked for."""
    y = np.asarray(response, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    n_samples, n_channels = y.shape
    if not (dt_s > 0 and np.isfinite(dt_s)):
        raise ValueError(f"dt_s must be finite and > 0, got {dt_s}")
    if n_modes < 1:
        raise ValueError(f"n_modes must be at least 1, got {n_modes}")
    if not np.all(np.isfinite(y)):
        raise ValueError("the response holds NaN or infinite samples")
    rows = n_block_rows if n_block_rows is not None else min(200, n_samples // 3)
    columns = n_samples - rows - 1
    order = 2 * n_modes
    if rows * n_channels < order or columns < order:
        raise ValueError(f"{n_samples} samples are too few for {n_modes} modes with {rows} block rows")
    scale = np.sqrt(np.mean(y**2, axis=0))
    if np.any(scale == 0):
        raise ValueError("a channel of the response is zero throughout")
    scaled = y / scale
    # block Hankel matrices by strided views: H0[i*n_channels + c, j] = y[i + j, c]
    windows = np.lib.stride_tricks.sliding_window_view(scaled, rows, axis=0)  # (n_samples - rows + 1, n_channels, rows)
    h0 = windows[:columns].transpose(2, 1, 0).reshape(rows * n_channels, columns)
    h1 = windows[1 : columns + 1].transpose(2, 1, 0).reshape(rows * n_channels, columns)
    u, singular, vt = np.linalg.svd(h0, full_matrices=False)
    u, singular, v = u[:, :order], singular[:order], vt[:order].T
    root = 1.0 / np.sqrt(singular)
    state = (root[:, None] * (u.T @ h1 @ v)) * root[None, :]
    output = (u[:n_channels] * np.sqrt(singular)[None, :]) * scale[:, None]  # C of the balanced realisation
    eigenvalues, vectors = np.linalg.eig(state)
    modes = []
    for z, vector in zip(eigenvalues, vectors.T):
        if z.imag <= 0:
            continue  # one of each conjugate pair; real poles do not oscillate
        s = np.log(z) / dt_s
        shape = output @ vector
        shape = shape / shape[np.argmax(np.abs(shape))]
        modes.append(IdentifiedMode(abs(s) / (2 * np.pi), -s.real / abs(s), tuple(complex(v) for v in shape)))
    if len(modes) < n_modes:
        raise ArithmeticError(f"the realisation of order {order} has {len(modes)} oscillating modes, not {n_modes}")
    return sorted(modes, key=lambda mode: mode.frequency_hz)
