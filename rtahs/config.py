"""Typed configuration of the rig and the controller, with the thesis's rig as defaults.

Every physical parameter of the simulated rig and every controller setting lives here, with its
unit in its name and its allowed range in its type: every number is finite (``.nan`` and ``.inf``
are refused) and inside physical bounds wide enough for any lab rig, or a near-ideal simulated
one (a delay in [0, 1000] ms, a servo bandwidth in (0, 10000] Hz, masses in (0, 1000] kg, a tick
in [1e-5, 0.1] s). A campaign's ``rig:`` and ``controller:`` blocks are validated against these models (``extra="forbid"``: a misspelled field is an error),
so a user can study a different rig without touching code.

Defaults reproduce Shim (2021): ~18 ms equivalent motor delay (Eq. 3.1), |H| ~ 1 over 0.1-10 Hz,
a load cell that lags the accelerometer by 1 ms (Table 4.1 through Eq. 4.7), B/D = 5 section of
2.974 kg, and Improved AIC with the thesis's gains (section 3.1.2).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from rtahs.channels import MEAS_ACCEL_PITCH_RADS2, MEASUREMENT_CHANNELS
from rtahs.rig.registry import CAMPAIGN_KINDS, DEFAULT_KIND, backend

DelayMs = Annotated[float, Field(ge=0, le=1000)]
LengthM = Annotated[float, Field(gt=0, le=10)]
MassKg = Annotated[float, Field(gt=0, le=1000)]
DurationS = Annotated[float, Field(gt=0, le=3600)]
Gain = Annotated[float, Field(ge=0, le=1000)]


class ConfigError(ValueError):
    """A configuration that is valid field by field but cannot run: names the field, its value and
    what is allowed (the campaign loader turns it into a located one-line error)."""

    def __init__(self, field: str, value: Any, allowed: str) -> None:
        super().__init__(f"{field} = {value!r}: {allowed}")
        self.field = field
        self.value = value
        self.allowed = allowed


class Model(BaseModel):
    """Base of every configuration block: unknown keys and wrong types are errors."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


IDENTIFIER = r"^[a-z0-9_]+$"  # a name in a campaign file: a step, a procedure, a gate
MAX_NAME_CHARS = 64  # a campaign's or step's name (a folder name and a column of every table)


class MotorConfig(Model):
    """Linear motors and their drivers: a cascaded servo on a moving mass plus a transport delay.

    Each driver interpolates the 2 ms set points linearly (as EtherCAT drives do), closes a
    proportional position loop (``bandwidth_hz`` = k_pp/2pi) around a PI velocity loop
    (``velocity_bandwidth_hz``, ``damping_ratio``) on the moving mass (carriage + specimen), with a
    ``transport_delay_ms`` between controller and driver. The PI term acts on the velocity error,
    so static loads (drag, a mean lift) leave no position error; a PI on the position error instead
    would make the loop type 2, with no constant delay and a 2-3 % magnitude bump between 1 and
    10 Hz, unlike the thesis's Fig 3.2. With the defaults the equivalent delay from command to
    position is ~18 ms and |H| ~ 1 over 0.1-10 Hz (Eq. 3.1).
    """

    transport_delay_ms: DelayMs = Field(14.0, description=(
        "Delay from the controller's command to the motor drivers [ms] (the equivalent delay with the servo is ~18 ms, Eq. 3.1)"))
    bandwidth_hz: Annotated[float, Field(gt=0, le=10_000)] = Field(40.0, description=(
        "Position-loop bandwidth k_pp/2pi of each driver's proportional position loop [Hz]"))  # 2000 Hz: a near-ideal servo (tests/control)
    velocity_bandwidth_hz: Annotated[float, Field(gt=0, le=10_000)] = Field(150.0, description=(
        "Bandwidth of each driver's PI velocity loop [Hz]"))
    damping_ratio: Annotated[float, Field(gt=0, le=10)] = Field(0.7, description="Damping ratio of the PI velocity loop [-]")
    carriage_mass_kg: MassKg = Field(1.2, description="Moving mass of the motors' carriage, without the specimen [kg]")
    stroke_mm: Annotated[float, Field(gt=0, le=1000)] = Field(40.0, description=(
        "Motor stroke from the centre to each end stop [mm]"))
    encoder_resolution_um: Annotated[float, Field(ge=0, le=1000)] = Field(1.0, description=(
        "Position encoder count; readings are quantised to it (0: not quantised) [um]"))


class LoadCellConfig(Model):
    """Four 2-axis load cells (Futek MBA400, +-200 lb) at the supports.

    They measure the force through the supports, F_W - M_E a (Eq. 2.2), after ``delay_ms``
    (anti-alias filter and acquisition; at least half a controller tick, since the filter averages
    over one tick) with white noise of ``noise_n`` per axis.
    """

    delay_ms: DelayMs = Field(2.0, description=(
        "Total delay of the load cells' reading (anti-alias filter and acquisition; at least half a tick) [ms]"))
    noise_n: Annotated[float, Field(ge=0, le=1000)] = Field(0.02, description=(
        "White noise of each load-cell axis, standard deviation [N]"))
    range_n: Annotated[float, Field(gt=0, le=100_000)] = Field(890.0, description=(
        "Measuring range of each load cell; beyond it the safety layer trips [N]"))


class AccelerometerConfig(Model):
    """Accelerometers (Kistler 8316A2D0, +-2 g): a pair at the supports' chord positions +-e.

    Heave is their mean (at the centre, where the thesis's single accelerometer sits), pitch their
    difference over 2e, both after ``delay_ms``; ``noise_ms2`` is each sensor's white noise, so
    heave reads noise/sqrt(2) and pitch noise/(sqrt(2) e). The range applies to each sensor,
    |a_h| + e |theta''|. The skew between this delay and the load cell's
    is what adds damping in free vibration (Eq. 4.7); at least half a controller tick.
    """

    delay_ms: DelayMs = Field(1.0, description=(
        "Total delay of the accelerometers' reading (at least half a tick; its skew to the load cell's adds damping, Eq. 4.7) [ms]"))
    noise_ms2: Annotated[float, Field(ge=0, le=100)] = Field(0.005, description=(
        "White noise of each accelerometer, standard deviation [m/s^2]"))
    range_ms2: Annotated[float, Field(gt=0, le=10_000)] = Field(19.6, description=(
        "Measuring range of each accelerometer (|a_h| + e |theta''|); beyond it the safety layer trips [m/s^2]"))


class SpecimenConfig(Model):
    """The rigid B/D = 5 section model on the four supports.

    ``span_m`` is chosen so that the thesis's Scruton numbers hold (DESIGN.md section 5:
    m/(rho B D) ~ 906 for the 15 kg target). Supports sit at +-``support_arm_m`` chordwise.
    """

    mass_kg: MassKg = Field(2.974, description="Mass of the rigid section model, M_E of Eq. 2.2 for heave [kg]")
    inertia_kgm2: Annotated[float, Field(gt=0, le=100)] = Field(0.0232, description=(
        "Mass moment of inertia of the section model about its axis, I_E of Eq. 2.2 for pitch [kg m^2]"))
    width_m: LengthM = Field(0.30, description="Chord B of the section (B/D = 5) [m]")
    depth_m: LengthM = Field(0.06, description=(
        "Depth D of the section; the reference length of the Strouhal and reduced-velocity numbers [m]"))
    span_m: LengthM = Field(0.75, description=(
        "Span of the section model in the tunnel (sets the wind loads and the Scruton numbers) [m]"))
    support_arm_m: LengthM = Field(0.10, description=(
        "Chordwise distance e of the supports (motors, load cells, accelerometers) from the axis [m]"))


Coefficient = Annotated[float, Field(ge=-10, le=10)]  # a force coefficient (a bluff section's are below 3)


class CoefficientTable(Model):
    """Static force coefficients over attack angle (Eq. 3.3; thesis Table 3.3 by default)."""

    attack_angle_deg: list[Annotated[float, Field(ge=-90, le=90)]] = Field([-6.0, -3.0, 0.0, 3.0, 6.0], description=(
        "Attack angles of the coefficient table, strictly increasing [deg]"))
    cd: list[Coefficient] = Field([0.314069, 0.256529, 0.239039, 0.259385, 0.32225], description=(
        "Static drag coefficient at each attack angle (Eq. 3.3) [-]"))
    cl: list[Coefficient] = Field([-0.44341, -0.32893, -0.00181, 0.320959, 0.432646], description=(
        "Static lift coefficient at each attack angle (Eq. 3.3) [-]"))
    cm: list[Coefficient] = Field([0.048959, 0.031576, -0.0022, -0.03668, -0.05253], description=(
        "Static moment coefficient at each attack angle (Eq. 3.3) [-]"))

    @model_validator(mode="after")
    def _same_length(self) -> "CoefficientTable":
        n = len(self.attack_angle_deg)
        if n < 2 or any(len(c) != n for c in (self.cd, self.cl, self.cm)):
            raise ValueError("attack_angle_deg, cd, cl and cm must have the same length (>= 2)")
        if any(b <= a for a, b in zip(self.attack_angle_deg, self.attack_angle_deg[1:])):
            raise ValueError("attack_angle_deg must increase strictly")
        return self


class VivConfig(Model):
    """Vortex-induced vibration (``rtahs.rig.tunnel``): Ehsan-Scanlan self-excited lift.

    Calibrated for the thesis's B/D = 5 section (section 4.2): lock-in centred at the reduced
    velocity U/(f D) = 10 (1.8 m/s for a 3 Hz heave mode, D = 60 mm; the thesis saw 1.5-2.1 m/s),
    and an amplitude that falls with the Scruton number over Sc = 68-214 (Table 4.2).
    """

    enabled: bool = Field(True, description="Whether the tunnel applies the self-excited vortex-induced lift")
    y1_peak: Annotated[float, Field(gt=0, le=1e6)] = Field(500.0, description=(
        "Peak of the Ehsan-Scanlan aerodynamic damping parameter Y1 over reduced velocity [-]"))
    lock_in_reduced_velocity: Annotated[float, Field(gt=0, le=1000)] = Field(10.0, description=(
        "Reduced velocity U/(f D) at the centre of lock-in [-]"))
    lock_in_width: Annotated[float, Field(gt=0, le=1000)] = Field(0.9, description=(
        "Width of the lock-in range in reduced velocity [-]"))
    epsilon: Annotated[float, Field(gt=0, le=1e6)] = Field(420.0, description=(
        "Ehsan-Scanlan nonlinear damping parameter: limits the amplitude, (1 - eps (y/D)^2) [-]"))
    shedding_lift_coefficient: Annotated[float, Field(ge=0, le=10)] = Field(0.02, description=(
        "Lift coefficient of the forced vortex-shedding load at f_s = St U / D (Eq. 4.8) [-]"))
    frequency_averaging_s: DurationS = Field(2.0, description=(
        "Averaging time of the online estimate of the response frequency used in U_r [s]"))


SelfExcitedModel = Literal["none", "flat_plate", "table"]
DERIVATIVE_COLUMNS = ("H1", "H2", "H3", "H4", "A1", "A2", "A3", "A4")  # rtahs.analysis.flutter.DERIVATIVE_NAMES
MIN_TABLE_ROWS = 4
MAX_TABLE_ROWS = 1000
MAX_LAGS = 6  # the compiled tunnel holds this many lag states


def _read_derivative_file(path_text: str) -> dict[str, list[float]]:
    """A derivative table from a CSV file (a header row naming reduced_velocity and the eight
    columns, then one row per reduced velocity) or a YAML file (a mapping of those names to lists),
    the path relative to the working directory. ValueError (one line) if it cannot be read."""
    import csv
    from pathlib import Path

    path = Path(path_text)
    if path.suffix.lower() not in (".csv", ".yaml", ".yml"):
        raise ValueError(f"{path_text}: a derivative table is a .csv or .yaml file")
    try:
        text = path.read_text()
    except OSError as error:
        raise ValueError(f"cannot read the derivative table {path_text!r}: {error.strerror}") from None
    if path.suffix.lower() == ".csv":
        rows = list(csv.DictReader(text.splitlines()))
        names = rows[0].keys() if rows else []
        try:
            return {name.strip(): [float(row[name]) for row in rows] for name in names}
        except (TypeError, ValueError):
            raise ValueError(f"{path_text}: every cell must be a number") from None
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        data = None
    if not isinstance(data, dict):
        raise ValueError(f"{path_text}: must be a mapping of reduced_velocity, {', '.join(DERIVATIVE_COLUMNS)} to lists")
    return data


class DerivativeTable(Model):
    """Flutter derivatives of the user's section against reduced velocity U/(f B) (Scanlan's
    convention, ``rtahs.analysis.flutter``: heave and lift down, pitch and moment nose up). In a
    campaign: inline (a mapping of ``reduced_velocity``, ``H1`` .. ``A4`` to lists), or the path of
    a CSV or YAML file holding that (read when the campaign is loaded, so its numbers are part of
    every run's inputs)."""

    reduced_velocity: Annotated[list[Annotated[float, Field(gt=0, le=1e4)]], Field(
        min_length=MIN_TABLE_ROWS, max_length=MAX_TABLE_ROWS, description="Reduced velocity U/(f B), strictly increasing [-]")]
    H1: list[float] = Field(description="H1* at each reduced velocity [-]")
    H2: list[float] = Field(description="H2* at each reduced velocity [-]")
    H3: list[float] = Field(description="H3* at each reduced velocity [-]")
    H4: list[float] = Field(description="H4* at each reduced velocity [-]")
    A1: list[float] = Field(description="A1* at each reduced velocity [-]")
    A2: list[float] = Field(description="A2* at each reduced velocity [-]")
    A3: list[float] = Field(description="A3* at each reduced velocity [-]")
    A4: list[float] = Field(description="A4* at each reduced velocity [-]")

    @model_validator(mode="before")
    @classmethod
    def _from_file(cls, data: Any) -> Any:
        return _read_derivative_file(data) if isinstance(data, str) else data

    @model_validator(mode="after")
    def _consistent(self) -> "DerivativeTable":
        n = len(self.reduced_velocity)
        short = [name for name in DERIVATIVE_COLUMNS if len(getattr(self, name)) != n]
        if short:
            raise ValueError(f"{', '.join(short)} must have one value per reduced velocity ({n})")
        if any(b <= a for a, b in zip(self.reduced_velocity, self.reduced_velocity[1:])):
            raise ValueError("reduced_velocity must increase strictly")
        return self

    def columns(self) -> list[list[float]]:
        """The eight derivative columns in ``DERIVATIVE_COLUMNS``' order."""
        return [getattr(self, name) for name in DERIVATIVE_COLUMNS]


class SelfExcitedConfig(Model):
    """Self-excited (motion-dependent) lift and moment on the section, the forces of flutter
    (``rtahs.rig.tunnel``). ``flat_plate``: Theodorsen's thin-aerofoil forces for the section's chord
    B about its mid-chord axis, in the time domain by Jones's two-lag approximation of the Wagner
    function (``rtahs.analysis.flutter.jones_theodorsen`` is its frequency response and the fit
    error). ``table``: the user's flutter derivatives (``table``), in the time domain by Roger's
    rational-function approximation with ``lags`` lag states (``rtahs.analysis.flutter.fit_roger``,
    its fit error reported by the flutter procedure). ``none`` (default): no self-excited force but
    the VIV model's."""

    model: SelfExcitedModel = Field("none", description=(
        "Self-excited forces of the section's heave and pitch: none, flat_plate (Theodorsen) or table (the user's derivatives) [-]"))
    table: Annotated[DerivativeTable | None, Field(exclude_if=lambda table: table is None, description=(
        "The flutter-derivative table of model: table (inline, or a .csv / .yaml file's path)"))] = None
    lags: Annotated[int, Field(ge=1, le=MAX_LAGS, exclude_if=lambda lags: lags == 3, description=(
        "Lag terms of Roger's approximation of the table (model: table) [-]"))] = 3

    @model_validator(mode="after")
    def _table_for_table(self) -> "SelfExcitedConfig":
        if (self.model == "table") != (self.table is not None):
            raise ValueError("model: table needs a table, and only model: table takes one")
        return self


class VerticalTurbulenceConfig(Model):
    """Vertical turbulence w(t) and the buffeting it drives (``rtahs.rig.tunnel``): von Karman's
    vertical spectrum of intensity sigma_w/U and integral length scale L_w, fully correlated along
    the span; the thin aerofoil's buffeting lift pi rho U B w (at the quarter chord, so a moment
    about the mid-chord of B/4 times it) through Sears's admittance, both in the time domain by
    the rational fits of ``rtahs.analysis.buffeting``. Off (intensity 0) by default."""

    intensity: Annotated[float, Field(ge=0, lt=0.2)] = Field(0.0, description=(
        "Vertical turbulence intensity I_w = sigma_w/U (0: none) [-]"))
    length_scale_m: Annotated[float, Field(gt=0, le=1000)] = Field(0.2, description=(
        "Integral length scale L_w of the vertical gust (von Karman's spectrum) [m]"))


class TunnelConfig(Model):
    """The virtual wind tunnel (SNU open-circuit tunnel: 1-23 m/s, Ti < 1 %)."""

    wind_speed_m_s: Annotated[float, Field(ge=0, le=23)] = Field(0.0, description="Mean wind speed U [m/s]")
    attack_angle_deg: Annotated[float, Field(ge=-20, le=20)] = Field(0.0, description="Attack angle of the section model [deg]")
    turbulence_intensity: Annotated[float, Field(ge=0, lt=0.2)] = Field(0.005, description=(
        "Along-wind turbulence intensity I_u = sigma_u/U [-]"))
    turbulence_length_scale_m: Annotated[float, Field(gt=0, le=1000)] = Field(0.2, description=(
        "Integral length scale of the along-wind gust (Ornstein-Uhlenbeck time scale L/U) [m]"))
    air_density: Annotated[float, Field(gt=0, le=10)] = Field(1.225, description="Air density rho [kg/m^3]")  # kg/m^3
    strouhal: Annotated[float, Field(gt=0, le=1)] = Field(0.11, description=(
        "Strouhal number St of the section, f_s = St U / D (Eq. 4.8) [-]"))
    shedding_coherence_s: DurationS = Field(2.0, description="Time scale of the vortex-shedding phase's random drift [s]")
    coefficients: CoefficientTable = Field(CoefficientTable(), description=(
        "Static force coefficients over attack angle (default: thesis Table 3.3)"))
    viv: VivConfig = Field(VivConfig(), description="Vortex-induced vibration model (Ehsan-Scanlan self-excited lift)")
    self_excited: Annotated[SelfExcitedConfig, Field(exclude_if=lambda self_excited: self_excited.model == "none", description=(
        "Self-excited flutter forces of the section's motion (default none)"))] = SelfExcitedConfig()
    vertical_turbulence: Annotated[VerticalTurbulenceConfig, Field(
        exclude_if=lambda vertical: vertical == VerticalTurbulenceConfig(), description=(
            "Vertical turbulence and its buffeting lift and moment through Sears's admittance (default none)"))] = \
        VerticalTurbulenceConfig()


MAX_FAULTS = 8  # the compiled rig holds this many fault slots
FaultKind = Literal["sensor_dropout", "sensor_spike", "delay_spike", "motor_saturation", "load_cell_overload"]
# the sensors' own channels (the two range-check channels after them are derived): from the channel table
SensorChannel = Literal[tuple(c.name for c in MEASUREMENT_CHANNELS[: MEAS_ACCEL_PITCH_RADS2 + 1])]


class FaultConfig(Model):
    """A fault the simulated rig injects from ``at_s`` for ``duration_s`` (tests the safety layer).

    * ``sensor_dropout``: ``channel`` reads NaN (``mode: nan``) or holds its last value (``freeze``);
    * ``sensor_spike``: ``magnitude`` (channel units) is added to ``channel``;
    * ``delay_spike``: the motors' transport delay grows by ``magnitude`` ms;
    * ``motor_saturation``: the motors' force is limited to ``magnitude`` N each;
    * ``load_cell_overload``: a lift growing steadily to ``magnitude`` N over the fault really acts
      on the specimen (the motors hold it; the load cells see it).
    """

    kind: Annotated[FaultKind, Field(description="What fails: sensor_dropout, sensor_spike, delay_spike, motor_saturation or load_cell_overload")]
    at_s: Annotated[float, Field(ge=0, le=86_400)] = Field(1.0, description=(
        "Time the fault starts, from the start of the run [s]"))
    duration_s: Annotated[float, Field(gt=0, le=86_400)] = Field(1.0, description="How long the fault lasts [s]")
    channel: SensorChannel = Field("force_lift_n", description="The sensor channel a sensor_dropout or sensor_spike affects")
    mode: Literal["nan", "freeze"] = Field("nan", description="A sensor_dropout's reading: nan, or freeze (holds its last value)")
    magnitude: float = Field(0.0, description=(
        "Size of the fault in the kind's unit: ms (delay_spike), N (motor_saturation, load_cell_overload), the channel's unit (sensor_spike)"))

    @field_validator("magnitude")
    @classmethod
    def _magnitude_in_bounds(cls, magnitude: float, info: ValidationInfo) -> float:
        """The magnitude's bounds depend on the kind (``FAULT_MAGNITUDES``)."""
        low, high, what = FAULT_MAGNITUDES.get(info.data.get("kind"), FAULT_MAGNITUDE_DEFAULT)
        if not low <= magnitude <= high:
            raise ValueError(f"must be in [{low:g}, {high:g}]: {what}")
        return magnitude


# Allowed magnitudes per fault kind (low, high, what the magnitude is): a delay spike cannot be
# negative, a saturated motor has a force limit of 0 N (it exerts no force) or more.
FAULT_MAGNITUDES: dict[str, tuple[float, float, str]] = {
    "delay_spike": (0.0, 1000.0, "a delay_spike adds this many ms to the motors' transport delay"),
    "motor_saturation": (0.0, 100_000.0, "a motor_saturation limits each motor's force to this many N"),
    "load_cell_overload": (-100_000.0, 100_000.0, "a load_cell_overload grows a lift to this many N"),
    "sensor_spike": (-1e6, 1e6, "a sensor_spike adds this much to the channel (its units)"),
}
FAULT_MAGNITUDE_DEFAULT = (-1e6, 1e6, "a magnitude in the fault's units")


class RemoteConfig(Model):
    """Where a remote rig (``rig.kind: remote``, docs/remote-rig.md) listens, and how long the
    controller waits for its replies.

    ``timeout_ms``: a tick's measurement that has not arrived this long after its command was
    first sent trips ``communication_lost`` (the controller ramps to rest). ``resend_ms``: the
    command of a tick still unanswered is sent again (same sequence number) every ``resend_ms``
    until the timeout: a lost datagram costs one resend, not the run.
    """

    host: Annotated[str, Field(min_length=1, max_length=253, pattern=r"^[A-Za-z0-9.:-]+$")] = Field("127.0.0.1", description=(
        "Host name or address of the rtahs rig-server"))
    port: Annotated[int, Field(ge=1, le=65_535)] = Field(47_800, description="UDP port of the rtahs rig-server")
    timeout_ms: Annotated[float, Field(gt=0, le=60_000)] = Field(10.0, description=(
        "A measurement this late after its command trips communication_lost [ms]"))
    resend_ms: Annotated[float, Field(gt=0, le=60_000)] = Field(1.0, description=(
        "An unanswered command is sent again this often until the timeout [ms]"))

    @model_validator(mode="after")
    def _resend_within_timeout(self) -> "RemoteConfig":
        if self.resend_ms > self.timeout_ms:
            raise ValueError(f"resend_ms ({self.resend_ms:g}) must be at most timeout_ms ({self.timeout_ms:g}): a resend after the timeout never happens")
        return self


class VrthsConfig(Model):
    """The actuator and specimen of the vRTHS benchmark (Silva, Dyke et al., MSSP 135 (2020)
    106381; ``rig.kind: vrths``, ``rtahs.rig.vrths``; docs/rths_benchmark.md). Defaults: the
    nominal plant. The uncertain parameters (a3, b1, b2, k_e and, with them, c_e) are fields so that
    a campaign grid can perturb them; c_e = 2 zeta_e sqrt(k_e m_e) is recomputed from the k_e given.

    Plant (command u -> displacement x): servo-valve q'' = -b2 q - b1 q' + a1b0 (g u - x), actuator
    force F' = -a3 F + q - a2 x', specimen m_e x'' = F - k_e x - c_e x'.
    """

    command_gain: Annotated[float, Field(gt=0, le=100)] = Field(1.0261, description="Command gain g of the servo-valve input [-]")
    a1b0: Annotated[float, Field(gt=0, le=1e16)] = Field(2.1283e13, description="Servo-valve gain a1 b0 of the plant [model units]")
    a2: Annotated[float, Field(ge=0, le=1e12)] = Field(4.2297e6, description="Actuator's velocity feedback a2 [model units]")
    a3: Annotated[float, Field(ge=0, le=1e6)] = Field(3.3, description="Actuator force's decay rate a3 (uncertain, std 1.3) [1/s]")
    b1: Annotated[float, Field(ge=0, le=1e6)] = Field(425.0, description="Servo-valve damping b1 (uncertain, std 3.3) [1/s]")
    b2: Annotated[float, Field(gt=0, le=1e10)] = Field(9.9976e4, description="Servo-valve stiffness b2 (uncertain, std 3.3e3) [1/s^2]")
    specimen_mass_kg: MassKg = Field(29.13, description="Specimen mass m_e [kg]")
    specimen_stiffness_n_per_m: Annotated[float, Field(gt=0, le=1e10)] = Field(1.19e6, description=(
        "Specimen stiffness k_e (uncertain, std 5e4) [N/m]"))
    specimen_damping_ratio: Annotated[float, Field(ge=0, le=10)] = Field(0.0097, description=(
        "Specimen damping ratio zeta_e; c_e = 2 zeta_e sqrt(k_e m_e) [-]"))
    displacement_noise_m: Annotated[float, Field(ge=0, le=1)] = Field(1.6e-5, description=(
        "Displacement sensor's white noise at the sample rate, standard deviation [m]"))
    force_noise_n: Annotated[float, Field(ge=0, le=1e6)] = Field(2.18, description=(
        "Force sensor's white noise at the sample rate, standard deviation [N]"))
    converter_limit: Annotated[float, Field(gt=0, le=1e6)] = Field(3.8, description=(
        "Saturation of the command's and the displacement's converters, +- (model units: m) [m]"))
    converter_resolution: Annotated[float, Field(ge=0, le=1)] = Field(2.0**-18, description=(
        "Quantisation step of the command's and the displacement's converters (0: none) [m]"))
    force_limit_n: Annotated[float, Field(gt=0, le=1e7)] = Field(8900.0, description="Abort limit on |F| [N]")
    stroke_mm: Annotated[float, Field(gt=0, le=1000)] = Field(7.0, description="Abort limit on the actuator's |x| [mm]")
    velocity_limit_mm_s: Annotated[float, Field(gt=0, le=1e6)] = Field(300.0, description="Abort limit on the actuator's |x'| [mm/s]")

    @property
    def specimen_damping_ns_per_m(self) -> float:
        """c_e = 2 zeta_e sqrt(k_e m_e) [N s/m], from the (possibly perturbed) k_e."""
        return 2.0 * self.specimen_damping_ratio * math.sqrt(self.specimen_stiffness_n_per_m * self.specimen_mass_kg)


class RigConfig(Model):
    """Which rig runs the campaign and its physical parameters (DESIGN.md section 4).

    ``remote`` says where a ``kind: remote`` rig is served (``rtahs rig-server``); it is left out
    of a run's inputs (its ``run_id``) and of run.json's ``rig`` unless set, so that results of
    the other kinds keep their names.
    """

    kind: Literal[CAMPAIGN_KINDS] = Field(DEFAULT_KIND, description=(  # the backends of rtahs.rig.registry a campaign may name
        "The rig: simulated (hybrid, motors move the model), conventional (the model on springs and dampers), remote "
        "(a rig served by rtahs rig-server, docs/remote-rig.md) or vrths (the vRTHS benchmark's actuator, docs/rths_benchmark.md)"))
    motor: MotorConfig = Field(MotorConfig(), description="Linear motors and their drivers")
    load_cell: LoadCellConfig = Field(LoadCellConfig(), description="Load cells at the supports")
    accelerometer: AccelerometerConfig = Field(AccelerometerConfig(), description="Accelerometers at the supports")
    specimen: SpecimenConfig = Field(SpecimenConfig(), description="The rigid section model")
    tunnel: TunnelConfig = Field(TunnelConfig(), description="The virtual wind tunnel")
    faults: Annotated[list[FaultConfig], Field(max_length=MAX_FAULTS)] = Field([], description=(
        "Faults the simulated rig injects (at most 8), to test the safety layer"))
    remote: Annotated[RemoteConfig | None, Field(exclude_if=lambda remote: remote is None, description=(
        "Where a remote rig listens and how long the controller waits for it (kind: remote only)"))] = None
    vrths: Annotated[VrthsConfig, Field(exclude_if=lambda vrths: vrths == VrthsConfig(), description=(
        "The vRTHS benchmark's actuator and specimen (kind: vrths only; default the nominal plant)"))] = VrthsConfig()

    @model_validator(mode="after")
    def _remote_only_for_remote(self) -> "RigConfig":
        if self.remote is not None and not backend(self.kind).networked:
            networked = ", ".join(kind for kind in CAMPAIGN_KINDS if backend(kind).networked)
            raise ValueError(f"rig.remote is only for a rig reached over the network (kind: {networked}; kind is {self.kind!r})")
        if self.vrths != VrthsConfig() and not backend(self.kind).benchmark_plant:
            raise ValueError(f"rig.vrths is only for the vRTHS benchmark's plant (kind: vrths; kind is {self.kind!r})")
        return self


CompensationMethod = Literal["none", "inverse", "aic", "improved_aic", "ats", "pi_lead"]  # new methods at the end: the codes are their positions

ATS_MAX_WINDOW = 4096  # samples the ATS compensator's moving window holds (1 s at 1/4096 s, 8 s at 2 ms)
ATS_MIN_WINDOW = 16  # fewer samples cannot separate three coefficients from the noise


def _ordered_bounds(name: str, bounds: list[float]) -> list[float]:
    if not bounds[0] <= bounds[1]:
        raise ValueError(f"{name} = [{bounds[0]:g}, {bounds[1]:g}]: the lower bound must not be above the upper one (equal bounds fix the coefficient)")
    return bounds


class AtsConfig(Model):
    """The adaptive time-series compensator (Chae, Kazemibidokhti & Ricles 2013; ``rtahs.control.ats``).

    The command is u = a0 x_t + a1 x_t' + a2 x_t'' (backward differences of the target); a0, a1,
    a2 are identified every ``update_ticks`` by least squares over the last ``window_s`` of the
    inverse relation u ~ a0 x_m + a1 x_m' + a2 x_m'' (measured), each kept inside its bounds and
    changed by at most its rate per second. A pure delay tau with gain g gives a0 = 1/g,
    a1 = tau/g, a2 = tau (tau + dt)/(2 g). Defaults: the authors' (1 s window, updates every
    ~16 ms, rates 2 /s, 0.05 s/s, 0.001 s^2/s, a 0.01 in threshold) with the initial
    coefficients of the thesis rig's ~18 ms delay at 2 ms ticks, and bounds that allow a gain
    error of a factor 2 and a delay up to 100 ms. Left out of a run's inputs while at its default.
    """

    window_s: Annotated[float, Field(gt=0, le=60)] = Field(1.0, description=(
        f"Length of the moving window the coefficients are fitted over ({ATS_MIN_WINDOW} to {ATS_MAX_WINDOW} ticks) [s]"))
    update_ticks: Annotated[int, Field(ge=1, le=10_000)] = Field(8, description=(
        "The coefficients are identified again every this many ticks [ticks]"))
    threshold_mm: Annotated[float, Field(ge=0, le=1000)] = Field(0.254, description=(
        "No identification while the RMS of the measured displacement over the window is below this [mm]"))
    lowpass_hz: Annotated[float, Field(gt=0, le=10_000)] = Field(50.0, description=(
        "Cut-off of the 2nd-order Butterworth low-pass on the command and the measurement the coefficients are "
        "fitted to (below 1/(2 dt)) [Hz]"))
    a0_initial: Annotated[float, Field(gt=0, le=100)] = Field(1.0, description="Initial a0, the amplitude factor (1/gain) [-]")
    a1_initial_s: Annotated[float, Field(ge=-1, le=1)] = Field(0.018, description=(
        "Initial a1, about the delay (the thesis rig's 18 ms) [s]"))
    a2_initial_s2: Annotated[float, Field(ge=-1, le=1)] = Field(1.8e-4, description=(
        "Initial a2, about tau (tau + dt)/2 [s^2]"))
    a0_bounds: Annotated[list[Annotated[float, Field(ge=0, le=100)]], Field(min_length=2, max_length=2)] = Field([0.5, 2.0], description=(
        "Lower and upper bound of a0 [-]"))
    a1_bounds_s: Annotated[list[Annotated[float, Field(ge=-1, le=1)]], Field(min_length=2, max_length=2)] = Field([0.0, 0.1], description=(
        "Lower and upper bound of a1 [s]"))
    a2_bounds_s2: Annotated[list[Annotated[float, Field(ge=-1, le=1)]], Field(min_length=2, max_length=2)] = Field([0.0, 0.005], description=(
        "Lower and upper bound of a2 [s^2]"))
    a0_rate_per_s: Annotated[float, Field(gt=0, le=1e6)] = Field(2.0, description="Largest rate of change of a0 [1/s]")
    a1_rate_s_per_s: Annotated[float, Field(gt=0, le=1e6)] = Field(0.05, description="Largest rate of change of a1 [s/s]")
    a2_rate_s2_per_s: Annotated[float, Field(gt=0, le=1e6)] = Field(0.001, description="Largest rate of change of a2 [s^2/s]")

    @model_validator(mode="after")
    def _initial_within_bounds(self) -> "AtsConfig":
        for name, bounds_name in (("a0_initial", "a0_bounds"), ("a1_initial_s", "a1_bounds_s"), ("a2_initial_s2", "a2_bounds_s2")):
            low, high = _ordered_bounds(bounds_name, getattr(self, bounds_name))
            value = getattr(self, name)
            if not low <= value <= high:
                raise ValueError(f"{name} = {value:g} must be within {bounds_name} [{low:g}, {high:g}]")
        return self

    def window_ticks(self, dt_s: float) -> int:
        """The window's length in ticks of ``dt_s``."""
        return int(round(self.window_s / dt_s))

PI_KP, PI_KI_PER_S = 2.0, 95.0  # the vRTHS benchmark's sample controller: PI = 2 + 95/s
LEAD_HIGH_FREQUENCY_GAIN, LEAD_POLE_RAD_S = 50.8316, 8570.40  # and GT = (50.8316 s + 8570.40)/(s + 8570.40)


class CompensationConfig(Model):
    """Delay compensation (Eq. 2.10-2.19). Gains are the thesis's (section 3.1.2).

    The tracking and amplitude indicators (Eq. 2.14-2.19) are areas, so they carry squared length
    and the adaptive gains only mean something in the unit they were tuned in.
    ``indicator_unit_m`` is that unit: displacements are divided by it before the indicators are
    accumulated. Measured on the simulated rig with the thesis's gains (1-4 Hz sweep, 10 mm):
    metres never adapt; 10 mm units give NRMS 1.4 % and 1.8 ms residual delay; 5 mm 0.74 % and
    1.2 ms; 2 mm 0.34 % and 0.04 ms; 1 mm diverges at 3 Hz. The default is 2 mm. The adaptation
    rate grows with (amplitude/unit)^2 f^2, so with 2 mm it is stable up to about
    (amplitude/unit) f ~ 20 Hz (10 mm at 4 Hz); beyond that the frequency steps of a sweep drive
    transients that the safety layer stops. See ``rtahs.control.compensation``.
    """

    method: CompensationMethod = Field("improved_aic", description=(
        "Delay compensation: none, inverse (Eq. 2.10), aic, improved_aic (Eq. 2.11-2.19), ats (Chae et al. 2013) or pi_lead "
        "(the vRTHS benchmark's sample controller, docs/rths_benchmark.md)"))
    alpha: Annotated[float, Field(ge=1, le=1000)] = Field(9.0, description=(
        "Initial compensation parameter alpha, in ticks of delay (Eq. 2.11; the vRTHS plant's ~25 ms are ~105 ticks at 4096 Hz) [-]"))
    k_est: Annotated[float, Field(gt=0, le=100)] = Field(1.0, description="Initial amplitude gain estimate k (Eq. 2.11) [-]")
    kp: Gain = Field(0.4, description="Proportional gain of alpha's adaptation on the tracking indicator TI (Eq. 2.15) [-]")
    ki: Gain = Field(0.04, description="Integral gain of alpha's adaptation on the tracking indicator TI (Eq. 2.15) [-]")
    kp_k: Gain = Field(2.0, description="Proportional gain of k's adaptation on the amplitude indicator AI (Eq. 2.19) [-]")
    ki_k: Gain = Field(0.2, description="Integral gain of k's adaptation on the amplitude indicator AI (Eq. 2.19) [-]")
    indicator_unit_m: Annotated[float, Field(gt=0, le=1)] = Field(2e-3, description=(
        "Length unit the indicators are accumulated in (the gains are tuned for 2 mm) [m]"))
    ats: Annotated[AtsConfig, Field(exclude_if=lambda ats: ats == AtsConfig(), description=(
        "The adaptive time-series compensator's window, bounds and rate limits (method ats)"))] = AtsConfig()
    # pi_lead's (u = PI(GT(x_t) - x_m)); left out of a run's inputs at their defaults (earlier results keep their names)
    pi_kp: Annotated[float, Field(ge=0, le=1e4, exclude_if=lambda kp: kp == PI_KP, description=(
        "pi_lead: proportional gain of the PI on the tracking error [-]"))] = PI_KP
    pi_ki_per_s: Annotated[float, Field(ge=0, le=1e6, exclude_if=lambda ki: ki == PI_KI_PER_S, description=(
        "pi_lead: integral gain of the PI on the tracking error [1/s]"))] = PI_KI_PER_S
    lead_high_frequency_gain: Annotated[float, Field(ge=1, le=1e4, exclude_if=lambda g: g == LEAD_HIGH_FREQUENCY_GAIN, description=(
        "pi_lead: phase lead GT = (g s + p)/(s + p) on the target, its gain g at high frequency (1 at 0 Hz) [-]"))] = \
        LEAD_HIGH_FREQUENCY_GAIN
    lead_pole_rad_s: Annotated[float, Field(gt=0, le=1e7, exclude_if=lambda p: p == LEAD_POLE_RAD_S, description=(
        "pi_lead: the phase lead's pole p [rad/s]"))] = LEAD_POLE_RAD_S


OVERRUN_MS = 20.0  # default controller.safety.overrun_ms


class SafetyConfig(Model):
    """Controller-side interlocks; hardware limits (stroke, sensor ranges) come from the rig.

    ``tracking_error_mm``: largest |target - measured| at the motors (an uncompensated 10 mm sine at
    4 Hz lags by 4.5 mm; a saturated or delayed motor goes far beyond). ``frozen_ticks``: a noisy
    sensor channel that repeats its reading exactly this many ticks is dead (0: no check).
    ``overrun_ms``: a tick of a paced (``--realtime``) run that starts later than this behind
    its 2 ms schedule trips ``deadline_overrun``: a loop that fell behind the structure it
    integrates no longer moves the model at the structure's time. The default, ten ticks, stays
    clear of a shared virtual machine's stalls (measured up to 19 ms at SCHED_FIFO: the
    hypervisor's, not the loop's); a dedicated real-time host can go down to a tick or two. Left
    out of a run's inputs while at its default, so that earlier results keep their names.
    """

    command_jump_mm: Annotated[float, Field(gt=0, le=1000)] = Field(2.0, description=(
        "Largest change of the motor command in one tick [mm]"))
    tracking_error_mm: Annotated[float, Field(gt=0, le=1000)] = Field(10.0, description=(
        "Largest |target - measured| displacement at the motors [mm]"))
    frozen_ticks: Annotated[int, Field(ge=0, le=100_000)] = Field(25, description=(
        "A noisy channel repeating its reading this many ticks is dead (0: no check) [ticks]"))
    ramp_to_rest_s: Annotated[float, Field(gt=0, le=60)] = Field(1.0, description=(
        "Time the command ramps to rest after a trip [s]"))
    overrun_ms: Annotated[float, Field(gt=0, le=60_000, exclude_if=lambda overrun_ms: overrun_ms == OVERRUN_MS, description=(
        "A paced tick starting this late behind its schedule trips deadline_overrun [ms]"))] = OVERRUN_MS


SKEW_LIMIT_MS = 10.0  # largest |skew| a campaign may give [ms]
SKEW_MAX_TICKS = 5  # largest |skew| the correction's delay line holds, in ticks (10 ms at 2 ms)


class SkewCorrectionConfig(Model):
    """Alignment of the load cell and the accelerometer before Eq. 2.2, and the robust low-pass.

    ``skew_ms`` is the load cell's delay minus the accelerometer's (what the calibration
    identifies). When ``enabled``, the faster sensor's reading is delayed by |skew_ms| before
    F_W = F_M + M_E a_M: the accelerometer's for a positive skew (the usual case: the load cell
    lags), the load cell's (lift and moment) for a negative one. A delay that is not a whole number
    of ticks goes through a cubic Lagrange fractional-delay FIR (``rtahs.control.skew``). With the
    two readings aligned, the residue of Eq. 2.2 that adds damping (Eq. 4.7) and that drives the
    high-frequency instability at low target mass vanishes. ``lowpass_hz`` (when enabled) filters
    F_W with a second-order Butterworth low-pass (both sensors alike, so their alignment is kept):
    it bounds the loop gain the compensator's extrapolation puts at high frequency. Off by
    default, and left out of a run's inputs while at its default (earlier results keep their names).
    """

    enabled: bool = Field(False, description="Whether the controller aligns the two sensors (and applies lowpass_hz) before Eq. 2.2")
    skew_ms: Annotated[float, Field(ge=-SKEW_LIMIT_MS, le=SKEW_LIMIT_MS)] = Field(0.0, description=(
        "Load cell's delay minus the accelerometer's: the faster sensor is delayed by it [ms]"))
    lowpass_hz: Annotated[float | None, Field(gt=0, lt=250, exclude_if=lambda lowpass_hz: lowpass_hz is None, description=(
        "Cut-off of a 2nd-order Butterworth low-pass on the fed-back force F_W (none: no filter); below the Nyquist "
        "frequency 1/(2 dt) [Hz]"))] = None


class ControllerConfig(Model):
    """The 2 ms real-time loop: integration, feedback choice, compensation and safety.

    ``experimental_mass_kg`` and ``experimental_inertia_kgm2`` are the M_E and I_E Eq. 2.2 uses
    (e.g. from a calibration); unset, the rig's specimen mass and inertia. These and
    ``skew_correction`` are left out of a run's inputs while unset or at their defaults.
    """

    dt_s: Annotated[float, Field(ge=1e-5, le=0.1)] = Field(0.002, description=(
        "Controller tick Delta t (the thesis's loop: 2 ms) [s]"))
    feedback: Literal["target", "measured"] = Field("target", description=(
        "Displacements Eq. 2.5 feeds back: target (default) or measured"))
    compensation: CompensationConfig = Field(CompensationConfig(), description="Delay compensation (Eq. 2.10-2.19)")
    safety: SafetyConfig = Field(SafetyConfig(), description="Controller-side interlocks")
    skew_correction: Annotated[SkewCorrectionConfig, Field(
        exclude_if=lambda skew_correction: skew_correction == SkewCorrectionConfig(),
        description="Alignment of the load cell and the accelerometer before Eq. 2.2, and a robust low-pass (off by default)")] = \
        SkewCorrectionConfig()
    experimental_mass_kg: Annotated[MassKg | None, Field(exclude_if=lambda mass: mass is None, description=(
        "M_E of Eq. 2.2 for heave (none: the rig's specimen mass) [kg]"))] = None
    experimental_inertia_kgm2: Annotated[Annotated[float, Field(gt=0, le=100)] | None, Field(
        exclude_if=lambda inertia: inertia is None, description=(
            "I_E of Eq. 2.2 for pitch (none: the rig's specimen inertia) [kg m^2]"))] = None

    @model_validator(mode="after")
    def _skew_correction_fits_the_tick(self) -> "ControllerConfig":
        skew_ms = self.skew_correction.skew_ms
        if abs(skew_ms) * 1e-3 > SKEW_MAX_TICKS * self.dt_s * (1 + 1e-12):
            raise ValueError(f"skew_correction.skew_ms ({skew_ms:g}) must be within {SKEW_MAX_TICKS} ticks of dt_s "
                             f"(+-{SKEW_MAX_TICKS * self.dt_s * 1e3:g} ms): the correction's delay line holds no more")
        window = self.compensation.ats.window_ticks(self.dt_s)
        if self.compensation.method == "ats" and not ATS_MIN_WINDOW <= window <= ATS_MAX_WINDOW:
            raise ValueError(f"compensation.ats.window_s ({self.compensation.ats.window_s:g}) is {window} ticks of dt_s; it must be "
                             f"{ATS_MIN_WINDOW} to {ATS_MAX_WINDOW} ticks ({ATS_MIN_WINDOW * self.dt_s:g} to {ATS_MAX_WINDOW * self.dt_s:g} s)")
        ats_cutoff = self.compensation.ats.lowpass_hz
        if self.compensation.method == "ats" and ats_cutoff >= 0.5 / self.dt_s:
            raise ValueError(f"compensation.ats.lowpass_hz ({ats_cutoff:g}) must be below the Nyquist frequency 1/(2 dt_s) = {0.5 / self.dt_s:g} Hz")
        cutoff = self.skew_correction.lowpass_hz
        if cutoff is not None and cutoff >= 0.5 / self.dt_s:
            raise ValueError(f"skew_correction.lowpass_hz ({cutoff:g}) must be below the Nyquist frequency 1/(2 dt_s) = {0.5 / self.dt_s:g} Hz")
        return self
