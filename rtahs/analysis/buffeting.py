"""Buffeting of a heave-pitch section by vertical turbulence: the frequency-domain prediction.

The reference a time-domain buffeting test is checked against, computed from spectra alone
(nothing here simulates); and the rational approximations the time domain realises.

**Turbulence.** The vertical gust w(t) of von Karman's spectrum (one-sided, per Hz; ESDU 85020's
constants), with sigma_w the gust's standard deviation, L_w its integral length scale and
n = f L_w / U:

    S_w(f) = sigma_w^2 (4 L_w / U) (1 + 755.2 n^2) / (1 + 283.2 n^2)^(11/6)      (``von_karman_vertical``)

**Admittance.** A thin aerofoil of chord B = 2b in a sinusoidal vertical gust (the gust fully
correlated along the span, as in a section-model test) carries the lift (up, per unit span)
L_b = pi rho U B w chi(k) at the quarter chord, so the moment about the mid-chord is
M_b = L_b B / 4 (nose up). chi is Sears's function of k = omega b / U, referred to the mid-chord
(Fung, *An introduction to the theory of aeroelasticity*, Eq. 6.11):

    S(k) = [J0(k) - i J1(k)] C(k) + i J1(k)                                          (``sears``)

with C(k) Theodorsen's function; |S(k)|^2 is close to Liepmann's 1 / (1 + 2 pi k).

**Response.** With the section's structure (``rtahs.analysis.flutter.Section``: Scanlan's axes,
heave down, lift down) and its self-excited forces (flutter derivatives), the transfer matrix
from the buffeting forces to ``[h, alpha]`` at omega = 2 pi f is

    H(f) = [K_s - omega^2 M + i omega (C_s - A_d(K)) - A_s(K)]^(-1),   K = B omega / U,

and the buffeting forces in those axes are ``L_b [-1, B/4]`` (an upward lift is a negative
Scanlan lift). Lift and moment share one gust and one admittance, so only |chi|^2 enters: the
response spectra are ``|H(f) [-1, B/4]|^2 (pi rho U B)^2 |chi(k)|^2 S_w(f)`` and the RMS their
integral's root (``buffeting_response``).

**The RMS estimate's own uncertainty.** For a stationary Gaussian x(t) of one-sided spectrum G(f),
the mean square over a record of length T has (for T much longer than the correlation time)
Var(sigma^2_T) = (2/T) int R(tau)^2 dtau = (1/T) int_0^inf G(f)^2 df (Parseval, with G = 2 S
for the two-sided S). The RMS's relative standard deviation is half the mean square's:

    eps(sigma_T) = (1/2) sqrt( int G^2 df / (T (int G df)^2) )                       (``rms_relative_uncertainty``)

and the record length for a target eps is ``int G^2 df / (4 eps^2 (int G df)^2)``
(``record_length_s``).

**Rational approximations** (the time domain's, ``rtahs.rig.tunnel``): both spectra are realised
by minimum-phase rational filters ``gain prod(1 + s/z_j) / prod(1 + s/p_i)`` with real
negative zeros and poles, fitted in the log of |.|^2 by least squares (``fit_minimum_phase``):
Sears's |S| in s = i k (``SEARS_ZEROS``, ``SEARS_POLES``) and von Karman's sqrt(S_w U /
(sigma_w^2 L_w)) in s = i omega L_w / U (``VON_KARMAN_ZEROS``, ``VON_KARMAN_POLES``, gain 2).
Their largest magnitude errors (``sears_fit_error``, ``von_karman_fit_error``) are 1.9 % on
k in [0.001, 10] and 1.3 % on n in [0.001, 10].
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtahs.analysis.flutter import Section, flat_plate_derivatives, theodorsen

__all__ = [
    "BuffetingResponse",
    "buffeting_response",
    "fit_minimum_phase",
    "gust_state_space",
    "minimum_phase",
    "record_length_s",
    "rms_relative_uncertainty",
    "sears",
    "sears_fit_error",
    "sears_fitted",
    "von_karman_fit_error",
    "von_karman_fitted",
    "von_karman_vertical",
]

# Sears's |S(k)| as a minimum-phase rational function of s = i k (DC gain 1): fit_minimum_phase
# on 400 log-spaced k in [1e-3, 10] from zeros (0.1, 1, 10) and poles (0.07, 0.5, 5, 30)
SEARS_ZEROS = (0.0475823, 0.466276, 3.03262)
SEARS_POLES = (0.0411451, 0.244995, 1.20687, 8.76339)
SEARS_FIT_RANGE = (1e-3, 10.0)
# von Karman's vertical spectrum, sqrt(S_w U / (sigma_w^2 L_w)) = |2 prod(1 + s/z) / prod(1 + s/p)|
# in s = i omega L_w / U: fit_minimum_phase on 400 log-spaced n = f L_w / U in [1e-3, 10], from the same start
VON_KARMAN_GAIN = 2.0
VON_KARMAN_ZEROS = (0.195173, 3.03812, 21.8272)
VON_KARMAN_POLES = (0.245144, 0.602149, 4.19388, 31.1944)
VON_KARMAN_FIT_RANGE = (1e-3, 10.0)
ONE_SIDED_WHITE_INTENSITY = 0.5  # a white noise of one-sided spectrum 1 per Hz: E[xi(t) xi(t + tau)] = delta(tau) / 2


def sears(k: ArrayLike) -> NDArray[np.complex128]:
    """Sears's function at the reduced frequency ``k = omega b / U`` > 0 (module docstring),
    referred to the mid-chord. S(0+) = 1; |S| falls like 1 / sqrt(2 pi k) at large k."""
    from scipy.special import j0, j1  # here, not at import: validating a campaign imports no scipy

    k = np.asarray(k, dtype=float)
    return (j0(k) - 1j * j1(k)) * theodorsen(k) + 1j * j1(k)


def minimum_phase(s: ArrayLike, gain: float, zeros: Sequence[float], poles: Sequence[float]) -> NDArray[np.complex128]:
    """``gain prod(1 + s/z_j) / prod(1 + s/p_i)`` at the complex ``s`` (zeros and poles > 0)."""
    s = np.asarray(s, dtype=complex)
    value = np.full(s.shape, complex(gain))
    for z in zeros:
        value = value * (1.0 + s / z)
    for p in poles:
        value = value / (1.0 + s / p)
    return value


def sears_fitted(k: ArrayLike) -> NDArray[np.complex128]:
    """The time domain's admittance at ``k``: the minimum-phase fit of |S(k)| (its phase is not Sears's)."""
    return minimum_phase(1j * np.asarray(k, dtype=float), 1.0, SEARS_ZEROS, SEARS_POLES)


def von_karman_vertical(frequency_hz: ArrayLike, wind_speed_m_s: float, sigma_w_m_s: float, length_scale_m: float) -> NDArray[np.float64]:
    """Von Karman's one-sided vertical-gust spectrum S_w(f) [m^2/s^2/Hz] (module docstring)."""
    n = np.asarray(frequency_hz, dtype=float) * length_scale_m / wind_speed_m_s
    return sigma_w_m_s**2 * 4.0 * length_scale_m / wind_speed_m_s * (1.0 + 755.2 * n**2) / (1.0 + 283.2 * n**2) ** (11.0 / 6.0)


def von_karman_fitted(frequency_hz: ArrayLike, wind_speed_m_s: float, sigma_w_m_s: float, length_scale_m: float) -> NDArray[np.float64]:
    """The spectrum the time domain's gust has: the rational fit of ``von_karman_vertical``."""
    scale = length_scale_m / wind_speed_m_s
    shape = minimum_phase(2j * np.pi * np.asarray(frequency_hz, dtype=float) * scale, VON_KARMAN_GAIN, VON_KARMAN_ZEROS, VON_KARMAN_POLES)
    return sigma_w_m_s**2 * scale * np.abs(shape) ** 2


def fit_minimum_phase(x: ArrayLike, magnitude_squared: ArrayLike, gain: float, zeros: Sequence[float],
                      poles: Sequence[float]) -> tuple[tuple[float, ...], tuple[float, ...], float]:
    """Zeros and poles (> 0) of ``minimum_phase(i x, gain, .)`` whose |.|^2 fits
    ``magnitude_squared`` at the points ``x`` in the least-squares sense of its logarithm, from
    the starting ``zeros`` and ``poles`` (their logarithms are the unknowns: they stay positive, the
    filter stable and minimum-phase); and the fit's largest relative magnitude error
    ``max |(|H| / sqrt(target)) - 1|``."""
    from scipy.optimize import least_squares

    x, target = np.asarray(x, dtype=float), np.asarray(magnitude_squared, dtype=float)
    n_zeros = len(zeros)

    def residual(log_roots: NDArray[np.float64]) -> NDArray[np.float64]:
        roots = np.exp(log_roots)
        return np.log(np.abs(minimum_phase(1j * x, gain, roots[:n_zeros], roots[n_zeros:])) ** 2) - np.log(target)

    solution = least_squares(residual, np.log(np.concatenate([zeros, poles])), method="lm", xtol=1e-14, ftol=1e-14)
    roots = np.exp(solution.x)
    fitted = np.abs(minimum_phase(1j * x, gain, roots[:n_zeros], roots[n_zeros:]))
    return tuple(map(float, roots[:n_zeros])), tuple(map(float, roots[n_zeros:])), float(np.max(np.abs(fitted / np.sqrt(target) - 1.0)))


def sears_fit_error(n_points: int = 2000) -> float:
    """Largest relative error of ``sears_fitted``'s magnitude against |S| on ``SEARS_FIT_RANGE``."""
    k = np.logspace(*np.log10(SEARS_FIT_RANGE), n_points)
    return float(np.max(np.abs(np.abs(sears_fitted(k)) / np.abs(sears(k)) - 1.0)))


def von_karman_fit_error(n_points: int = 2000) -> float:
    """Largest relative error of the fitted gust's spectral magnitude, sqrt(S_fit / S_w), on
    ``VON_KARMAN_FIT_RANGE`` of n = f L / U."""
    n = np.logspace(*np.log10(VON_KARMAN_FIT_RANGE), n_points)
    return float(np.max(np.abs(np.sqrt(von_karman_fitted(n, 1.0, 1.0, 1.0) / von_karman_vertical(n, 1.0, 1.0, 1.0)) - 1.0)))


def _diagonal_realisation(gain: float, zeros: Sequence[float], poles: Sequence[float], time_scale_s: float):
    """``(A, B, C, D)`` of ``minimum_phase(s T, gain, zeros, poles)`` (T = ``time_scale_s``) by
    partial fractions: distinct real poles -p_i / T on the diagonal, B = 1, C the residues."""
    rates = np.asarray(poles, dtype=float) / time_scale_s
    zero_rates = np.asarray(zeros, dtype=float) / time_scale_s
    residues = np.empty(rates.size)
    for i, rate in enumerate(rates):  # (s + p_i) H(s) at s = -p_i
        others = np.delete(rates, i)
        residues[i] = gain * rate * np.prod(1.0 - rate / zero_rates) / np.prod(1.0 - rate / others)
    direct = gain * np.prod(rates) / np.prod(zero_rates) if len(zeros) == len(poles) else 0.0
    return np.diag(-rates), np.ones((rates.size, 1)), residues[None, :], direct


def gust_state_space(wind_speed_m_s: float, sigma_w_m_s: float, length_scale_m: float,
                     half_chord_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(A, B, C)`` of the continuous system x' = A x + B xi from a white noise xi of one-sided
    spectrum 1 per Hz to the outputs ``C x = [w, w_chi]``: the gust w [m/s] of the fitted von
    Karman spectrum (``von_karman_fitted``) and w_chi, the gust through the fitted Sears
    admittance (``sears_fitted``), whose lift is ``pi rho U B w_chi``. Diagonal (partial-fraction)
    realisations of the two filters in series."""
    a1, b1, c1, _ = _diagonal_realisation(VON_KARMAN_GAIN * sigma_w_m_s * np.sqrt(length_scale_m / wind_speed_m_s), VON_KARMAN_ZEROS,
                                          VON_KARMAN_POLES, length_scale_m / wind_speed_m_s)
    a2, b2, c2, d2 = _diagonal_realisation(1.0, SEARS_ZEROS, SEARS_POLES, half_chord_m / wind_speed_m_s)
    n1, n2 = a1.shape[0], a2.shape[0]
    a = np.block([[a1, np.zeros((n1, n2))], [b2 @ c1, a2]])
    b = np.vstack([b1, np.zeros((n2, 1))])
    c = np.vstack([np.hstack([c1, np.zeros((1, n2))]), np.hstack([d2 * c1, c2])])
    return a, b, c


@dataclass(frozen=True)
class BuffetingResponse:
    """One-sided response spectra of heave [m^2/Hz] and pitch [rad^2/Hz] on ``frequency_hz``, and
    their RMS [m, rad]."""

    frequency_hz: NDArray[np.float64]
    heave_m2_hz: NDArray[np.float64]
    pitch_rad2_hz: NDArray[np.float64]

    @property
    def rms_heave_m(self) -> float:
        return float(np.sqrt(np.trapezoid(self.heave_m2_hz, self.frequency_hz)))

    @property
    def rms_pitch_rad(self) -> float:
        return float(np.sqrt(np.trapezoid(self.pitch_rad2_hz, self.frequency_hz)))


FREQUENCY_STEP_HZ = 2e-4  # the prediction's grid: a few points across the narrowest resonance (0.5 % at 0.5 Hz: 5e-3 Hz)


def buffeting_response(section: Section, wind_speed_m_s: float, sigma_w_m_s: float, length_scale_m: float, max_frequency_hz: float,
                       derivatives: Callable[[NDArray[np.float64]], NDArray[np.float64]] = flat_plate_derivatives,
                       admittance: Callable[[ArrayLike], NDArray[np.complex128]] = sears,
                       spectrum: Callable[..., NDArray[np.float64]] = von_karman_vertical) -> BuffetingResponse:
    """The section's buffeting response spectra (module docstring) on a grid of
    ``FREQUENCY_STEP_HZ`` from one step up to ``max_frequency_hz``. ``derivatives``: K (an array)
    -> the eight flutter derivatives (``DERIVATIVE_NAMES``' order, each an array like K);
    ``admittance`` of k = omega b / U; ``spectrum(f, U, sigma_w, L)``. The defaults are the exact
    flat plate, Sears and von Karman; the time domain's approximations are
    ``flat_plate_derivatives(K, jones_theodorsen)``, ``sears_fitted`` and ``von_karman_fitted``."""
    if not (wind_speed_m_s > 0 and sigma_w_m_s >= 0 and length_scale_m > 0 and max_frequency_hz > FREQUENCY_STEP_HZ):
        raise ValueError(f"need U > 0, sigma_w >= 0, L > 0 and a band above {FREQUENCY_STEP_HZ} Hz: got U = {wind_speed_m_s}, "
                         f"sigma_w = {sigma_w_m_s}, L = {length_scale_m}, f_max = {max_frequency_hz}")
    f = np.arange(FREQUENCY_STEP_HZ, max_frequency_hz + 0.5 * FREQUENCY_STEP_HZ, FREQUENCY_STEP_HZ)
    omega, U, B, rho = 2 * np.pi * f, wind_speed_m_s, section.width_m, section.air_density_kg_m3
    K = B * omega / U
    H1, H2, H3, H4, A1, A2, A3, A4 = derivatives(K)
    mass, damping, stiffness = section.matrices()
    q_damping, q_stiffness = 0.5 * rho * U * B * K, 0.5 * rho * U**2 * K**2  # Section.aerodynamic, for every K at once
    aero_damping = np.array([[H1, H2 * B], [A1 * B, A2 * B**2]]) * q_damping
    aero_stiffness = np.array([[H4, H3 * B], [A4 * B, A3 * B**2]]) * q_stiffness
    impedance = (stiffness[:, :, None] - omega**2 * mass[:, :, None] + 1j * omega * (damping[:, :, None] - aero_damping)
                 - aero_stiffness).transpose(2, 0, 1)
    shape = np.linalg.solve(impedance, np.broadcast_to(np.array([-1.0, B / 4.0]), (f.size, 2))[..., None])[..., 0]
    lift = (np.pi * rho * U * B) ** 2 * np.abs(admittance(0.5 * K)) ** 2 * spectrum(f, U, sigma_w_m_s, length_scale_m)
    return BuffetingResponse(f, np.abs(shape[:, 0]) ** 2 * lift, np.abs(shape[:, 1]) ** 2 * lift)


def rms_relative_uncertainty(frequency_hz: ArrayLike, spectrum: ArrayLike, record_s: float) -> float:
    """Relative standard deviation of the RMS of a Gaussian record of ``record_s`` whose one-sided
    spectrum is ``spectrum`` on ``frequency_hz`` (module docstring)."""
    f, g = np.asarray(frequency_hz, dtype=float), np.asarray(spectrum, dtype=float)
    return float(0.5 * np.sqrt(np.trapezoid(g**2, f) / (record_s * np.trapezoid(g, f) ** 2)))


def record_length_s(frequency_hz: ArrayLike, spectrum: ArrayLike, relative_uncertainty: float) -> float:
    """The record length [s] whose RMS has ``relative_uncertainty`` (``rms_relative_uncertainty`` inverted)."""
    return rms_relative_uncertainty(frequency_hz, spectrum, 1.0) ** 2 / relative_uncertainty**2
