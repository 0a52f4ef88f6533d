"""Plant families: seeded perturbations of a vehicle's plant truth, for robustness campaigns.

A family spec (YAML) gives each perturbed quantity a range, relative to the vehicle file's plant
section; the autopilot's own configuration is never touched, so every member is a vehicle the
controller was not tuned on. Members are drawn by a scrambled Latin hypercube or Sobol sequence
(``scipy.stats.qmc``), so a family is reproducible from (spec, n, seed)::

    sampler: lhs              # or sobol
    dimensions:
      mass_scale: [0.7, 1.3]                      # m × k (and W with it)
      inertia_scale: [0.7, 1.3]                   # I_b × k
      added_mass_scale: {range: [0.5, 2.0], log: true}
      linear_damping_scale: {range: [0.5, 2.0], log: true}
      quadratic_damping_scale: {range: [0.5, 2.0], log: true}
      floatability_scale: [0.0, 4.0]              # B = W' + k (B − W): a negative k sinks it
      cg_x_m: [-0.03, 0.03]                       # r_g shift (m)
      cg_y_m: [-0.03, 0.03]
      cg_z_m: [-0.02, 0.02]
      thruster_efficiency: [0.7, 1.0]             # one draw per thruster
      deadband_scale: [1.0, 2.0]
      time_constant_scale: {range: [0.5, 2.0], log: true}
      current_speed_m_s: [0.0, 0.2]               # horizontal, direction uniform in [0, 2π)
      sensor_noise_scale: [1.0, 3.0]              # every noise term × k

A dimension left out is not perturbed. ``log: true`` draws uniformly in log space (×0.5–2 is then
symmetric about 1). Every error names the file, the key and what was expected.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import qmc

from autopilot.config import ConfigError, PlantConfig, read_yaml

# name → (lowest allowed, highest allowed, what it means)
DIMENSIONS: dict[str, tuple[float, float, str]] = {
    "mass_scale": (0.1, 10.0, "mass × k (weight follows)"),
    "inertia_scale": (0.1, 10.0, "rigid-body inertia × k"),
    "added_mass_scale": (0.05, 20.0, "added mass × k (all DOF)"),
    "linear_damping_scale": (0.05, 20.0, "linear damping × k (all DOF)"),
    "quadratic_damping_scale": (0.05, 20.0, "quadratic damping × k (all DOF)"),
    "floatability_scale": (-20.0, 20.0, "floatability B − W × k"),
    "cg_x_m": (-0.5, 0.5, "centre of gravity shift along x (m)"),
    "cg_y_m": (-0.5, 0.5, "centre of gravity shift along y (m)"),
    "cg_z_m": (-0.5, 0.5, "centre of gravity shift along z (m)"),
    "thruster_efficiency": (0.05, 1.5, "thrust × k, drawn per thruster"),
    "deadband_scale": (0.0, 10.0, "thruster dead band × k"),
    "time_constant_scale": (0.0, 20.0, "thruster time constant × k"),
    "current_speed_m_s": (0.0, 3.0, "horizontal water current speed (m/s), random direction"),
    "sensor_noise_scale": (0.0, 20.0, "every sensor noise term × k"),
}
SAMPLERS = ("lhs", "sobol")


@dataclass(frozen=True)
class Range:
    low: float
    high: float
    log: bool = False

    def at(self, u: float) -> float:
        """The value at the unit-interval coordinate ``u``."""
        if self.log:
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)


@dataclass(frozen=True)
class FamilySpec:
    name: str
    dimensions: Mapping[str, Range]
    sampler: str = "lhs"
    path: str = "(inline)"

    def digest(self) -> str:
        """A short hash of the spec's content: a campaign's results are only resumed on the same."""
        body = {k: dataclasses.astuple(v) for k, v in sorted(self.dimensions.items())}
        text = json.dumps({"sampler": self.sampler, "dimensions": body}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class Member:
    """One plant of a family: its index, the values drawn, and the plant they make."""

    index: int
    values: Mapping[str, float]
    plant: PlantConfig


def _suggest(name: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def parse_spec(data: object, path: str = "(inline)") -> FamilySpec:
    """A family spec from its YAML mapping; ConfigError naming file and key otherwise."""
    if not isinstance(data, Mapping):
        raise ConfigError(path, "(top level)", "a mapping with 'dimensions'", type(data).__name__)
    for key in data:
        if key not in ("name", "sampler", "dimensions"):
            raise ConfigError(
                path,
                str(key),
                "one of name, sampler, dimensions" + _suggest(str(key), ["name", "sampler", "dimensions"]),
            )
    sampler = data.get("sampler", "lhs")
    if sampler not in SAMPLERS:
        raise ConfigError(path, "sampler", f"one of {', '.join(SAMPLERS)}", sampler)
    dims_raw = data.get("dimensions")
    if not isinstance(dims_raw, Mapping) or not dims_raw:
        raise ConfigError(path, "dimensions", "a non-empty mapping of dimension: range", dims_raw)
    dims: dict[str, Range] = {}
    for name, value in dims_raw.items():
        key = f"dimensions.{name}"
        if name not in DIMENSIONS:
            raise ConfigError(path, key, "a known dimension" + _suggest(str(name), list(DIMENSIONS)))
        log = False
        if isinstance(value, Mapping):
            extra = set(value) - {"range", "log"}
            if extra:
                raise ConfigError(path, f"{key}.{sorted(extra)[0]}", "only 'range' and 'log'")
            log = value.get("log", False)
            if not isinstance(log, bool):
                raise ConfigError(path, f"{key}.log", "true or false", log)
            value = value.get("range")
        if (
            not isinstance(value, list | tuple)
            or len(value) != 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            or not all(math.isfinite(v) for v in value)
        ):
            raise ConfigError(path, key, "[low, high], two finite numbers", value)
        low, high = float(value[0]), float(value[1])
        lo_ok, hi_ok, _ = DIMENSIONS[name]
        if not (lo_ok <= low <= high <= hi_ok):
            raise ConfigError(path, key, f"{lo_ok} <= low <= high <= {hi_ok}", list(value))
        if log and low <= 0.0:
            raise ConfigError(path, key, "low > 0 for a log range", list(value))
        dims[str(name)] = Range(low, high, log)
    name = data.get("name", Path(path).stem if path != "(inline)" else "family")
    return FamilySpec(name=str(name), dimensions=dims, sampler=str(sampler), path=path)


def load_spec(path: str | Path) -> FamilySpec:
    return parse_spec(read_yaml(path, "family spec"), str(path))


def _columns(spec: FamilySpec, n_thrusters: int) -> list[tuple[str, int]]:
    """The sampled coordinates: (dimension, k) with k the thruster for per-thruster ones."""
    cols: list[tuple[str, int]] = []
    for name in DIMENSIONS:  # fixed order: the same spec draws the same plants
        if name not in spec.dimensions:
            continue
        if name == "thruster_efficiency":
            cols += [(name, k) for k in range(n_thrusters)]
        else:
            cols.append((name, 0))
        if name == "current_speed_m_s":
            cols.append(("current_direction_rad", 0))
    return cols


def unit_samples(d: int, n: int, seed: int, sampler: str) -> np.ndarray:
    """n points in [0, 1)^d, scrambled and seeded."""
    if sampler == "sobol":
        return qmc.Sobol(d, scramble=True, seed=seed).random(n)
    return qmc.LatinHypercube(d, seed=seed).random(n)


def sample_family(spec: FamilySpec, base: PlantConfig, n: int, seed: int) -> list[Member]:
    """``n`` members of the family around ``base``, reproducible from (spec, n, seed)."""
    if n < 1:
        raise ValueError(f"a family needs n >= 1 members, got {n}")
    cols = _columns(spec, base.thrusters.count)
    u = unit_samples(len(cols), n, seed, spec.sampler)
    members = []
    for i in range(n):
        values: dict[str, float] = {}
        for j, (name, k) in enumerate(cols):
            if name == "current_direction_rad":
                values[name] = 2.0 * math.pi * float(u[i, j])
                continue
            v = spec.dimensions[name].at(float(u[i, j]))
            values[f"{name}_{k + 1}" if name == "thruster_efficiency" else name] = v
        members.append(Member(i, values, perturb(base, values)))
    return members


def perturb(base: PlantConfig, values: Mapping[str, float]) -> PlantConfig:
    """``base`` with the drawn values applied (names as :func:`sample_family` gives them)."""
    g = base.gravity_m_s2
    mass = base.mass_kg * values.get("mass_scale", 1.0)
    floatability_n = (base.buoyancy_n - base.weight_n) * values.get("floatability_scale", 1.0)
    buoyancy = max(mass * g + floatability_n, 0.0)
    r_g = (
        base.r_g_m[0] + values.get("cg_x_m", 0.0),
        base.r_g_m[1] + values.get("cg_y_m", 0.0),
        base.r_g_m[2] + values.get("cg_z_m", 0.0),
    )
    k_inertia = values.get("inertia_scale", 1.0)
    k_am = values.get("added_mass_scale", 1.0)
    k_dl = values.get("linear_damping_scale", 1.0)
    k_dq = values.get("quadratic_damping_scale", 1.0)
    thr = base.thrusters
    layout = thr.layout
    if any(f"thruster_efficiency_{k + 1}" in values for k in range(thr.count)):
        layout = tuple(
            dataclasses.replace(t, efficiency=t.efficiency * values.get(f"thruster_efficiency_{k + 1}", 1.0))
            for k, t in enumerate(thr.layout)
        )
    curve = dataclasses.replace(
        thr.curve, deadband_us=thr.curve.deadband_us * values.get("deadband_scale", 1.0)
    )
    thrusters = dataclasses.replace(
        thr,
        curve=curve,
        layout=layout,
        time_constant_s=thr.time_constant_s * values.get("time_constant_scale", 1.0),
    )
    speed = values.get("current_speed_m_s", 0.0)
    heading = values.get("current_direction_rad", 0.0)
    current = (
        base.current_m_s[0] + speed * math.cos(heading),
        base.current_m_s[1] + speed * math.sin(heading),
        base.current_m_s[2],
    )
    kn = values.get("sensor_noise_scale", 1.0)
    s = base.sensors
    sensors = dataclasses.replace(
        s,
        pressure=dataclasses.replace(s.pressure, noise_pa=s.pressure.noise_pa * kn),
        imu=dataclasses.replace(
            s.imu,
            gyro_noise_rad_s=s.imu.gyro_noise_rad_s * kn,
            accel_noise_m_s2=s.imu.accel_noise_m_s2 * kn,
            mag_noise_gauss=s.imu.mag_noise_gauss * kn,
        ),
        position=dataclasses.replace(s.position, noise_m=s.position.noise_m * kn),
    )
    return dataclasses.replace(
        base,
        mass_kg=mass,
        buoyancy_n=buoyancy,
        inertia_kg_m2=tuple(v * k_inertia for v in base.inertia_kg_m2),  # type: ignore[arg-type]
        r_g_m=r_g,
        added_mass=tuple(v * k_am for v in base.added_mass),
        linear_damping=tuple(v * k_dl for v in base.linear_damping),
        quadratic_damping=tuple(v * k_dq for v in base.quadratic_damping),
        thrusters=thrusters,
        sensors=sensors,
        current_m_s=current,
    )


def plant_to_yaml(plant: PlantConfig) -> dict[str, Any]:
    """A vehicle file's ``thrusters`` and ``plant`` sections for one member (``--plant FILE``)."""
    thr = plant.thrusters
    s = plant.sensors
    return {
        "thrusters": {
            "pwm": dataclasses.asdict(thr.pwm),
            "curve": dataclasses.asdict(thr.curve),
            "time_constant_s": thr.time_constant_s,
            "layout": [
                {
                    "name": t.name,
                    "position_m": list(t.position_m),
                    "direction": list(t.direction),
                    "efficiency": t.efficiency,
                }
                for t in thr.layout
            ],
        },
        "plant": {
            "mass_kg": plant.mass_kg,
            "buoyancy_n": plant.buoyancy_n,
            "gravity_m_s2": plant.gravity_m_s2,
            "water_density_kg_m3": plant.water_density_kg_m3,
            "inertia_kg_m2": list(plant.inertia_kg_m2),
            "r_g_m": list(plant.r_g_m),
            "r_b_m": list(plant.r_b_m),
            "added_mass": list(plant.added_mass),
            "linear_damping": list(plant.linear_damping),
            "quadratic_damping": list(plant.quadratic_damping),
            "surface_band_m": plant.surface_band_m,
            "current_m_s": list(plant.current_m_s),
            "integrator_rate_hz": plant.integrator_rate_hz,
            "sensors": {
                "rate_hz": s.rate_hz,
                "pressure": dataclasses.asdict(s.pressure),
                "imu": {
                    k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(s.imu).items()
                },
                "position": dataclasses.asdict(s.position),
                "battery_v": s.battery_v,
                "leak": s.leak,
            },
        },
    }
