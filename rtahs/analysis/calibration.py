"""Sensor skew and moving mass from a model moved without wind (the calibration of Eq. 2.2).

Without wind the load cells carry only the model's inertia, F_M = -M_E a (Eq. 2.2 with F_W = 0),
each sensor after its own delay: F_M(t) = -M_E a(t - tau_F), a_M(t) = a(t - tau_a). The
frequency response of -F_M against a_M is therefore

    H(f) = M_E exp(-i 2 pi f s),    s = tau_F - tau_a (the skew of Eq. 4.7),

a magnitude equal to the moving mass and a phase linear in frequency whose slope is the skew.
``identify`` estimates H with the H1 estimator (``frf.frequency_response``), fits the phase
by weighted least squares through the origin and averages the magnitude, each bin weighted by the
inverse variance its coherence gives (Bendat & Piersol, *Random Data*, 4th ed., Table 9.6:
sigma[phase] = sigma[|H|]/|H| = sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_d)) for n_d averages).
The same holds for pitch with the moment and I_E.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtahs.analysis.frf import FrequencyResponse, frequency_response

__all__ = ["Calibration", "identify", "averages_of", "phase_uncertainty_rad"]


@dataclass(frozen=True)
class Calibration:
    """Skew and gain of ``-force`` against ``acceleration`` over the coherent band.

    ``skew_ms`` [ms]: positive when the force lags the acceleration (the load cell's delay minus
    the accelerometer's); ``skew_uncertainty_ms`` [ms] its standard uncertainty; ``gain`` the
    mean |H| (the moving mass [kg], or inertia [kg m^2] for pitch) and ``gain_uncertainty`` its
    standard uncertainty, in the same unit; ``n_points`` the bins used. ``frf`` is the whole
    estimate, ``used`` marks the bins of the fit and ``phase_deg`` is the phase of H wrapped to
    (-180, 180] deg (a skew of a few ms is a few tens of degrees at most in the band).
    """

    skew_ms: float
    skew_uncertainty_ms: float
    gain: float
    gain_uncertainty: float
    n_points: int
    frf: FrequencyResponse
    phase_deg: NDArray[np.float64]
    used: NDArray[np.bool_]


def averages_of(n_samples: int, nperseg: int) -> int:
    """The number of Welch segments (half-overlapping) in a record of ``n_samples``: n_d of the
    uncertainties (the segments scipy averages; a partial one at the end is dropped)."""
    step = nperseg - nperseg // 2
    return (n_samples - nperseg // 2) // step


def phase_uncertainty_rad(coherence: NDArray[np.float64], n_averages: int) -> NDArray[np.float64]:
    """Standard deviation of the H1 phase [rad], equal to the relative one of |H| [-]:
    sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_d)) (Bendat & Piersol, Table 9.6)."""
    gamma2 = np.asarray(coherence, dtype=float)
    return np.sqrt(1.0 - gamma2) / np.sqrt(gamma2 * 2.0 * n_averages)


def identify(acceleration: ArrayLike, force: ArrayLike, fs_hz: float, nperseg: int,
             f_min_hz: float, f_max_hz: float, min_coherence: float) -> Calibration:
    """Skew and gain of ``-force`` against ``acceleration`` (equal-length records at ``fs_hz``).

    Bins in [``f_min_hz``, ``f_max_hz``] with coherence at least ``min_coherence`` (below 1) are
    used. Phase: phi_k = -2 pi f_k s, weights w_k = 1 / sigma_k^2 (``phase_uncertainty_rad``), so
    s = -sum(w f phi) / (2 pi sum(w f^2)) and u(s) = 1 / (2 pi sqrt(sum(w f^2))). Gain: the
    intercept of the weighted fit |H_k| = gain + b f_k^2 (weights 1 / (sigma_k |H_k|)^2) and its
    standard uncertainty: a sensor's filter departs from a flat magnitude as f^2 at low frequency
    (a linear fractional-delay interpolation of mu ticks by mu (1 - mu) (2 pi f dt)^2 / 2, 0.8 %
    at 20 Hz for half a 2 ms tick), so the mass is the f -> 0 limit, not the band's mean. Each
    uncertainty is multiplied by the Birge ratio sqrt(chi^2 / (n - p)) when that exceeds 1, so
    that a residue the model does not explain widens it. The uncertainties are the random part
    (the coherence's); the Welch estimate of a delay also carries a bias of order skew x
    (skew / segment length), a few microseconds for a 1 ms skew and 4 s segments.

    Raises ValueError if fewer than 3 bins qualify.
    """
    a = np.asarray(acceleration, dtype=float)
    minus_force = -np.asarray(force, dtype=float)
    frf = frequency_response(a, minus_force, fs_hz, nperseg)
    f = frf.frequency_hz
    with np.errstate(invalid="ignore"):
        used = (f >= f_min_hz) & (f <= f_max_hz) & (frf.coherence >= min_coherence) & (frf.coherence < 1.0)
    n = int(used.sum())
    if n < 3:
        raise ValueError(f"only {n} frequency bins in [{f_min_hz}, {f_max_hz}] Hz have coherence >= {min_coherence}; "
                         "at least 3 are needed: lengthen the record, widen the band or lower min_coherence")
    phase_deg = (frf.phase_deg + 180.0) % 360.0 - 180.0  # the unwrap's branch outside the band does not matter here
    sigma = phase_uncertainty_rad(frf.coherence[used], averages_of(a.size, nperseg))
    fu, phi = f[used], np.radians(phase_deg[used])
    w = 1.0 / sigma**2
    sum_wf2 = float(np.sum(w * fu**2))
    skew_s = -float(np.sum(w * fu * phi)) / (2 * np.pi * sum_wf2)
    skew_u = _birge(w, phi + 2 * np.pi * fu * skew_s) / (2 * np.pi * np.sqrt(sum_wf2))
    magnitude = frf.magnitude[used]
    design = np.column_stack([np.ones(n), fu**2])  # |H| = gain + b f^2: the gain is the f -> 0 limit
    w_gain = 1.0 / (sigma * magnitude) ** 2
    normal = design.T @ (w_gain[:, None] * design)
    coefficients = np.linalg.solve(normal, design.T @ (w_gain * magnitude))
    gain = float(coefficients[0])
    gain_u = _birge(w_gain, magnitude - design @ coefficients, 2) * float(np.sqrt(np.linalg.inv(normal)[0, 0]))
    return Calibration(skew_ms=skew_s * 1e3, skew_uncertainty_ms=skew_u * 1e3, gain=gain, gain_uncertainty=gain_u,
                       n_points=n, frf=frf, phase_deg=phase_deg, used=used)


def _birge(weights: NDArray[np.float64], residuals: NDArray[np.float64], n_fitted: int = 1) -> float:
    """max(1, sqrt(chi^2 / (n - n_fitted))) of weighted residuals."""
    chi2 = float(np.sum(weights * residuals**2))
    return max(1.0, float(np.sqrt(chi2 / (residuals.size - n_fitted))))
