"""What a procedure prepares for one run, before any rig is touched.

A ``RunPlan`` says, tick by tick, where the target comes from (a prescribed signal until
``release_tick``, the numerical substructure after it), which target structures govern which part
of the run, whether measured forces feed back, and what wind the tunnel blows. The execution
loops consume it unchanged on a simulated rig, in the compiled free run, or on hardware.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtahs import channels as ch


@dataclass(frozen=True)
class StructureSegment:
    """Target M, C, K (n x n, the structure's DOFs: heave and pitch unless the plan has a
    ``rig_map``) from ``start_tick`` on.

    ``velocity_scale`` multiplies the integrator's velocity when the segment starts (w_new/w_old
    keeps an undamped oscillation's amplitude through a stiffness step).
    """

    start_tick: int
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    velocity_scale: float = 1.0


def sdof_structure(mass_kg: float, frequency_hz: float, damping_ratio: float, dof: int = ch.HEAVE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, C, K of a single mode in ``dof`` (the other DOF gets unit mass and no stiffness).

    K = M (2 pi f)^2 and C = 2 zeta sqrt(K M) (thesis Eq. 4.7's normalisation).
    """
    omega = 2 * np.pi * frequency_hz
    mass = np.eye(ch.N_DOF)
    damping = np.zeros((ch.N_DOF, ch.N_DOF))
    stiffness = np.zeros((ch.N_DOF, ch.N_DOF))
    mass[dof, dof] = mass_kg
    stiffness[dof, dof] = mass_kg * omega**2
    damping[dof, dof] = 2 * damping_ratio * mass_kg * omega
    return mass, damping, stiffness


@dataclass(frozen=True)
class RunPlan:
    """One run's inputs for the real-time loop (all arrays in SI, in the structure's DOFs).

    The numerical substructure has n DOFs y. Without a ``rig_map`` they are the rig's, heave and
    pitch (n = 2, the thesis's section). With one, ``rig_map`` is Phi (2 x n, at most
    ``channels.N_STRUCTURE_MAX`` columns): the rig follows Phi y and the measured force enters
    as Phi^T F_W (``rtahs.control.loop``). A frame tested at its first floor has Phi = [[1, 0, ...],
    [0, 0, ...]]; a bridge deck's modes have each mode's heave and pitch at the section in their
    column. ``prescribed_target``, ``integrate_dof``, ``applied_force`` and the segments'
    matrices are all in the structure's DOFs.

    ``prescribed_target`` has ``n_ticks + 1`` rows: row k is the target x_t^k for tick k. Targets
    before ``release_tick`` and, always, those of the DOFs not in ``integrate_dof`` are prescribed;
    from ``release_tick`` on the CDM integrates, starting from x_t^{r-1} and x_t^{r-2} (with
    ``target_before_start`` as x_t^{-1}: a release at tick 1 starts from x_t^0 with velocity
    (x_t^0 - x_t^{-1})/dt). ``applied_force`` (n_ticks x n) is a numerical load on the target
    structure, added to the measured force in Eq. 2.5 (a ground motion's -M iota x_g''(t)). The
    wind is the rig's (its tunnel).
    """

    n_ticks: int
    dt_s: float
    prescribed_target: np.ndarray
    release_tick: int
    integrate_dof: tuple[bool, ...]
    segments: tuple[StructureSegment, ...]
    force_feedback: bool
    target_before_start: np.ndarray | None = None
    applied_force: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    rig_map: np.ndarray | None = None
    force_held: bool = False  # Eq. 2.5 takes the measured force held over each sample (rtahs.control.loop)

    def __post_init__(self) -> None:
        n = self.n_structure
        if self.rig_map is not None and not (np.shape(self.rig_map)[0] == ch.N_DOF and 1 <= n <= ch.N_STRUCTURE_MAX):
            raise ValueError(f"rig_map must be {ch.N_DOF} x n with 1 <= n <= {ch.N_STRUCTURE_MAX}, got {np.shape(self.rig_map)}")
        if self.prescribed_target.shape != (self.n_ticks + 1, n):
            raise ValueError(f"prescribed_target must be ({self.n_ticks + 1}, {n}), got {self.prescribed_target.shape}")
        if len(self.integrate_dof) != n:
            raise ValueError(f"integrate_dof must have {n} entries (one per structure DOF), got {len(self.integrate_dof)}")
        if any(np.shape(m) != (n, n) for s in self.segments for m in (s.mass, s.damping, s.stiffness)):
            raise ValueError(f"every structure segment's M, C and K must be {n} x {n}")
        if self.applied_force is not None and np.shape(self.applied_force) != (self.n_ticks, n):
            raise ValueError(f"applied_force must be ({self.n_ticks}, {n}), got {np.shape(self.applied_force)}")
        if self.segments and self.segments[0].start_tick > self.release_tick:
            raise ValueError("the first structure segment must start at or before release")

    @property
    def n_structure(self) -> int:
        """DOFs of the numerical substructure (2, heave and pitch, without a rig map)."""
        return ch.N_DOF if self.rig_map is None else int(np.shape(self.rig_map)[1])

    @property
    def duration_s(self) -> float:
        return self.n_ticks * self.dt_s

    def applied_force_array(self) -> np.ndarray:
        """``applied_force`` as an (n_ticks, n) array (zeros when there is none)."""
        if self.applied_force is None:
            return np.zeros((self.n_ticks, self.n_structure))
        return np.ascontiguousarray(self.applied_force, dtype=np.float64)

    @property
    def previous_target(self) -> np.ndarray:
        """x_t^{-1}: the target one tick before the start (at rest: the initial position)."""
        return self.prescribed_target[0].copy() if self.target_before_start is None else np.asarray(self.target_before_start, dtype=float)

    @property
    def initial_position(self) -> np.ndarray:
        """The rig's position at tick 0 (heave, pitch): Phi x_t^0 with a rig map."""
        if self.rig_map is None:
            return self.prescribed_target[0].copy()
        return np.asarray(self.rig_map, dtype=float) @ self.prescribed_target[0]
