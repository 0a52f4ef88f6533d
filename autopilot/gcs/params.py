"""Vehicle parameters: the table, a validated store, and atomic persistence.

Every tunable value the ground station may read or change is a :class:`ParamSpec` built by
:func:`build_param_table` from the loaded configuration (the config gives the defaults). The
:class:`ParamStore` holds the current values, refuses bad ones with a reason, saves accepted
changes atomically (temp file in the same directory, fsync, ``os.replace``, fsync of the
directory) and queues them for the composition root, which applies them between control steps
(:meth:`ParamStore.take_changes`).

The MAVLink side is :mod:`autopilot.gcs.param_protocol`; the generated reference for the
default vehicle is ``docs/parameters.md`` (:func:`render_markdown`).
"""

from __future__ import annotations

import json
import logging
import math
import numbers
import os
import struct
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common

from autopilot.config import (
    AXES,
    CONTROLLERS,
    ArdusubAxisParams,
    AutopilotConfig,
    NpdgbAxisParams,
    PidAxisParams,
    RacAxisParams,
    RaciAxisParams,
    SmcAxisParams,
    ThrusterConfig,
    TrajectoryLimits,
)
from autopilot.control.ardusub import ARDUSUB_DEFAULTS, TRANSLATION
from autopilot.gcs.statefiles import StateFileError, StateReport, finite_number, quarantine, read_json

log = logging.getLogger(__name__)

PARAM_ID_LEN = 16
"""MAVLink's param_id field holds 16 characters (no terminating NUL when all 16 are used)."""

PERSIST_VERSION = 1


class ParamType(Enum):
    """The MAVLink type of a parameter's value (``MAV_PARAM_TYPE_*``).

    Every parameter goes on the wire as REAL32 (as ArduPilot does, "C-cast" encoding); INT32
    marks the parameters that must hold whole numbers and is what the docs show.
    """

    REAL32 = common.MAV_PARAM_TYPE_REAL32
    INT32 = common.MAV_PARAM_TYPE_INT32


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default, allowed range, units and meaning."""

    name: str
    """≤ 16 characters, upper case, ArduPilot style (``RAC_Z_GAMMA``, ``MOT_PWM_MIN``)."""
    default: float
    lo: float
    hi: float
    units: str
    ptype: ParamType
    description: str
    integer: bool
    """the value must be a whole number (then ``ptype`` is INT32)."""
    values: tuple[tuple[int, str], ...] = ()
    """when not empty, the only allowed values and what each means."""
    reboot_required: bool = False
    """the value is read at start-up only: a change takes effect after a restart."""

    def __post_init__(self) -> None:
        if not (0 < len(self.name) <= PARAM_ID_LEN) or self.name != self.name.upper():
            raise ValueError(f"parameter name {self.name!r}: 1..16 upper-case characters")
        if not self.name.isascii() or not all(c.isalnum() or c == "_" for c in self.name):
            raise ValueError(f"parameter name {self.name!r}: letters, digits and '_' only")
        if self.integer != (self.ptype is ParamType.INT32):
            raise ValueError(f"{self.name}: integer={self.integer} disagrees with ptype {self.ptype.name}")
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo <= self.hi):
            raise ValueError(f"{self.name}: range [{self.lo}, {self.hi}] is not a finite interval")
        if self.values and not self.integer:
            raise ValueError(f"{self.name}: only integer parameters take a list of values")
        problem = self.check(self.default)
        if problem is not None:
            raise ValueError(f"{self.name}: default {self.default!r} is not valid: {problem}")

    def check(self, value: float) -> str | None:
        """Why ``value`` is not allowed (a reason under 50 characters), or None if it is."""
        n = self.name
        if not isinstance(value, numbers.Real) or isinstance(value, bool):
            return f"{n}: not a number"
        if not math.isfinite(value):
            return f"{n}: {value} is not a finite number"
        if self.values:
            if value not in {v for v, _ in self.values}:
                allowed = ", ".join(str(v) for v, _ in self.values)
                return f"{n}: {value:g} not one of {allowed}"
            return None
        # A value that went through the float32 of the wire may sit a hair outside the bound.
        if value < self.lo and _f32(value) < _f32(self.lo):
            return f"{n}: {value:g} below min {self.lo:g}"
        if value > self.hi and _f32(value) > _f32(self.hi):
            return f"{n}: {value:g} above max {self.hi:g}"
        if self.integer and value != math.floor(value):
            return f"{n}: {value:g} is not a whole number"
        return None

    def normalise(self, value: float) -> float:
        """The value to store for an accepted ``value`` (clamped into range, whole if integer)."""
        v = min(max(float(value), self.lo), self.hi)
        return float(round(v)) if self.integer else v


def _f32(x: float) -> float:
    """``x`` rounded to the float32 the MAVLink param_value field carries."""
    try:
        return struct.unpack("<f", struct.pack("<f", x))[0]
    except OverflowError:
        return math.copysign(math.inf, x)


@dataclass(frozen=True)
class Constraint:
    """``lower`` ≤ ``upper`` (or < when ``strict``) between two parameters' current values."""

    lower: str
    upper: str
    strict: bool = False

    def violated(self, lower_value: float, upper_value: float) -> bool:
        return lower_value >= upper_value if self.strict else lower_value > upper_value


@dataclass(frozen=True)
class SetResult:
    """The answer to :meth:`ParamStore.set`."""

    ok: bool
    name: str
    value: float
    """the parameter's value after the call: the new one if accepted, the old one if refused
    (NaN for an unknown name)."""
    reason: str = ""
    """why it was refused (≤ 50 characters, fit for a STATUSTEXT); empty when accepted."""
    persisted: bool = True
    """False when the value was accepted but could not be saved (``save_error`` says why)."""
    save_error: str = ""


# --------------------------------------------------------------------------- the table

AXIS_CODES: Mapping[str, str] = {
    "x": "X",
    "y": "Y",
    "z": "Z",
    "roll": "ROLL",
    "pitch": "PITCH",
    "yaw": "YAW",
}
"""Axis name (``AXES``) → the code in parameter names."""

_ROTATION = {"roll", "pitch", "yaw"}

RAC_FIELDS: Mapping[str, str] = {
    "Lambda0": "L0",
    "Gamma": "GAMMA",
    "sigma0": "SIG0",
    "mu": "MU",
    "gamma": "G_FLR",
    "lambda_min": "LMIN",
    "beta": "BETA",
    "Lambda_max": "LMAX",
    "delta": "DELTA",
    "epsilon": "EPS",
}
"""RacAxisParams field → parameter suffix (``RAC_<AX>_<suffix>``)."""

RACI_FIELDS: Mapping[str, str] = {
    **RAC_FIELDS,
    "Gamma_b": "GAMB",
    "bias_max": "BMAX",
    "leak": "LEAK",
    "sigma_fast": "SFST",
    "Gamma_fast": "GFST",
}
"""RaciAxisParams field → suffix (``RCI_<AX>_<suffix>``): the RAC's, plus bias, leakage and the
fast growth of Λ far outside the surface."""

PID_FIELDS: Mapping[str, str] = {"kp": "KP", "ki": "KI", "kd": "KD", "i_max": "IMAX"}
NPDGB_FIELDS: Mapping[str, str] = {"kp": "KP", "kd": "KD", "sat_p": "SATP", "sat_d": "SATD"}
SMC_FIELDS: Mapping[str, str] = {"K": "K", "beta": "BETA", "sigma0": "SIG0"}

ARDUSUB_AXIS_CODES: Mapping[str, str] = {
    "x": "X",
    "y": "Y",
    "z": "Z",
    "roll": "RLL",
    "pitch": "PIT",
    "yaw": "YAW",
}
"""ArduSub's own axis codes (ATC_RAT_RLL_P), so ``ADS_PIT_RAT_IMAX`` fits in 16 characters."""

ARDUSUB_TRANSLATION_FIELDS: Mapping[str, str] = {
    "pos_p": "POS_P",
    "accel_max": "AMAX",
    "vel_p": "VEL_P",
    "vel_i": "VEL_I",
    "vel_d": "VEL_D",
    "vel_imax": "VEL_IMAX",
    "vel_flt_t_hz": "VEL_FLTT",
    "vel_flt_e_hz": "VEL_FLTE",
    "vel_flt_d_hz": "VEL_FLTD",
    "acc_p": "ACC_P",
    "acc_i": "ACC_I",
    "acc_d": "ACC_D",
    "acc_imax": "ACC_IMAX",
    "acc_flt_e_hz": "ACC_FLTE",
    "acc_flt_d_hz": "ACC_FLTD",
    "authority": "AUTH",
}
"""ArdusubAxisParams field → suffix on x, y, z (``ADS_Z_VEL_P`` ≙ PSC_VELZ_P)."""
ARDUSUB_ROTATION_FIELDS: Mapping[str, str] = {
    "pos_p": "ANG_P",
    "accel_max": "AMAX",
    "vel_p": "RAT_P",
    "vel_i": "RAT_I",
    "vel_d": "RAT_D",
    "vel_imax": "RAT_IMAX",
    "vel_flt_t_hz": "RAT_FLTT",
    "vel_flt_e_hz": "RAT_FLTE",
    "vel_flt_d_hz": "RAT_FLTD",
    "authority": "AUTH",
}
"""… on roll, pitch, yaw (``ADS_YAW_RAT_P`` ≙ ATC_RAT_YAW_P); the acceleration stage is unused."""

CTRL_TYPES: Mapping[str, tuple[int, str]] = {
    "rac": (0, "RAC"),
    "npdgb": (1, "NPDGB"),
    "pid": (2, "PID"),
    "smc": (3, "SMC"),
    "ardusub": (4, "ARDUSUB"),
    "raci": (5, "RACI"),
}
"""Controller (config name) → its CTRL_TYPE value and label; a new law takes the next number."""
assert set(CTRL_TYPES) == set(CONTROLLERS), "every law needs a CTRL_TYPE value"
_CTRL_CODE: Mapping[str, int] = {name: code for name, (code, _) in CTRL_TYPES.items()}
CTRL_TYPE_VALUES: tuple[tuple[int, str], ...] = tuple(sorted(CTRL_TYPES.values()))

FS_ACTION_VALUES: tuple[tuple[int, str], ...] = ((0, "disabled"), (1, "warn only"), (2, "surface"))
"""Leak and battery failsafe actions (ArduSub FS_LEAK_ENABLE numbering)."""
FS_GCS_ACTION_VALUES: tuple[tuple[int, str], ...] = (
    (0, "disabled"),
    (1, "warn only"),
    (2, "disarm"),
    (3, "depth hold"),
    (4, "surface"),
)
"""Ground-station failsafe actions, numbered as ArduSub's FS_GCS_ENABLE (QGC labels them so)."""

TRAJECTORY_FIELDS: Mapping[str, str] = {
    "max_speed_m_s": "TRAJ_SPD_MAX",
    "max_accel_m_s2": "TRAJ_ACC_MAX",
    "max_yaw_rate_rad_s": "TRAJ_YAWR_MAX",
    "max_yaw_accel_rad_s2": "TRAJ_YAWA_MAX",
}

PWM_LIMIT_US = (1000.0, 2000.0)
"""The standard ESC pulse range: MOT_PWM_MIN/MAX never leave it."""


def rac_name(axis: str, field: str) -> str:
    return f"RAC_{AXIS_CODES[axis]}_{RAC_FIELDS[field]}"


def pid_name(axis: str, field: str) -> str:
    return f"PID_{AXIS_CODES[axis]}_{PID_FIELDS[field]}"


def npdgb_name(axis: str, field: str) -> str:
    return f"NPD_{AXIS_CODES[axis]}_{NPDGB_FIELDS[field]}"


def smc_name(axis: str, field: str) -> str:
    return f"SMC_{AXIS_CODES[axis]}_{SMC_FIELDS[field]}"


def ardusub_fields(axis: str) -> Mapping[str, str]:
    """The ArdusubAxisParams fields exposed on ``axis`` and their suffixes."""
    return ARDUSUB_TRANSLATION_FIELDS if TRANSLATION[AXES.index(axis)] else ARDUSUB_ROTATION_FIELDS


def ardusub_name(axis: str, field: str) -> str:
    return f"ADS_{ARDUSUB_AXIS_CODES[axis]}_{ardusub_fields(axis)[field]}"


def motor_direction_name(n: int) -> str:
    """``MOT_<n>_DIRECTION``, n counted from 1 as in the thruster layout."""
    return f"MOT_{n}_DIRECTION"


def motor_health_name(n: int) -> str:
    """``MOT_<n>_HEALTH``, n counted from 1 as in the thruster layout (ours; ArduSub has none)."""
    return f"MOT_{n}_HEALTH"


def _real(
    name: str, default: float, lo: float, hi: float, units: str, description: str, *, reboot: bool = False
) -> ParamSpec:
    # The configured default always fits: a vehicle whose gains lie outside the table's range
    # widens that range rather than failing to start.
    return ParamSpec(
        name=name,
        default=float(default),
        lo=min(lo, float(default)),
        hi=max(hi, float(default)),
        units=units,
        ptype=ParamType.REAL32,
        description=description,
        integer=False,
        reboot_required=reboot,
    )


def _int(
    name: str,
    default: float,
    lo: float,
    hi: float,
    units: str,
    description: str,
    *,
    values: tuple[tuple[int, str], ...] = (),
    reboot: bool = False,
) -> ParamSpec:
    if values:
        lo, hi = min(v for v, _ in values), max(v for v, _ in values)
        description = f"{description} ({', '.join(f'{v} = {m}' for v, m in values)})"
    else:
        lo, hi = min(lo, default), max(hi, default)
    return ParamSpec(
        name=name,
        default=float(default),
        lo=float(lo),
        hi=float(hi),
        units=units,
        ptype=ParamType.INT32,
        description=description,
        integer=True,
        values=values,
        reboot_required=reboot,
    )


def _rac_specs(axis: str, p: RacAxisParams) -> list[ParamSpec]:
    rot = axis in _ROTATION
    tau = "N·m" if rot else "N"  # τ(η) units: force on x, y, z; moment on roll, pitch, yaw
    err = "rad" if rot else "m"
    sig = "rad/s" if rot else "m/s"  # σ = ė + β e (eq. 12)
    a = axis
    return [
        _real(rac_name(a, "Lambda0"), p.Lambda0, 0.001, 5000.0, tau, f"RAC {a}: initial gain Λ(0) (eq. 14)"),
        _real(
            # as wide as autopilot tune may search it: 500 × the axis' authority, widened ×3
            rac_name(a, "Gamma"),
            p.Gamma,
            0.0,
            1e6,
            f"{tau}/{err}",
            f"RAC {a}: adaptation rate Γ (eq. 14)",
        ),
        _real(
            rac_name(a, "sigma0"),
            p.sigma0,
            0.01,
            1000.0,
            f"s/{err}",
            f"RAC {a}: slope σ0 of the smooth sign tanh(σ0 σ) (eq. 13)",
        ),
        _real(
            rac_name(a, "mu"),
            p.mu,
            0.0,
            10.0,
            sig,
            f"RAC {a}: band μ in which the gain stops growing (eq. 14)",
        ),
        _real(
            rac_name(a, "gamma"), p.gamma, 0.0, 100.0, f"{tau}/s", f"RAC {a}: push γ at the floor (eq. 14)"
        ),
        _real(
            rac_name(a, "lambda_min"), p.lambda_min, 0.001, 5000.0, tau, f"RAC {a}: minimum gain λ (eq. 14)"
        ),
        _real(rac_name(a, "beta"), p.beta, 0.001, 100.0, "1/s", f"RAC {a}: sliding-surface slope β (eq. 12)"),
        _real(
            rac_name(a, "Lambda_max"),
            p.Lambda_max,
            0.001,
            5000.0,
            tau,
            f"RAC {a}: upper bound Λ* of the gain (Remark 2); ≥ λ",
        ),
        _real(
            rac_name(a, "delta"),
            p.delta,
            0.0,
            10.0,
            sig,
            f"RAC {a}: reporting threshold δ for |σ| (Table II)",
        ),
        _real(
            rac_name(a, "epsilon"),
            p.epsilon,
            0.0,
            10.0,
            sig,
            f"RAC {a}: width ε of the smoothed sgn(|σ|−μ) (0 → μ/4)",
        ),
    ]


def _raci_specs(axis: str, p: RaciAxisParams) -> list[ParamSpec]:
    """The RAC's parameters under ``RCI_``, then the adaptive bias and the leakage."""
    rot = axis in _ROTATION
    tau, err, sig = ("N·m", "rad", "rad/s") if rot else ("N", "m", "m/s")
    a = axis
    code = AXIS_CODES[a]
    rac = [
        replace(s, name="RCI" + s.name[3:], description=s.description.replace("RAC", "RACI", 1))
        for s in _rac_specs(axis, p)
    ]
    return [
        *rac,
        _real(f"RCI_{code}_GAMB", p.Gamma_b, 0.0, 100000.0, f"{tau}/s", f"RACI {a}: bias adaptation rate Γb"),
        _real(f"RCI_{code}_BMAX", p.bias_max, 0.0, 5000.0, tau, f"RACI {a}: bound of the adaptive bias |d̂|"),
        _real(f"RCI_{code}_LEAK", p.leak, 0.0, 100.0, "1/s", f"RACI {a}: leakage rate ρ of Λ towards λ"),
        _real(
            f"RCI_{code}_SFST",
            p.sigma_fast,
            0.0,
            100.0,
            sig,
            f"RACI {a}: |σ| beyond which Λ grows fast (0 off)",
        ),
        _real(
            f"RCI_{code}_GFST", p.Gamma_fast, 0.0, 1e6, f"{tau}/{err}", f"RACI {a}: fast growth rate Γf of Λ"
        ),
    ]


def _pid_specs(axis: str, p: PidAxisParams) -> list[ParamSpec]:
    rot = axis in _ROTATION
    tau = "N·m" if rot else "N"
    err = "rad" if rot else "m"
    a = axis
    return [
        _real(pid_name(a, "kp"), p.kp, 0.0, 10000.0, f"{tau}/{err}", f"PID {a}: proportional gain"),
        _real(pid_name(a, "ki"), p.ki, 0.0, 5000.0, f"{tau}/({err}·s)", f"PID {a}: integral gain"),
        _real(pid_name(a, "kd"), p.kd, 0.0, 5000.0, f"{tau}·s/{err}", f"PID {a}: derivative gain"),
        _real(pid_name(a, "i_max"), p.i_max, 0.0, 1000.0, tau, f"PID {a}: integrator clamp"),
    ]


def _npdgb_specs(axis: str, p: NpdgbAxisParams) -> list[ParamSpec]:
    rot = axis in _ROTATION
    tau = "N·m" if rot else "N"
    err = "rad" if rot else "m"
    a = axis
    return [
        _real(npdgb_name(a, "kp"), p.kp, 0.0, 10000.0, f"{tau}/{err}", f"NPDGB {a}: proportional gain"),
        _real(npdgb_name(a, "kd"), p.kd, 0.0, 5000.0, f"{tau}·s/{err}", f"NPDGB {a}: derivative gain"),
        _real(npdgb_name(a, "sat_p"), p.sat_p, 0.001, 1000.0, tau, f"NPDGB {a}: saturation of the P part"),
        _real(npdgb_name(a, "sat_d"), p.sat_d, 0.001, 1000.0, tau, f"NPDGB {a}: saturation of the D part"),
    ]


def _smc_specs(axis: str, p: SmcAxisParams) -> list[ParamSpec]:
    rot = axis in _ROTATION
    tau = "N·m" if rot else "N"
    err = "rad" if rot else "m"
    a = axis
    return [
        _real(smc_name(a, "K"), p.K, 0.001, 5000.0, tau, f"SMC {a}: fixed gain K of K tanh(σ0 σ)"),
        _real(smc_name(a, "beta"), p.beta, 0.001, 100.0, "1/s", f"SMC {a}: sliding-surface slope β (eq. 12)"),
        _real(
            smc_name(a, "sigma0"), p.sigma0, 0.01, 1000.0, f"s/{err}", f"SMC {a}: slope σ0 of the smooth sign"
        ),
    ]


def _ardusub_specs(axis: str, p: ArdusubAxisParams) -> list[ParamSpec]:
    """ArduSub's cascade on ``axis``; each description names the ArduSub parameter it mirrors."""
    a = axis
    if TRANSLATION[AXES.index(axis)]:
        ax = "Z" if axis == "z" else "XY"
        outer, vel, stage = f"position P (PSC_POS{ax}_P)", f"PSC_VEL{ax}_", "velocity"
        fltt = "ArduSub has none here"
        u_acc = "m/s²"
        # the velocity PID maps m/s to m/s²
        u_vel, imax_hi = ("1/s", "1/s²", "", "m/s²"), 50.0
    else:
        code = ARDUSUB_AXIS_CODES[axis]
        outer, vel, stage = f"angle P (ATC_ANG_{code}_P)", f"ATC_RAT_{code}_", "rate"
        fltt = f"ATC_RAT_{code}_FLTT"
        u_acc = "rad/s²"
        # the rate PID maps rad/s to the output −1..1
        u_vel, imax_hi = ("s/rad", "1/rad", "s²/rad", ""), 1.0
    rows: list[tuple[str, float, float, str, str]] = [
        ("pos_p", 0.0, 20.0, "1/s", outer),
        ("accel_max", 0.0, 50.0, u_acc, "sqrt_controller acceleration limit (0: linear)"),
        ("vel_p", 0.0, 50.0, u_vel[0], f"{stage} P ({vel}P)"),
        ("vel_i", 0.0, 50.0, u_vel[1], f"{stage} I ({vel}I)"),
        ("vel_d", 0.0, 10.0, u_vel[2], f"{stage} D ({vel}D)"),
        ("vel_imax", 0.0, imax_hi, u_vel[3], f"{stage} integrator clamp ({vel}IMAX)"),
        ("vel_flt_t_hz", 0.0, 100.0, "Hz", f"{stage} target filter, 0 off ({fltt})"),
        ("vel_flt_e_hz", 0.0, 100.0, "Hz", f"{stage} error filter, 0 off ({vel}FLTE)"),
        ("vel_flt_d_hz", 0.0, 100.0, "Hz", f"{stage} derivative filter, 0 off ({vel}FLTD)"),
    ]
    if TRANSLATION[AXES.index(axis)]:
        if axis == "z":
            ref = {k: f" (PSC_ACCZ_{k}{x})" for k, x in (("P", " × 0.1"), ("I", " × 0.1"), ("D", " × 0.1"))}
            ref |= {"IMAX": " (PSC_ACCZ_IMAX × 0.001; in effect ≥ hover 0.5)"}
            ref |= {k: f" (PSC_ACCZ_{k})" for k in ("FLTE", "FLTD")}
        else:  # this project's a/g stage (autopilot.control.ardusub): no ArduSub counterpart
            ref = dict.fromkeys(("P", "I", "D", "IMAX", "FLTE", "FLTD"), " (x/y: the a/g stage)")
        rows += [
            ("acc_p", 0.0, 1.0, "s²/m", f"acceleration P, throttle per m/s²{ref['P']}"),
            ("acc_i", 0.0, 1.0, "s/m", f"acceleration I{ref['I']}"),
            ("acc_d", 0.0, 1.0, "s³/m", f"acceleration D{ref['D']}"),
            ("acc_imax", 0.0, 1.0, "", f"acceleration integrator clamp, throttle{ref['IMAX']}"),
            ("acc_flt_e_hz", 0.0, 100.0, "Hz", f"acceleration error filter, 0 off{ref['FLTE']}"),
            ("acc_flt_d_hz", 0.0, 100.0, "Hz", f"acceleration derivative filter, 0 off{ref['FLTD']}"),
        ]
    tau = "N·m" if axis in _ROTATION else "N"
    rows.append(("authority", 0.001, 5000.0, tau, "τ at output 1.0 (default: from the thruster layout)"))
    return [
        _real(ardusub_name(a, f), getattr(p, f), lo, hi, units, f"ArduSub {a}: {text}")
        for f, lo, hi, units, text in rows
    ]


@dataclass(frozen=True)
class GainTable:
    """How one control law's per-axis parameters become ground-station parameters."""

    prefix: str
    """head of every name: ``<prefix>_<axis code>_<suffix>`` (``param_group`` reads it back)."""
    fields: Callable[[str], Mapping[str, str]]
    """axis → {parameter-dataclass field: name suffix}, the fields exposed on that axis."""
    specs: Callable[[str, Any], list[ParamSpec]]
    """(axis, the config's parameters for it) → its ParamSpecs, in ``fields`` order."""
    build: Callable[[str, dict[str, float]], object]
    """(axis, {field: current value}) → the parameter dataclass the controller takes."""
    axis_codes: Mapping[str, str] = field(default_factory=lambda: AXIS_CODES)

    def name(self, axis: str, field: str) -> str:
        return f"{self.prefix}_{self.axis_codes[axis]}_{self.fields(axis)[field]}"


GAIN_TABLES: Mapping[str, GainTable] = {
    "rac": GainTable("RAC", lambda a: RAC_FIELDS, _rac_specs, lambda a, v: RacAxisParams(**v)),
    "pid": GainTable("PID", lambda a: PID_FIELDS, _pid_specs, lambda a, v: PidAxisParams(**v)),
    "npdgb": GainTable("NPD", lambda a: NPDGB_FIELDS, _npdgb_specs, lambda a, v: NpdgbAxisParams(**v)),
    "smc": GainTable("SMC", lambda a: SMC_FIELDS, _smc_specs, lambda a, v: SmcAxisParams(**v)),
    "raci": GainTable("RCI", lambda a: RACI_FIELDS, _raci_specs, lambda a, v: RaciAxisParams(**v)),
    # the acceleration stage of a rotation axis is not exposed: ArduSub's defaults fill it
    "ardusub": GainTable(
        "ADS",
        ardusub_fields,
        _ardusub_specs,
        lambda a, v: replace(ARDUSUB_DEFAULTS[a], **v),
        ARDUSUB_AXIS_CODES,
    ),
}
"""Every controller whose gains the ground station can tune, in parameter-table order (the config
section and the controller name are the key). A new law adds one entry and one CTRL_TYPE code."""


def build_param_table(cfg: AutopilotConfig, thrusters: ThrusterConfig) -> list[ParamSpec]:
    """Every parameter, defaults from the loaded config, in a stable order.

    Controller gains exist only for the axes the config tunes. Order: controller choice, the
    controllers' gains in ``GAIN_TABLES`` order (RAC, PID, NPDGB, SMC, ArduSub; axes in η order,
    fields in dataclass order), trajectory, pilot, failsafes, motors, system.
    """
    specs: list[ParamSpec] = [
        _int(
            "CTRL_TYPE",
            _CTRL_CODE[cfg.controller],
            0,
            max(_CTRL_CODE.values()),
            "",
            "Controller flown on every axis",
            values=CTRL_TYPE_VALUES,
        )
    ]
    for controller, table in GAIN_TABLES.items():
        section: Mapping[str, Any] = getattr(cfg, controller)
        for axis in AXES:
            if axis in section:
                specs += table.specs(axis, section[axis])

    t = cfg.trajectory
    specs += [
        _real("TRAJ_SPD_MAX", t.max_speed_m_s, 0.001, 2.0, "m/s", "Trajectory: maximum translation speed"),
        _real("TRAJ_ACC_MAX", t.max_accel_m_s2, 0.001, 2.0, "m/s²", "Trajectory: maximum acceleration"),
        _real("TRAJ_YAWR_MAX", t.max_yaw_rate_rad_s, 0.001, 3.14, "rad/s", "Trajectory: maximum yaw rate"),
        _real(
            "TRAJ_YAWA_MAX",
            t.max_yaw_accel_rad_s2,
            0.001,
            3.14,
            "rad/s²",
            "Trajectory: maximum yaw acceleration",
        ),
    ]

    specs += [
        _real("PILOT_GAIN", 0.5, 0.1, 1.0, "", "Pilot: joystick gain (fraction of full authority)"),
        _real("PILOT_SPEED_Z", 0.25, 0.01, 2.0, "m/s", "Pilot: vertical speed at full stick in depth hold"),
        _real(
            "MAX_DEPTH",
            cfg.max_depth_m,
            min(0.1, cfg.max_depth_m),
            cfg.max_depth_m,
            "m",
            "Deepest allowed depth (≤ the vehicle's rated depth in the config)",
        ),
    ]

    # Values and defaults as autopilot.gcs.failsafe reads them (FailsafeParams, lower case).
    specs += [
        _real(
            "FS_LINK_TOUT",
            1.0,
            0.05,
            10.0,
            "s",
            "Failsafe: firmware link silent this long → link lost (the firmware's own watchdog"
            " neutralises the outputs)",
        ),
        _int(
            "FS_GCS_ENABLE",
            3,  # depth hold (ArduSub's default is 2, disarm)
            0,
            4,
            "",
            "Failsafe action when no ground-station heartbeat for FS_GCS_TOUT, once one was heard",
            values=FS_GCS_ACTION_VALUES,
        ),
        _real("FS_GCS_TOUT", 5.0, 1.0, 120.0, "s", "Failsafe: ground-station heartbeat timeout"),
        _int("FS_LEAK_ENABLE", 1, 0, 2, "", "Failsafe action on a leak", values=FS_ACTION_VALUES),
        _int(
            "FS_BATT_ENABLE",
            1,
            0,
            2,
            "",
            "Failsafe action when the supply stays below FS_BATT_VOLT",
            values=FS_ACTION_VALUES,
        ),
        _real(
            "FS_BATT_VOLT", 0.0, 0.0, 60.0, "V", "Failsafe: supply voltage floor (0: battery failsafe off)"
        ),
        _real(
            "FS_SENSOR_TOUT",
            0.5,
            0.05,
            10.0,
            "s",
            "Failsafe: IMU or pressure sample older than this → sensor failsafe",
        ),
    ]

    for n, spec in enumerate(thrusters.layout, start=1):
        specs.append(
            _int(
                motor_direction_name(n),
                1,
                -1,
                1,
                "",
                f"Thruster {n} ({spec.name}): spin direction",
                values=((1, "normal"), (-1, "reversed")),
            )
        )
    for n, spec in enumerate(thrusters.layout, start=1):
        specs.append(
            _real(
                motor_health_name(n),
                1.0,
                0.0,
                1.0,
                "",
                f"Thruster {n} ({spec.name}): share of its nominal thrust it delivers (0 dead,"
                " 1 healthy; not ArduSub's); allocation is rebuilt over the rest, lost axes told",
            )
        )
    pwm = thrusters.pwm
    # Keep twice the dead band on each side of neutral, as the config loader requires.
    margin_us = 2.0 * thrusters.curve.deadband_us
    specs += [
        _int(
            "MOT_PWM_MIN",
            pwm.min_us,
            max(PWM_LIMIT_US[0], pwm.min_us),
            math.floor(pwm.neutral_us - max(margin_us, 1.0)),
            "us",
            f"Thrusters: full-reverse pulse (tighten only; neutral {pwm.neutral_us:g} us)",
        ),
        _int(
            "MOT_PWM_MAX",
            pwm.max_us,
            math.ceil(pwm.neutral_us + max(margin_us, 1.0)),
            min(PWM_LIMIT_US[1], pwm.max_us),
            "us",
            f"Thrusters: full-forward pulse (tighten only; neutral {pwm.neutral_us:g} us)",
        ),
        _int(
            "SYSID_THISMAV",
            cfg.system_id,
            1,
            254,
            "",
            "MAVLink system id of this vehicle (after a restart)",
            reboot=True,
        ),
    ]

    from autopilot.gcs.ardusub_params import ardusub_specs  # it builds on this module's helpers

    specs += ardusub_specs(len(thrusters.layout))  # ArduSub's names that QGC reads unguarded

    seen: set[str] = set()
    for s in specs:
        if s.name in seen:
            raise ValueError(f"duplicate parameter {s.name}")
        seen.add(s.name)
    return specs


def standard_constraints(names: Iterable[str]) -> list[Constraint]:
    """The cross-parameter rules among ``names``: λ ≤ Λ* per RAC axis, PWM min < max."""
    have = set(names)
    out: list[Constraint] = []
    for axis in AXES:
        lo, hi = rac_name(axis, "lambda_min"), rac_name(axis, "Lambda_max")
        if lo in have and hi in have:
            out.append(Constraint(lo, hi))
    if {"MOT_PWM_MIN", "MOT_PWM_MAX"} <= have:
        out.append(Constraint("MOT_PWM_MIN", "MOT_PWM_MAX", strict=True))
    return out


def param_group(name: str) -> tuple[str, str | None]:
    """What a parameter feeds: (controller, axis) for gains, e.g. ("rac", "z"), or (group, None).

    Groups: "controller" (CTRL_TYPE), "trajectory", "pilot", "failsafe", "motors", "system".
    Lets the composition root rebuild only what a change touches.
    """
    head, _, rest = name.partition("_")
    for controller, table in GAIN_TABLES.items():
        if head == table.prefix:
            codes = {v: k for k, v in table.axis_codes.items()}
            return controller, codes.get(rest.split("_", 1)[0])
    if name == "CTRL_TYPE":
        return "controller", None
    if head == "TRAJ":
        return "trajectory", None
    if head == "PILOT" or name == "MAX_DEPTH":
        return "pilot", None
    if head == "FS":
        return "failsafe", None
    if head == "MOT":
        return "motors", None
    return "system", None


# --------------------------------------------------------------------------- persistence

WriteFn = Callable[[int, bytes], int]


def atomic_write_bytes(path: Path, data: bytes, *, write: WriteFn = os.write) -> None:
    """Replace ``path`` with ``data`` so that a crash leaves either the old or the new file.

    Write a temp file in the same directory, flush and fsync it, ``os.replace`` it over the
    target, then fsync the directory so the rename itself is durable. On any error the temp
    file is removed and the old file is untouched. ``write`` is injectable for tests.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        view = memoryview(data)
        while view:
            n = write(fd, view)
            if n <= 0:
                raise OSError(f"short write to {tmp}")
            view = view[n:]
        os.fsync(fd)
        os.close(fd)
        fd = -1
        os.replace(tmp, path)
    except BaseException:
        if fd >= 0:
            os.close(fd)
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    dfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def default_persist_path(cfg: AutopilotConfig) -> Path:
    """``<state_dir>/params.json`` with ``~`` expanded."""
    return Path(cfg.state_dir).expanduser() / "params.json"


# --------------------------------------------------------------------------- the store


class ParamStore:
    """Current parameter values: validated sets, atomic persistence, pending changes.

    The persisted file holds only the values that differ from the defaults (JSON
    ``{"version": 1, "params": {NAME: value}}``), so a changed config default still takes
    effect for parameters nobody tuned.
    """

    def __init__(
        self,
        specs: Sequence[ParamSpec],
        persist_path: Path | None,
        *,
        constraints: Sequence[Constraint] | None = None,
        writer: Callable[[Path, bytes], None] = atomic_write_bytes,
        report: StateReport | None = None,
    ) -> None:
        """``report``: where a refused ``persist_path`` is recorded (it is moved aside)."""
        self._report = report
        self._specs: dict[str, ParamSpec] = {}
        for s in specs:
            if s.name in self._specs:
                raise ValueError(f"duplicate parameter {s.name}")
            self._specs[s.name] = s
        self._names = list(self._specs)
        self._index = {n: i for i, n in enumerate(self._names)}
        self._values: dict[str, float] = {n: s.default for n, s in self._specs.items()}
        self._constraints = list(standard_constraints(self._names) if constraints is None else constraints)
        for c in self._constraints:
            if c.lower not in self._specs or c.upper not in self._specs:
                raise ValueError(f"constraint {c} names an unknown parameter")
        self._persist_path = None if persist_path is None else Path(persist_path)
        self._writer = writer
        self._pending: dict[str, float] = {}
        if self._persist_path is not None:
            self._load(self._persist_path)

    # ------------------------------------------------------------------ lookup

    def names(self) -> list[str]:
        return list(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def index_of(self, name: str) -> int:
        """Position of ``name`` in :meth:`names` (KeyError if unknown)."""
        return self._index[name]

    def spec(self, name: str) -> ParamSpec:
        return self._specs[name]

    def get(self, name: str) -> float:
        return self._values[name]

    def values(self) -> dict[str, float]:
        """A copy of every current value."""
        return dict(self._values)

    # ------------------------------------------------------------------ changing

    def check(self, name: str, value: float) -> str | None:
        """Why ``set(name, value)`` would be refused, or None."""
        spec = self._specs.get(name)
        if spec is None:
            return f"unknown parameter {name}"
        problem = spec.check(value)
        if problem is not None:
            return problem
        v = spec.normalise(value)
        for c in self._constraints:
            if c.lower == name and c.violated(v, self._values[c.upper]):
                rel = "at or above" if c.strict else "above"
                return f"{name}: {v:g} {rel} {c.upper} {self._values[c.upper]:g}"
            if c.upper == name and c.violated(self._values[c.lower], v):
                rel = "at or below" if c.strict else "below"
                return f"{name}: {v:g} {rel} {c.lower} {self._values[c.lower]:g}"
        return None

    def set(self, name: str, value: float) -> SetResult:
        """Validate and apply one value; persist it and queue it for :meth:`take_changes`.

        Refused (store unchanged): unknown name, non-finite, out of [lo, hi] or not one of the
        listed values, non-integer for an integer parameter, a broken cross-parameter rule.
        If saving fails the value still applies (tuning goes on) and the result says so.
        """
        problem = self.check(name, value)
        if problem is not None:
            old = self._values.get(name, math.nan)
            return SetResult(ok=False, name=name, value=old, reason=problem)
        v = self._specs[name].normalise(value)
        if v == self._values[name]:
            return SetResult(ok=True, name=name, value=v)
        self._values[name] = v
        self._pending.pop(name, None)  # re-insert so the queue is in order of the last change
        self._pending[name] = v
        error = self._save()
        return SetResult(ok=True, name=name, value=v, persisted=not error, save_error=error)

    def take_changes(self) -> list[tuple[str, float]]:
        """Changes since the last call (latest value per name), for the next control step."""
        out = list(self._pending.items())
        self._pending.clear()
        return out

    # ------------------------------------------------------------------ assembled values

    def gains(self, controller: str, axis: str) -> Any:
        """Current parameters of ``controller`` on ``axis``, the dataclass its law takes
        (KeyError if the config has none for that axis, or the law has no gain table)."""
        table = GAIN_TABLES[controller]
        return table.build(axis, {f: self._values[table.name(axis, f)] for f in table.fields(axis)})

    def rac_params(self, axis: str) -> RacAxisParams:
        """Current RAC parameters of ``axis`` (KeyError if the config has no RAC for it)."""
        return self.gains("rac", axis)  # type: ignore[no-any-return]

    def pid_params(self, axis: str) -> PidAxisParams:
        return self.gains("pid", axis)  # type: ignore[no-any-return]

    def npdgb_params(self, axis: str) -> NpdgbAxisParams:
        return self.gains("npdgb", axis)  # type: ignore[no-any-return]

    def trajectory_limits(self) -> TrajectoryLimits:
        return TrajectoryLimits(**{f: self._values[n] for f, n in TRAJECTORY_FIELDS.items()})

    def controller(self) -> str:
        """CTRL_TYPE as the config spells it ("rac", "npdgb", "pid", "smc", "ardusub")."""
        code = int(self._values["CTRL_TYPE"])
        return next(k for k, v in _CTRL_CODE.items() if v == code)

    def failsafe_kwargs(self) -> dict[str, float | int]:
        """The FS_* values by lower-case name (``FailsafeParams(**store.failsafe_kwargs())``)."""
        return {
            n.lower(): int(v) if self._specs[n].integer else v
            for n, v in self._values.items()
            if n.startswith("FS_")
        }

    def motor_directions(self) -> tuple[int, ...]:
        """MOT_<n>_DIRECTION for n = 1, 2, … (±1)."""
        out: list[int] = []
        while motor_direction_name(len(out) + 1) in self._specs:
            out.append(int(self._values[motor_direction_name(len(out) + 1)]))
        return tuple(out)

    def motor_health(self) -> tuple[float, ...]:
        """MOT_<n>_HEALTH for n = 1, 2, … (0 dead … 1 healthy)."""
        out: list[float] = []
        while motor_health_name(len(out) + 1) in self._specs:
            out.append(float(self._values[motor_health_name(len(out) + 1)]))
        return tuple(out)

    # ------------------------------------------------------------------ persistence

    def _overrides(self) -> dict[str, float]:
        return {n: v for n, v in self._values.items() if v != self._specs[n].default}

    def _save(self) -> str:
        """Write the overrides; "" on success, the error text otherwise (logged)."""
        if self._persist_path is None:
            return ""
        doc = {"version": PERSIST_VERSION, "params": self._overrides()}
        data = (json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n").encode("utf-8")
        try:
            self._writer(self._persist_path, data)
        except OSError as exc:
            log.warning("parameters not saved to %s: %s", self._persist_path, exc)
            return f"params not saved: {exc.strerror or exc}"
        return ""

    def _load(self, path: Path) -> None:
        """Saved values, each checked on its own (autopilot.gcs.statefiles): a file that cannot
        be read as a whole, or with a refused entry, is moved aside and reported; the good
        entries still apply (and are saved again at once)."""
        try:
            doc = read_json(path)
        except StateFileError as exc:
            quarantine(path, str(exc), self._report)
            return
        if doc is None:
            return
        if (
            not isinstance(doc, dict)
            or doc.get("version") != PERSIST_VERSION
            or not isinstance(doc.get("params"), dict)
        ):
            quarantine(path, f"not a version-{PERSIST_VERSION} parameter file", self._report)
            return
        loaded: list[str] = []
        refused: list[str] = []
        for name, value in doc["params"].items():
            spec = self._specs.get(name)
            if spec is None:
                log.warning("%s: ignoring unknown parameter %r", path, name)
                continue
            number = finite_number(value)
            problem = f"{name}: not a finite number" if number is None else spec.check(number)
            if problem is not None or number is None:
                log.warning("%s: ignoring saved value: %s", path, problem)
                refused.append(problem or name)
                continue
            self._values[name] = spec.normalise(number)
            loaded.append(name)
        if refused:
            more = f" (+{len(refused) - 1})" if len(refused) > 1 else ""
            quarantine(path, f"{refused[0]}{more}", self._report)
            self._save()
        # Saved values may break a rule against a default that changed in the config since.
        for c in self._constraints:
            if c.violated(self._values[c.lower], self._values[c.upper]):
                log.warning(
                    "%s: saved %s %g / %s %g break %s %s %s; using their defaults",
                    path,
                    c.lower,
                    self._values[c.lower],
                    c.upper,
                    self._values[c.upper],
                    c.lower,
                    "<" if c.strict else "≤",
                    c.upper,
                )
                for n in (c.lower, c.upper):
                    self._values[n] = self._specs[n].default


# --------------------------------------------------------------------------- documentation


def _fmt(x: float) -> str:
    return f"{x:g}"


def render_markdown(specs: Sequence[ParamSpec], vehicle: str = "leonard") -> str:
    """``docs/parameters.md``: every parameter with default, range, units and meaning."""
    lines = [
        "# Vehicle parameters",
        "",
        "<!-- Generated by autopilot.gcs.params.render_markdown; do not edit by hand.",
        "     Regenerate: python -m autopilot.gcs.params > docs/parameters.md -->",
        "",
        f"Defaults are those of the `{vehicle}` vehicle (`configs/{vehicle}.yaml`): every default",
        "comes from the loaded config, and controller gains exist only for the axes the config",
        "tunes. A range widens to include the configured default when that lies outside it.",
        "",
        "- **Wire encoding.** Every parameter is sent as `MAV_PARAM_TYPE_REAL32` (as ArduPilot",
        '  does, "C-cast"): integer parameters carry their value as a plain float and must be',
        "  whole numbers (type INT32 below). A `PARAM_SET` tagged with an integer type is read",
        "  the same way; a byte-wise-cast integer (PX4 style) reads as a tiny fraction and is",
        "  refused.",
        "- **Refusals.** A value that is not finite, lies outside the range, is not whole for an",
        "  integer parameter, or breaks a rule below is refused: the vehicle answers with the",
        "  old value and a STATUSTEXT giving the reason. Unknown names get a STATUSTEXT only.",
        "- **Rules between parameters.** `RAC_<AX>_LMIN` ≤ `RAC_<AX>_LMAX`;"
        " `MOT_PWM_MIN` < neutral < `MOT_PWM_MAX`.",
        "- **Persistence.** Accepted values that differ from the defaults are saved atomically to",
        "  `<state_dir>/params.json` and apply from the next control step; a corrupt file means",
        "  defaults. Parameters marked *restart* take effect after a restart.",
        "- **Thruster health.** `MOT_<n>_HEALTH` is this autopilot's own (ArduSub has none): the",
        "  share of its nominal thrust thruster n delivers. The allocation is rebuilt over the",
        "  thrusters weighted by it (0 takes the thruster out); axes the rest cannot drive",
        '  independently are lost and named in a STATUSTEXT ("Lost axes: pitch (thr 5 dead)");',
        "  the others are still flown (docs/reliability.md). The operator sets it, by hand or from",
        "  the thruster check (`MAV_CMD_USER_1`, docs/modes.md), which measures each thruster's",
        "  current and writes `MOT_<n>_HEALTH` of the ones it flags only when asked (param3 1).",
        "- **Units.** τ is in N on x, y, z and N·m on roll, pitch, yaw; σ = ė + β e (eq. 12) in",
        "  m/s or rad/s. `ADS_*` are ArduSub's gains in SI (`autopilot/control/ardusub.py` lists the",
        "  conversions): throttle is ArduSub's 0..1 scale around the 0.5 neutral, so ±0.5 is full",
        "  thrust, and `ADS_<AX>_AUTH` is the force or moment at full output.",
        "",
        "| name | default | range | units | type | description |",
        "|---|---|---|---|---|---|",
    ]
    for s in specs:
        if s.values:
            rng = ", ".join(str(v) for v, _ in s.values)
        else:
            rng = f"{_fmt(s.lo)} … {_fmt(s.hi)}"
        kind = s.ptype.name + (", restart" if s.reboot_required else "")
        desc = s.description.replace("|", "\\|")
        lines.append(f"| `{s.name}` | {_fmt(s.default)} | {rng} | {s.units} | {kind} | {desc} |")
    lines.append("")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print ``docs/parameters.md`` for a vehicle (default ``leonard``)."""
    import sys

    from autopilot.config import load_vehicle

    args = list(sys.argv[1:] if argv is None else argv)
    name = args[0] if args else "leonard"
    v = load_vehicle(name)
    sys.stdout.write(render_markdown(build_param_table(v.autopilot, v.thrusters), v.name))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
