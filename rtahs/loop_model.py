"""The hybrid loop of a rig and a controller as the stability analysis models it (issue 14).

``predicted_loop`` turns what a campaign knows -- the rig's motors and sensor delays, the
controller's M_E and skew correction, a target structure -- into the
``rtahs.analysis.hybrid_stability.HybridLoop`` whose ``is_stable``, ``margins`` and
``critical_skew_s`` predict the loop's stability without simulating it: the servo from
``rig.motor``, the load cell's and the accelerometer's delays, the skew correction's filters as
``rtahs.control.skew`` builds them, and the compensator where Improved AIC comes to rest at the
structure's frequency. It knows a rig's configuration and the controller's, as ``execution`` does,
and sits beside it.
"""

from __future__ import annotations

from rtahs.analysis import hybrid_stability as hs
from rtahs.config import ControllerConfig, RigConfig
from rtahs.control.skew import new_sensor_filter


def predicted_loop(rig: RigConfig, controller: ControllerConfig, mass_kg: float, frequency_hz: float,
                   damping_ratio: float) -> hs.HybridLoop:
    """The loop of a heave target (``mass_kg``, ``frequency_hz``, ``damping_ratio``) on ``rig``
    under ``controller`` (module docstring)."""
    motor = rig.motor
    servo = hs.Servo(motor.transport_delay_ms * 1e-3, motor.bandwidth_hz, motor.velocity_bandwidth_hz, motor.damping_ratio)
    alpha, gain = hs.converged_compensator(servo, controller.dt_s, frequency_hz)
    state = new_sensor_filter(controller.skew_correction, controller.dt_s)[0]
    filters = {"accelerometer_filter": hs.IDENTITY, "force_filter": hs.IDENTITY, "lowpass": hs.IDENTITY}
    if state["enabled"]:
        line = (tuple([0.0] * int(state["offset_ticks"]) + list(state["taps"])), (1.0,))
        filters["force_filter" if state["delay_force"] else "accelerometer_filter"] = line
        if state["lowpass"]:
            filters["lowpass"] = (tuple(state["lowpass_b"]), tuple(state["lowpass_a"]))
    experimental = rig.specimen.mass_kg if controller.experimental_mass_kg is None else controller.experimental_mass_kg
    return hs.HybridLoop(controller.dt_s, mass_kg, frequency_hz, damping_ratio, servo, rig.load_cell.delay_ms * 1e-3,
                         rig.accelerometer.delay_ms * 1e-3, rig.specimen.mass_kg, experimental, alpha=alpha, gain=gain, **filters)
