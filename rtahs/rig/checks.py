"""What each backend can run, checked when a campaign is validated (``Backend.check`` in
``rtahs.rig.registry``), without loading any rig's compiled kernels: ``rtahs validate`` imports no
numba."""

from __future__ import annotations

from rtahs.config import ConfigError, RigConfig
from rtahs.rig.simulated_limits import COMMAND_RING, SENSOR_RING, EndStops
from rtahs.runplan import RunPlan


def check_rig(config: RigConfig, dt_s: float, plan: RunPlan | None = None) -> None:
    """``ConfigError`` for a rig this simulator cannot run at ``dt_s`` (its fixed buffers, its
    filters); it runs any plan."""
    stops = EndStops.from_config(config)
    if stops.face_m <= 0.0:
        inside_mm = config.motor.stroke_mm - 1e3 * stops.face_m
        raise ConfigError("rig.motor.stroke_mm", config.motor.stroke_mm, f"must be more than {inside_mm:g} mm: the end stops' bumpers sit inside the stroke")
    spikes = max((f.magnitude for f in config.faults if f.kind == "delay_spike"), default=0.0)
    longest_ms = 1e3 * (COMMAND_RING - 3) * dt_s
    if config.motor.transport_delay_ms + spikes > longest_ms:
        field = "rig.faults" if spikes else "rig.motor.transport_delay_ms"
        raise ConfigError(field, config.motor.transport_delay_ms + spikes, f"transport delay (with delay spikes) must be at most {longest_ms:g} ms")
    for name, sensor in (("load_cell", config.load_cell), ("accelerometer", config.accelerometer)):
        if sensor.delay_ms < 500 * dt_s - 1e-9:
            raise ConfigError(f"rig.{name}.delay_ms", sensor.delay_ms, f"must be at least half a tick ({500 * dt_s:g} ms): the anti-alias filter averages over one tick")
        if sensor.delay_ms > 1e3 * (SENSOR_RING - 2) * dt_s:
            raise ConfigError(f"rig.{name}.delay_ms", sensor.delay_ms, f"must be at most {1e3 * (SENSOR_RING - 2) * dt_s:g} ms")


def check_conventional(config: RigConfig, dt_s: float, plan: RunPlan) -> None:
    """``ConfigError`` for a plan the conventional rig cannot build: one without a structure
    (a motion the motors prescribe, as delay identification and the force balance need), or a
    structure of other DOFs than the section's own heave and pitch (a plan with a rig map: the
    modes of a full bridge; springs on the section are one 2-DOF structure, not N modes)."""
    if not plan.segments:
        raise ConfigError("rig.kind", config.kind, "cannot run this procedure: the conventional rig has no motors and needs a target "
                                                    "structure (springs) to build; allowed here: simulated")
    if plan.rig_map is not None:
        raise ConfigError("rig.kind", config.kind, f"cannot be a structure of {plan.n_structure} modes mapped onto the section: its "
                                                    "springs are the section's own heave and pitch; allowed here: simulated")
