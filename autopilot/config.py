"""Vehicle configuration: YAML loaded once into frozen dataclasses.

A vehicle file has three sections:

- ``thrusters``: geometry and PWM→thrust curve (data, shared by the plant and the allocator);
- ``plant``: the simulated truth (Fossen's M_RB, M_A, D, g(η), sensors) for the SITL;
- ``autopilot``: what the autopilot believes and how it flies (gains, limits, links).

``--plant FILE`` takes the ``plant`` section (and, if present, its own ``thrusters``) from
another file, so the plant can differ from what the controller believes.

Every error names the file, the key path and what was expected (:class:`ConfigError`).
Axis order everywhere is η = [x, y, z, φ, θ, ψ] (SNAME), named ``AXES``.
"""

from __future__ import annotations

import difflib
import math
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

AXES: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
"""Degrees of freedom in η order; the index of a name is its row in η, ν and τ."""


def _config_dir() -> Path:
    """configs/ of the source tree (an editable install), else the copy a wheel installs."""
    here = Path(__file__).resolve().parent.parent / "configs"
    if here.is_dir():
        return here
    return Path(sys.prefix) / "share" / "rac-autopilot" / "configs"


CONFIG_DIR = _config_dir()


class ConfigError(ValueError):
    """A configuration problem, naming the file, the key path and what was expected."""

    def __init__(self, path: str | Path, key: str, expected: str, got: object = None) -> None:
        self.path = str(path)
        self.key = key
        self.expected = expected
        self.got = got
        shown = "" if got is None else f", got {got!r}"
        super().__init__(f"{self.path}: {key}: expected {expected}{shown}")


class UnknownKeyError(ConfigError):
    """A key the schema does not have (a typo, or a key at the wrong level)."""

    def __init__(self, path: str | Path, key: str, suggestion: str | None) -> None:
        self.suggestion = suggestion
        hint = f"did you mean `{suggestion}`?" if suggestion else "no similar key"
        super().__init__(path, key, f"a known key ({hint})")
        ValueError.__init__(self, f"{self.path}: {key}: unknown key; {hint}")


class ConfigErrors(ConfigError):
    """Every problem found in one reading of a file, in the order the loader met them.

    ``path``, ``key``, ``expected`` and ``got`` are the first one's; ``errors`` holds them all,
    and the message is one line per problem, each naming its file and key.
    """

    def __init__(self, errors: Sequence[ConfigError]) -> None:
        first = errors[0]
        super().__init__(first.path, first.key, first.expected, first.got)
        self.errors: tuple[ConfigError, ...] = tuple(errors)
        ValueError.__init__(self, "\n".join(str(e) for e in self.errors))

    def __str__(self) -> str:
        return "\n".join(str(e) for e in self.errors)


def _suggest(name: str, siblings: set[str], elsewhere: Sequence[str]) -> str | None:
    """The nearest valid key: a sibling, else a key path of the same leaf name elsewhere."""
    near = difflib.get_close_matches(name, sorted(siblings), n=1, cutoff=0.6)
    if near:
        return near[0]
    by_leaf: dict[str, str] = {}
    for p in elsewhere:
        by_leaf.setdefault(re.split(r"[.\]]", p)[-1], p)
    near = difflib.get_close_matches(name, sorted(by_leaf), n=1, cutoff=0.75)
    return by_leaf[near[0]] if near else None


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class PwmRange:
    min_us: float = 1100.0
    max_us: float = 1900.0
    neutral_us: float = 1500.0


@dataclass(frozen=True)
class ThrustCurveConfig:
    """PWM→thrust shape of one thruster (see ``autopilot.thrusters.ThrustCurve``)."""

    max_forward_n: float
    max_reverse_n: float
    deadband_us: float = 25.0
    exponent: float = 1.6
    """thrust ∝ (normalised command beyond the dead band) ** exponent (T200 data fit ≈ 1.6)."""


@dataclass(frozen=True)
class ThrusterSpec:
    name: str
    position_m: tuple[float, float, float]
    direction: tuple[float, float, float]
    """unit vector of positive (forward) thrust in the body frame."""
    efficiency: float = 1.0
    """ε in (0, 1.5]: the SITL plant delivers ε × the curve's thrust (a weakened or fouled
    thruster, τ = T diag(ε) f); the autopilot's allocator always assumes ε = 1."""


@dataclass(frozen=True)
class ThrusterConfig:
    pwm: PwmRange
    curve: ThrustCurveConfig
    time_constant_s: float
    layout: tuple[ThrusterSpec, ...]

    @property
    def count(self) -> int:
        return len(self.layout)

    def effectiveness_matrix(self) -> np.ndarray:
        """T in τ = T f (paper eq. 7): column i is [d_i; r_i × d_i] (6×N)."""
        cols = []
        for t in self.layout:
            d = np.asarray(t.direction, dtype=float)
            r = np.asarray(t.position_m, dtype=float)
            cols.append(np.concatenate([d, np.cross(r, d)]))
        return np.array(cols, dtype=float).T


@dataclass(frozen=True)
class PressureSensorConfig:
    noise_pa: float = 20.0
    resolution_pa: float = 10.0
    bias_pa: float = 0.0
    surface_pressure_pa: float = 101325.0
    temperature_c: float = 20.0


@dataclass(frozen=True)
class ImuSensorConfig:
    gyro_noise_rad_s: float = 0.0017
    gyro_bias_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_noise_m_s2: float = 0.08
    accel_bias_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mag_noise_gauss: float = 0.004
    mag_field_gauss: tuple[float, float, float] = (0.2, 0.0, 0.4)
    """earth magnetic field in NED (gauss); yaw 0 points at magnetic north."""


@dataclass(frozen=True)
class PositionSensorConfig:
    enabled: bool = False
    rate_hz: float = 2.0
    noise_m: float = 0.05


@dataclass(frozen=True)
class SensorConfig:
    rate_hz: float = 20.0
    pressure: PressureSensorConfig = field(default_factory=PressureSensorConfig)
    imu: ImuSensorConfig = field(default_factory=ImuSensorConfig)
    position: PositionSensorConfig = field(default_factory=PositionSensorConfig)
    battery_v: float = 48.0
    leak: bool = False


@dataclass(frozen=True)
class PlantConfig:
    """Simulated truth, Fossen notation (all damping and added-mass values as magnitudes)."""

    mass_kg: float
    buoyancy_n: float
    inertia_kg_m2: tuple[float, float, float]
    r_g_m: tuple[float, float, float]
    r_b_m: tuple[float, float, float]
    added_mass: tuple[float, ...]  # |X_u̇| |Y_v̇| |Z_ẇ| |K_ṗ| |M_q̇| |N_ṙ|
    linear_damping: tuple[float, ...]  # |X_u| … |N_r|
    quadratic_damping: tuple[float, ...]  # |X_u|u|| … |N_r|r||
    thrusters: ThrusterConfig
    sensors: SensorConfig
    gravity_m_s2: float = 9.81
    water_density_kg_m3: float = 1000.0
    surface_band_m: float = 0.1
    """height over which buoyancy falls to zero as the hull leaves the water (estimate)."""
    current_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    integrator_rate_hz: float = 40.0
    """RK4 steps per second (the dynamics are slow; see ``sitl.plant``), 20 … 10000."""

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2


@dataclass(frozen=True)
class RacAxisParams:
    """Per-axis RAC parameters (rac-law.md, eqs. 12–14; Table II names)."""

    Lambda0: float  # Λ(0), initial gain
    Gamma: float  # Γ, adaptation rate
    sigma0: float  # σ0, slope of the smooth sign tanh(σ0 σ)
    mu: float  # μ, band in which the gain stops growing
    gamma: float  # γ, push at the floor
    lambda_min: float  # λ, minimum gain
    beta: float  # β, sliding-surface slope
    Lambda_max: float  # Λ*, upper bound (Remark 2)
    delta: float = 0.015  # δ, reporting threshold for |σ|
    epsilon: float = 0.0  # width of the smoothed sgn(|σ|−μ); 0 → μ/4


@dataclass(frozen=True)
class RaciAxisParams(RacAxisParams):
    """RAC plus an adaptive bias and leakage on Λ (autopilot.control.raci)."""

    Gamma_b: float = 0.0  # Γb, bias adaptation rate (τ unit per unit σ per s)
    bias_max: float = 0.0  # d_max, bound of |d̂| (τ unit)
    leak: float = 0.0  # ρ, leakage rate of Λ towards λ (1/s)
    sigma_fast: float = 0.0  # σ_f, |σ| beyond which Λ also grows at Γ_f, saturated or not (0: off)
    Gamma_fast: float = 0.0  # Γ_f, that growth rate (τ unit per unit σ per s)


@dataclass(frozen=True)
class PidAxisParams:
    kp: float
    ki: float
    kd: float
    i_max: float
    """integrator clamp, in the axis' force/torque units."""


@dataclass(frozen=True)
class NpdgbAxisParams:
    """Saturated nonlinear PD+ with g(η) compensation (see autopilot.control.npdgb)."""

    kp: float
    kd: float
    sat_p: float  # saturation level of the P part (N or N·m)
    sat_d: float  # saturation level of the D part


@dataclass(frozen=True)
class SmcAxisParams:
    """Fixed-gain sliding mode, the RAC with Γ = 0 (autopilot.control.smc)."""

    K: float  # fixed gain of τ = K tanh(σ0 σ) (N or N·m), > 0
    beta: float  # β, sliding-surface slope σ = ė + β e (1/s), > 0
    sigma0: float  # σ0, slope of the smooth sign, > 0


@dataclass(frozen=True)
class ArdusubAxisParams:
    """ArduSub 4.x's cascade on one axis, ArduSub's quantities in SI (autopilot.control.ardusub).

    Translation (x, y, z): position P → velocity PID → acceleration PID → throttle.
    Rotation (roll, pitch, yaw): angle P → rate PID → output; the ``acc_*`` fields are unused.
    Throttle is ArduSub's 0..1 scale around the 0.5 neutral (so ±0.5 is full thrust).
    """

    pos_p: float  # 1/s: PSC_POSZ_P, PSC_POSXY_P, ATC_ANG_<AX>_P
    accel_max: float  # m/s² or rad/s²: sqrt_controller's limit (0: linear P)
    vel_p: float  # z: (m/s²)/(m/s) PSC_VELZ_P; rotation: output/(rad/s) ATC_RAT_<AX>_P
    vel_i: float  # 1/s² (translation) or output/rad (rotation)
    vel_d: float  # dimensionless (translation) or output per rad/s² (rotation)
    vel_imax: float  # m/s² (translation) or output (rotation)
    vel_flt_t_hz: float  # target filter (FLTT; 0: none)
    vel_flt_e_hz: float  # error filter (FLTE / FILT; 0: none)
    vel_flt_d_hz: float  # derivative filter (FLTD / D_FILT; 0: none)
    acc_p: float  # throttle/(m/s²): PSC_ACCZ_P × 0.001 × 100
    acc_i: float  # throttle/(m/s²·s)
    acc_d: float  # throttle·s/(m/s²)
    acc_imax: float  # throttle (z: at least the hover throttle 0.5, as ArduSub enforces)
    acc_flt_e_hz: float
    acc_flt_d_hz: float
    authority: float  # N or N·m at output 1.0; 0 in a file: from the thruster layout at load


@dataclass(frozen=True)
class TrajectoryLimits:
    max_speed_m_s: float = 0.1
    max_accel_m_s2: float = 0.05
    max_yaw_rate_rad_s: float = 0.35
    max_yaw_accel_rad_s2: float = 0.35


@dataclass(frozen=True)
class VehicleModel:
    """What the autopilot believes of the vehicle (used by NPDGB's g(η) compensation)."""

    mass_kg: float
    buoyancy_n: float
    r_g_m: tuple[float, float, float]
    r_b_m: tuple[float, float, float]
    gravity_m_s2: float = 9.81


@dataclass(frozen=True)
class EstimationConfig:
    attitude_kp: float = 1.0
    attitude_ki: float = 0.02
    depth_filter_hz: float = 2.0
    """bandwidth of the filtered differentiation of depth (pressure alone)."""
    depth_accel_hz: float = 0.0
    """> 0: depth and ż from pressure aided by the accelerometer, error poles at this bandwidth
    (a third-order complementary filter); 0: pressure alone (``depth_filter_hz``)."""


@dataclass(frozen=True)
class AutopilotConfig:
    sample_rate_hz: float
    water_density_kg_m3: float
    max_depth_m: float
    model: VehicleModel
    controller: str
    rac: Mapping[str, RacAxisParams]
    pid: Mapping[str, PidAxisParams]
    npdgb: Mapping[str, NpdgbAxisParams]
    trajectory: TrajectoryLimits
    estimation: EstimationConfig
    firmware_link: str
    firmware_watchdog_s: float
    gcs_links: tuple[str, ...]
    firmware_copies: int = 2
    """each firmware-link frame (sample frames, commands, topside heartbeats) goes this many times
    (``autopilot.firmware.copies``, docs/firmware-link.md): 2 for a noisy tether, 1 for twice the
    sample rate."""
    system_id: int = 1
    state_dir: str = "~/.local/state/autopilot"
    position_source: bool = False
    """the vehicle has a position sensor (USBL/DVL-like): x, y can be held and flown to."""
    low_priority_axes: tuple[str, ...] = ("roll", "pitch")
    """axes the allocator serves last, from the headroom the others leave (autopilot.allocation)."""
    origin_lat_lon_deg: tuple[float, float] | None = None
    """where the local NED frame's origin is, for missions in global frames (lat/lon)."""
    raci: Mapping[str, RaciAxisParams] = field(default_factory=dict)
    smc: Mapping[str, SmcAxisParams] = field(default_factory=dict)
    ardusub: Mapping[str, ArdusubAxisParams] = field(default_factory=dict)
    """authority filled from the thruster layout when the file leaves it out (load_vehicle)."""


@dataclass(frozen=True)
class VehicleConfig:
    name: str
    path: str
    thrusters: ThrusterConfig
    plant: PlantConfig
    autopilot: AutopilotConfig


# --------------------------------------------------------------------------- reading


class _Reader:
    """Typed access to one YAML mapping, with errors that name file and key path."""

    def __init__(
        self,
        path: str | Path,
        data: object,
        key: str = "",
        *,
        errors: list[ConfigError],
        phantom: bool = False,
    ) -> None:
        self.path = str(path)
        self.key = key
        self.errors = errors
        """Every problem of the file so far, shared by its readers: reading goes on past one with
        a stand-in value, and :func:`load_vehicle` reports them all at once."""
        self.phantom = phantom
        """A section that is missing or not a mapping: its own keys are not reported missing."""
        if not isinstance(data, Mapping):
            self.fail(ConfigError(self.path, key or "(top level)", "a mapping", type(data).__name__))
            data, self.phantom = {}, True
        self.data: Mapping[str, Any] = data
        self.known: set[str] = set()
        """every key asked for (present or defaulted) or allowed: the valid keys of this mapping."""
        self.children: list[_Reader] = []

    def fail(self, error: ConfigError) -> None:
        """Collect ``error`` and go on (see ``errors``)."""
        self.errors.append(error)

    def mark(self) -> int:
        """A point to ask :meth:`clean_since` about."""
        return len(self.errors)

    def clean(self) -> bool:
        """No problem collected in the whole file yet: checks across sections may run."""
        return not self.errors

    def clean_since(self, mark: int) -> bool:
        """No problem collected since ``mark`` and no stand-in read: a check across the keys
        read since then sees the file's own values."""
        return not self.phantom and len(self.errors) == mark

    def _k(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def allow(self, *names: str) -> None:
        """Keys valid here that this loader does not read (another module's, or ignored)."""
        self.known.update(names)

    def child(self, data: object, key: str) -> _Reader:
        """A reader for a nested mapping (a list entry, an axis), checked with this one."""
        reader = _Reader(self.path, data, key, errors=self.errors, phantom=self.phantom)
        self.children.append(reader)
        return reader

    def check_unknown(self, elsewhere: Sequence[str] = ()) -> None:
        """ConfigError for each key nobody asked for, here or below, with the nearest valid key.

        ``elsewhere``: every valid key path of the file, for a key written at the wrong level.
        """
        if not elsewhere:
            elsewhere = sorted(self._known_paths())
        for name in self.data:
            if str(name) not in self.known:
                hint = _suggest(str(name), self.known, elsewhere)
                self.fail(UnknownKeyError(self.path, self._k(str(name)), hint))
        for c in self.children:
            c.check_unknown(elsewhere)

    def _known_paths(self) -> set[str]:
        out = {self._k(n) for n in self.known}
        for c in self.children:
            out |= c._known_paths()
        return out

    def has(self, name: str) -> bool:
        self.known.add(name)
        return name in self.data

    def raw(self, name: str, default: object = ...) -> Any:
        """The value of ``name``, else ``default``; missing without one: :data:`_MISSING`, the
        problem collected."""
        self.known.add(name)
        if name not in self.data:
            if default is ...:
                if self.phantom:
                    return _MISSING
                typo = difflib.get_close_matches(name, [str(k) for k in self.data if k not in self.known], 1)
                if typo:  # "Lamda_max: 4" is a misspelled key more than a missing one
                    self.known.add(str(typo[0]))  # reported once, here, not again as unknown
                    self.fail(UnknownKeyError(self.path, self._k(typo[0]), name))
                else:
                    self.fail(ConfigError(self.path, self._k(name), "this key (it is missing)"))
                return _MISSING
            return default
        return self.data[name]

    def sub(self, name: str, default: object = ...) -> _Reader:
        value = self.raw(name, default)
        if value is _MISSING:
            reader = _Reader(self.path, {}, self._k(name), errors=self.errors, phantom=True)
            self.children.append(reader)
            return reader
        return self.child(value, self._k(name))

    def number(
        self,
        name: str,
        default: float | None = None,
        *,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = False,
    ) -> float:
        value = self.raw(name, ... if default is None else default)
        if value is not _MISSING:
            try:
                return _check_number(self.path, self._k(name), value, lo=lo, hi=hi, lo_open=lo_open)
            except ConfigError as exc:
                self.fail(exc)
        return _stand_in(default, lo, hi, lo_open)

    def integer(self, name: str, default: int | None = None, *, lo: int, hi: int) -> int:
        value = self.raw(name, ... if default is None else default)
        stand_in = lo if default is None else default
        if value is _MISSING:
            return stand_in
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            self.fail(ConfigError(self.path, self._k(name), f"an integer in [{lo}, {hi}]", value))
            return stand_in
        return value

    def boolean(self, name: str, default: bool) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            self.fail(ConfigError(self.path, self._k(name), "true or false", value))
            return default
        return value

    def string(self, name: str, default: str | None = None) -> str:
        value = self.raw(name, ... if default is None else default)
        if value is not _MISSING and not (isinstance(value, str) and value):
            self.fail(ConfigError(self.path, self._k(name), "a non-empty string", value))
        return value if isinstance(value, str) and value else default or "?"

    def vector(
        self, name: str, n: int, default: Sequence[float] | None = None, *, lo: float | None = None
    ) -> tuple[float, ...]:
        value = self.raw(name, ... if default is None else list(default))
        key = self._k(name)
        stand_in = tuple(default) if default is not None else (_stand_in(None, lo, None, False),) * n
        if value is _MISSING:
            return stand_in
        if not isinstance(value, list | tuple) or len(value) != n:
            self.fail(ConfigError(self.path, key, f"a list of {n} numbers", value))
            return stand_in
        try:
            return tuple(_check_number(self.path, f"{key}[{i}]", v, lo=lo) for i, v in enumerate(value))
        except ConfigError as exc:
            self.fail(exc)
            return stand_in


class _Missing:
    def __repr__(self) -> str:
        return "(missing)"


_MISSING: Any = _Missing()
"""What :meth:`_Reader.raw` gives for a missing key once the problem is collected."""


def _stand_in(default: float | None, lo: float | None, hi: float | None, lo_open: bool) -> float:
    """A value in range for a key that is missing or bad, so that reading can go on; never
    flown (a file with a problem does not load)."""
    if default is not None:
        return float(default)
    for v in (1.0, (lo + 1.0) if lo is not None else None, hi):
        if v is not None and (lo is None or v > lo or (v == lo and not lo_open)) and (hi is None or v <= hi):
            return float(v)
    return float(lo if lo is not None else 0.0)


def _check_number(
    path: str,
    key: str,
    value: object,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(path, key, "a number", value)
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(path, key, "a finite number", value)
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ConfigError(path, key, f"a number {'>' if lo_open else '>='} {lo}", value)
    if hi is not None and v > hi:
        raise ConfigError(path, key, f"a number <= {hi}", value)
    return v


SAFE_LOADER: type = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""PyYAML's safe loader on libyaml's C parser when PyYAML was built with it (the same values:
the constructor is the same; a vehicle file parses ~7× faster, which every process start and
every test that loads one pays), the pure-Python one otherwise."""


def read_yaml(path: str | Path, what: str) -> Mapping[str, Any]:
    """:func:`_read_yaml` for the other YAML files of the project (family and campaign specs)."""
    return _read_yaml(Path(path), what)


def _read_yaml(path: Path, what: str = "vehicle file") -> Mapping[str, Any]:
    """A YAML mapping from ``path`` (a vehicle file, a family or campaign spec), or ConfigError."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(path, "(file)", f"an existing {what}") from None
    except OSError as exc:
        raise ConfigError(path, "(file)", f"a readable file ({exc.strerror})") from None
    try:
        data = yaml.load(text, Loader=SAFE_LOADER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "somewhere"
        raise ConfigError(path, "(syntax)", f"valid YAML (error at {where})") from None
    if not isinstance(data, Mapping):
        raise ConfigError(path, "(top level)", "a mapping of sections", type(data).__name__)
    return data


MAX_THRUSTERS = 16
"""Outputs one SERVO_OUTPUT_RAW carries (servo1…servo16; ``firmware_bridge.link.MAX_OUTPUTS``)."""

EFFICIENCY_RANGE: tuple[float, float] = (0.0, 1.5)
"""A thruster's ``efficiency`` lies in (lo, hi]."""


def _efficiency(t: _Reader) -> float:
    """``efficiency`` of one thruster entry: a number in (0, 1.5], 1.0 when absent."""
    lo, hi = EFFICIENCY_RANGE
    value = t.raw("efficiency", 1.0)
    expected = f"a number in ({lo:g}, {hi:g}]"
    if isinstance(value, bool) or not isinstance(value, int | float) or not lo < float(value) <= hi:
        t.fail(ConfigError(t.path, t._k("efficiency"), expected, value))
        return 1.0
    return float(value)


def _thrusters(r: _Reader) -> ThrusterConfig:
    pwm_r = r.sub("pwm")
    mark = pwm_r.mark()
    lo = pwm_r.number("min_us", lo=500, hi=2500)
    hi = pwm_r.number("max_us", lo=500, hi=2500)
    neutral = pwm_r.number("neutral_us", lo=500, hi=2500)
    if pwm_r.clean_since(mark) and not lo < neutral < hi:
        order = f"min_us < neutral_us < max_us ({lo} .. {hi})"
        pwm_r.fail(ConfigError(r.path, pwm_r._k("neutral_us"), order, neutral))
    if not pwm_r.clean_since(mark):
        lo, hi, neutral = 1100.0, 1900.0, 1500.0  # stand-ins for what the curve below checks against
    c = r.sub("curve")
    curve = ThrustCurveConfig(
        max_forward_n=c.number("max_forward_n", lo=0, lo_open=True),
        max_reverse_n=c.number("max_reverse_n", lo=0, lo_open=True),
        deadband_us=c.number("deadband_us", 25.0, lo=0, hi=min(neutral - lo, hi - neutral) / 2),
        exponent=c.number("exponent", 1.6, lo=0.5, hi=3.0),
    )
    layout_raw = r.raw("layout")
    key = r._k("layout")
    if layout_raw is _MISSING:
        layout_raw = []
    elif not isinstance(layout_raw, list) or not layout_raw:
        r.fail(ConfigError(r.path, key, "a non-empty list of thrusters", layout_raw))
        layout_raw = []
    if len(layout_raw) > MAX_THRUSTERS:
        r.fail(
            ConfigError(
                r.path,
                key,
                f"at most {MAX_THRUSTERS} thrusters (SERVO_OUTPUT_RAW carries {MAX_THRUSTERS} outputs)",
                f"{len(layout_raw)} thrusters",
            )
        )
        layout_raw = layout_raw[:MAX_THRUSTERS]
    layout = []
    for i, item in enumerate(layout_raw):
        t = r.child(item, f"{key}[{i}]")
        mark = t.mark()
        direction = t.vector("direction", 3)
        norm = math.sqrt(sum(d * d for d in direction))
        if t.clean_since(mark) and not 0.99 < norm < 1.01:
            t.fail(ConfigError(r.path, t._k("direction"), "a unit vector (norm 1)", list(direction)))
        layout.append(
            ThrusterSpec(
                name=t.string("name", f"T{i + 1}"),
                position_m=t.vector("position_m", 3),
                direction=direction,
                efficiency=_efficiency(t),
            )
        )
    cfg = ThrusterConfig(
        pwm=PwmRange(lo, hi, neutral),
        curve=curve,
        time_constant_s=r.number("time_constant_s", 0.1, lo=0.0, hi=5.0),
        layout=tuple(layout),
    )
    return cfg


FRAME_NEEDS: tuple[str, ...] = ("z", "yaw")
"""Axes every frame must drive: depth and heading are what the autopilot holds without a
position fix. The others may be passive, as on ArduSub's SimpleROV-3/4/5 frames (roll and pitch
righted by the centre of gravity below the centre of buoyancy, no sway thruster)."""


def _check_frame(path: str, thrusters: ThrusterConfig, low_priority: tuple[str, ...]) -> None:
    """A layout that cannot drive every axis is a reduced frame; it must still drive z and yaw,
    as the allocator keeps them (``autopilot.allocation.frame_axis_names``)."""
    from autopilot.allocation import frame_axis_names  # allocation imports this module

    driven, _ = frame_axis_names(thrusters, low_priority)
    missing = [a for a in FRAME_NEEDS if a not in driven]
    if missing:
        rank = int(np.linalg.matrix_rank(thrusters.effectiveness_matrix(), tol=1e-6))
        names = " ".join(driven) or "none"
        raise ConfigError(
            path,
            "thrusters.layout",
            f"a thruster layout that drives depth (z) and yaw independently; this one drives"
            f" {names} (the 6×{thrusters.count} matrix has rank {rank}), not {' '.join(missing)}",
        )


def _plant(r: _Reader, thrusters: ThrusterConfig) -> PlantConfig:
    s = r.sub("sensors", {})
    p = s.sub("pressure", {})
    i = s.sub("imu", {})
    q = s.sub("position", {})
    pd, idf, qd = PressureSensorConfig(), ImuSensorConfig(), PositionSensorConfig()
    sensors = SensorConfig(
        rate_hz=s.number("rate_hz", 20.0, lo=1.0, hi=400.0),
        pressure=PressureSensorConfig(
            noise_pa=p.number("noise_pa", pd.noise_pa, lo=0),
            resolution_pa=p.number("resolution_pa", pd.resolution_pa, lo=0),
            bias_pa=p.number("bias_pa", pd.bias_pa),
            surface_pressure_pa=p.number("surface_pressure_pa", pd.surface_pressure_pa, lo=50000, hi=120000),
            temperature_c=p.number("temperature_c", pd.temperature_c, lo=-5, hi=50),
        ),
        imu=ImuSensorConfig(
            gyro_noise_rad_s=i.number("gyro_noise_rad_s", idf.gyro_noise_rad_s, lo=0),
            gyro_bias_rad_s=i.vector("gyro_bias_rad_s", 3, idf.gyro_bias_rad_s),
            accel_noise_m_s2=i.number("accel_noise_m_s2", idf.accel_noise_m_s2, lo=0),
            accel_bias_m_s2=i.vector("accel_bias_m_s2", 3, idf.accel_bias_m_s2),
            mag_noise_gauss=i.number("mag_noise_gauss", idf.mag_noise_gauss, lo=0),
            mag_field_gauss=i.vector("mag_field_gauss", 3, idf.mag_field_gauss),
        ),
        position=PositionSensorConfig(
            enabled=q.boolean("enabled", qd.enabled),
            rate_hz=q.number("rate_hz", qd.rate_hz, lo=0.1, hi=100),
            noise_m=q.number("noise_m", qd.noise_m, lo=0),
        ),
        battery_v=s.number("battery_v", 48.0, lo=0),
        leak=s.boolean("leak", False),
    )
    mass = r.number("mass_kg", lo=0, lo_open=True)
    return PlantConfig(
        mass_kg=mass,
        buoyancy_n=r.number("buoyancy_n", lo=0),
        inertia_kg_m2=r.vector("inertia_kg_m2", 3, lo=1e-6),
        r_g_m=r.vector("r_g_m", 3),
        r_b_m=r.vector("r_b_m", 3),
        added_mass=r.vector("added_mass", 6, lo=0),
        linear_damping=r.vector("linear_damping", 6, lo=0),
        quadratic_damping=r.vector("quadratic_damping", 6, lo=0),
        thrusters=thrusters,
        sensors=sensors,
        gravity_m_s2=r.number("gravity_m_s2", 9.81, lo=0, lo_open=True),
        water_density_kg_m3=r.number("water_density_kg_m3", 1000.0, lo=900, hi=1100),
        surface_band_m=r.number("surface_band_m", 0.1, lo=0.001),
        current_m_s=r.vector("current_m_s", 3, (0.0, 0.0, 0.0)),
        integrator_rate_hz=r.number("integrator_rate_hz", 40.0, lo=20.0, hi=10000.0),
    )


def _per_axis(r: _Reader, name: str, build: Any) -> dict[str, Any]:
    sec = r.sub(name, {})
    out: dict[str, Any] = {}
    for axis in _axes_of(sec):
        out[axis] = build(sec.sub(axis))
    return out


def _axes_of(sec: _Reader) -> list[str]:
    """The keys of a per-axis section that are axes; each other one is a problem, told here
    (not again as an unknown key)."""
    axes = []
    for axis in sec.data:
        if axis in AXES:
            axes.append(str(axis))
        else:
            sec.allow(str(axis))
            sec.fail(ConfigError(sec.path, sec._k(str(axis)), f"one of the axes {', '.join(AXES)}", axis))
    return axes


def _rac(a: _Reader) -> RacAxisParams:
    mark = a.mark()
    lam = a.number("lambda_min", lo=0, lo_open=True)
    lam_max = a.number("Lambda_max", lo=0, lo_open=True)
    if a.clean_since(mark) and lam_max < lam:
        a.fail(ConfigError(a.path, a._k("Lambda_max"), f"Λ* >= lambda_min ({lam})", lam_max))
    return RacAxisParams(
        Lambda0=a.number("Lambda0", lo=0, lo_open=True),
        Gamma=a.number("Gamma", lo=0),
        sigma0=a.number("sigma0", lo=0, lo_open=True),
        mu=a.number("mu", lo=0),
        gamma=a.number("gamma", lo=0),
        lambda_min=lam,
        beta=a.number("beta", lo=0, lo_open=True),
        Lambda_max=lam_max,
        delta=a.number("delta", 0.015, lo=0),
        epsilon=a.number("epsilon", 0.0, lo=0),
    )


def _raci(a: _Reader) -> RaciAxisParams:
    base = _rac(a)
    return RaciAxisParams(
        **{f: getattr(base, f) for f in RacAxisParams.__dataclass_fields__},
        Gamma_b=a.number("Gamma_b", 0.0, lo=0),
        bias_max=a.number("bias_max", 0.0, lo=0),
        leak=a.number("leak", 0.0, lo=0),
        sigma_fast=a.number("sigma_fast", 0.0, lo=0),
        Gamma_fast=a.number("Gamma_fast", 0.0, lo=0),
    )


def _pid(a: _Reader) -> PidAxisParams:
    return PidAxisParams(
        kp=a.number("kp", lo=0),
        ki=a.number("ki", lo=0),
        kd=a.number("kd", lo=0),
        i_max=a.number("i_max", lo=0),
    )


def _npdgb(a: _Reader) -> NpdgbAxisParams:
    return NpdgbAxisParams(
        kp=a.number("kp", lo=0),
        kd=a.number("kd", lo=0),
        sat_p=a.number("sat_p", lo=0, lo_open=True),
        sat_d=a.number("sat_d", lo=0, lo_open=True),
    )


def _smc(a: _Reader) -> SmcAxisParams:
    return SmcAxisParams(
        K=a.number("K", lo=0, lo_open=True),
        beta=a.number("beta", lo=0, lo_open=True),
        sigma0=a.number("sigma0", lo=0, lo_open=True),
    )


def _ardusub(r: _Reader, thrusters: ThrusterConfig) -> dict[str, ArdusubAxisParams]:
    """``autopilot.ardusub``: every key optional (ArduSub's default); authority from the layout."""
    # imported here: autopilot.control imports this module
    from autopilot.control.ardusub import ARDUSUB_DEFAULTS, vehicle_authority

    sec = r.sub("ardusub", {})
    names = [f.name for f in fields(ArdusubAxisParams)]
    out: dict[str, ArdusubAxisParams] = {}
    for axis in _axes_of(sec):
        raw = sec.data[axis]
        a = sec.child({} if raw is None else raw, sec._k(str(axis)))  # "z:" alone: all defaults
        sec.allow(str(axis))
        d = ARDUSUB_DEFAULTS[axis]
        values = {n: a.number(n, getattr(d, n), lo=0) for n in names if n != "authority"}
        authority = a.number("authority", 0.0, lo=0) or vehicle_authority(thrusters, axis)
        out[axis] = ArdusubAxisParams(**values, authority=authority)
    return out


GCS_KEYS_READ_ELSEWHERE: tuple[str, ...] = ("signing", "allowed_sysids")  # autopilot.gcs.security
"""Keys of ``autopilot.gcs`` that another module reads from the YAML itself: list them here
(one line) so the strict check accepts them. Keys read below with ``g.<type>(...)`` are known."""

CONTROLLERS = ("rac", "raci", "npdgb", "pid", "smc", "ardusub")
"""Every control law by config name (its CTRL_TYPE code is in autopilot.gcs.params.CTRL_TYPES)."""


def _low_priority(r: _Reader) -> tuple[str, ...]:
    a = r.sub("allocation", {})
    axes = a.raw("low_priority", ["roll", "pitch"])
    if not isinstance(axes, list) or not all(isinstance(x, str) and x in AXES for x in axes):
        a.fail(ConfigError(r.path, a._k("low_priority"), f"a list of axes among {', '.join(AXES)}", axes))
        return ("roll", "pitch")
    return tuple(axes)


def _origin(r: _Reader) -> tuple[float, float] | None:
    if not r.has("origin"):
        return None
    o = r.sub("origin")
    return (o.number("lat_deg", lo=-90.0, hi=90.0), o.number("lon_deg", lo=-180.0, hi=180.0))


def _autopilot(r: _Reader, thrusters: ThrusterConfig) -> AutopilotConfig:
    m = r.sub("model")
    t = r.sub("trajectory", {})
    td = TrajectoryLimits()
    e = r.sub("estimation", {})
    ed = EstimationConfig()
    fw = r.sub("firmware", {})
    g = r.sub("gcs", {})
    g.allow(*GCS_KEYS_READ_ELSEWHERE)
    links = g.raw("links", ["udpout:127.0.0.1:14550"])
    if not isinstance(links, list) or not all(isinstance(x, str) and x for x in links):
        g.fail(ConfigError(r.path, g._k("links"), "a list of connection strings", links))
        links = []
    controller = r.string("controller", "rac")
    if controller not in CONTROLLERS:
        r.fail(ConfigError(r.path, r._k("controller"), f"one of {', '.join(CONTROLLERS)}", controller))
        controller = "rac"
    cfg = AutopilotConfig(
        sample_rate_hz=r.number("sample_rate_hz", 20.0, lo=1.0, hi=400.0),
        water_density_kg_m3=r.number("water_density_kg_m3", 1000.0, lo=900, hi=1100),
        max_depth_m=r.number("max_depth_m", lo=0, lo_open=True),
        model=VehicleModel(
            mass_kg=m.number("mass_kg", lo=0, lo_open=True),
            buoyancy_n=m.number("buoyancy_n", lo=0),
            r_g_m=m.vector("r_g_m", 3),
            r_b_m=m.vector("r_b_m", 3),
            gravity_m_s2=m.number("gravity_m_s2", 9.81, lo=0, lo_open=True),
        ),
        controller=controller,
        rac=_per_axis(r, "rac", _rac),
        pid=_per_axis(r, "pid", _pid),
        npdgb=_per_axis(r, "npdgb", _npdgb),
        trajectory=TrajectoryLimits(
            max_speed_m_s=t.number("max_speed_m_s", td.max_speed_m_s, lo=0, lo_open=True),
            max_accel_m_s2=t.number("max_accel_m_s2", td.max_accel_m_s2, lo=0, lo_open=True),
            max_yaw_rate_rad_s=t.number("max_yaw_rate_rad_s", td.max_yaw_rate_rad_s, lo=0, lo_open=True),
            max_yaw_accel_rad_s2=t.number(
                "max_yaw_accel_rad_s2", td.max_yaw_accel_rad_s2, lo=0, lo_open=True
            ),
        ),
        estimation=EstimationConfig(
            attitude_kp=e.number("attitude_kp", ed.attitude_kp, lo=0),
            attitude_ki=e.number("attitude_ki", ed.attitude_ki, lo=0),
            depth_filter_hz=e.number("depth_filter_hz", ed.depth_filter_hz, lo=0, lo_open=True),
            depth_accel_hz=e.number("depth_accel_hz", ed.depth_accel_hz, lo=0, hi=5.0),
        ),
        firmware_link=fw.string("link", "serial:/dev/ttyACM0:115200"),
        firmware_watchdog_s=fw.number("watchdog_s", 0.5, lo=0.05, hi=10),
        firmware_copies=fw.integer("copies", 2, lo=1, hi=2),
        gcs_links=tuple(links),
        system_id=g.integer("system_id", 1, lo=1, hi=254),
        state_dir=r.string("state_dir", "~/.local/state/autopilot"),
        position_source=r.boolean("position_source", False),
        low_priority_axes=_low_priority(r),
        origin_lat_lon_deg=_origin(r),
        raci=_per_axis(r, "raci", _raci),
        smc=_per_axis(r, "smc", _smc),
        ardusub=_ardusub(r, thrusters),
    )
    if not r.clean():
        return cfg  # the checks across sections wait for every key to be right
    _check_frame(r.path, thrusters, cfg.low_priority_axes)
    missing = [a for a in ("z", "yaw") if a not in cfg.rac]
    if missing:
        raise ConfigError(
            r.path, r._k("rac"), "RAC parameters for at least the z and yaw axes", sorted(cfg.rac)
        )
    return cfg


def resolve_vehicle_path(name_or_path: str | Path) -> Path:
    """A bare name (``leonard``) means ``configs/<name>.yaml``; anything else is a path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists() or "/" in str(name_or_path):
        return p
    return CONFIG_DIR / f"{name_or_path}.yaml"


def load_vehicle(path: str | Path, plant_path: str | Path | None = None) -> VehicleConfig:
    """Load a vehicle file; ``plant_path`` takes the plant truth from another file.

    Every key of both files must be one the loader reads (:class:`UnknownKeyError` otherwise).
    Every problem of a key (missing, of the wrong type, out of range, unknown) is found in one
    reading: one is raised as it is, several as :class:`ConfigErrors`. The checks across keys
    (a thruster layout that drives depth and yaw, the link's rate, …) run once the keys are right.
    """
    path = resolve_vehicle_path(path)
    data = _read_yaml(path)
    ppath = resolve_vehicle_path(plant_path) if plant_path is not None else None
    pdata = _read_yaml(ppath) if ppath is not None else None
    errors: list[ConfigError] = []
    try:
        config = _load_vehicle(path, data, ppath, pdata, errors)
    except Exception:
        if not errors:
            raise
        config = None  # a check that met a stand-in value: the problems before it are the news
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise ConfigErrors(errors)
    assert config is not None
    check_link_rate(config)
    return config


def _load_vehicle(
    path: Path,
    data: Mapping[str, Any],
    ppath: Path | None,
    pdata: Mapping[str, Any] | None,
    errors: list[ConfigError],
) -> VehicleConfig:
    top = _Reader(path, data, errors=errors)
    thrusters = _thrusters(top.sub("thrusters"))
    plant = _plant(top.sub("plant"), thrusters)  # checked even when --plant replaces it
    if ppath is not None:
        ptop = _Reader(ppath, pdata, errors=errors)
        ptop.allow("name", "autopilot")  # a whole vehicle file may serve as a plant file
        pthr = _thrusters(ptop.sub("thrusters")) if ptop.has("thrusters") else thrusters
        if ptop.clean() and pthr.count != thrusters.count:
            ptop.fail(
                ConfigError(
                    ppath, "thrusters.layout", f"{thrusters.count} thrusters, as in {path}", pthr.count
                )
            )
        plant = _plant(ptop.sub("plant"), pthr)
        ptop.check_unknown()
    config = VehicleConfig(
        name=top.string("name"),
        path=str(path),
        thrusters=thrusters,
        plant=plant,
        autopilot=_autopilot(top.sub("autopilot"), thrusters),
    )
    top.check_unknown()
    return config


def link_rate_error(config: VehicleConfig, link: str | None = None) -> tuple[str, str] | None:
    """(key, why) when a sample rate of ``config`` does not fit the firmware link's baud with
    its copies (``link``: a ``--link`` that overrides ``autopilot.firmware.link``); None when it
    fits or the link has no baud (a socket)."""
    from firmware_bridge.budget import rate_error
    from firmware_bridge.connection import parse_connection

    ap = config.autopilot
    try:
        spec = parse_connection(link or ap.firmware_link)
    except ValueError:
        return None  # the link string's own check names it
    if spec.kind != "serial" or not spec.baud:
        return None
    sensors = config.plant.sensors
    position_hz = sensors.position.rate_hz if sensors.position.enabled else 0.0
    rates = (("autopilot.sample_rate_hz", ap.sample_rate_hz), ("plant.sensors.rate_hz", sensors.rate_hz))
    for key, rate in rates:
        why = rate_error(
            rate, spec.baud, position_hz=position_hz, sample_copies=ap.firmware_copies,
            command_copies=ap.firmware_copies,
        )  # fmt: skip
        if why is not None:
            return key, f"{why}, autopilot.firmware.copies {ap.firmware_copies}"
    return None


def check_link_rate(config: VehicleConfig, link: str | None = None) -> None:
    """Refuse a sample rate above the firmware link's capacity (:func:`link_rate_error`)."""
    err = link_rate_error(config, link)
    if err is not None:
        key, why = err
        raise ConfigError(config.path, key, f"a sample rate the firmware link carries ({why})")
