"""Which displacement Eq. 2.5 feeds back (DESIGN.md section 6), shown on free vibration.

With ``feedback="target"`` the numerical substructure integrates its own targets: the measured
displacement only feeds the compensator, and a free vibration keeps the target damping. With
``feedback="measured"`` (Eq. 2.5 literally) a residual tracking lag delta enters through M / dt^2:
with m_i = x(t_i - delta) the recursion becomes x'' + w^2 x = -(delta / dt^2) x' to first order,
i.e. an added damping ratio delta / (2 w dt^2) (0.66 % per microsecond at 3 Hz).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.analysis.damping import log_decrement
from rtahs.execution import execute
from rtahs.rig import registry
from rtahs.rig.base import RigLimits

from .helpers import DT, controller_config, free_vibration_plan, rig_config, run

MASS_KG, FREQUENCY_HZ, ZETA = 15.0, 3.0, 0.005


@pytest.fixture(autouse=True)
def lagging_actuator_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    """The test double registered as a backend, as any rig is: stepped, hybrid, no compiled kernel."""
    monkeypatch.setitem(registry.BACKENDS, LaggingActuator.kind, registry.Backend(
        LaggingActuator.kind, hybrid=True, parallel_safe=True, stepping="tick", compiled=False,
        rig=f"{__name__}:LaggingActuator", in_campaigns=False))


class LaggingActuator:
    """A Rig-protocol test double: an ideal actuator that follows the set points ``lag_ticks`` late.

    The set point sent at tick j is the target for t_{j+1}, so at tick i the newest set point is
    x_t^i; the measurement is m_i = (1 - e) x_t^i + e x_t^{i-1} with e = ``lag_ticks`` (< 1): the
    target delayed by e ticks, linearly interpolated. No force, no acceleration, no noise.
    """

    kind = "lagging_actuator"
    channels = ch.MEASUREMENT_CHANNELS

    def __init__(self, lag_ticks: float, dt_s: float = DT) -> None:
        self.lag_ticks = lag_ticks
        self.dt_s = dt_s
        self.limits = RigLimits(stroke_m=0.04, load_cell_range_n=890.0, accelerometer_range_ms2=19.6,
                                support_arm_m=0.1, experimental_mass_kg=2.974, experimental_inertia_kgm2=0.0232)

    def reset(self, *, seed: int, n_ticks: int, initial_position: np.ndarray) -> None:
        self._newest = np.asarray(initial_position, dtype=float).copy()
        self._before = self._newest.copy()

    def read(self) -> np.ndarray:
        measurement = np.zeros(ch.N_MEAS)
        position = (1 - self.lag_ticks) * self._newest + self.lag_ticks * self._before
        measurement[ch.MEAS_HEAVE_M] = position[0]
        measurement[ch.MEAS_PITCH_RAD] = position[1]
        measurement[ch.MEAS_MOTOR_ABS_MAX_M] = abs(position[0]) + 0.1 * abs(position[1])
        return measurement

    def command(self, command: np.ndarray) -> None:
        self._before = self._newest
        self._newest = np.asarray(command, dtype=float).copy()


def measured_feedback_damping_ratio(lag_ticks: float) -> float:
    """Exact damping ratio of the CDM recursion fed m_i = (1 - e) x_i + e x_{i-1} (Eq. 2.5 literally).

    (M + C dt/2) x_{i+1} = (2M - dt^2 K) m_i - (M - C dt/2) m_{i-1} gives the characteristic cubic
    (M + C dt/2) z^3 - (2M - dt^2 K)(1 - e) z^2 + [(M - C dt/2)(1 - e) - (2M - dt^2 K) e] z
    + (M - C dt/2) e = 0; its oscillating pair z = exp((-s +- i W) dt) has zeta = s / sqrt(s^2 + W^2).
    """
    omega = 2 * math.pi * FREQUENCY_HZ
    m, c, k, e = MASS_KG, 2 * ZETA * MASS_KG * omega, MASS_KG * omega**2, lag_ticks
    plus, minus, middle = m + c * DT / 2, m - c * DT / 2, 2 * m - DT**2 * k
    roots = np.roots([plus, -middle * (1 - e), minus * (1 - e) - middle * e, minus * e])
    z = roots[np.argmax(np.abs(roots.imag))]
    sigma, big_omega = -math.log(abs(z)) / DT, abs(np.angle(z)) / DT
    return sigma / math.hypot(sigma, big_omega)


def free_decay(outcome, channel: str, release_tick: int):
    x = outcome.channel(channel)[release_tick:].astype(float)
    return log_decrement(np.arange(x.size) * DT, x)


@pytest.mark.parametrize("lag_us", [0.5, 1.0, 2.0])
def test_measured_feedback_adds_damping_delta_over_2_omega_dt2(lag_us):
    plan = free_vibration_plan(MASS_KG, FREQUENCY_HZ, ZETA, free_s=20.0)
    release = plan.metadata["release_tick"]
    lag_ticks = lag_us * 1e-6 / DT
    target_fed = execute(plan, LaggingActuator(lag_ticks), controller_config("none", feedback="target"), seed=0)
    measured_fed = execute(plan, LaggingActuator(lag_ticks), controller_config("none", feedback="measured"), seed=0)
    assert target_fed.status == measured_fed.status == "finished"
    zeta_target_fed = free_decay(target_fed, "target_heave_m", release).damping_ratio
    zeta_measured_fed = free_decay(measured_fed, "target_heave_m", release).damping_ratio
    # target feedback: the lag is invisible, the CDM keeps its damping (to its O((w dt)^2) period shift)
    assert zeta_target_fed == pytest.approx(ZETA, rel=2e-3)
    # measured feedback: the exact root of the recursion, and the first-order rule of DESIGN.md
    omega = 2 * math.pi * FREQUENCY_HZ
    added_first_order = lag_us * 1e-6 / (2 * omega * DT**2)
    assert added_first_order == pytest.approx(0.0066315 * lag_us, rel=1e-4)  # 0.66 % per microsecond at 3 Hz
    assert zeta_measured_fed == pytest.approx(measured_feedback_damping_ratio(lag_ticks), rel=1e-3)
    assert zeta_measured_fed - ZETA == pytest.approx(added_first_order, rel=0.05)


@pytest.fixture(scope="module")
def simulated_free_vibration():
    """The free vibration of DESIGN.md section 6 on the default simulated rig, both feedbacks."""
    plan = free_vibration_plan(MASS_KG, FREQUENCY_HZ, ZETA, initial_m=0.01, ramp_s=2.0, free_s=25.0, force_feedback=False)
    rig = rig_config()
    return plan, {fb: run(plan, rig, controller_config("improved_aic", feedback=fb)) for fb in ("target", "measured")}


def test_target_feedback_keeps_the_target_damping_on_the_rig(simulated_free_vibration):
    plan, outcomes = simulated_free_vibration
    outcome = outcomes["target"]
    assert outcome.status == "finished", outcome.reason
    release = plan.metadata["release_tick"]
    measured = free_decay(outcome, "measured_heave_m", release)
    target = free_decay(outcome, "target_heave_m", release)
    assert measured.damping_pct == pytest.approx(100 * ZETA, abs=0.02)
    assert target.damping_pct == pytest.approx(100 * ZETA, abs=0.001)
    assert measured.frequency_hz == pytest.approx(FREQUENCY_HZ, abs=0.005)
    # released at rest at 10 mm
    assert outcome.channel("target_heave_m")[release] == pytest.approx(0.01, abs=1e-6)


def test_measured_feedback_is_sensitive_on_the_rig(simulated_free_vibration):
    """Observed: the run goes unstable within ~30 ms of release; the accelerometer trips it.

    With measured feedback the recursion x_{i+1} = 2 m_i - m_{i-1} - ... closes a loop through the
    compensated 18 ms servo whose residual lag (and the compensator's high-frequency gain) it
    amplifies by M / dt^2: either damping far from the target, or a divergence the safety layer stops.
    """
    plan, outcomes = simulated_free_vibration
    outcome = outcomes["measured"]
    release = plan.metadata["release_tick"]
    if outcome.status == "aborted":
        assert outcome.trip_rule in {"accelerometer_range", "command_jump", "command_stroke", "stroke", "load_cell_range"}
        assert outcome.record.shape[0] < plan.n_ticks
        # it did not survive the first second of the free vibration
        trip_tick = int(np.argmax(outcome.channel("status") > 0))
        assert trip_tick >= release
        assert (trip_tick - release) * DT < 1.0
    else:
        measured = free_decay(outcome, "measured_heave_m", release)
        assert abs(measured.damping_pct - 100 * ZETA) > 0.2
