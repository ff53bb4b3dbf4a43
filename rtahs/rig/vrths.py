"""The vRTHS benchmark's actuator and specimen (``rig.kind: vrths``; docs/rths_benchmark.md).

Silva, Dyke et al., "Benchmark control problem for real-time hybrid simulation", MSSP 135 (2020)
106381: one servo-hydraulic actuator drives the first storey of a frame (mass m_e, stiffness
k_e, damping c_e). States z = (q, q', F, x, x'), the servo-valve, the actuator force and the
specimen:

    q'' = -b2 q - b1 q' + a1b0 (g u - x)        F' = -a3 F + q - a2 x'        m_e x'' = F - k_e x - c_e x'

so that x/u = g a1b0 / {(s^2 + b1 s + b2) [(s + a3)(m_e s^2 + c_e s + k_e) + a2 s] + a1b0}.

**Discretisation.** The command leaves a digital-to-analogue converter that holds it over the
tick, so the plant is discretised by zero-order hold, exactly: [[Ad, Bd], [0, 1]] =
expm([[A, B], [0, 0]] dt) at the controller's tick (1/4096 s), no sub-steps: a ZOH
discretisation is exact for a held input at any tick (nothing to converge), and the nominal poles
(a real one at 7.7 Hz, pairs at 47 and 67 Hz) are far below the 2048 Hz Nyquist frequency. Its
frequency response equals the closed form Gp (``transfer_function``) times the hold's half-tick
delay (``tests/rig/test_vrths.py``).

**Per tick** (``sense`` then, after the controller, ``send_and_advance``):

* displacement: x(t_i) plus white noise (``displacement_noise_m``), through the
  analogue-to-digital converter (saturation +-``converter_limit``, rounding to
  ``converter_resolution``): the measured x_m, channel ``measured_heave_m``;
* force: F(t_{i-1}) plus white noise (``force_noise_n``), one sample old (the benchmark's
  one-sample delay of the measured force). The force the specimen puts on the numerical
  substructure is its reaction, -F: that is the ``force_lift_n`` channel, so that Eq. 2.2 with
  M_E = 0 gives F_W = -F (the benchmark's -[f_e, 0, 0]);
* abort limits: |x| (``motor_abs_max_m``) against ``stroke_mm`` and |F| (``load_cell_abs_max_n``)
  against ``force_limit_n`` are the safety layer's stroke and load-cell rules; |x'| against
  ``velocity_limit_mm_s`` is the rig's own interlock (``velocity_interlock``), which the loop
  turns into the ``actuator_velocity`` stop;
* the command u = command[0] (heave) goes through the converter (saturation, quantisation) and is
  held for the tick. Pitch, drag, moment and the accelerometers read 0.

The noise of a run comes from a numpy ``Generator`` seeded by the run, drawn ``BLOCK_TICKS`` ticks
at a time (row-major: the same numbers whatever the blocks), as the simulated rig does.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from scipy.linalg import expm

from rtahs import channels as ch
from rtahs.config import RigConfig, VrthsConfig
from rtahs.rig.base import RigLimits

BLOCK_TICKS = 8192  # ticks of noise drawn at a time (2 s at 4096 Hz); a compiled run's chunk
N_STATE = 5
Q, Q_DOT, FORCE, X, X_DOT = range(N_STATE)
N_NOISE = 2  # displacement, force (standard normal; scaled in the kernel)

# np.record elements: state[0].field works in plain Python (NUMBA_DISABLE_JIT=1) as it does compiled
VRTHS_DTYPE = np.dtype(
    (np.record, [
        ("tick", np.int64),
        ("transition", np.float64, (N_STATE, N_STATE)),  # Ad
        ("input", np.float64, (N_STATE,)),  # Bd
        ("z", np.float64, (N_STATE,)),
        ("z_next", np.float64, (N_STATE,)),
        ("displacement_noise_m", np.float64),
        ("force_noise_n", np.float64),
        ("converter_limit", np.float64),
        ("converter_resolution", np.float64),
        ("force_reading_n", np.float64),  # F(t_{i-1}) + noise: what the next tick reads
        ("velocity_limit_m_s", np.float64),
        ("velocity_broken", np.bool_),
        ("velocity_m_s", np.float64),
    ])
)


def plant_matrices(config: VrthsConfig) -> tuple[np.ndarray, np.ndarray]:
    """Continuous A (5 x 5) and B (5,) of the plant, states (q, q', F, x, x'), input u."""
    m, k, c = config.specimen_mass_kg, config.specimen_stiffness_n_per_m, config.specimen_damping_ns_per_m
    a = np.zeros((N_STATE, N_STATE))
    a[Q, Q_DOT] = 1.0
    a[Q_DOT, Q], a[Q_DOT, Q_DOT], a[Q_DOT, X] = -config.b2, -config.b1, -config.a1b0
    a[FORCE, FORCE], a[FORCE, Q], a[FORCE, X_DOT] = -config.a3, 1.0, -config.a2
    a[X, X_DOT] = 1.0
    a[X_DOT, FORCE], a[X_DOT, X], a[X_DOT, X_DOT] = 1.0 / m, -k / m, -c / m
    b = np.zeros(N_STATE)
    b[Q_DOT] = config.a1b0 * config.command_gain
    return a, b


def zero_order_hold(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of z' = A z + B u with u held over ``dt_s``: (Ad, Bd)."""
    n = a.shape[0]
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n] = a
    augmented[:n, n] = b
    held = expm(augmented * dt_s)
    return held[:n, :n], held[:n, n]


def transfer_function(config: VrthsConfig, frequency_hz: np.ndarray) -> np.ndarray:
    """Gp(j w) = x/u of the README's closed form (for tests and docs)."""
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    m, k, c = config.specimen_mass_kg, config.specimen_stiffness_n_per_m, config.specimen_damping_ns_per_m
    servo = s**2 + config.b1 * s + config.b2
    actuator = (s + config.a3) * (m * s**2 + c * s + k) + config.a2 * s
    return config.command_gain * config.a1b0 / (servo * actuator + config.a1b0)


@nb.njit(cache=True)
def convert(value: float, limit: float, resolution: float) -> float:
    """A converter: saturation at +-``limit``, rounding to ``resolution`` (0: none)."""
    clipped = min(max(value, -limit), limit)
    if resolution > 0.0:
        return resolution * np.round(clipped / resolution)
    return clipped


@nb.njit(cache=True)
def sense(rig_state, noise, measurement) -> None:
    """The measurement of the present tick (module docstring); ``noise``: the tick's two standard normals."""
    rig = rig_state[0]
    for k in range(ch.N_MEAS):
        measurement[k] = 0.0
    measurement[ch.MEAS_HEAVE_M] = convert(rig.z[X] + rig.displacement_noise_m * noise[0], rig.converter_limit, rig.converter_resolution)
    measurement[ch.MEAS_LIFT_N] = -rig.force_reading_n  # the specimen's reaction on the frame, one sample old
    measurement[ch.MEAS_MOTOR_ABS_MAX_M] = abs(rig.z[X])
    measurement[ch.MEAS_LOAD_CELL_ABS_MAX_N] = abs(rig.z[FORCE])
    rig.force_reading_n = rig.z[FORCE] + rig.force_noise_n * noise[1]


@nb.njit(cache=True)
def send_and_advance(rig_state, command) -> None:
    """Hold the converted command over the tick: z <- Ad z + Bd u (exact ZOH); check the velocity."""
    rig = rig_state[0]
    u = convert(command[0], rig.converter_limit, rig.converter_resolution)
    for r in range(N_STATE):
        acc = rig.input[r] * u
        for c in range(N_STATE):
            acc += rig.transition[r, c] * rig.z[c]
        rig.z_next[r] = acc
    for r in range(N_STATE):
        rig.z[r] = rig.z_next[r]
    rig.velocity_m_s = rig.z[X_DOT]
    rig.velocity_broken = abs(rig.z[X_DOT]) >= rig.velocity_limit_m_s
    rig.tick += 1


@nb.njit(cache=True)
def velocity_interlock(rig_state):
    """(broken, |x'|, limit): whether the last tick passed the velocity abort limit [m/s]."""
    rig = rig_state[0]
    return rig.velocity_broken, abs(rig.velocity_m_s), rig.velocity_limit_m_s


class VrthsRig:
    """The benchmark's actuator and specimen behind the Rig protocol (module docstring)."""

    kind = "vrths"
    channels = ch.MEASUREMENT_CHANNELS

    def __init__(self, config: RigConfig, dt_s: float) -> None:
        self.config = config
        self.dt_s = dt_s
        plant = config.vrths
        noisy = ((ch.MEAS_HEAVE_M,) if plant.displacement_noise_m > 0 else ()) + ((ch.MEAS_LIFT_N,) if plant.force_noise_n > 0 else ())
        self.limits = RigLimits(stroke_m=plant.stroke_mm * 1e-3, load_cell_range_n=plant.force_limit_n, accelerometer_range_ms2=math.inf,
                                support_arm_m=0.0, experimental_mass_kg=0.0, experimental_inertia_kgm2=0.0, noisy_channels=noisy)
        self.state = np.zeros(1, dtype=VRTHS_DTYPE)
        self._noise = np.zeros((0, N_NOISE))
        self._block_start = 0
        self._n_ticks = 0
        self._measurement = np.zeros(ch.N_MEAS)

    def reset(self, *, seed: int, n_ticks: int, initial_position: np.ndarray) -> None:
        """At rest (the specimen at x = 0; the benchmark starts from rest) before tick 0, with the
        noise of ``seed``. ``initial_position`` must be rest: the plant has no pre-positioning."""
        if np.any(np.asarray(initial_position) != 0.0):
            raise ValueError(f"the vRTHS plant starts at rest; initial position {list(initial_position)} asked for")
        plant = self.config.vrths
        self.state[0] = np.zeros((), dtype=VRTHS_DTYPE)
        s = self.state[0]
        s["transition"], s["input"] = zero_order_hold(*plant_matrices(plant), self.dt_s)
        s["displacement_noise_m"] = plant.displacement_noise_m
        s["force_noise_n"] = plant.force_noise_n
        s["converter_limit"] = plant.converter_limit
        s["converter_resolution"] = plant.converter_resolution
        s["velocity_limit_m_s"] = plant.velocity_limit_mm_s * 1e-3
        self._rng = np.random.default_rng(seed)
        self._n_ticks = n_ticks
        self._draw_block(0)

    def _draw_block(self, first_tick: int) -> None:
        self._block_start = first_tick
        self._noise = self._rng.standard_normal((min(BLOCK_TICKS, self._n_ticks - first_tick), N_NOISE))

    def inputs(self, first_tick: int) -> np.ndarray:
        """Standard normal noise (rows x 2) of the block of ticks from ``first_tick`` (blocks in order)."""
        if first_tick != self._block_start:
            if first_tick != self._block_start + len(self._noise):
                raise ValueError(f"block at tick {first_tick} asked for; the present block starts at tick {self._block_start}")
            self._draw_block(first_tick)
        return self._noise

    def read(self) -> np.ndarray:
        i = int(self.state["tick"][0])
        if i == self._block_start + len(self._noise):
            self._draw_block(i)
        sense(self.state, self._noise[i - self._block_start], self._measurement)
        return self._measurement.copy()

    def command(self, command: np.ndarray) -> None:
        send_and_advance(self.state, np.asarray(command, dtype=np.float64))

    def interlock(self) -> tuple[bool, float, float]:
        """The rig's own abort (``velocity_interlock``) after the last ``command``."""
        broken, value, limit = velocity_interlock(self.state)
        return bool(broken), float(value), float(limit)
