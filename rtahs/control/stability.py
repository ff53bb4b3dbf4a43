"""Stability and period error of the central difference method (thesis Eq. 2.6), for planning.

Plain numpy, nothing compiled: a campaign checks every run's structure with it before anything
runs (``rtahs.procedures.release``), without loading the compiled kernels of
``rtahs.control.integrator``.
"""

from __future__ import annotations

import math

import numpy as np


def natural_frequencies_hz(mass: np.ndarray, stiffness: np.ndarray) -> np.ndarray:
    """Undamped natural frequencies of (M, K) in Hz, ascending (generalised eigenproblem)."""
    eigenvalues = np.linalg.eigvals(np.linalg.solve(mass, stiffness)).real
    return np.sort(np.sqrt(np.clip(eigenvalues, 0.0, None)) / (2 * math.pi))


def cdm_stability_ratio(mass: np.ndarray, stiffness: np.ndarray, dt_s: float) -> float:
    """Largest dt/T_n over the modes; the CDM is stable when it is below 1/pi (Eq. 2.6)."""
    return float(natural_frequencies_hz(mass, stiffness).max() * dt_s)


def cdm_frequency_ratio(omega_rad_s: float, dt_s: float) -> float:
    """Apparent/true frequency of an undamped CDM oscillator: (2/(w dt)) asin(w dt/2)."""
    x = omega_rad_s * dt_s / 2.0
    return math.asin(x) / x
