"""Sensor and thruster faults the SITL injects: scenario events and ``autopilot-sitl --fault``.

- :class:`SensorFault` — the pressure sensor, the gyro, the accelerometer or the compass
  ``freeze`` (repeats the reading it gave at the onset), reads ``nan``, or reads with a ``bias``
  (added) or a ``drift`` (a bias growing at ``value`` per second from the onset). Units are the
  sensor's SI ones: Pa for pressure, rad/s for the gyro, m/s² for the accelerometer, gauss for
  the compass; a vector sensor takes one value for every axis or one per axis.
- :class:`ThrusterFault` — thruster ``thruster`` (1-based, as ``MOT_n_*``) delivers
  ``efficiency`` of its thrust: 0 is dead, 0.5 half thrust. It multiplies the plant file's own
  efficiency and ends (back to it) after ``duration_s``.

Times count from the simulator's ``start_events()`` (the first armed command), as the
disturbances' do (sitl.disturbances). A thruster fault takes effect from the first sample
period that starts at or after its time; a sensor fault from the first reading at or after it.
Faults are deterministic: with the sensor noise seeded, a run with faults is repeatable bit
for bit (tests/test_sensor_faults.py). The firmware encodes what the faulty sensor gives as it
would any reading: a NaN pressure goes out as NaN (the topside decoder refuses the frame), a
NaN IMU value as 0 (SCALED_IMU is int16; see autopilot.sensor_health).

:func:`parse_fault` reads the command line's form, ``WHAT:KIND[=VALUE]@T[+D]``::

    thruster5:dead@20           thruster 5 dead from t = 20 s
    thruster3:weak=0.5@10+30    thruster 3 at half thrust from 10 s to 40 s
    pressure:freeze@15          the depth sensor stuck from 15 s
    gyro:nan@15+5               the gyro reads NaN for 5 s
    accel:bias=0.3@0            0.3 m/s² added on every axis
    mag:drift=0.001,0,0@5       the compass x axis drifting 1 mgauss/s
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from sitl.disturbances import _check_time, _is_finite_number
from sitl.sensors import SensorReading

SensorName = Literal["pressure", "gyro", "accel", "mag"]
SensorKind = Literal["freeze", "nan", "bias", "drift"]
SENSORS: tuple[str, ...] = ("pressure", "gyro", "accel", "mag")
KINDS: tuple[str, ...] = ("freeze", "nan", "bias", "drift")
_FIELD = {"pressure": "pressure_pa", "gyro": "gyro_rad_s", "accel": "accel_m_s2", "mag": "mag_gauss"}


@dataclass(frozen=True)
class SensorFault:
    t_s: float
    sensor: SensorName
    kind: SensorKind
    value: float | tuple[float, float, float] = 0.0
    """bias: the offset; drift: its rate per second; unused by freeze and nan."""
    duration_s: float = math.inf

    def __post_init__(self) -> None:
        _check_time("SensorFault", "t_s", self.t_s)
        if not (isinstance(self.duration_s, int | float) and self.duration_s > 0):
            raise ValueError(f"SensorFault.duration_s: expected seconds > 0, got {self.duration_s!r}")
        if self.sensor not in SENSORS:
            raise ValueError(f"SensorFault.sensor: expected one of {', '.join(SENSORS)}, got {self.sensor!r}")
        if self.kind not in KINDS:
            raise ValueError(f"SensorFault.kind: expected one of {', '.join(KINDS)}, got {self.kind!r}")
        v = self.value
        if isinstance(v, tuple | list):
            if self.sensor == "pressure" or len(v) != 3 or not all(_is_finite_number(x) for x in v):
                raise ValueError(f"SensorFault.value: expected one number or 3 for a vector, got {v!r}")
            object.__setattr__(self, "value", tuple(float(x) for x in v))
        elif not _is_finite_number(v):
            raise ValueError(f"SensorFault.value: expected a finite number, got {v!r}")
        object.__setattr__(self, "t_s", float(self.t_s))
        object.__setattr__(self, "duration_s", float(self.duration_s))

    @property
    def end_s(self) -> float:
        return self.t_s + self.duration_s

    def resolve(self, plant: object) -> SensorFault:
        """Already absolute (a scenario event resolves against its plant)."""
        return self


@dataclass(frozen=True)
class ThrusterFault:
    t_s: float
    thruster: int
    """1-based, as MOT_n_HEALTH."""
    efficiency: float = 0.0
    """share of its thrust it still delivers: 0 dead … 1."""
    duration_s: float = math.inf

    def __post_init__(self) -> None:
        _check_time("ThrusterFault", "t_s", self.t_s)
        if isinstance(self.thruster, bool) or not isinstance(self.thruster, int) or self.thruster < 1:
            raise ValueError(f"ThrusterFault.thruster: expected an integer >= 1, got {self.thruster!r}")
        e = self.efficiency
        if not (_is_finite_number(e) and 0.0 <= e <= 1.0):
            raise ValueError(f"ThrusterFault.efficiency: expected a number in [0, 1], got {e!r}")
        if not (isinstance(self.duration_s, int | float) and self.duration_s > 0):
            raise ValueError(f"ThrusterFault.duration_s: expected seconds > 0, got {self.duration_s!r}")
        object.__setattr__(self, "t_s", float(self.t_s))
        object.__setattr__(self, "efficiency", float(e))
        object.__setattr__(self, "duration_s", float(self.duration_s))

    @property
    def end_s(self) -> float:
        return self.t_s + self.duration_s

    def resolve(self, plant: object) -> ThrusterFault:
        return self


Fault = SensorFault | ThrusterFault


def is_fault(event: object) -> bool:
    return isinstance(event, SensorFault | ThrusterFault)


class FaultInjector:
    """Applies faults to a plant's thrusters and to sensor readings, by time since the start."""

    def __init__(self, faults: Sequence[Fault], base_efficiency: np.ndarray) -> None:
        self.faults = tuple(faults)
        self.base_efficiency = np.array(base_efficiency, dtype=float)
        n = self.base_efficiency.size
        for f in self.faults:
            if not is_fault(f):
                raise ValueError(f"expected a SensorFault or ThrusterFault, got {f!r}")
            if isinstance(f, ThrusterFault) and f.thruster > n:
                raise ValueError(f"ThrusterFault.thruster: {f.thruster} but the plant has {n} thrusters")
        self._frozen: dict[int, float | tuple[float, ...]] = {}

    def efficiency(self, t_s: float | None) -> np.ndarray:
        """Each thruster's efficiency at ``t_s`` since the start (None: not started)."""
        eff = self.base_efficiency.copy()
        if t_s is None:
            return eff
        for f in self.faults:
            if isinstance(f, ThrusterFault) and f.t_s <= t_s + 1e-9 < f.end_s:
                eff[f.thruster - 1] *= f.efficiency
        return eff

    def corrupt(self, reading: SensorReading, t_s: float | None) -> SensorReading:
        """The reading as the faulty sensors give it at ``t_s`` since the start."""
        if t_s is None:
            return reading
        changes: dict[str, object] = {}
        for i, f in enumerate(self.faults):
            if not isinstance(f, SensorFault):
                continue
            name = _FIELD[f.sensor]
            if not f.t_s <= t_s + 1e-9 < f.end_s:
                self._frozen.pop(i, None)
                continue
            current = changes.get(name, getattr(reading, name))
            changes[name] = self._apply(i, f, current, t_s)  # type: ignore[arg-type]
        return replace(reading, **changes) if changes else reading  # type: ignore[arg-type]

    def _apply(self, i: int, f: SensorFault, value: float | tuple[float, ...], t_s: float) -> object:
        vector = isinstance(value, tuple)
        if f.kind == "freeze":
            return self._frozen.setdefault(i, value)
        if f.kind == "nan":
            return (math.nan,) * 3 if vector else math.nan
        k = 1.0 if f.kind == "bias" else t_s - f.t_s
        offset = f.value if isinstance(f.value, tuple) else (f.value,) * 3
        if vector:
            assert isinstance(value, tuple)
            return tuple(v + k * o for v, o in zip(value, offset, strict=True))
        assert isinstance(value, float | int)
        return float(value) + k * offset[0]


def parse_fault(spec: str) -> Fault:
    """``WHAT:KIND[=VALUE]@T[+D]`` (the module docstring's examples) → a fault; ValueError says why."""
    s = spec.strip()
    head, at, when = s.partition("@")
    if not at:
        raise ValueError(f"{spec!r}: expected WHAT:KIND[=VALUE]@T[+D], e.g. thruster5:dead@20")
    t_txt, plus, d_txt = when.partition("+")
    try:
        t_s = float(t_txt)
        duration_s = float(d_txt) if plus else math.inf
    except ValueError:
        raise ValueError(f"{spec!r}: time {when!r} is not T or T+D in seconds") from None
    what, colon, kind_txt = head.partition(":")
    if not colon:
        raise ValueError(f"{spec!r}: expected WHAT:KIND, e.g. pressure:freeze or thruster5:dead")
    kind, eq, value_txt = kind_txt.partition("=")
    try:
        values = tuple(float(x) for x in value_txt.split(",")) if eq else ()
    except ValueError:
        raise ValueError(f"{spec!r}: value {value_txt!r} is not a number or 3 numbers") from None
    if what.startswith("thruster"):
        try:
            n = int(what.removeprefix("thruster"))
        except ValueError:
            raise ValueError(f"{spec!r}: expected thrusterN with N from 1") from None
        if kind == "dead" and not eq:
            return ThrusterFault(t_s, n, 0.0, duration_s)
        if kind == "weak" and len(values) == 1:
            return ThrusterFault(t_s, n, values[0], duration_s)
        raise ValueError(f"{spec!r}: a thruster is dead or weak=EFFICIENCY (0..1)")
    if what not in SENSORS:
        raise ValueError(f"{spec!r}: {what!r} is not thrusterN or one of {', '.join(SENSORS)}")
    if kind in ("freeze", "nan"):
        if eq:
            raise ValueError(f"{spec!r}: {kind} takes no value")
        return SensorFault(t_s, what, kind, 0.0, duration_s)  # type: ignore[arg-type]
    if kind in ("bias", "drift") and len(values) in (1, 3):
        value: float | tuple[float, float, float] = values[0] if len(values) == 1 else values  # type: ignore[assignment]
        return SensorFault(t_s, what, kind, value, duration_s)  # type: ignore[arg-type]
    raise ValueError(f"{spec!r}: a sensor fault is freeze, nan, bias=V or drift=V (V one number or 3)")
