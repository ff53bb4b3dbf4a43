"""Uncompensated tracking of a (nearly) pure-delay rig: NRMS = 2 |sin(pi f tau_total)| (Eq. 3.2).

Timing convention, read from the code:

* at tick i the controller records the target x_t^i (time t_i) and sends the command x_c^{i+1}
  (``compensation = none``: x_c^{i+1} = x_t^{i+1}), the set point for t_{i+1};
* the driver interpolates the set points linearly, reaching set point i at t_{i+1} (one tick of
  interpolation), and receives them ``transport_delay_ms`` late;
* the measurement of tick i is the position at t_i.

So the set point for t_{i+1} is sent at t_i, reached by the reference at t_{i+1} + tau: the tick
of interpolation and the tick of the target-time convention cancel, and the reference is
x_t(t - tau) exactly. A servo with position bandwidth f_p adds its own first-order lag
1 / (2 pi f_p) (0.080 ms at 2000 Hz; a velocity loop 4x faster keeps it first order), so
tau_total = tau + 1 / (2 pi f_p). The random-signal delay identification measures the same
number, and the NRMS of a sine over whole periods is then 2 |sin(pi f tau_total)|. One tick of
error would shift the NRMS by 1.25 (1 Hz) to 5 (4 Hz) percentage points; the tolerance is 0.02.
"""

from __future__ import annotations

import math

import pytest

from rtahs.analysis.nrms import nrms_pct
from rtahs.procedures.delay_identification import DelayIdentification
from rtahs.recording import Recording

from .helpers import DT, controller_config, prescribed_plan, rig_config, run, tapered_sine

SERVO_BANDWIDTH_HZ = 2000.0


def fast_rig(transport_delay_ms: float):
    return rig_config(motor=dict(transport_delay_ms=transport_delay_ms, bandwidth_hz=SERVO_BANDWIDTH_HZ,
                                 velocity_bandwidth_hz=4 * SERVO_BANDWIDTH_HZ, encoder_resolution_um=0.0))


def identified_delay_ms(rig) -> float:
    procedure = DelayIdentification()
    params = procedure.Params()
    controller = procedure.controller_for_run(params, controller_config())
    assert controller.compensation.method == "none"
    plan = procedure.prepare(params, rig, controller)
    outcome = run(plan, rig, controller)
    return float(procedure.analyze(Recording.from_outcome(outcome, plan.metadata), params).metrics["delay_ms"])


@pytest.mark.parametrize("transport_delay_ms", [14.0, 15.0, 20.0])  # whole ticks, half a tick, longer
def test_uncompensated_nrms_is_that_of_a_pure_delay(transport_delay_ms):
    rig = fast_rig(transport_delay_ms)
    tau_total_ms = identified_delay_ms(rig)
    # the convention above: neither tick of interpolation nor of target time is left over
    assert tau_total_ms == pytest.approx(transport_delay_ms + 1e3 / (2 * math.pi * SERVO_BANDWIDTH_HZ), abs=0.01)
    controller = controller_config("none")
    for frequency_hz in (1.0, 2.0, 4.0):
        outcome = run(prescribed_plan(tapered_sine(frequency_hz, 0.01, 7.0)), rig, controller)
        assert outcome.status == "finished", outcome.reason
        steady = slice(int(1.5 / DT), int(6.5 / DT))  # 5 s: whole periods, after the fade-in
        got = nrms_pct(outcome.channel("target_heave_m")[steady], outcome.channel("measured_heave_m")[steady])
        expected = 100 * 2 * abs(math.sin(math.pi * frequency_hz * tau_total_ms * 1e-3))
        assert got == pytest.approx(expected, abs=0.02), (frequency_hz, got, expected)
