"""Strict vehicle files: an unknown key anywhere is an error naming file, key and the nearest
valid key; every problem of a file is told in one reading."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from autopilot.config import CONFIG_DIR, ConfigError, ConfigErrors, UnknownKeyError, load_vehicle
from tests.helpers import run_cli


def _rename(
    section: Callable[[dict[str, Any]], dict[str, Any]], old: str, new: str
) -> Callable[[dict], None]:
    def mutate(d: dict[str, Any]) -> None:
        s = section(d)
        s[new] = s.pop(old)

    return mutate


def _add(
    section: Callable[[dict[str, Any]], dict[str, Any]], key: str, value: object
) -> Callable[[dict], None]:
    return lambda d: section(d).__setitem__(key, value)


# typo in the file → (the key path reported, the suggestion)
TYPOS: list[tuple[str, Callable[[dict], None], str, str]] = [
    (
        "controler",
        _rename(lambda d: d["autopilot"], "controller", "controler"),
        "autopilot.controler",
        "controller",
    ),
    (
        "max_sped_m_s",
        _add(lambda d: d["autopilot"].setdefault("trajectory", {}), "max_sped_m_s", 0.2),
        "autopilot.trajectory.max_sped_m_s",
        "max_speed_m_s",
    ),
    (
        "watchdog",
        _add(lambda d: d["autopilot"], "watchdog", 1.0),
        "autopilot.watchdog",
        "autopilot.firmware.watchdog_s",
    ),
    (
        "Lamda_max",
        _rename(lambda d: d["autopilot"]["rac"]["z"], "Lambda_max", "Lamda_max"),
        "autopilot.rac.z.Lamda_max",
        "Lambda_max",
    ),
    (
        "noise_p",
        _add(lambda d: d["plant"].setdefault("sensors", {}).setdefault("pressure", {}), "noise_p", 5.0),
        "plant.sensors.pressure.noise_p",
        "noise_pa",
    ),
    (
        "time_constant",
        _add(lambda d: d["thrusters"], "time_constant", 0.2),
        "thrusters.time_constant",
        "time_constant_s",
    ),
    (
        "sampel_rate_hz",
        _add(lambda d: d["autopilot"], "sampel_rate_hz", 50.0),
        "autopilot.sampel_rate_hz",
        "sample_rate_hz",
    ),
    (
        "positon_source",
        _add(lambda d: d["autopilot"], "positon_source", True),
        "autopilot.positon_source",
        "position_source",
    ),
    (
        "efficency",
        _add(lambda d: d["thrusters"]["layout"][2], "efficency", 0.8),
        "thrusters.layout[2].efficency",
        "efficiency",
    ),
    (
        "depth_acel_hz",
        _add(lambda d: d["autopilot"].setdefault("estimation", {}), "depth_acel_hz", 1.0),
        "autopilot.estimation.depth_acel_hz",
        "depth_accel_hz",
    ),
]


def _write(tmp_path: Path, mutate: Callable[[dict], None], name: str = "typo.yaml") -> Path:
    data = yaml.safe_load((CONFIG_DIR / "leonard.yaml").read_text())
    mutate(data)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize(("typo", "mutate", "key", "suggestion"), TYPOS, ids=[t[0] for t in TYPOS])
def test_typo_is_refused_with_the_nearest_key(
    tmp_path: Path, typo: str, mutate: Callable[[dict], None], key: str, suggestion: str
) -> None:
    path = _write(tmp_path, mutate)
    with pytest.raises(UnknownKeyError) as info:
        load_vehicle(path)
    err = info.value
    assert (err.path, err.key, err.suggestion) == (str(path), key, suggestion)
    assert str(err) == f"{path}: {key}: unknown key; did you mean `{suggestion}`?"


@pytest.mark.parametrize(("typo", "mutate", "key", "suggestion"), TYPOS, ids=[t[0] for t in TYPOS])
def test_typo_through_the_cli(
    tmp_path: Path, typo: str, mutate: Callable[[dict], None], key: str, suggestion: str
) -> None:
    path = _write(tmp_path, mutate)
    proc = run_cli("scenario", "paper-reference", "--vehicle", str(path))
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"autopilot: error: {path}: {key}: unknown key; did you mean `{suggestion}`?"
    ]


def test_unknown_key_in_every_controller_section(tmp_path: Path) -> None:
    for section in ("rac", "raci", "pid", "npdgb", "smc", "ardusub"):
        path = _write(tmp_path, _add(lambda d, s=section: d["autopilot"][s]["z"], "kpp", 1.0))
        with pytest.raises(UnknownKeyError) as info:
            load_vehicle(path)
        assert info.value.key == f"autopilot.{section}.z.kpp"


def test_unknown_key_far_from_anything(tmp_path: Path) -> None:
    path = _write(tmp_path, _add(lambda d: d["autopilot"], "zzzqqq", 1))
    with pytest.raises(UnknownKeyError) as info:
        load_vehicle(path)
    assert info.value.suggestion is None and "no similar key" in str(info.value)


def test_plant_file_is_strict_too(tmp_path: Path) -> None:
    """A whole vehicle file serves as a plant file (its autopilot section ignored), typos refused."""
    assert load_vehicle("leonard", CONFIG_DIR / "leonard.yaml").plant.mass_kg == 28.0
    path = _write(tmp_path, _add(lambda d: d["plant"], "mass_kgg", 30.0), "plant.yaml")
    with pytest.raises(UnknownKeyError) as info:
        load_vehicle("leonard", path)
    assert (info.value.path, info.value.key, info.value.suggestion) == (
        str(path),
        "plant.mass_kgg",
        "mass_kg",
    )


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_vehicle_files_are_clean(path: Path) -> None:
    load_vehicle(path)


# --------------------------------------------------------------------------- every problem at once


def _several(d: dict[str, Any]) -> None:
    del d["thrusters"]["pwm"]  # a whole section
    d["thrusters"]["layout"][2]["efficiency"] = 2.0  # out of range
    del d["plant"]["mass_kg"]
    d["plant"]["sensors"]["imu"] = "noisy"  # not a mapping
    d["autopilot"]["estimation"]["depth_accel_hz"] = "x"  # not a number
    d["autopilot"]["rac"]["z"]["Lamda_max"] = d["autopilot"]["rac"]["z"].pop("Lambda_max")  # a typo
    d["autopilot"]["controller"] = "lqr"
    d["autopilot"]["pid"]["q"] = {"kp": 1.0}  # not an axis
    d["autopilot"]["gcs"]["sytem_id"] = 3  # unknown, with a neighbour


SEVERAL = [
    "thrusters.pwm: expected this key (it is missing)",
    "thrusters.layout[2].efficiency: expected a number in (0, 1.5], got 2.0",
    "plant.sensors.imu: expected a mapping, got 'str'",
    "plant.mass_kg: expected this key (it is missing)",
    "autopilot.controller: expected one of rac, raci, npdgb, pid, smc, ardusub, got 'lqr'",
    "autopilot.rac.z.Lamda_max: unknown key; did you mean `Lambda_max`?",
    "autopilot.pid.q: expected one of the axes x, y, z, roll, pitch, yaw, got 'q'",
    "autopilot.estimation.depth_accel_hz: expected a number, got 'x'",
    "autopilot.gcs.sytem_id: unknown key; did you mean `system_id`?",
]


def test_every_problem_of_a_file_is_told_in_one_reading(tmp_path: Path) -> None:
    """Keys missing, mistyped, out of range, unknown, in every section: all of them, in the
    loader's order, each with its file and key; the first one's fields on the exception."""
    path = _write(tmp_path, _several)
    with pytest.raises(ConfigErrors) as info:
        load_vehicle(path)
    err = info.value
    assert [str(e) for e in err.errors] == [f"{path}: {line}" for line in SEVERAL]
    assert str(err).splitlines() == [f"{path}: {line}" for line in SEVERAL]
    assert (err.path, err.key) == (str(path), "thrusters.pwm")


def test_every_problem_through_the_cli(tmp_path: Path) -> None:
    path = _write(tmp_path, _several)
    proc = run_cli("scenario", "paper-reference", "--vehicle", str(path))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert lines == [f"autopilot: error: {path}: {SEVERAL[0]}", *(f"{path}: {x}" for x in SEVERAL[1:])]


def test_a_single_problem_is_raised_as_it_is(tmp_path: Path) -> None:
    path = _write(tmp_path, lambda d: d["plant"].pop("mass_kg"))
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    assert type(info.value) is ConfigError
    assert str(info.value) == f"{path}: plant.mass_kg: expected this key (it is missing)"


def test_checks_across_keys_wait_for_the_keys(tmp_path: Path) -> None:
    """A layout that cannot drive yaw is told once the file's keys are right, never beside a
    key problem whose stand-in value it might have met."""

    def no_yaw(d: dict[str, Any]) -> None:
        for t in d["thrusters"]["layout"]:
            t["direction"] = [0.0, 0.0, 1.0]  # every thruster vertical: no yaw

    path = _write(tmp_path, no_yaw)
    with pytest.raises(ConfigError, match=r"drives depth \(z\) and yaw independently"):
        load_vehicle(path)

    def no_yaw_and_a_bad_key(d: dict[str, Any]) -> None:
        no_yaw(d)
        d["plant"]["mass_kg"] = -1.0

    path = _write(tmp_path, no_yaw_and_a_bad_key)
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    assert str(info.value) == f"{path}: plant.mass_kg: expected a number > 0, got -1.0"
