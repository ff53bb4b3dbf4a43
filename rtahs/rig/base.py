"""The rig protocols: the only interface between the controller loop and hardware.

A rig is stepped in ticks of ``dt_s``. Each tick the loop calls ``read()`` once, computes, and
calls ``command()`` once; a simulated rig advances its physics by one tick inside ``command()``
(simulated time is explicit), a hardware rig sends the set point and the loop waits for the next
2 ms boundary. Procedures and the controller never see more of a rig than this. A rig with
no loop (``PlanRig``) is given the whole plan instead. Which protocol a backend implements is
its ``stepping`` capability (``rtahs.rig.registry``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from rtahs.channels import Channel
from rtahs.config import RigConfig
from rtahs.outcome import RunOutcome
from rtahs.runplan import RunPlan


@dataclass(frozen=True)
class RigLimits:
    """Hardware limits the controller's safety layer enforces, and the specimen it must know."""

    stroke_m: float
    load_cell_range_n: float
    accelerometer_range_ms2: float
    support_arm_m: float
    experimental_mass_kg: float
    experimental_inertia_kgm2: float
    noisy_channels: tuple[int, ...] = ()  # measurement channels that never repeat exactly (a frozen one is dead)

    @classmethod
    def from_config(cls, config: RigConfig, noisy_channels: tuple[int, ...] = ()) -> "RigLimits":
        spec = config.specimen
        return cls(stroke_m=config.motor.stroke_mm * 1e-3, load_cell_range_n=config.load_cell.range_n,
                   accelerometer_range_ms2=config.accelerometer.range_ms2, support_arm_m=spec.support_arm_m,
                   experimental_mass_kg=spec.mass_kg, experimental_inertia_kgm2=spec.inertia_kgm2, noisy_channels=noisy_channels)


class _Backend(Protocol):
    """What every rig declares: its kind (``rtahs.rig.registry``), tick, channels and limits."""

    kind: str
    dt_s: float
    channels: tuple[Channel, ...]
    limits: RigLimits


@runtime_checkable
class Rig(_Backend, Protocol):
    """A rig stepped tick by tick (``Backend.stepping == "tick"``): simulated, replay or hardware."""

    def reset(self, *, seed: int, n_ticks: int, initial_position: np.ndarray) -> None:
        """Bring the rig to rest at ``initial_position`` (heave m, pitch rad) before tick 0.

        ``seed`` fixes every random number of a simulated rig (sensor noise, turbulence).
        """

    def read(self) -> np.ndarray:
        """The measurement of the current tick (layout ``rtahs.channels.MEAS_*``)."""

    def command(self, command: np.ndarray) -> None:
        """Send the set point (heave m, pitch rad) and let the tick pass."""


@runtime_checkable
class PlanRig(_Backend, Protocol):
    """A rig that carries out a whole run plan itself, with no controller loop
    (``Backend.stepping == "plan"``): the conventional spring-supported model."""

    def run(self, plan: RunPlan, seed: int) -> RunOutcome:
        """The model's response to ``plan`` (every tick recorded, layout ``rtahs.channels``)."""
