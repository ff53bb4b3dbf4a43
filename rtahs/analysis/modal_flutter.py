"""Classical flutter analysis of a structure of N modes seen through one section: the modal p-k method.

The frequency-domain reference of a multi-mode flutter test (issue 16, part 2), the N-mode form of
``rtahs.analysis.flutter`` (whose conventions, flutter derivatives and p-k settings it takes).

**Structure.** N still-air modes of a full bridge, each with modal mass m_i [kg], frequency f_i
[Hz], damping ratio zeta_i and its shape at the section: heave phi_h,i [m per m of modal
coordinate] and pitch phi_a,i [rad per m]. The modal coordinates q (metres: a mode normalised to
its own heave, as bridge modes usually are) obey

    M q'' + C q' + K q = Phi^T F_se,    M = diag(m_i), K = diag(m_i w_i^2), C = diag(2 zeta_i m_i w_i),

with w_i = 2 pi f_i, the section's motion ``[h, alpha] = Phi q`` (Phi = [[phi_h,1 ...], [phi_a,1
...]], 2 x N) and F_se its self-excited lift and moment. Per unit span of the section model (as
``flutter.Section`` is), the modal masses are divided by the span and F_se is the section's per
unit span: ``F_se = A_d Phi q' + A_s Phi q`` with ``flutter.Section.aerodynamic``'s 2 x 2 matrices,
so that the generalised aerodynamic forces are ``Q = Phi^T (A_d s + A_s) Phi q`` (N x N). N = 2 with
Phi = I and masses m, I is ``flutter.Section`` itself.

**p-k method** (``pk_modes``): as ``flutter.pk_modes``, for N modes. At each wind speed U each
mode's frequency is iterated until the eigenvalue lambda of the 2N-state aeroelastic system, its
aerodynamics evaluated at ``K = B |Im lambda| / U``, reproduces it; damping ratio ``-Re lambda /
|lambda|``, frequency ``|Im lambda| / 2 pi``. Each mode is tracked from its still-air frequency
upwards; a mode whose iteration lands on another mode's root has lost its own (it is overdamped)
and is not tracked further.

**Flutter** (``flutter_point``): the lowest speed at which a mode's damping crosses zero;
``flutter.flutter_determinant`` (re-exported here) is the harmonic flutter condition
``det(K - w^2 M + i w (C - Q_d) - Q_s) = 0`` (N x N) that checks it independently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rtahs.analysis.flutter import (
    AIR_DENSITY_KG_M3,
    Derivatives,
    FlutterPoint,
    ModalEstimate,
    Section,
    first_zero_damping,
    flat_plate_derivatives,
    flutter_determinant,
    pk_root,
    track_modes,
)

__all__ = ["ModalSection", "StructuralMode", "flutter_determinant", "flutter_point", "pk_modes"]


@dataclass(frozen=True)
class StructuralMode:
    """One still-air mode per unit span of the section model: modal mass [kg/m], frequency [Hz],
    damping ratio [-] and its shape at the section, heave [m/m] and pitch [rad/m] per metre of
    modal coordinate."""

    mass_kg_m: float
    frequency_hz: float
    damping_ratio: float
    heave_m_per_m: float
    pitch_rad_per_m: float


@dataclass(frozen=True)
class ModalSection:
    """N modes seen through a section of width B [m] in air of density rho [kg/m^3] (module
    docstring); ValueError naming the field for a non-positive mass or frequency, a damping
    outside [0, 1), or a mode with no shape at the section."""

    modes: tuple[StructuralMode, ...]
    width_m: float
    air_density_kg_m3: float = AIR_DENSITY_KG_M3

    def __post_init__(self) -> None:
        if not self.modes:
            raise ValueError("ModalSection.modes: at least one mode")
        for name in ("width_m", "air_density_kg_m3"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"ModalSection.{name} = {value}: must be finite and > 0")
        for index, mode in enumerate(self.modes):
            for name in ("mass_kg_m", "frequency_hz"):
                value = getattr(mode, name)
                if not (np.isfinite(value) and value > 0):
                    raise ValueError(f"ModalSection.modes[{index}].{name} = {value}: must be finite and > 0")
            if not (np.isfinite(mode.damping_ratio) and 0 <= mode.damping_ratio < 1):
                raise ValueError(f"ModalSection.modes[{index}].damping_ratio = {mode.damping_ratio}: must be in [0, 1)")
            shape = (mode.heave_m_per_m, mode.pitch_rad_per_m)
            if not all(np.isfinite(shape)) or shape == (0.0, 0.0):
                raise ValueError(f"ModalSection.modes[{index}]: heave_m_per_m and pitch_rad_per_m must be finite and not both 0 "
                                 "(a mode the section does not see)")

    @classmethod
    def of_section(cls, section: Section) -> ModalSection:
        """``flutter.Section`` as two modes: heave (mass m, shape [1, 0]) and pitch (mass I, [0, 1])."""
        return cls((StructuralMode(section.mass_kg_m, section.frequency_heave_hz, section.damping_heave, 1.0, 0.0),
                    StructuralMode(section.inertia_kgm2_m, section.frequency_pitch_hz, section.damping_pitch, 0.0, 1.0)),
                   section.width_m, section.air_density_kg_m3)

    @property
    def n_modes(self) -> int:
        return len(self.modes)

    @property
    def shapes(self) -> NDArray[np.float64]:
        """Phi (2 x N): the section's heave and pitch per metre of each modal coordinate."""
        return np.array([[m.heave_m_per_m for m in self.modes], [m.pitch_rad_per_m for m in self.modes]])

    def matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Modal mass, damping and stiffness matrices (diagonal, per unit span)."""
        mass = np.array([m.mass_kg_m for m in self.modes])
        omega = 2 * np.pi * np.array([m.frequency_hz for m in self.modes])
        zeta = np.array([m.damping_ratio for m in self.modes])
        return np.diag(mass), np.diag(2 * mass * zeta * omega), np.diag(mass * omega**2)

    def aerodynamic(self, wind_speed_m_s: float, reduced_frequency: float,
                    derivatives: Derivatives) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Generalised aerodynamic damping and stiffness ``(Phi^T A_d Phi, Phi^T A_s Phi)`` (N x N)
        at ``K = reduced_frequency``; ``A_d, A_s`` are the section's (``flutter.Section.aerodynamic``,
        which reads only the width and the air density)."""
        damping, stiffness = Section.aerodynamic(self, wind_speed_m_s, reduced_frequency, derivatives)  # type: ignore[arg-type]
        phi = self.shapes
        return phi.T @ damping @ phi, phi.T @ stiffness @ phi


def _eigenvalues(structure: ModalSection, wind_speed_m_s: float, reduced_frequency: float,
                 derivatives: Derivatives) -> NDArray[np.complex128]:
    mass, damping, stiffness = structure.matrices()
    if wind_speed_m_s > 0:
        aero_damping, aero_stiffness = structure.aerodynamic(wind_speed_m_s, reduced_frequency, derivatives)
        damping, stiffness = damping - aero_damping, stiffness - aero_stiffness
    n = structure.n_modes
    inverse = np.linalg.inv(mass)
    state = np.block([[np.zeros((n, n)), np.eye(n)], [-inverse @ stiffness, -inverse @ damping]])
    return np.linalg.eigvals(state)


def _pk_mode(structure: ModalSection, wind_speed_m_s: float, omega_guess: float,
             derivatives: Derivatives) -> complex | None:
    """The eigenvalue (upper half-plane) of the mode near ``omega_guess`` with its aerodynamics at
    its own frequency; None where no oscillating root is found (``flutter.pk_root``)."""
    return pk_root(lambda k: _eigenvalues(structure, wind_speed_m_s, k, derivatives), wind_speed_m_s, structure.width_m, omega_guess)


def pk_modes(structure: ModalSection, wind_speeds_m_s: ArrayLike,
             derivatives: Derivatives = flat_plate_derivatives) -> list[list[ModalEstimate]]:
    """Each mode's frequency and damping against wind speed (increasing, > 0 [m/s]) by the p-k
    method, one list per mode in the structure's order, each tracked from its still-air frequency
    (``flutter.track_modes``). A mode that stops oscillating has NaN frequency and damping from
    that speed on."""
    return track_modes(lambda speed, omega: _pk_mode(structure, speed, omega, derivatives),
                       [mode.frequency_hz for mode in structure.modes], wind_speeds_m_s)


def flutter_point(structure: ModalSection, wind_speeds_m_s: ArrayLike,
                  derivatives: Derivatives = flat_plate_derivatives) -> FlutterPoint | None:
    """The lowest speed on or inside the grid at which a mode's p-k damping crosses zero (None if
    none does), refined by Brent's method to 1e-9 relative; ``FlutterPoint.mode`` is the mode's
    index in ``structure.modes``."""
    speeds = np.asarray(wind_speeds_m_s, dtype=float)
    return first_zero_damping(pk_modes(structure, speeds, derivatives), speeds,
                              lambda speed, omega: _pk_mode(structure, speed, omega, derivatives), structure.width_m)


