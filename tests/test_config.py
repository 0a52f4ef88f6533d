"""Vehicle files: both shipped vehicles load, and bad files stop with file, key and expectation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from autopilot.config import CONFIG_DIR, MAX_THRUSTERS, ConfigError, load_vehicle
from firmware_bridge.link import MAX_OUTPUTS


@pytest.mark.parametrize("name", ["leonard", "bluerov2_heavy"])
def test_shipped_vehicles_load(name: str) -> None:
    v = load_vehicle(name)
    assert v.thrusters.effectiveness_matrix().shape == (6, v.thrusters.count)
    assert {"z", "yaw"} <= set(v.autopilot.rac)


def _write(tmp_path: Path, mutate) -> Path:
    data = yaml.safe_load((CONFIG_DIR / "leonard.yaml").read_text())
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _expect(path: Path, key: str, expected_fragment: str) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    err = info.value
    assert err.path == str(path)
    assert err.key == key
    assert expected_fragment in err.expected
    assert str(path) in str(err) and key in str(err)
    return err


def test_missing_key(tmp_path: Path) -> None:
    path = _write(tmp_path, lambda d: d["plant"].pop("mass_kg"))
    _expect(path, "plant.mass_kg", "missing")


def test_wrong_type(tmp_path: Path) -> None:
    path = _write(tmp_path, lambda d: d["plant"].__setitem__("mass_kg", "heavy"))
    _expect(path, "plant.mass_kg", "a number")


def test_negative_mass(tmp_path: Path) -> None:
    path = _write(tmp_path, lambda d: d["plant"].__setitem__("mass_kg", -28.0))
    _expect(path, "plant.mass_kg", "> 0")


def test_singular_thruster_matrix(tmp_path: Path) -> None:
    def all_vertical(d: dict) -> None:
        for t in d["thrusters"]["layout"]:
            t["direction"] = [0, 0, 1]

    err = _expect(_write(tmp_path, all_vertical), "thrusters.layout", "rank 3")
    assert "drives depth (z) and yaw" in err.expected and "drives z roll pitch" in err.expected
    assert err.expected.endswith("not yaw")


def test_more_thrusters_than_the_command_carries_are_refused(tmp_path: Path) -> None:
    def seventeen(d: dict) -> None:
        lay = d["thrusters"]["layout"]
        d["thrusters"]["layout"] = (lay * 3)[:17]

    err = _expect(_write(tmp_path, seventeen), "thrusters.layout", "at most 16 thrusters")
    assert err.got == "17 thrusters" and MAX_THRUSTERS == MAX_OUTPUTS


def test_a_frame_without_depth_names_depth(tmp_path: Path) -> None:
    def all_horizontal(d: dict) -> None:
        for t in d["thrusters"]["layout"][2:5]:
            t["direction"] = [1, 0, 0]

    err = _expect(_write(tmp_path, all_horizontal), "thrusters.layout", "not z")
    assert "drives x y yaw" in err.expected


def test_non_unit_direction(tmp_path: Path) -> None:
    path = _write(tmp_path, lambda d: d["thrusters"]["layout"][0].__setitem__("direction", [2, 0, 0]))
    _expect(path, "thrusters.layout[0].direction", "unit vector")


def test_unknown_axis_and_bad_gain(tmp_path: Path) -> None:
    path = _write(tmp_path, lambda d: d["autopilot"]["rac"].__setitem__("heave", d["autopilot"]["rac"]["z"]))
    _expect(path, "autopilot.rac.heave", "one of the axes")
    path = _write(tmp_path, lambda d: d["autopilot"]["rac"]["z"].__setitem__("Lambda_max", 1.0))
    _expect(path, "autopilot.rac.z.Lambda_max", "lambda_min")


def test_nan_and_unknown_controller(tmp_path: Path) -> None:
    path = _write(tmp_path, lambda d: d["autopilot"].__setitem__("max_depth_m", float("nan")))
    _expect(path, "autopilot.max_depth_m", "finite")
    path = _write(tmp_path, lambda d: d["autopilot"].__setitem__("controller", "lqr"))
    _expect(path, "autopilot.controller", "rac")


def test_truncated_yaml(tmp_path: Path) -> None:
    text = (CONFIG_DIR / "leonard.yaml").read_text()
    path = tmp_path / "truncated.yaml"
    path.write_text(text[: len(text) // 3] + "\n  layout: [ {name: T1, position_m: [0, 0")
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    assert info.value.path == str(path)
    assert "YAML" in info.value.expected or "missing" in info.value.expected


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        load_vehicle(tmp_path / "nope.yaml")
    assert "existing" in info.value.expected


def test_plant_from_another_file_must_match_thruster_count(tmp_path: Path) -> None:
    v = load_vehicle("leonard", "leonard")
    assert v.plant.mass_kg == 28.0
    with pytest.raises(ConfigError) as info:
        load_vehicle("leonard", "bluerov2_heavy")
    assert "6 thrusters" in info.value.expected


def test_thruster_efficiency(tmp_path: Path) -> None:
    """``efficiency`` of a layout entry: default 1.0, a number in (0, 1.5], else a ConfigError."""
    v = load_vehicle("leonard")
    assert all(t.efficiency == 1.0 for t in v.thrusters.layout)
    path = _write(tmp_path, lambda d: d["thrusters"]["layout"][3].__setitem__("efficiency", 0.7))
    v = load_vehicle(path)
    assert [t.efficiency for t in v.plant.thrusters.layout] == [1.0, 1.0, 1.0, 0.7, 1.0, 1.0]
    np.testing.assert_array_equal(  # the matrix the allocator uses stays geometric
        v.thrusters.effectiveness_matrix(), load_vehicle("leonard").thrusters.effectiveness_matrix()
    )
    path = _write(tmp_path, lambda d: d["thrusters"]["layout"][3].__setitem__("efficiency", 1.5))
    assert load_vehicle(path).plant.thrusters.layout[3].efficiency == 1.5
    for bad in (0, -0.2, 1.51, float("nan"), "weak", True, None):
        path = _write(tmp_path, lambda d, bad=bad: d["thrusters"]["layout"][3].__setitem__("efficiency", bad))
        _expect(path, "thrusters.layout[3].efficiency", "a number in (0, 1.5]")


def test_integrator_rate_range(tmp_path: Path) -> None:
    assert load_vehicle("leonard").plant.integrator_rate_hz == 40.0
    path = _write(tmp_path, lambda d: d["plant"].__setitem__("integrator_rate_hz", 20))
    assert load_vehicle(path).plant.integrator_rate_hz == 20.0
    path = _write(tmp_path, lambda d: d["plant"].pop("integrator_rate_hz"))
    assert load_vehicle(path).plant.integrator_rate_hz == 40.0
    path = _write(tmp_path, lambda d: d["plant"].__setitem__("integrator_rate_hz", 19))
    _expect(path, "plant.integrator_rate_hz", ">= 20")


# --------------------------------------------------------------------------- YAML loader


def test_the_c_yaml_loader_reads_every_shipped_file_as_the_python_one() -> None:
    """SAFE_LOADER is libyaml's parser when PyYAML has it; every YAML file the project ships
    (vehicles, plant families, campaigns, missions' specs) reads to the same data either way."""
    from autopilot.config import SAFE_LOADER

    files = sorted(CONFIG_DIR.rglob("*.yaml"))
    assert len(files) >= 5
    for path in files:
        text = path.read_text(encoding="utf-8")
        assert yaml.load(text, Loader=SAFE_LOADER) == yaml.load(text, Loader=yaml.SafeLoader), path


def test_a_yaml_syntax_error_names_the_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: broken\nthrusters: [1, 2\nplant: {}\n", encoding="utf-8")
    with pytest.raises(ConfigError) as err:
        load_vehicle(str(path))
    assert str(err.value) == f"{path}: (syntax): expected valid YAML (error at line 3, column 6)"
