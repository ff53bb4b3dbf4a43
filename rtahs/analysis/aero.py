"""Aerodynamic force coefficients, Scruton number and the VIV amplitude-vs-wind-speed curve."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["VACurve", "force_coefficients", "scruton_number", "va_curve"]

AIR_DENSITY_KG_M3 = 1.225  # thesis section 3.2.1

Coefficient = float | NDArray[np.float64]


def force_coefficients(
    drag_n: ArrayLike,
    lift_n: ArrayLike,
    moment_nm: ArrayLike,
    wind_speed_m_s: ArrayLike,
    width_m: float,
    span_m: float,
    air_density: float = AIR_DENSITY_KG_M3,
) -> tuple[Coefficient, Coefficient, Coefficient]:
    """Static coefficients ``(cd, cl, cm)`` [-] from total (mean) forces on the section model.

    Inputs: total drag and lift [N] and pitching moment [N m] on the model (scalars or arrays,
    broadcast together with ``wind_speed_m_s`` [m/s], which must be > 0); deck width B [m]; model
    span [m]; air density [kg/m^3] (default 1.225). Forces are divided by the span to get forces
    per unit length, then (thesis Eq. 3.3)
    ``C_D = F_D / (0.5 rho U^2 B)``, ``C_L = F_L / (0.5 rho U^2 B)``, ``C_M = M / (0.5 rho U^2 B^2)``.
    Note: the thesis normalises drag by the width B as well (not the depth D); a C_D referred to
    D is ``cd * B / D``.
    Output: floats for scalar inputs, else arrays of the broadcast shape.
    """
    if not width_m > 0 or not span_m > 0 or not air_density > 0:
        raise ValueError(
            f"width_m, span_m and air_density must be positive, got {width_m}, {span_m}, {air_density}"
        )
    u = np.asarray(wind_speed_m_s, dtype=float)
    if np.any(~(u > 0)):
        raise ValueError(f"wind_speed_m_s must be positive, got {wind_speed_m_s}")
    q_b = 0.5 * air_density * u**2 * width_m  # dynamic pressure x width [N/m]
    cd = np.asarray(drag_n, dtype=float) / span_m / q_b  # Eq. 3.3 (drag on B)
    cl = np.asarray(lift_n, dtype=float) / span_m / q_b  # Eq. 3.3
    cm = np.asarray(moment_nm, dtype=float) / span_m / (q_b * width_m)  # Eq. 3.3 (moment on B^2)
    if cd.ndim == 0 and cl.ndim == 0 and cm.ndim == 0:
        return float(cd), float(cl), float(cm)
    return cd, cl, cm


def scruton_number(
    mass_per_length_kg_m: float,
    damping_ratio: float,
    air_density: float,
    width_m: float,
    depth_m: float,
) -> float:
    """Scruton number ``Sc = 2 pi m zeta / (rho B D)`` [-].

    Inputs: mass per unit span m [kg/m]; damping ratio zeta [-] (a fraction, not %); air
    density rho [kg/m^3]; deck width B [m] and depth D [m].
    Thesis Eq. 4.9 prints ``2 pi zeta / (rho B^2)``, which lacks the mass and is not
    dimensionless; the form above (DESIGN.md section 5) reproduces Table 4.2's 68/128/214 for
    zeta = 1.2/2.25/3.75 % with m/(rho B D) = 906.
    """
    if not air_density > 0 or not width_m > 0 or not depth_m > 0:
        raise ValueError(
            f"air_density, width_m and depth_m must be positive, got {air_density}, {width_m}, {depth_m}"
        )
    return float(2.0 * np.pi * mass_per_length_kg_m * damping_ratio / (air_density * width_m * depth_m))  # Eq. 4.9 (with m)


@dataclass(frozen=True)
class VACurve:
    """Summary of a VIV amplitude vs wind-speed curve.

    ``peak_amplitude`` (unit of the input amplitudes) at ``wind_speed_at_peak_m_s`` [m/s];
    ``lock_in_lower_m_s`` / ``lock_in_upper_m_s`` [m/s]: where the amplitude crosses
    ``threshold_fraction * peak_amplitude`` on either side of the peak, linearly interpolated
    between sampled speeds. If the curve never drops below the threshold on a side, that limit is
    the extreme sampled speed and ``lock_in_closed`` is False.
    """

    peak_amplitude: float
    wind_speed_at_peak_m_s: float
    lock_in_lower_m_s: float
    lock_in_upper_m_s: float
    threshold_fraction: float
    lock_in_closed: bool


def va_curve(wind_speed_m_s: ArrayLike, amplitude: ArrayLike, threshold_fraction: float = 0.2) -> VACurve:
    """Peak and lock-in range of a VIV response curve.

    Inputs: wind speeds [m/s] and response amplitudes (any unit, >= 0), equal length, any order;
    amplitudes at repeated speeds are averaged. ``threshold_fraction`` in (0, 1).
    The lock-in range is the contiguous interval around the (first) peak where
    ``amplitude > threshold_fraction * peak``; its ends are the linearly interpolated crossings.
    Raises ValueError for mismatched lengths, non-finite values, an empty input or a zero peak.
    """
    u = np.asarray(wind_speed_m_s, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    if u.shape != a.shape or u.ndim != 1 or u.size == 0:
        raise ValueError(f"wind_speed_m_s and amplitude must be non-empty 1-D, equal length: {u.shape} vs {a.shape}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(a))):
        raise ValueError("wind_speed_m_s and amplitude must be finite")
    if not 0 < threshold_fraction < 1:
        raise ValueError(f"threshold_fraction must be in (0, 1), got {threshold_fraction}")
    speeds, inverse = np.unique(u, return_inverse=True)
    amps = np.bincount(inverse, weights=a) / np.bincount(inverse)
    k = int(np.argmax(amps))
    peak = float(amps[k])
    if not peak > 0:
        raise ValueError("the amplitude is never positive: no peak")
    level = threshold_fraction * peak
    closed = True

    below = np.flatnonzero(amps[:k] <= level)
    if below.size:
        j = int(below[-1])  # amps[j] <= level < amps[j + 1]
        lower = float(np.interp(level, amps[j : j + 2], speeds[j : j + 2]))
    else:
        lower, closed = float(speeds[0]), False
    above = np.flatnonzero(amps[k + 1 :] <= level)
    if above.size:
        j = k + 1 + int(above[0])  # amps[j - 1] > level >= amps[j]
        lower_amp, upper_amp = amps[j], amps[j - 1]
        upper = float(np.interp(level, [lower_amp, upper_amp], [speeds[j], speeds[j - 1]]))
    else:
        upper, closed = float(speeds[-1]), False
    return VACurve(
        peak_amplitude=peak,
        wind_speed_at_peak_m_s=float(speeds[k]),
        lock_in_lower_m_s=lower,
        lock_in_upper_m_s=upper,
        threshold_fraction=float(threshold_fraction),
        lock_in_closed=closed,
    )


def interpolate_coefficients(table_angles_deg: ArrayLike, cd: ArrayLike, cl: ArrayLike, cm: ArrayLike,
                             attack_angle_deg: float) -> tuple[float, float, float]:
    """C_D, C_L, C_M at an attack angle: shape-preserving (PCHIP) interpolation of a table."""
    from scipy.interpolate import PchipInterpolator

    angles = np.asarray(table_angles_deg, dtype=float)
    return tuple(float(PchipInterpolator(angles, np.asarray(c, dtype=float), extrapolate=True)(attack_angle_deg)) for c in (cd, cl, cm))
