"""The virtual wind tunnel: the wind load on the section, motion-independent and motion-dependent.

Per unit span, with q = rho U^2 / 2 (thesis Eq. 3.3's normalisation, B for drag and lift, B^2
for the moment), the load on the whole span ``span_m``:

* **static**: D = q B C_D(a), L = q B C_L(a), M = q B^2 C_M(a), the coefficients interpolated
  shape-preservingly (PCHIP) over the attack angle from the configured table (thesis Table 3.3);
* **buffeting**: quasi-steady, from the along-wind turbulence u' = I_u U s(t), with s(t) an
  Ornstein-Uhlenbeck process of unit variance and time scale L_x/U: D' = rho U B C_D u',
  L' = rho U B C_L u', M' = rho U B^2 C_M u';
* **vertical buffeting** (``tunnel.vertical_turbulence``, off by default): a vertical gust w(t)
  of von Karman's spectrum (intensity I_w = sigma_w/U, length scale L_w) through Sears's
  admittance, the thin aerofoil's lift L_b = pi rho U B w_chi (up) at the quarter chord and so a
  moment M_b = L_b B/4 (nose up) about the mid-chord; both filters are the rational fits of
  ``rtahs.analysis.buffeting`` (``gust_state_space``), sampled exactly at the ticks (``VerticalGust``);
* **vortex shedding**: a lift q D C_L,vs sin(2 pi f_s t + phi) at f_s = St U / D (Eq. 4.8), the
  phase drifting slowly (random walk) as real shedding does;
* **vortex-induced vibration** (motion-dependent, evaluated every tick inside the compiled rig):
  the Ehsan-Scanlan self-excited lift q D Y1(U_r) (1 - eps (y/D)^2) y'/U, a negative aerodynamic
  damping that limits itself at amplitude ~2D sqrt((1 - r)/eps), with r the ratio of structural to
  aerodynamic damping, so the amplitude falls with the Scruton number. Y1 is a bell over the
  reduced velocity U_r = U/(f D) of the *response*: f is tracked online from the running mean
  squares of velocity and of the displacement about its running mean (a held or statically
  deflected body has no response frequency), so lock-in follows whatever structure is in the tunnel;
* **self-excited forces** (``tunnel.self_excited.model: flat_plate``; motion-dependent, evaluated
  inside the compiled rigs): Theodorsen's lift and moment of a thin aerofoil of chord B about its
  mid-chord, the forces of classical flutter. The circulatory part follows the downwash at three
  quarters of the chord, w = -h' + U alpha + (b/2) alpha' (b = B/2, heave h up), through Jones's
  two-lag approximation of the Wagner function (``rtahs.analysis.flutter.JONES_AMPLITUDES``,
  ``JONES_EXPONENTS``): w_eff = (1 - A1 - A2) w + sum A_i beta_i (U/b) x_i, x_i' = w - beta_i (U/b) x_i.
  Per unit span, L = pi rho b^2 (-h'' + U alpha') + 2 pi rho U b w_eff (up) and
  M = -pi rho b^2 (U b alpha'/2 + b^2 alpha''/8) + pi rho U b^2 w_eff (nose up); the non-circulatory
  (apparent-mass) terms need the acceleration. The frequency response of this model is
  ``rtahs.analysis.flutter.flat_plate_derivatives(K, jones_theodorsen)``, which the p-k analysis
  uses as the time domain's own reference.

The motion-dependent models share one record (``VIV_DTYPE``), the tunnel's state inside a run.
"""

from __future__ import annotations

import copy
import math

import numba as nb
import numpy as np
from rtahs.analysis.aero import interpolate_coefficients
from rtahs.analysis.buffeting import ONE_SIDED_WHITE_INTENSITY, gust_state_space
from rtahs.analysis.flutter import JONES_AMPLITUDES, JONES_EXPONENTS
from rtahs.analysis.flutter import RogerFit, fit_roger
from rtahs.config import MAX_LAGS, SpecimenConfig, TunnelConfig

# np.record elements: state[0].field works in plain Python (NUMBA_DISABLE_JIT=1) as it does compiled
VIV_DTYPE = np.dtype(
    (np.record, [
        ("enabled", np.bool_),
        ("half_rho_d_span", np.float64),  # rho D span / 2: q D span = this * U^2
        ("depth_m", np.float64),
        ("y1_peak", np.float64),
        ("reduced_velocity_centre", np.float64),
        ("reduced_velocity_width", np.float64),
        ("epsilon", np.float64),
        ("averaging_s", np.float64),
        ("mean_displacement", np.float64),
        ("mean_square_displacement", np.float64),
        ("mean_square_velocity", np.float64),
        ("flat_plate", np.bool_),  # the self-excited flat-plate forces (tunnel.self_excited)
        ("half_chord_m", np.float64),
        ("air_density", np.float64),
        ("span_m", np.float64),
        ("lag_1", np.float64),  # Jones's lag states x_1, x_2 of the downwash [m]
        ("lag_2", np.float64),
        ("self_excited", np.bool_),  # either self-excited model is on
        ("table", np.bool_),  # the user's derivative table through Roger's approximation (Tunnel.roger_fit)
        ("rfa_n_lags", np.int64),
        ("rfa_to_q", np.float64, (2,)),  # q = [h/B, alpha] in Scanlan's axes = this * [heave up, pitch]
        ("rfa_displacement", np.float64, (2, 2)),  # [lift up, moment] on the span of [heave, pitch]
        ("rfa_velocity", np.float64, (2, 2)),
        ("rfa_acceleration", np.float64, (2, 2)),
        ("rfa_lag", np.float64, (MAX_LAGS, 2, 2)),  # of each lag state
        ("rfa_rates", np.float64, (MAX_LAGS,)),  # gamma_l U / B [1/s]
        ("rfa_states", np.float64, (MAX_LAGS, 2)),
    ])
)
JONES_A1, JONES_A2 = JONES_AMPLITUDES
JONES_B1, JONES_B2 = JONES_EXPONENTS
SKIP_BLOCK = 65_536  # normals drawn at a time to move a generator past a long run's draws


class Tunnel:
    """The tunnel's load model for one section (``SpecimenConfig``) in one flow (``TunnelConfig``)."""

    def __init__(self, config: TunnelConfig, specimen: SpecimenConfig) -> None:
        self.config = config
        self.specimen = specimen

    @property
    def flat_plate_on(self) -> bool:
        """Whether the self-excited flat plate acts: configured, and the wind blowing."""
        return self.config.self_excited.model == "flat_plate" and self.config.wind_speed_m_s > 0.0

    @property
    def table_on(self) -> bool:
        """Whether the user's derivative table acts: configured, and the wind blowing."""
        return self.config.self_excited.model == "table" and self.config.wind_speed_m_s > 0.0

    def roger_fit(self) -> RogerFit:
        """Roger's approximation of the configured derivative table (``self_excited.table``)."""
        settings = self.config.self_excited
        return fit_roger(settings.table.reduced_velocity, settings.table.columns(), settings.lags)

    def _roger_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The table's forces in the rig's axes on the span: ``F = P0 y + P1 y' + P2 y'' + sum G_l x_l``
        with ``x_l' = S y' - r_l x_l`` (y = [heave up, pitch], F = [lift up, moment], S the map to
        Scanlan's q = [h/B, alpha]): returns (S's diagonal, P0, P1, P2, G (lags x 2 x 2), r)."""
        fit, U, B = self.roger_fit(), self.config.wind_speed_m_s, self.specimen.width_m
        to_q = np.array([-1.0 / B, 1.0])
        to_rig = 0.5 * self.config.air_density * U**2 * B * self.specimen.span_m * np.array([-1.0, B])  # [lift up, moment] of Scanlan's
        def rig(matrix: np.ndarray) -> np.ndarray:
            return to_rig[:, None] * matrix * to_q[None, :]
        lags = np.array([to_rig[:, None] * lag for lag in fit.lags])
        return (to_q, rig(fit.stiffness), rig(fit.damping) * B / U, rig(fit.mass) * (B / U) ** 2, lags,
                np.array(fit.lag_rates) * U / B)

    def coefficients(self, attack_angle_deg: float) -> tuple[float, float, float]:
        """C_D, C_L, C_M at the attack angle (shape-preserving interpolation of the table)."""
        table = self.config.coefficients
        return interpolate_coefficients(table.attack_angle_deg, table.cd, table.cl, table.cm, attack_angle_deg)

    def shedding_frequency_hz(self, wind_speed_m_s: float) -> float:
        """f_s = St U / D (Eq. 4.8)."""
        return self.config.strouhal * wind_speed_m_s / self.specimen.depth_m

    def motion_independent_load(self, n_ticks: int, dt_s: float, rng: np.random.Generator) -> np.ndarray:
        """Drag, lift and moment on the span per tick (n_ticks x 3): static + buffeting + shedding."""
        return WindLoadStream(self, n_ticks, dt_s, rng).next(n_ticks)

    def viv_state(self) -> np.ndarray:
        """The compiled model's parameters and running averages (one record)."""
        cfg, viv = self.config, self.config.viv
        state = np.zeros(1, dtype=VIV_DTYPE)
        s = state[0]
        s["enabled"] = viv.enabled and cfg.wind_speed_m_s > 0.0
        s["half_rho_d_span"] = 0.5 * cfg.air_density * self.specimen.depth_m * self.specimen.span_m
        s["depth_m"] = self.specimen.depth_m
        s["y1_peak"] = viv.y1_peak
        s["reduced_velocity_centre"] = viv.lock_in_reduced_velocity
        s["reduced_velocity_width"] = viv.lock_in_width
        s["epsilon"] = viv.epsilon
        s["averaging_s"] = viv.frequency_averaging_s
        s["flat_plate"] = self.flat_plate_on
        s["table"] = self.table_on
        s["self_excited"] = self.flat_plate_on or self.table_on
        if self.table_on:
            to_q, displacement, velocity, acceleration, lags, rates = self._roger_matrices()
            s["rfa_n_lags"] = len(rates)
            s["rfa_to_q"] = to_q
            s["rfa_displacement"] = displacement
            s["rfa_velocity"] = velocity
            s["rfa_acceleration"] = acceleration
            s["rfa_lag"][: len(rates)] = lags
            s["rfa_rates"][: len(rates)] = rates
        s["half_chord_m"] = 0.5 * self.specimen.width_m
        s["air_density"] = cfg.air_density
        s["span_m"] = self.specimen.span_m
        return state

    def apparent_mass(self) -> np.ndarray:
        """The self-excited forces' apparent mass matrix [kg, kg m, kg m^2] of [heave up, pitch] on
        the span: the part of the forces in the acceleration, which a rig may carry as mass
        instead of as a force. The flat plate's pi rho b^2 and pi rho b^4 / 8 per unit span
        (diagonal); the table's -P2 of Roger's approximation (``_roger_matrices``); else zero."""
        if self.table_on:
            return -self._roger_matrices()[3]
        if not self.flat_plate_on:
            return np.zeros((2, 2))
        b, rho, span = 0.5 * self.specimen.width_m, self.config.air_density, self.specimen.span_m
        return np.diag([math.pi * rho * b**2 * span, math.pi * rho * b**4 / 8.0 * span])


class WindLoadStream:
    """The tunnel's motion-independent load (drag, lift, moment on the span) of a run of ``n_ticks``,
    handed out in blocks of ticks (``next``) so that a long run never holds all of it.

    The numbers do not depend on the block sizes: blocks of any sizes, concatenated, are the same
    bytes as one block of every tick (``Tunnel.motion_independent_load``). ``rng`` draws, in this
    order, the gust's drive (one normal per tick), the gust's initial value, and the shedding
    phase's random walk (one per tick); the gust and the phase each read from their own copy of the
    generator, placed where that draw starts, and the cumulative phase is carried across blocks.
    The vertical gust (when on) draws from a generator of its own, spawned from ``rng``, so the
    other draws are those of a run without it.
    """

    def __init__(self, tunnel: Tunnel, n_ticks: int, dt_s: float, rng: np.random.Generator) -> None:
        cfg, spec = tunnel.config, tunnel.specimen
        self._n_left, self._tick, self._dt_s = n_ticks, 0, dt_s
        speed = cfg.wind_speed_m_s
        self._blowing = speed > 0.0
        if not self._blowing:
            return
        rho, b, span = cfg.air_density, spec.width_m, spec.span_m
        cd, cl, cm = tunnel.coefficients(cfg.attack_angle_deg)
        q = 0.5 * rho * speed**2
        self._static = (q * b * cd * span, q * b * cl * span, q * b * b * cm * span)  # Eq. 3.3
        self._gust: OrnsteinUhlenbeck | None = None
        if cfg.turbulence_intensity > 0.0:
            self._gust = OrnsteinUhlenbeck(n_ticks, dt_s, cfg.turbulence_length_scale_m / speed, rng)
            self._gust_scale = cfg.turbulence_intensity * speed
            self._buffeting = rho * speed, np.array([b * cd, b * cl, b * b * cm]), span
        self._vertical: VerticalGust | None = None
        if cfg.vertical_turbulence.intensity > 0.0:
            vertical = cfg.vertical_turbulence
            self._vertical = VerticalGust(speed, vertical.intensity * speed, vertical.length_scale_m, 0.5 * b, dt_s, rng.spawn(1)[0])
            self._vertical_lift = math.pi * rho * speed * b * span  # L_b = this * w_chi; M_b = L_b B / 4
            self._vertical_arm = 0.25 * b
        self._phase_rng, self._phase_sum = rng, 0.0
        self._phase_step = math.sqrt(dt_s / cfg.shedding_coherence_s)
        self._shedding_amplitude = q * spec.depth_m * cfg.viv.shedding_lift_coefficient * span
        self._shedding_omega = 2 * np.pi * tunnel.shedding_frequency_hz(speed)

    def next(self, n: int) -> np.ndarray:
        """The load of the next ``n`` ticks (n x 3); at most the ticks that are left."""
        if not 0 <= n <= self._n_left:
            raise ValueError(f"{n} ticks asked for, {self._n_left} left")
        first, self._tick, self._n_left = self._tick, self._tick + n, self._n_left - n
        load = np.zeros((n, 3))
        if not self._blowing:
            return load
        load[:] = self._static
        if self._gust is not None:
            gust = self._gust_scale * self._gust.next(n)
            air, arms, span = self._buffeting
            load += air * gust[:, None] * arms * span
        if self._vertical is not None:
            lift = self._vertical_lift * self._vertical.next(n)
            load[:, 1] += lift
            load[:, 2] += self._vertical_arm * lift
        t = np.arange(first, first + n) * self._dt_s
        walk = np.cumsum(np.concatenate(([self._phase_sum], self._phase_rng.standard_normal(n))))[1:]  # sequential, as one cumsum
        if n:
            self._phase_sum = float(walk[-1])
        load[:, 1] += self._shedding_amplitude * np.sin(self._shedding_omega * t + walk * self._phase_step)
        return load


class OrnsteinUhlenbeck:
    """Unit-variance, zero-mean OU process with correlation exp(-|tau|/time_scale), exact in dt, for
    ``n`` steps, drawn block by block (``next``). Takes its draws from ``rng`` as one draw of the
    ``n`` drives followed by the initial value would, and leaves ``rng`` after them."""

    def __init__(self, n: int, dt_s: float, time_scale_s: float, rng: np.random.Generator) -> None:
        self._decay = math.exp(-dt_s / time_scale_s)
        self._drive_scale = math.sqrt(1.0 - self._decay**2)
        self._drive_rng = copy.deepcopy(rng)
        for start in range(0, n, SKIP_BLOCK):  # move rng past the drives, a block at a time
            rng.standard_normal(min(SKIP_BLOCK, n - start))
        self._value = rng.standard_normal()

    def next(self, n: int) -> np.ndarray:
        drive = self._drive_rng.standard_normal(n) * self._drive_scale
        out = np.empty(n)
        value = self._value
        for k in range(n):
            value = self._decay * value + drive[k]
            out[k] = value
        self._value = value
        return out


class VerticalGust:
    """The vertical gust through Sears's admittance, w_chi [m/s] at each tick, drawn block by block
    (``next``): the continuous system of ``rtahs.analysis.buffeting.gust_state_space`` driven by
    white noise, sampled exactly at the ticks (Van Loan: the transition Phi = exp(A dt) and the
    drive's covariance Q = int_0^dt exp(A s) B q B^T exp(A^T s) ds, q = 1/2 for a one-sided unit
    spectrum), started from its stationary covariance P (A P + P A^T + B q B^T = 0), so the record
    is stationary from its first tick. ``rng`` draws the initial state, then one row of drives a
    tick: the same numbers whatever the blocks."""

    def __init__(self, wind_speed_m_s: float, sigma_w_m_s: float, length_scale_m: float, half_chord_m: float, dt_s: float,
                 rng: np.random.Generator) -> None:
        from scipy.linalg import expm, solve_continuous_lyapunov

        a, b, c = gust_state_space(wind_speed_m_s, sigma_w_m_s, length_scale_m, half_chord_m)
        n = a.shape[0]
        drive = ONE_SIDED_WHITE_INTENSITY * (b @ b.T)
        van_loan = expm(np.block([[-a, drive], [np.zeros((n, n)), a.T]]) * dt_s)
        self._transition = np.ascontiguousarray(van_loan[n:, n:].T)
        self._drive_root = np.ascontiguousarray(_root(self._transition @ van_loan[:n, n:]))
        self._output = np.ascontiguousarray(c[1])
        self._rng = rng
        self._state = _root(solve_continuous_lyapunov(a, -drive)) @ rng.standard_normal(n)

    def next(self, n: int) -> np.ndarray:
        return _propagate(self._transition, self._drive_root, self._rng.standard_normal((n, self._state.size)), self._output, self._state)


def _root(covariance: np.ndarray) -> np.ndarray:
    """A square root R of a covariance (R R^T = it), by its eigen-decomposition (round-off's
    negative eigenvalues are taken as zero)."""
    values, vectors = np.linalg.eigh(0.5 * (covariance + covariance.T))
    return vectors * np.sqrt(np.clip(values, 0.0, None))


@nb.njit(cache=True)
def _propagate(transition, drive_root, normals, output, state):
    """x_{k+1} = Phi x_k + R n_k from ``state`` (updated in place), returning C x_k of each tick
    (row by row, so the numbers do not depend on how many rows a call has)."""
    out = np.empty(normals.shape[0])
    n = state.size
    new = np.empty(n)
    for k in range(normals.shape[0]):
        value = 0.0
        for i in range(n):
            value += output[i] * state[i]
        out[k] = value
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += transition[i, j] * state[j] + drive_root[i, j] * normals[k, j]
            new[i] = acc
        state[:] = new
    return out


@nb.njit(cache=True)
def viv_lift(viv_state, wind_speed_m_s: float, displacement_m: float, velocity_m_s: float, dt_s: float) -> float:
    """Self-excited lift on the span (Ehsan-Scanlan), updating the response-frequency estimate."""
    s = viv_state[0]
    if not s.enabled:
        return 0.0
    blend = dt_s / s.averaging_s
    s.mean_displacement += (displacement_m - s.mean_displacement) * blend
    oscillation = displacement_m - s.mean_displacement  # a held or statically deflected body does not oscillate
    s.mean_square_displacement += (oscillation * oscillation - s.mean_square_displacement) * blend
    s.mean_square_velocity += (velocity_m_s * velocity_m_s - s.mean_square_velocity) * blend
    if s.mean_square_displacement <= 1e-30 or s.mean_square_velocity <= 1e-30:
        return 0.0  # no motion yet: no response frequency, no self-excited force
    frequency_hz = math.sqrt(s.mean_square_velocity / s.mean_square_displacement) / (2.0 * math.pi)
    if frequency_hz * s.depth_m <= 1e-12 * wind_speed_m_s:
        return 0.0  # far from any lock-in
    reduced = wind_speed_m_s / (frequency_hz * s.depth_m)
    bell = math.exp(-0.5 * ((reduced - s.reduced_velocity_centre) / s.reduced_velocity_width) ** 2)
    ratio = displacement_m / s.depth_m
    return s.half_rho_d_span * wind_speed_m_s * s.y1_peak * bell * (1.0 - s.epsilon * ratio * ratio) * velocity_m_s


@nb.njit(cache=True)
def self_excited_load(tunnel_state, wind_speed_m_s: float, heave_m: float, heave_velocity_m_s: float, pitch_rad: float,
                      pitch_velocity_rad_s: float, heave_acceleration_m_s2: float, pitch_acceleration_rad_s2: float, dt_s: float):
    """Self-excited lift [N] and moment [N m] on the span (module docstring) at the motion given,
    which acts over the next ``dt_s``; advances Jones's lag states over it with the downwash held
    (exact for a held downwash). The derivative table's (``VIV_DTYPE.table``) instead, by
    ``_table_load``. Zero unless one of them is on. A rig that carries the apparent mass as mass
    (``Tunnel.apparent_mass``) passes zero accelerations."""
    s = tunnel_state[0]
    if s.table:
        return _table_load(s, heave_m, heave_velocity_m_s, pitch_rad, pitch_velocity_rad_s, heave_acceleration_m_s2,
                           pitch_acceleration_rad_s2, dt_s)
    if not s.flat_plate:
        return 0.0, 0.0
    b, rho, speed = s.half_chord_m, s.air_density, wind_speed_m_s
    downwash = -heave_velocity_m_s + speed * pitch_rad + 0.5 * b * pitch_velocity_rad_s
    rate_1, rate_2 = JONES_B1 * speed / b, JONES_B2 * speed / b
    effective = (1.0 - JONES_A1 - JONES_A2) * downwash + JONES_A1 * rate_1 * s.lag_1 + JONES_A2 * rate_2 * s.lag_2
    lift = math.pi * rho * b * b * (-heave_acceleration_m_s2 + speed * pitch_velocity_rad_s) + 2.0 * math.pi * rho * speed * b * effective
    moment = (-math.pi * rho * b * b * (0.5 * speed * b * pitch_velocity_rad_s + b * b * pitch_acceleration_rad_s2 / 8.0)
              + math.pi * rho * speed * b * b * effective)
    decay_1, decay_2 = math.exp(-rate_1 * dt_s), math.exp(-rate_2 * dt_s)
    s.lag_1 = s.lag_1 * decay_1 + downwash * (1.0 - decay_1) / rate_1
    s.lag_2 = s.lag_2 * decay_2 + downwash * (1.0 - decay_2) / rate_2
    return lift * s.span_m, moment * s.span_m


@nb.njit(cache=True)
def _table_load(s, heave_m, heave_velocity_m_s, pitch_rad, pitch_velocity_rad_s, heave_acceleration_m_s2, pitch_acceleration_rad_s2,
                dt_s):
    """Roger's approximation of the derivative table in the rig's axes (``Tunnel._roger_matrices``):
    F = P0 y + P1 y' + P2 y'' + sum G_l x_l, then each lag state advanced over ``dt_s`` with the
    velocity held, x_l <- x_l exp(-r_l dt) + S y' (1 - exp(-r_l dt)) / r_l."""
    y = (heave_m, pitch_rad)
    v = (heave_velocity_m_s, pitch_velocity_rad_s)
    a = (heave_acceleration_m_s2, pitch_acceleration_rad_s2)
    force = [0.0, 0.0]
    for r in range(2):
        acc = 0.0
        for c in range(2):
            acc += s.rfa_displacement[r, c] * y[c] + s.rfa_velocity[r, c] * v[c] + s.rfa_acceleration[r, c] * a[c]
        for lag in range(s.rfa_n_lags):
            for c in range(2):
                acc += s.rfa_lag[lag, r, c] * s.rfa_states[lag, c]
        force[r] = acc
    for lag in range(s.rfa_n_lags):
        rate = s.rfa_rates[lag]
        decay = math.exp(-rate * dt_s)
        for c in range(2):
            s.rfa_states[lag, c] = s.rfa_states[lag, c] * decay + s.rfa_to_q[c] * v[c] * (1.0 - decay) / rate
    return force[0], force[1]
