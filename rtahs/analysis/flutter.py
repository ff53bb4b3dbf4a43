"""Classical flutter analysis of a heave-pitch section: flutter derivatives and the p-k method.

The reference a time-domain flutter test is checked against, computed from the frequency domain
alone (nothing here simulates).

**Conventions** (Scanlan's, as in bridge aeroelasticity): heave h positive downward [m], pitch
alpha positive nose-up [rad], lift L positive downward [N/m], moment M positive nose-up [N m/m],
both per unit span; B the deck width [m]; reduced frequency ``K = B omega / U`` (the flat plate's
half-chord b = B/2, so Theodorsen's ``k = K / 2``); reduced velocity ``U / (f B) = 2 pi / K``.
The self-excited forces of a harmonic motion at circular frequency omega are

    L = 1/2 rho U^2 B   (K H1* h'/U + K H2* B alpha'/U + K^2 H3* alpha + K^2 H4* h/B)
    M = 1/2 rho U^2 B^2 (K A1* h'/U + K A2* B alpha'/U + K^2 A3* alpha + K^2 A4* h/B)

with the eight flutter derivatives ``H1*..H4*, A1*..A4*`` functions of K. A flat plate's follow
from Theodorsen's function ``C(k) = F + iG`` in closed form (``flat_plate_derivatives``; the
elastic axis at mid-chord).

**Structure.** The section's own equations (no static coupling: the elastic axis at the centre of
mass, as a bridge deck's section model):

    m (h'' + 2 zeta_h omega_h h' + omega_h^2 h) = L
    I (alpha'' + 2 zeta_a omega_a alpha' + omega_a^2 alpha) = M

**p-k method** (``pk_modes``): at each wind speed U, for each mode, the reduced frequency is
iterated until the aeroelastic state matrix's eigenvalue lambda, with the aerodynamic damping
and stiffness evaluated at ``K = B |Im lambda| / U``, reproduces its own frequency. The mode's
damping ratio is ``-Re lambda / |lambda|`` and its frequency ``|Im lambda| / 2 pi``. Exact where
the damping is zero (the motion is then harmonic, which the derivatives describe); below flutter
the usual p-k approximation of a lightly damped motion by a harmonic one.

**Flutter** (``flutter_point``): the lowest wind speed at which a mode's damping crosses zero
(bracketed on the speed grid, then solved by Brent's method). ``flutter_determinant`` is the
harmonic flutter condition itself, ``det(K_s - omega^2 M + i omega C_s - i omega A_d - A_s) = 0``
for real omega, which checks the p-k solution independently.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DERIVATIVE_NAMES",
    "FlutterPoint",
    "ModalEstimate",
    "Section",
    "flat_plate_derivatives",
    "first_zero_damping",
    "flutter_determinant",
    "flutter_point",
    "jones_theodorsen",
    "pk_modes",
    "theodorsen",
]

AIR_DENSITY_KG_M3 = 1.225
DERIVATIVE_NAMES = ("H1", "H2", "H3", "H4", "A1", "A2", "A3", "A4")
PK_TOLERANCE = 1e-10  # relative change of the iterated frequency at which the p-k iteration stops
PK_MAX_ITERATIONS = 500
PK_PLAIN_ITERATIONS = 20
PK_RELAXATION = 0.3
SAME_ROOT = 1e-6  # relative distance at which two modes' p-k eigenvalues are one root
ROGER_FLOOR = 1e-3  # Roger's fit weighs each point by 1/|Q|, |Q| taken as at least this fraction of the entry's largest

Derivatives = Callable[[float], NDArray[np.float64]]  # K -> the eight derivatives, DERIVATIVE_NAMES' order

# R. T. Jones's approximation of the Wagner function, phi(s) = 1 - sum A_i exp(-beta_i s) with
# s = U t / b: the time-domain flat plate of rtahs.rig.tunnel uses these lags
JONES_AMPLITUDES = (0.165, 0.335)
JONES_EXPONENTS = (0.0455, 0.3)


def theodorsen(k: ArrayLike) -> NDArray[np.complex128]:
    """Theodorsen's function ``C(k) = H1(k) / (H1(k) + i H0(k))`` (Hankel functions of the second
    kind) of the reduced frequency ``k = b omega / U`` > 0 (b the half-chord). C(0+) = 1,
    C(inf) = 1/2."""
    from scipy.special import hankel2  # here, not at import: validating a campaign imports no scipy

    k = np.asarray(k, dtype=float)
    if np.any(~(k > 0)) or not np.all(np.isfinite(k)):
        raise ValueError(f"reduced frequency k must be finite and > 0, got {k}")
    h1, h0 = hankel2(1, k), hankel2(0, k)
    return h1 / (h1 + 1j * h0)


def jones_theodorsen(k: ArrayLike) -> NDArray[np.complex128]:
    """The frequency response of Jones's two-lag Wagner approximation, the ``C(k)`` the time-domain
    flat plate realises: ``1 - sum A_i i k / (i k + beta_i)`` (``JONES_AMPLITUDES``,
    ``JONES_EXPONENTS``). Its largest error against ``theodorsen`` is about 0.01 in |C| (k < 2)."""
    k = np.asarray(k, dtype=float)
    ik = 1j * k
    return 1.0 - sum(a * ik / (ik + beta) for a, beta in zip(JONES_AMPLITUDES, JONES_EXPONENTS))


def flat_plate_derivatives(reduced_frequency: ArrayLike,
                           circulation: Callable[[ArrayLike], NDArray[np.complex128]] = theodorsen) -> NDArray[np.float64]:
    """The flat plate's eight flutter derivatives at ``K = B omega / U`` (Scanlan's convention,
    the elastic axis at mid-chord), in ``DERIVATIVE_NAMES``' order, from Theodorsen's
    ``C(K/2) = F + iG``:

        H1* = -2 pi F / K                  A1* = pi F / (2K)
        H2* = -pi/(2K) (1 + F + 4G/K)      A2* = pi/(2K) (-1/4 + F/4 + G/K)
        H3* = -pi/(2K^2) (4F - K G)        A3* = pi/(2K^2) (K^2/32 + F - K G/4)
        H4* = pi/2 (1 + 4G/K)              A4* = -pi G / (2K)

    (Theodorsen's lift and moment, apparent mass included, written in Scanlan's form.)
    ``circulation``: Theodorsen's function (default), or ``jones_theodorsen`` for the derivatives
    the time-domain flat plate has. K may be an array: each derivative is then an array like K
    (the result's first axis is the eight)."""
    K = np.asarray(reduced_frequency, dtype=float)
    c = np.asarray(circulation(K / 2.0))
    F, G = c.real, c.imag
    pi = np.pi
    return np.array([
        -2.0 * pi * F / K,
        -pi / (2.0 * K) * (1.0 + F + 4.0 * G / K),
        -pi / (2.0 * K**2) * (4.0 * F - K * G),
        pi / 2.0 * (1.0 + 4.0 * G / K),
        pi * F / (2.0 * K),
        pi / (2.0 * K) * (-0.25 + F / 4.0 + G / K),
        pi / (2.0 * K**2) * (K**2 / 32.0 + F - K * G / 4.0),
        -pi * G / (2.0 * K),
    ])


@dataclass(frozen=True)
class Section:
    """A heave-pitch section per unit span: mass [kg/m], mass moment of inertia [kg m^2/m], still-air
    natural frequencies [Hz] and damping ratios [-], deck width B [m], air density [kg/m^3]."""

    mass_kg_m: float
    inertia_kgm2_m: float
    frequency_heave_hz: float
    frequency_pitch_hz: float
    damping_heave: float
    damping_pitch: float
    width_m: float
    air_density_kg_m3: float = AIR_DENSITY_KG_M3

    def __post_init__(self) -> None:
        positive = ("mass_kg_m", "inertia_kgm2_m", "frequency_heave_hz", "frequency_pitch_hz", "width_m", "air_density_kg_m3")
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"Section.{name} = {value}: must be finite and > 0")
        for name in ("damping_heave", "damping_pitch"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value < 1):
                raise ValueError(f"Section.{name} = {value}: must be in [0, 1)")

    def matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Mass, damping and stiffness matrices (per unit span) of ``[h, alpha]``."""
        wh, wa = 2 * np.pi * self.frequency_heave_hz, 2 * np.pi * self.frequency_pitch_hz
        m, i = self.mass_kg_m, self.inertia_kgm2_m
        return (np.diag([m, i]), np.diag([2 * m * self.damping_heave * wh, 2 * i * self.damping_pitch * wa]),
                np.diag([m * wh**2, i * wa**2]))

    def aerodynamic(self, wind_speed_m_s: float, reduced_frequency: float, derivatives: Derivatives,
                    delay_s: float = 0.0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Aerodynamic damping and stiffness matrices ``(A_d, A_s)``: the self-excited forces are
        ``A_d [h', alpha'] + A_s [h, alpha]`` at ``K = reduced_frequency``. With ``delay_s`` > 0
        the forces reach the structure that much late (a hybrid loop's sensors and residual motor
        lag): at omega = K U / B, (i omega A_d + A_s) exp(-i omega tau) = i omega A_d' + A_s' with
        A_s' = A_s cos(omega tau) + omega A_d sin(omega tau), A_d' = A_d cos(omega tau) - A_s sin(omega tau) / omega."""
        U, B, K, rho = wind_speed_m_s, self.width_m, reduced_frequency, self.air_density_kg_m3
        H1, H2, H3, H4, A1, A2, A3, A4 = derivatives(K)
        damping = 0.5 * rho * U * B * K * np.array([[H1, H2 * B], [A1 * B, A2 * B**2]])
        stiffness = 0.5 * rho * U**2 * K**2 * np.array([[H4, H3 * B], [A4 * B, A3 * B**2]])
        if delay_s == 0.0:
            return damping, stiffness
        omega = K * U / B
        phase = omega * delay_s
        return (damping * np.cos(phase) - stiffness * np.sin(phase) / omega,
                stiffness * np.cos(phase) + omega * damping * np.sin(phase))


@dataclass(frozen=True)
class ModalEstimate:
    """One mode at one wind speed: frequency [Hz] and damping ratio [-] of the coupled system."""

    wind_speed_m_s: float
    frequency_hz: float
    damping_ratio: float


def _eigenvalues(section: Section, wind_speed_m_s: float, reduced_frequency: float,
                 derivatives: Derivatives, delay_s: float = 0.0) -> NDArray[np.complex128]:
    mass, damping, stiffness = section.matrices()
    if wind_speed_m_s > 0:
        aero_damping, aero_stiffness = section.aerodynamic(wind_speed_m_s, reduced_frequency, derivatives, delay_s)
        damping, stiffness = damping - aero_damping, stiffness - aero_stiffness
    inverse = np.linalg.inv(mass)
    state = np.block([[np.zeros((2, 2)), np.eye(2)], [-inverse @ stiffness, -inverse @ damping]])
    return np.linalg.eigvals(state)


def _pk_mode(section: Section, wind_speed_m_s: float, omega_guess: float,
             derivatives: Derivatives, delay_s: float = 0.0) -> complex | None:
    """The eigenvalue (upper half-plane) of the mode near ``omega_guess``, its aerodynamics
    evaluated at its own frequency (``pk_root``)."""
    return pk_root(lambda k: _eigenvalues(section, wind_speed_m_s, k, derivatives, delay_s), wind_speed_m_s, section.width_m, omega_guess)


def pk_root(eigenvalues_at: Callable[[float], NDArray[np.complex128]], wind_speed_m_s: float, width_m: float,
            omega_guess: float) -> complex | None:
    """The p-k iteration of one mode, for any structure: ``eigenvalues_at(k)`` are the aeroelastic
    system's eigenvalues with its aerodynamics at reduced frequency ``k = B omega / U``; returns
    the eigenvalue (upper half-plane) whose frequency is the one its aerodynamics were taken at,
    from ``omega_guess`` [rad/s]; None where the mode no longer oscillates (overdamped) or the
    iteration finds no such frequency. Plain fixed-point steps first, then relaxed ones
    (``PK_RELAXATION``): a heavily damped mode's plain iteration can cycle."""
    omega = omega_guess
    for iteration in range(PK_MAX_ITERATIONS):
        eigenvalues = eigenvalues_at(width_m * omega / wind_speed_m_s)
        upper = eigenvalues[eigenvalues.imag > 0]
        if upper.size == 0:
            return None
        eigenvalue = upper[np.argmin(np.abs(upper.imag - omega))]
        if abs(eigenvalue.imag - omega) <= PK_TOLERANCE * omega:
            return complex(eigenvalue)
        relaxation = 1.0 if iteration < PK_PLAIN_ITERATIONS else PK_RELAXATION
        omega += relaxation * (eigenvalue.imag - omega)
    return None


def pk_modes(section: Section, wind_speeds_m_s: ArrayLike, derivatives: Derivatives = flat_plate_derivatives,
             delay_s: float = 0.0) -> list[list[ModalEstimate]]:
    """Each mode's frequency and damping against wind speed by the p-k method (module docstring).

    ``wind_speeds_m_s``: increasing, > 0 [m/s]. Returns one list per mode, heave-like first
    (the mode that starts at ``frequency_heave_hz``), each tracked from the still-air frequencies
    upwards: each speed's iteration starts from the mode's frequency at the previous speed. A mode
    that stops oscillating (overdamped: a light section's heave at high speed) has NaN frequency
    and damping from that speed on. ``delay_s``: the self-excited forces reach the structure that
    late (``Section.aerodynamic``; a hybrid loop's delays)."""
    return track_modes(lambda speed, omega: _pk_mode(section, speed, omega, derivatives, delay_s),
                       (section.frequency_heave_hz, section.frequency_pitch_hz), wind_speeds_m_s)


def track_modes(mode_near: Callable[[float, float], complex | None], still_air_hz: Sequence[float],
                wind_speeds_m_s: ArrayLike) -> list[list[ModalEstimate]]:
    """Each mode's frequency and damping at each of ``wind_speeds_m_s`` (increasing, > 0 [m/s]),
    one list per mode of ``still_air_hz``: ``mode_near(speed, omega)`` is the p-k eigenvalue
    (``pk_root``) of the mode near ``omega`` [rad/s] at ``speed``, each speed's iteration started
    from the mode's frequency at the previous speed. Two modes on one root (within ``SAME_ROOT``):
    the one that moved further lost its own, it is overdamped. A mode that stops oscillating has
    NaN frequency and damping from that speed on."""
    speeds = np.asarray(wind_speeds_m_s, dtype=float)
    if speeds.ndim != 1 or speeds.size == 0 or np.any(~(speeds > 0)) or np.any(np.diff(speeds) <= 0):
        raise ValueError(f"wind speeds must be a non-empty increasing list of positive speeds [m/s], got {speeds}")
    n = len(still_air_hz)
    previous: list[complex | None] = [complex(0.0, 2 * np.pi * hz) for hz in still_air_hz]
    modes: list[list[ModalEstimate]] = [[] for _ in range(n)]
    for speed in map(float, speeds):
        found = [mode_near(speed, last.imag) if last is not None else None for last in previous]
        for i in range(n):
            for j in range(n):
                mine, other = found[i], found[j]
                if i != j and mine is not None and other is not None and abs(mine - other) <= SAME_ROOT * abs(mine) \
                        and abs(mine - previous[i]) > abs(other - previous[j]):
                    found[i] = None
        for track, eigenvalue in zip(modes, found):
            if eigenvalue is None:  # overdamped from here on: not tracked further
                track.append(ModalEstimate(speed, np.nan, np.nan))
            else:
                track.append(ModalEstimate(speed, eigenvalue.imag / (2 * np.pi), -eigenvalue.real / abs(eigenvalue)))
        previous = found
    return modes


@dataclass(frozen=True)
class FlutterPoint:
    """Where a mode's damping first crosses zero: wind speed [m/s], frequency [Hz], which mode
    (0 heave-like, 1 pitch-like) and the reduced velocity ``U / (f B)`` there."""

    wind_speed_m_s: float
    frequency_hz: float
    mode: int
    reduced_velocity: float


def flutter_point(section: Section, wind_speeds_m_s: ArrayLike, derivatives: Derivatives = flat_plate_derivatives,
                  delay_s: float = 0.0) -> FlutterPoint | None:
    """The lowest speed on or inside the grid ``wind_speeds_m_s`` at which a mode's p-k damping
    crosses zero (None if no mode does), refined by Brent's method to 1e-9 relative; ``delay_s``:
    the self-excited forces reach the structure that late (``Section.aerodynamic``)."""
    speeds = np.asarray(wind_speeds_m_s, dtype=float)
    return first_zero_damping(pk_modes(section, speeds, derivatives, delay_s), speeds,
                              lambda speed, omega: _pk_mode(section, speed, omega, derivatives, delay_s), section.width_m)


def first_zero_damping(tracks: list[list[ModalEstimate]], speeds: NDArray[np.float64],
                       mode_near: Callable[[float, float], complex | None], width_m: float) -> FlutterPoint | None:
    """The lowest speed at which one of the p-k ``tracks`` (one per mode, over ``speeds``) crosses
    zero damping, refined by Brent's method between the two grid speeds that bracket it;
    ``mode_near(speed, omega)`` is that mode's p-k eigenvalue at ``speed`` iterated from ``omega``
    (None if the iteration fails). Shared by ``flutter_point`` and ``modal_flutter.flutter_point``."""
    from scipy.optimize import brentq  # here, not at import: validating a campaign imports no scipy

    found: FlutterPoint | None = None
    for index, track in enumerate(tracks):
        damping = np.array([estimate.damping_ratio for estimate in track])
        crossings = np.flatnonzero((damping[:-1] > 0) & (damping[1:] <= 0))
        if crossings.size == 0:
            continue
        j = int(crossings[0])
        omega_below = 2 * np.pi * track[j].frequency_hz

        def eigenvalue_at(speed: float) -> complex:
            eigenvalue = mode_near(speed, omega_below)
            if eigenvalue is None:
                raise ArithmeticError(f"the p-k iteration lost mode {index} at {speed} m/s, between two speeds it converged at")
            return eigenvalue

        speed = brentq(lambda u: -eigenvalue_at(u).real, speeds[j], speeds[j + 1], xtol=1e-12, rtol=1e-9)
        frequency_hz = eigenvalue_at(speed).imag / (2 * np.pi)
        if found is None or speed < found.wind_speed_m_s:
            found = FlutterPoint(speed, frequency_hz, index, speed / (frequency_hz * width_m))
    return found


class HarmonicModel(Protocol):
    """What ``flutter_determinant`` needs of a structure in the wind: its M, C, K and the
    aerodynamic damping and stiffness at a reduced frequency, in the same coordinates."""

    width_m: float

    def matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...

    def aerodynamic(self, wind_speed_m_s: float, reduced_frequency: float,
                    derivatives: Derivatives) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]: ...


def flutter_determinant(section: HarmonicModel, wind_speed_m_s: float, frequency_hz: float,
                        derivatives: Derivatives = flat_plate_derivatives) -> complex:
    """``det(K_s - omega^2 M + i omega C_s - i omega A_d - A_s)`` for a harmonic motion at
    ``frequency_hz``: zero at a flutter point (the check of ``flutter_point``), scaled by
    ``det(K_s)`` so that it is dimensionless. ``section``: this module's ``Section`` or
    ``modal_flutter.ModalSection`` (the N x N determinant of the modal coordinates)."""
    omega = 2 * np.pi * frequency_hz
    mass, damping, stiffness = section.matrices()
    aero_damping, aero_stiffness = section.aerodynamic(wind_speed_m_s, section.width_m * omega / wind_speed_m_s, derivatives)
    impedance = stiffness - omega**2 * mass + 1j * omega * (damping - aero_damping) - aero_stiffness
    return complex(np.linalg.det(impedance) / np.linalg.det(stiffness))


def table_derivatives(reduced_velocity: ArrayLike, derivatives: ArrayLike) -> Derivatives:
    """The derivatives of a table (``reduced_velocity`` U/(fB) increasing; ``derivatives`` 8 x n in
    ``DERIVATIVE_NAMES``' order) as a function of K = 2 pi / U_r: shape-preserving (PCHIP)
    interpolation in U_r, held at the table's ends outside it."""
    from scipy.interpolate import PchipInterpolator

    velocity, table = np.asarray(reduced_velocity, dtype=float), np.asarray(derivatives, dtype=float)
    interpolant = PchipInterpolator(velocity, table, axis=1, extrapolate=False)

    def at(reduced_frequency: ArrayLike) -> NDArray[np.float64]:
        return interpolant(np.clip(2 * np.pi / np.asarray(reduced_frequency, dtype=float), velocity[0], velocity[-1]))

    return at


def _aerodynamic_transfer(derivatives: NDArray[np.float64], K: NDArray[np.float64]) -> NDArray[np.complex128]:
    """Q(K) (2 x 2 x n): the self-excited lift / (rho U^2 B / 2) and moment / (rho U^2 B^2 / 2) of
    ``[h/B, alpha]`` = ``[h0/B, alpha0] exp(i omega t)``, K^2 [[H4* + i H1*, H3* + i H2*], [A4* + i A1*, A3* + i A2*]]."""
    H1, H2, H3, H4, A1, A2, A3, A4 = derivatives
    return K**2 * np.array([[H4 + 1j * H1, H3 + 1j * H2], [A4 + 1j * A1, A3 + 1j * A2]])


@dataclass(frozen=True)
class RogerFit:
    """Roger's rational-function approximation of the self-excited forces, in the Laplace variable
    p = s B / U (p = iK for a harmonic motion):

        Q(p) = A_0 + A_1 p + A_2 p^2 + sum_l D_l p / (p + gamma_l)

    ``stiffness`` A_0, ``damping`` A_1, ``mass`` A_2 and ``lags`` D_l (2 x 2 each; rows lift and
    moment, columns h/B and alpha, Scanlan's axes), ``lag_rates`` gamma_l (> 0, in units of U/B).
    In the time domain each lag is a state x_l' = q' - gamma_l (U/B) x_l of q = [h/B, alpha], and
    the forces are (rho U^2 B / 2) diag(1, B) [A_0 q + A_1 (B/U) q' + A_2 (B/U)^2 q'' + sum D_l x_l].
    ``error``: the fit's largest |Q_fit - Q| / |Q| on the table (``fit_roger``'s weights)."""

    stiffness: NDArray[np.float64]
    damping: NDArray[np.float64]
    mass: NDArray[np.float64]
    lags: NDArray[np.float64]
    lag_rates: tuple[float, ...]
    error: float

    def transfer(self, reduced_frequency: ArrayLike) -> NDArray[np.complex128]:
        """Q(iK) (2 x 2 x n) of the fit."""
        p = 1j * np.atleast_1d(np.asarray(reduced_frequency, dtype=float))
        q = self.stiffness[..., None] + self.damping[..., None] * p + self.mass[..., None] * p**2
        for lag, rate in zip(self.lags, self.lag_rates):
            q = q + lag[..., None] * p / (p + rate)
        return q

    def derivatives(self, reduced_frequency: ArrayLike) -> NDArray[np.float64]:
        """The eight flutter derivatives the fit has (``DERIVATIVE_NAMES``' order), the time
        domain's own reference for the p-k analysis."""
        K = np.asarray(reduced_frequency, dtype=float)
        q = self.transfer(K).reshape(2, 2, *K.shape) / K**2
        return np.array([q[0, 0].imag, q[0, 1].imag, q[0, 1].real, q[0, 0].real, q[1, 0].imag, q[1, 1].imag, q[1, 1].real, q[1, 0].real])


def fit_roger(reduced_velocity: ArrayLike, derivatives: ArrayLike, n_lags: int) -> RogerFit:
    """Roger's approximation (``RogerFit``) of a derivative table (``table_derivatives``' arguments)
    by linear least squares, entry by entry, on the real and imaginary parts of Q(iK) at the
    table's K = 2 pi / U_r, each point weighted by 1 / |Q| (a relative fit; |Q| no smaller than
    ``ROGER_FLOOR`` of the entry's largest). The ``n_lags`` lag rates are fixed beforehand, spread geometrically
    inside the table's K range: gamma_l = K_min (K_max / K_min)^(l / (n_lags + 1)), l = 1..n_lags."""
    velocity, table = np.asarray(reduced_velocity, dtype=float), np.asarray(derivatives, dtype=float)
    K = 2 * np.pi / velocity
    k_min, k_max = float(K.min()), float(K.max())
    rates = tuple(float(k_min * (k_max / k_min) ** (l / (n_lags + 1))) for l in range(1, n_lags + 1))
    columns_real = [np.ones_like(K), np.zeros_like(K), -(K**2), *(K**2 / (K**2 + g**2) for g in rates)]
    columns_imag = [np.zeros_like(K), K, np.zeros_like(K), *(K * g / (K**2 + g**2) for g in rates)]
    design = np.vstack([np.column_stack(columns_real), np.column_stack(columns_imag)])
    target = _aerodynamic_transfer(table, K)
    scale = np.maximum(np.abs(target), ROGER_FLOOR * np.abs(target).max(axis=2, keepdims=True))  # a relative fit
    coefficients = np.empty((3 + n_lags, 2, 2))
    for i in range(2):
        for j in range(2):
            weight = np.concatenate([1 / scale[i, j], 1 / scale[i, j]])
            rhs = np.concatenate([target[i, j].real, target[i, j].imag])
            coefficients[:, i, j] = np.linalg.lstsq(design * weight[:, None], rhs * weight, rcond=None)[0]
    fit = RogerFit(coefficients[0], coefficients[1], coefficients[2], coefficients[3:], rates, 0.0)
    return RogerFit(fit.stiffness, fit.damping, fit.mass, fit.lags, rates, float((np.abs(fit.transfer(K) - target) / scale).max()))
