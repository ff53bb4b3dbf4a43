"""The virtual wind tunnel: the wind load on the section, motion-independent and motion-dependent.

Per unit span, with q = rho U^2 / 2 (thesis Eq. 3.3's normalisation, B for drag and lift, B^2
for the moment), the load on the whole span ``span_m``:

* **static**: D = q B C_D(a), L = q B C_L(a), M = q B^2 C_M(a), the coefficients interpolated
  shape-preservingly (PCHIP) over the attack angle from the configured table (thesis Table 3.3);
* **buffeting**: quasi-steady, from the along-wind turbulence u' = I_u U s(t), with s(t) an
  Ornstein-Uhlenbeck process of unit variance and time scale L_x/U: D' = rho U B C_D u',
  L' = rho U B C_L u', M' = rho U B^2 C_M u';
* **vortex shedding**: a lift q D C_L,vs sin(2 pi f_s t + phi) at f_s = St U / D (Eq. 4.8), the
  phase drifting slowly (random walk) as real shedding does;
* **vortex-induced vibration** (motion-dependent, evaluated every tick inside the compiled rig):
  the Ehsan-Scanlan self-excited lift q D Y1(U_r) (1 - eps (y/D)^2) y'/U, a negative aerodynamic
  damping that limits itself at amplitude ~2D sqrt((1 - r)/eps), with r the ratio of structural to
  aerodynamic damping, so the amplitude falls with the Scruton number. Y1 is a bell over the
  reduced velocity U_r = U/(f D) of the *response*: f is tracked online from the running mean
  squares of velocity and of the displacement about its running mean (a held or statically
  deflected body has no response frequency), so lock-in follows whatever structure is in the tunnel.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from rtahs.analysis.aero import interpolate_coefficients
from rtahs.config import SpecimenConfig, TunnelConfig

VIV_DTYPE = np.dtype(
    [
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
    ]
)


class Tunnel:
    """The tunnel's load model for one section (``SpecimenConfig``) in one flow (``TunnelConfig``)."""

    def __init__(self, config: TunnelConfig, specimen: SpecimenConfig) -> None:
        self.config = config
        self.specimen = specimen

    def coefficients(self, attack_angle_deg: float) -> tuple[float, float, float]:
        """C_D, C_L, C_M at the attack angle (shape-preserving interpolation of the table)."""
        table = self.config.coefficients
        return interpolate_coefficients(table.attack_angle_deg, table.cd, table.cl, table.cm, attack_angle_deg)

    def shedding_frequency_hz(self, wind_speed_ms: float) -> float:
        """f_s = St U / D (Eq. 4.8)."""
        return self.config.strouhal * wind_speed_ms / self.specimen.depth_m

    def motion_independent_load(self, n_ticks: int, dt_s: float, rng: np.random.Generator) -> np.ndarray:
        """Drag, lift and moment on the span per tick (n_ticks x 3): static + buffeting + shedding."""
        cfg, spec = self.config, self.specimen
        speed = cfg.wind_speed_ms
        load = np.zeros((n_ticks, 3))
        if speed <= 0.0:
            return load
        rho, b, span = cfg.air_density, spec.width_m, spec.span_m
        cd, cl, cm = self.coefficients(cfg.attack_angle_deg)
        q = 0.5 * rho * speed**2
        load[:] = (q * b * cd * span, q * b * cl * span, q * b * b * cm * span)  # Eq. 3.3
        if cfg.turbulence_intensity > 0.0:
            gust = cfg.turbulence_intensity * speed * ornstein_uhlenbeck(n_ticks, dt_s, cfg.turbulence_length_scale_m / speed, rng)
            load += rho * speed * gust[:, None] * np.array([b * cd, b * cl, b * b * cm]) * span
        t = np.arange(n_ticks) * dt_s
        phase = np.cumsum(rng.standard_normal(n_ticks)) * math.sqrt(dt_s / cfg.shedding_coherence_s)
        load[:, 1] += q * spec.depth_m * cfg.viv.shedding_lift_coefficient * span * np.sin(2 * np.pi * self.shedding_frequency_hz(speed) * t + phase)
        return load

    def viv_state(self) -> np.ndarray:
        """The compiled model's parameters and running averages (one record)."""
        cfg, viv = self.config, self.config.viv
        state = np.zeros(1, dtype=VIV_DTYPE)
        s = state[0]
        s["enabled"] = viv.enabled and cfg.wind_speed_ms > 0.0
        s["half_rho_d_span"] = 0.5 * cfg.air_density * self.specimen.depth_m * self.specimen.span_m
        s["depth_m"] = self.specimen.depth_m
        s["y1_peak"] = viv.y1_peak
        s["reduced_velocity_centre"] = viv.lock_in_reduced_velocity
        s["reduced_velocity_width"] = viv.lock_in_width
        s["epsilon"] = viv.epsilon
        s["averaging_s"] = viv.frequency_averaging_s
        return state


def ornstein_uhlenbeck(n: int, dt_s: float, time_scale_s: float, rng: np.random.Generator) -> np.ndarray:
    """Unit-variance, zero-mean OU process with correlation exp(-|tau|/time_scale), exact in dt."""
    decay = math.exp(-dt_s / time_scale_s)
    drive = rng.standard_normal(n) * math.sqrt(1.0 - decay**2)
    out = np.empty(n)
    value = rng.standard_normal()
    for k in range(n):
        value = decay * value + drive[k]
        out[k] = value
    return out


@nb.njit(cache=True)
def viv_lift(viv_state, wind_speed_ms: float, displacement_m: float, velocity_ms: float, dt_s: float) -> float:
    """Self-excited lift on the span (Ehsan-Scanlan), updating the response-frequency estimate."""
    s = viv_state[0]
    if not s.enabled:
        return 0.0
    blend = dt_s / s.averaging_s
    s.mean_displacement += (displacement_m - s.mean_displacement) * blend
    oscillation = displacement_m - s.mean_displacement  # a held or statically deflected body does not oscillate
    s.mean_square_displacement += (oscillation * oscillation - s.mean_square_displacement) * blend
    s.mean_square_velocity += (velocity_ms * velocity_ms - s.mean_square_velocity) * blend
    if s.mean_square_displacement <= 1e-30 or s.mean_square_velocity <= 1e-30:
        return 0.0  # no motion yet: no response frequency, no self-excited force
    frequency_hz = math.sqrt(s.mean_square_velocity / s.mean_square_displacement) / (2.0 * math.pi)
    if frequency_hz * s.depth_m <= 1e-12 * wind_speed_ms:
        return 0.0  # far from any lock-in
    reduced = wind_speed_ms / (frequency_hz * s.depth_m)
    bell = math.exp(-0.5 * ((reduced - s.reduced_velocity_centre) / s.reduced_velocity_width) ** 2)
    ratio = displacement_m / s.depth_m
    return s.half_rho_d_span * wind_speed_ms * s.y1_peak * bell * (1.0 - s.epsilon * ratio * ratio) * velocity_ms
