"""Reduced frames: a layout that drives fewer than six axes (ArduSub's SimpleROV-3/4/5).

Built from Leonard's vehicle file with its thruster table replaced: SimpleROV-3 has two surge
thrusters (surge and yaw) and one vertical thruster at the centre (depth); SimpleROV-4 two
vertical thrusters port and starboard (depth and roll). The other axes are passive: roll and
pitch righted by the centre of gravity 5 cm below the centre of buoyancy, no sway thruster.
The plant truth is the same file's, so the SITL flies the frame the autopilot believes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from autopilot.allocation import axis_authority, frame_axes
from autopilot.config import CONFIG_DIR, load_vehicle
from autopilot.control.ardusub import vehicle_authority
from autopilot.core import ControlCore
from autopilot.oplog import startup_line
from sitl.scenarios import get_scenario
from tests.fault_helpers import fly_with_gcs
from tests.helpers import run_cli

SURGE = [
    {"name": "T1 port", "position_m": [-0.20, -0.29, 0.0], "direction": [1, 0, 0]},
    {"name": "T2 starboard", "position_m": [-0.20, 0.29, 0.0], "direction": [1, 0, 0]},
]
FRAMES = {
    "simplerov3": [*SURGE, {"name": "T3 vertical", "position_m": [0.0, 0.0, 0.0], "direction": [0, 0, -1]}],
    "simplerov4": [
        *SURGE,
        {"name": "T3 vertical port", "position_m": [0.0, -0.20, 0.0], "direction": [0, 0, -1]},
        {"name": "T4 vertical starboard", "position_m": [0.0, 0.20, 0.0], "direction": [0, 0, -1]},
    ],
}
PASSIVE = {"simplerov3": ("y", "roll", "pitch"), "simplerov4": ("y", "pitch")}


def write_frame(tmp_path: Path, name: str) -> Path:
    data = yaml.safe_load((CONFIG_DIR / "leonard.yaml").read_text())
    data["name"] = name
    data["thrusters"]["layout"] = FRAMES[name]
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize("name", sorted(FRAMES))
def test_a_reduced_frame_loads_and_names_its_passive_axes(tmp_path: Path, name: str) -> None:
    config = load_vehicle(write_frame(tmp_path, name))
    core = ControlCore(config)
    assert core.passive_axes == PASSIVE[name]
    assert frame_axes(config.thrusters, config.autopilot.low_priority_axes) == core.frame_axes
    # a passive axis has no authority; the driven ones keep Leonard's (same thrusters)
    leonard = load_vehicle("leonard")
    for i, axis in enumerate(("x", "y", "z", "roll", "pitch", "yaw")):
        a = axis_authority(config.thrusters, i)
        assert (a == 0.0) == (axis in PASSIVE[name])
        assert vehicle_authority(config.thrusters, axis) == pytest.approx(a)
    assert axis_authority(config.thrusters, 5) == pytest.approx(axis_authority(leonard.thrusters, 5))
    line = startup_line(
        version="0", vehicle_path="v.yaml", vehicle_name=name, controller="rac", firmware_link="serial:x",
        gcs_links=("udpin:0.0.0.0:14550",), state_dir=Path("s"), log_dir=None, signing=False,
        passive_axes=core.passive_axes,
    )  # fmt: skip
    assert f"frame without {' '.join(PASSIVE[name])} (passive)" in line


def test_a_passive_axis_demand_is_dropped_and_flagged_never_nan(tmp_path: Path) -> None:
    core = ControlCore(load_vehicle(write_frame(tmp_path, "simplerov3")))
    r = core.allocator.allocate(np.array([5.0, 3.0, -10.0, 2.0, 1.0, 0.5]))
    # surge, depth and yaw delivered exactly; sway, roll and pitch asked for and not given
    assert r.tau_achieved[[0, 2, 5]] == pytest.approx([5.0, -10.0, 0.5])
    assert r.tau_achieved[[1, 3, 4]] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    assert r.saturated.tolist() == [False, True, False, True, True, False]
    pwm = core.thrust_to_pwm(core.allocator.allocate(np.full(6, np.nan)).f_n)
    assert pwm == (1500,) * 3


@pytest.mark.parametrize(("name", "depth_max_m"), [("simplerov3", 0.0069), ("simplerov4", 0.0041)])
def test_a_reduced_frame_holds_depth_and_yaw_on_the_paper_reference(
    tmp_path: Path, name: str, depth_max_m: float
) -> None:
    flight = fly_with_gcs(load_vehicle(write_frame(tmp_path, name)), get_scenario("paper-reference"))
    # measured (true η, from 10 s), Leonard's gains unchanged: depth 6.3 mm on one vertical
    # thruster (a third of Leonard's heave authority), 3.7 mm on two (Leonard 3.6 mm); yaw
    # 0.0123 rad on both (Leonard 0.0124)
    assert flight.rmse(flight.z_err_true_m, 10.0) < depth_max_m
    assert flight.rmse(flight.yaw_err_true_rad, 10.0) < 0.0130
    assert flight.lost_axes == ()  # passive axes are the frame's, not a fault's
    assert all(1100 <= p <= 1900 for row in flight.pwm_us for p in row)


def test_a_dead_thruster_on_a_reduced_frame_names_only_what_it_lost(tmp_path: Path) -> None:
    config = load_vehicle(write_frame(tmp_path, "simplerov4"))
    flight = fly_with_gcs(
        config,
        get_scenario("paper-reference"),
        param_sets=((10.0, "MOT_3_HEALTH", 0.0), (30.0, "MOT_3_HEALTH", 1.0)),
    )
    # T4 alone heaves: roll is lost; sway and pitch were never driven and are not named
    assert flight.first("Lost axes: roll (thr 3 dead)") == pytest.approx(10.0)
    assert flight.first("Thrusters healthy: axes x z roll yaw") == pytest.approx(30.0)
    assert not any("Lost axes" in t and ("pitch" in t or " y " in t) for _, t in flight.texts)
    # depth and yaw still held on one vertical thruster, rolled (measured 10-30 s: depth 6.5 mm,
    # yaw 0.0168 rad; healthy again from 35 s, depth 3.7 mm)
    assert flight.rmse(flight.z_err_true_m, 10.0, 30.0) < 0.0072
    assert flight.rmse(flight.yaw_err_true_rad, 10.0, 30.0) < 0.0180
    assert flight.rmse(flight.z_err_true_m, 35.0) < 0.0041
    assert all(row[2] == 1500 for t, row in zip(flight.t_s, flight.pwm_us, strict=True) if 10.04 <= t < 30.0)


def test_tune_refuses_an_attitude_search_on_a_frame_without_pitch(tmp_path: Path) -> None:
    path = write_frame(tmp_path, "simplerov4")
    proc = run_cli(
        "tune", "--vehicle", str(path), "--controller", "rac", "--axes", "roll,pitch",
        "--out", str(tmp_path / "t"),
    )  # fmt: skip
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"{path} is a reduced frame whose thrusters drive x z roll yaw, not pitch" in proc.stderr
    assert not (tmp_path / "t").exists()  # refused before anything is made
