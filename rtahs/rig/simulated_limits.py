"""The simulated rig's end stops and fixed buffers, known without its compiled kernels
(``rtahs.rig.checks`` validates a campaign with them; ``rtahs.rig.simulated`` builds on them)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtahs.config import RigConfig

END_STOP_FREQUENCY_HZ = 250.0  # the stiffest contact mode of the moving mass against its bumpers
END_STOP_DAMPING_RATIO = 0.5
END_STOP_BUMPER_M = 1e-3  # how far a bumper compresses before the frame behind it stops the carriage
FRAME_INSET_M = 1e-6  # the frame stands at least this far (and one encoder count) inside the stroke
COMMAND_RING = 128
SENSOR_RING = 64


@dataclass(frozen=True)
class EndStops:
    """The end stops of the motors: a bumper in front of a rigid frame at each end of the stroke.

    Each side (the two motors at -e, the two at +e) meets a bumper at ``face_m``: a spring-damper
    that pushes back ``stiffness_n_per_m`` x depth + ``damping_ns_per_m`` x depth' and never pulls.
    Its stiffness puts the stiffest contact mode at ``END_STOP_FREQUENCY_HZ`` with
    ``END_STOP_DAMPING_RATIO``, whatever the masses (the sub-steps resolve it). A steady force F
    on one side presses its bumper in by F / k; past ``END_STOP_BUMPER_M`` the bumper is solid and
    the frame at ``frame_m`` stops the carriage (perfectly inelastic). The frame stands one encoder
    count (at least ``FRAME_INSET_M``) inside the stroke, so the encoder's reading of it, rounded
    to its count and to float32, stays below the stroke: ``encoder_end_m`` is that reading, the
    end of the encoder's scale.
    """

    face_m: float
    frame_m: float
    encoder_end_m: float
    stiffness_n_per_m: float
    damping_ns_per_m: float

    @classmethod
    def from_config(cls, config: RigConfig) -> "EndStops":
        stroke_m, q = config.motor.stroke_mm * 1e-3, config.motor.encoder_resolution_um * 1e-6
        frame_m = stroke_m - max(q, FRAME_INSET_M)
        mass, inertia = moving_inertia(config)
        e = config.specimen.support_arm_m
        # contact modes (both sides pressed): heave k 2/M, pitch k 2 e^2/I; one side alone lies between
        modal_mass = min(mass / 2.0, inertia / (2.0 * e**2))
        omega = 2.0 * math.pi * END_STOP_FREQUENCY_HZ
        return cls(face_m=frame_m - END_STOP_BUMPER_M, frame_m=frame_m, encoder_end_m=q * round(frame_m / q) if q > 0 else frame_m,
                   stiffness_n_per_m=modal_mass * omega**2, damping_ns_per_m=2.0 * END_STOP_DAMPING_RATIO * omega * modal_mass)


def moving_inertia(config: RigConfig) -> tuple[float, float]:
    """Mass of the heave servo (four carriages + specimen, kg) and inertia of the pitch servo (kg m^2)."""
    carriage, spec, e = config.motor.carriage_mass_kg, config.specimen, config.specimen.support_arm_m
    return 4 * carriage + spec.mass_kg, 4 * carriage * e**2 + spec.inertia_kgm2
