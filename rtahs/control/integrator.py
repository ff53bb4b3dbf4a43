"""Central difference integration of the numerical substructure M x'' + C x' + K x = F_W.

The explicit recursion of thesis Eq. 2.5 (with the errata of DESIGN.md section 6: C multiplies
the velocity, Eq. 2.3 is (x_{i+1} - x_{i-1})/(2 dt), Eq. 2.4 has 1/dt^2):

    x_{i+1} = (M + C dt/2)^-1 [ dt^2 F_i + (2M - dt^2 K) x_i - (M - C dt/2) x_{i-1} ]

The Python functions prepare the constant matrices once per structure; ``cdm_step`` is the
compiled per-tick update. Stability requires dt/T_n < 1/pi for every mode (Eq. 2.6); the period
is shortened by the known factor (2/(w dt)) asin(w dt/2) (``cdm_frequency_ratio``); both are
in ``rtahs.control.stability``, which compiles nothing (planning checks it without numba).
"""

from __future__ import annotations

import numba as nb
import numpy as np


def cdm_matrices(
    mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant matrices of Eq. 2.5: ((M + C dt/2)^-1, 2M - dt^2 K, M - C dt/2)."""
    mass, damping, stiffness = (np.asarray(a, dtype=np.float64) for a in (mass, damping, stiffness))
    lhs_inverse = np.linalg.inv(mass + damping * dt_s / 2.0)  # Eq. 2.5
    current_term = 2.0 * mass - dt_s**2 * stiffness  # Eq. 2.5
    previous_term = mass - damping * dt_s / 2.0  # Eq. 2.5
    return lhs_inverse, current_term, previous_term


@nb.njit(cache=True)
def cdm_step(
    x_current: np.ndarray,
    x_previous: np.ndarray,
    force: np.ndarray,
    dt_s: float,
    lhs_inverse: np.ndarray,
    current_term: np.ndarray,
    previous_term: np.ndarray,
    x_next: np.ndarray,
    rhs: np.ndarray,
) -> None:
    """One step of Eq. 2.5: writes x_{i+1} into ``x_next`` (vectors of the DOFs); ``rhs`` is work space."""
    n = x_current.shape[0]
    for r in range(n):
        acc = dt_s * dt_s * force[r]
        for c in range(n):
            acc += current_term[r, c] * x_current[c] - previous_term[r, c] * x_previous[c]
        rhs[r] = acc
    for r in range(n):
        acc = 0.0
        for c in range(n):
            acc += lhs_inverse[r, c] * rhs[c]
        x_next[r] = acc


@nb.njit(cache=True)
def _cdm_run(x_first: np.ndarray, x_before: np.ndarray, force: np.ndarray, dt_s: float, lhs_inverse: np.ndarray, current_term: np.ndarray,
             previous_term: np.ndarray, response: np.ndarray) -> None:
    n_steps, n = force.shape
    rhs = np.empty(n)
    response[0] = x_first
    previous = x_before.copy()
    for i in range(n_steps):
        cdm_step(response[i], previous, force[i], dt_s, lhs_inverse, current_term, previous_term, response[i + 1], rhs)
        previous = response[i]


def cdm_response(mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, force: np.ndarray, dt_s: float,
                 x_first: np.ndarray | None = None, x_before: np.ndarray | None = None) -> np.ndarray:
    """The all-numerical response of M x'' + C x' + K x = F by Eq. 2.5: ``force`` (steps x n) is
    F_i, the result (steps + 1 x n) x_0 .. x_steps, from x_0 = ``x_first`` and x_{-1} =
    ``x_before`` (both at rest by default). The same recursion, step by step, as the loop's."""
    force = np.ascontiguousarray(force, dtype=np.float64)
    n = force.shape[1]
    x_first = np.zeros(n) if x_first is None else np.asarray(x_first, dtype=np.float64)
    x_before = x_first.copy() if x_before is None else np.asarray(x_before, dtype=np.float64)
    response = np.zeros((force.shape[0] + 1, n))
    _cdm_run(x_first, x_before, force, dt_s, *cdm_matrices(mass, damping, stiffness, dt_s), response)
    return response
