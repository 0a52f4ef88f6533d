"""Strict vehicle files: an unknown key anywhere is an error naming file, key and the nearest valid key."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from autopilot.config import CONFIG_DIR, UnknownKeyError, load_vehicle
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
