"""The parameter table, the validated store and its atomic persistence."""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.config import AXES, load_vehicle
from autopilot.gcs import params as P
from autopilot.gcs.params import (
    ParamSpec,
    ParamStore,
    ParamType,
    atomic_write_bytes,
    build_param_table,
    param_group,
    render_markdown,
)

REPO = Path(__file__).resolve().parent.parent
VEHICLE = load_vehicle(Path(__file__).parent / "data" / "leonard_fixed_gains.yaml")
"""Round gains, frozen: the shipped vehicle file is retuned by `autopilot tune`."""
SPECS = build_param_table(VEHICLE.autopilot, VEHICLE.thrusters)


def store(path: Path | None = None) -> ParamStore:
    return ParamStore(SPECS, path)


def leftovers(directory: Path) -> list[str]:
    """Temp files the atomic writer left behind."""
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


# --------------------------------------------------------------------------- the table


def test_names_are_short_unique_and_ardupilot_style() -> None:
    names = [s.name for s in SPECS]
    assert len(names) == len(set(names))
    for n in names:
        assert len(n) <= 16, n
        assert re.fullmatch(r"[A-Z][A-Z0-9_]*", n), n


def test_table_order_is_stable() -> None:
    again = build_param_table(VEHICLE.autopilot, VEHICLE.thrusters)
    assert [s.name for s in again] == [s.name for s in SPECS]
    assert SPECS[0].name == "CTRL_TYPE"


def test_defaults_come_from_the_config() -> None:
    s = store()
    cfg = VEHICLE.autopilot
    for axis in AXES:
        assert s.rac_params(axis) == cfg.rac[axis]
        assert s.pid_params(axis) == cfg.pid[axis]
        assert s.npdgb_params(axis) == cfg.npdgb[axis]
        assert s.gains("smc", axis) == cfg.smc[axis]
        assert s.gains("ardusub", axis) == cfg.ardusub[axis]
    assert s.trajectory_limits() == cfg.trajectory
    assert s.controller() == cfg.controller
    assert s.get("MAX_DEPTH") == cfg.max_depth_m
    assert s.get("SYSID_THISMAV") == cfg.system_id
    assert s.failsafe_kwargs() == {
        "fs_link_tout": 1.0,
        "fs_gcs_enable": 3,
        "fs_gcs_tout": 5.0,
        "fs_leak_enable": 1,
        "fs_batt_enable": 1,
        "fs_batt_volt": 0.0,
        "fs_sensor_tout": 0.5,
        "fs_pilot_input": 1,
        "fs_pilot_timeout": 3.0,
        "fs_press_enable": 0,
        "fs_press_max": 105000.0,
        "fs_temp_enable": 0,
        "fs_temp_max": 62.0,
        "fs_ekf_action": 0,
        "fs_ekf_thresh": 0.8,
    }
    assert s.get("MOT_PWM_MIN") == VEHICLE.thrusters.pwm.min_us
    assert s.get("MOT_PWM_MAX") == VEHICLE.thrusters.pwm.max_us
    assert s.motor_directions() == (1,) * VEHICLE.thrusters.count


def test_every_spec_is_documented_and_consistent() -> None:
    for s in SPECS:
        assert s.description
        assert s.lo <= s.default <= s.hi
        assert s.integer == (s.ptype is ParamType.INT32)
        assert s.check(s.default) is None
    assert P.ParamStore(SPECS, None).spec("SYSID_THISMAV").reboot_required
    assert store().spec("MAX_DEPTH").hi == VEHICLE.autopilot.max_depth_m
    assert store().spec("PILOT_GAIN").lo == 0.1 and store().spec("PILOT_GAIN").hi == 1.0


def test_only_configured_axes_get_gains() -> None:
    cfg = dataclasses.replace(
        VEHICLE.autopilot,
        rac={a: VEHICLE.autopilot.rac[a] for a in ("z", "yaw")},
        pid={"z": VEHICLE.autopilot.pid["z"]},
        npdgb={},
        controller="pid",
    )
    names = {s.name for s in build_param_table(cfg, VEHICLE.thrusters)}
    assert "RAC_Z_GAMMA" in names and "RAC_YAW_LMAX" in names
    assert not any(n.startswith(("RAC_X_", "RAC_ROLL_", "NPD_")) for n in names)
    assert {n for n in names if n.startswith("PID_")} == {"PID_Z_KP", "PID_Z_KI", "PID_Z_KD", "PID_Z_IMAX"}
    s = ParamStore(build_param_table(cfg, VEHICLE.thrusters), None)
    assert s.controller() == "pid"
    with pytest.raises(KeyError):
        s.rac_params("x")


def test_a_default_outside_the_range_widens_it() -> None:
    big = dataclasses.replace(VEHICLE.autopilot.rac["z"], Lambda_max=9000.0)
    cfg = dataclasses.replace(VEHICLE.autopilot, rac={**VEHICLE.autopilot.rac, "z": big})
    spec = {s.name: s for s in build_param_table(cfg, VEHICLE.thrusters)}["RAC_Z_LMAX"]
    assert spec.hi == 9000.0


def test_bad_specs_are_rejected() -> None:
    ok = dict(default=1.0, lo=0.0, hi=2.0, units="", ptype=ParamType.REAL32, description="d", integer=False)
    with pytest.raises(ValueError):
        ParamSpec(name="A_NAME_LONGER_THAN_16", **ok)
    with pytest.raises(ValueError):
        ParamSpec(name="lower", **ok)
    with pytest.raises(ValueError):
        ParamSpec(name="OK", **{**ok, "default": 3.0})
    with pytest.raises(ValueError):
        ParamSpec(name="OK", **{**ok, "integer": True})


def test_param_group() -> None:
    assert param_group("RAC_PITCH_G_FLR") == ("rac", "pitch")
    assert param_group("PID_Z_KP") == ("pid", "z")
    assert param_group("NPD_YAW_SATD") == ("npdgb", "yaw")
    assert param_group("SMC_Z_K") == ("smc", "z")
    assert param_group("ADS_Z_VEL_P") == ("ardusub", "z")
    assert param_group("ADS_PIT_RAT_IMAX") == ("ardusub", "pitch")
    assert param_group("CTRL_TYPE") == ("controller", None)
    assert param_group("TRAJ_SPD_MAX") == ("trajectory", None)
    assert param_group("MAX_DEPTH") == ("pilot", None)
    assert param_group("FS_GCS_TOUT") == ("failsafe", None)
    assert param_group("MOT_3_DIRECTION") == ("motors", None)
    assert param_group("SYSID_THISMAV") == ("system", None)


# --------------------------------------------------------------------------- set


def test_set_accepted_changes_persists_and_queues(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    s = store(path)
    r = s.set("RAC_Z_GAMMA", 300.0)
    assert r.ok and r.persisted and r.value == 300.0 and r.reason == ""
    assert s.get("RAC_Z_GAMMA") == 300.0
    assert s.rac_params("z").Gamma == 300.0
    assert s.take_changes() == [("RAC_Z_GAMMA", 300.0)]
    assert s.take_changes() == []
    assert json.loads(path.read_text())["params"] == {"RAC_Z_GAMMA": 300.0}
    assert leftovers(tmp_path) == []


def test_changes_keep_the_latest_value_per_name() -> None:
    s = store()
    s.set("RAC_Z_GAMMA", 30.0)
    s.set("PID_Z_KP", 10.0)
    s.set("RAC_Z_GAMMA", 40.0)
    assert s.take_changes() == [("PID_Z_KP", 10.0), ("RAC_Z_GAMMA", 40.0)]


def test_setting_the_same_value_queues_nothing(tmp_path: Path) -> None:
    s = store(tmp_path / "p.json")
    r = s.set("RAC_Z_GAMMA", s.get("RAC_Z_GAMMA"))
    assert r.ok
    assert s.take_changes() == []
    assert not (tmp_path / "p.json").exists()


def test_integer_values_are_stored_whole() -> None:
    s = store()
    assert s.set("MOT_3_DIRECTION", -1.0).ok
    assert s.set("CTRL_TYPE", 1).ok
    assert s.controller() == "npdgb"
    assert s.motor_directions() == (1, 1, -1, 1, 1, 1)
    assert s.set("MOT_PWM_MIN", 1200.0).ok and s.get("MOT_PWM_MIN") == 1200.0


def test_baseline_gains_and_controller_choice() -> None:
    s = store()
    assert s.set("SMC_Z_K", 123.0).ok
    assert s.gains("smc", "z") == dataclasses.replace(VEHICLE.autopilot.smc["z"], K=123.0)
    assert s.set("ADS_Z_VEL_P", 4.0).ok
    assert s.gains("ardusub", "z") == dataclasses.replace(VEHICLE.autopilot.ardusub["z"], vel_p=4.0)
    assert s.take_changes() == [("SMC_Z_K", 123.0), ("ADS_Z_VEL_P", 4.0)]
    # the rotations' rate loop is ATC_RAT_<AX>; they have no acceleration stage to tune
    assert "ADS_YAW_RAT_P" in s and "ADS_YAW_ACC_P" not in s
    assert s.gains("ardusub", "yaw") == VEHICLE.autopilot.ardusub["yaw"]
    assert s.set("CTRL_TYPE", 3).ok and s.controller() == "smc"
    assert s.set("CTRL_TYPE", 4).ok and s.controller() == "ardusub"
    assert dict(P.CTRL_TYPE_VALUES)[3] == "SMC" and dict(P.CTRL_TYPE_VALUES)[4] == "ARDUSUB"


def test_a_float32_rounded_bound_is_accepted_and_clamped() -> None:
    s = store()
    f32 = P._f32(3.14)
    assert f32 > 3.14
    r = s.set("TRAJ_YAWR_MAX", f32)
    assert r.ok and s.get("TRAJ_YAWR_MAX") == 3.14


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("NO_SUCH_PARAM", 1.0, "unknown parameter NO_SUCH_PARAM"),
        ("RAC_Z_GAMMA", math.nan, "RAC_Z_GAMMA: nan is not a finite number"),
        ("RAC_Z_GAMMA", math.inf, "RAC_Z_GAMMA: inf is not a finite number"),
        ("RAC_Z_MU", -math.inf, "RAC_Z_MU: -inf is not a finite number"),
        ("RAC_Z_GAMMA", 1e9, "RAC_Z_GAMMA: 1e+09 above max 1e+06"),
        ("RAC_Z_BETA", -0.5, "RAC_Z_BETA: -0.5 below min 0.001"),
        ("PILOT_GAIN", 1.5, "PILOT_GAIN: 1.5 above max 1"),
        ("MAX_DEPTH", 150.0, "MAX_DEPTH: 150 above max 100"),
        ("SYSID_THISMAV", 2.5, "SYSID_THISMAV: 2.5 is not a whole number"),
        ("MOT_PWM_MIN", 1200.5, "MOT_PWM_MIN: 1200.5 is not a whole number"),
        ("SYSID_THISMAV", 255.0, "SYSID_THISMAV: 255 above max 254"),
        ("MOT_1_DIRECTION", 0.0, "MOT_1_DIRECTION: 0 not one of 1, -1"),
        ("CTRL_TYPE", 9.0, f"CTRL_TYPE: 9 not one of {', '.join(str(v) for v, _ in P.CTRL_TYPE_VALUES)}"),
        ("FS_LEAK_ENABLE", 0.5, "FS_LEAK_ENABLE: 0.5 not one of 0, 1, 2"),
        ("MOT_PWM_MIN", 1500.0, "MOT_PWM_MIN: 1500 above max 1450"),
        ("MOT_PWM_MAX", 1000.0, "MOT_PWM_MAX: 1000 below min 1550"),
        ("MOT_PWM_MAX", 2000.0, "MOT_PWM_MAX: 2000 above max 1900"),
        ("RAC_Z_LMIN", 400.0, "RAC_Z_LMIN: 400 above RAC_Z_LMAX 300"),
        ("RAC_YAW_LMAX", 5.0, "RAC_YAW_LMAX: 5 below RAC_YAW_LMIN 8"),
    ],
)
def test_set_refused_leaves_the_store_unchanged(tmp_path: Path, name: str, value: float, reason: str) -> None:
    path = tmp_path / "params.json"
    s = store(path)
    before = s.values()
    r = s.set(name, value)
    assert not r.ok
    assert r.reason == reason
    assert len(r.reason) <= 50
    assert s.values() == before
    assert s.take_changes() == []
    assert not path.exists()
    if name in s:
        assert r.value == before[name]
    else:
        assert math.isnan(r.value)


def test_cross_constraint_uses_current_values() -> None:
    s = store()
    assert not s.set("RAC_Z_LMIN", 350.0).ok
    assert s.set("RAC_Z_LMAX", 400.0).ok
    assert s.set("RAC_Z_LMIN", 350.0).ok
    assert s.set("RAC_Z_LMIN", 400.0).ok  # λ = Λ* is allowed
    assert s.set("MOT_PWM_MIN", 1400.0).ok
    assert s.set("MOT_PWM_MAX", 1600.0).ok


def test_pwm_constraint_is_strict() -> None:
    specs = [
        ParamSpec("MOT_PWM_MIN", 1100, 1000, 2000, "us", ParamType.INT32, "min", True),
        ParamSpec("MOT_PWM_MAX", 1900, 1000, 2000, "us", ParamType.INT32, "max", True),
    ]
    s = ParamStore(specs, None)
    r = s.set("MOT_PWM_MIN", 1900.0)
    assert not r.ok and r.reason == "MOT_PWM_MIN: 1900 at or above MOT_PWM_MAX 1900"
    r = s.set("MOT_PWM_MAX", 1100.0)
    assert not r.ok and r.reason == "MOT_PWM_MAX: 1100 at or below MOT_PWM_MIN 1100"


NUMBERED = [s for s in SPECS if not s.values]


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    index=st.integers(min_value=0, max_value=len(NUMBERED) - 1),
    value=st.floats(allow_nan=True, allow_infinity=True, width=32),
)
def test_set_never_stores_an_invalid_value(index: int, value: float) -> None:
    s = store()
    spec = NUMBERED[index]
    before = s.get(spec.name)
    r = s.set(spec.name, value)
    now = s.get(spec.name)
    assert math.isfinite(now)
    if r.ok:
        assert spec.lo <= now <= spec.hi
        assert not spec.integer or now == int(now)
    else:
        assert now == before and r.reason.startswith(spec.name)


# --------------------------------------------------------------------------- persistence


def test_values_survive_a_new_store(tmp_path: Path) -> None:
    path = tmp_path / "state" / "params.json"  # the directory is created on the first save
    s = store(path)
    assert s.set("RAC_Z_GAMMA", 123.5).ok
    assert s.set("MOT_2_DIRECTION", -1).ok
    assert s.set("CTRL_TYPE", 2).ok
    t = store(path)
    assert t.get("RAC_Z_GAMMA") == 123.5
    assert t.motor_directions()[1] == -1
    assert t.controller() == "pid"
    assert t.take_changes() == []  # loaded values are the starting point, not changes


def test_only_overrides_are_saved(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    s = store(path)
    default = s.get("RAC_Z_GAMMA")
    s.set("RAC_Z_GAMMA", 50.0)
    s.set("PID_Z_KP", 10.0)
    s.set("RAC_Z_GAMMA", default)  # back to the default
    assert json.loads(path.read_text())["params"] == {"PID_Z_KP": 10.0}


def write_doc(path: Path, params: object, version: object = 1) -> None:
    path.write_text(json.dumps({"version": version, "params": params}))


def test_unknown_and_invalid_saved_values_are_ignored(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    path = tmp_path / "params.json"
    write_doc(
        path,
        {
            "RAC_Z_GAMMA": 42.0,
            "GONE_PARAM": 1.0,
            "PILOT_GAIN": 7.0,
            "SYSID_THISMAV": 2.5,
            "RAC_Z_MU": "fast",
            "RAC_Z_BETA": None,
            "MOT_1_DIRECTION": True,
        },
    )
    with caplog.at_level(logging.WARNING, logger="autopilot.gcs.params"):
        s = store(path)
    assert s.get("RAC_Z_GAMMA") == 42.0
    for name in ("PILOT_GAIN", "SYSID_THISMAV", "RAC_Z_MU", "RAC_Z_BETA", "MOT_1_DIRECTION"):
        assert s.get(name) == s.spec(name).default
    text = caplog.text
    assert "GONE_PARAM" in text and "PILOT_GAIN: 7 above max 1" in text and "SYSID_THISMAV" in text


def test_saved_values_breaking_a_rule_fall_back(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "params.json"
    write_doc(path, {"RAC_YAW_LMIN": 30.0, "RAC_Z_GAMMA": 42.0})  # λ 30 > Λ* 20 (default)
    with caplog.at_level(logging.WARNING, logger="autopilot.gcs.params"):
        s = store(path)
    assert s.get("RAC_YAW_LMIN") == 8.0
    assert s.get("RAC_Z_GAMMA") == 42.0
    assert "RAC_YAW_LMIN" in caplog.text


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"{",
        b"not json at all",
        b"\xff\xfe\x00garbage",
        b"[1, 2, 3]",
        b'{"version": 99, "params": {"RAC_Z_GAMMA": 42.0}}',
        b'{"version": 1, "params": [1]}',
        b'{"version": 1}',
    ],
)
def test_corrupt_file_means_defaults(
    tmp_path: Path, content: bytes, caplog: pytest.LogCaptureFixture
) -> None:
    path = tmp_path / "params.json"
    path.write_bytes(content)
    with caplog.at_level(logging.WARNING, logger="autopilot.gcs.params"):
        s = store(path)
    assert s.values() == store().values()
    assert caplog.records
    # The next accepted set replaces the bad file with a good one.
    assert s.set("RAC_Z_GAMMA", 42.0).ok
    assert store(path).get("RAC_Z_GAMMA") == 42.0


def test_truncated_file_means_defaults(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    s = store(path)
    for i, name in enumerate(("RAC_Z_GAMMA", "RAC_YAW_GAMMA", "PID_Z_KP", "TRAJ_SPD_MAX")):
        assert s.set(name, 0.5 + 0.25 * i).ok
    good = path.read_bytes()
    for cut in (1, len(good) // 3, len(good) // 2, len(good) - 3):
        path.write_bytes(good[:cut])
        assert store(path).values() == store().values(), cut


def test_atomic_write_failure_keeps_the_good_file(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    s = store(path)
    assert s.set("RAC_Z_GAMMA", 42.0).ok
    good = path.read_bytes()
    calls = {"n": 0}

    def failing_write(fd: int, data: bytes) -> int:
        calls["n"] += 1
        os.write(fd, bytes(data[: len(data) // 2]))  # half the file lands, then the disk fails
        raise OSError(28, "No space left on device")

    def writer(p: Path, data: bytes) -> None:
        atomic_write_bytes(p, data, write=failing_write)

    s2 = ParamStore(SPECS, path, writer=writer)
    r = s2.set("RAC_Z_GAMMA", 77.0)
    assert calls["n"] == 1
    # The value applies (live tuning goes on) but the caller is told it was not saved.
    assert r.ok and not r.persisted and "No space left" in r.save_error
    assert s2.get("RAC_Z_GAMMA") == 77.0
    assert path.read_bytes() == good
    assert leftovers(tmp_path) == []
    assert store(path).get("RAC_Z_GAMMA") == 42.0


def test_atomic_write_short_write_and_failed_replace(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "f.json"
    path.write_bytes(b"old")
    with pytest.raises(OSError):
        atomic_write_bytes(path, b"new content", write=lambda fd, data: 0)
    assert path.read_bytes() == b"old" and leftovers(tmp_path) == []

    def no_replace(src: str, dst: str) -> None:
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(P.os, "replace", no_replace)
    with pytest.raises(OSError):
        atomic_write_bytes(path, b"new content")
    assert path.read_bytes() == b"old" and leftovers(tmp_path) == []


def test_atomic_write_writes_everything(tmp_path: Path) -> None:
    path = tmp_path / "a" / "b.json"
    data = bytes(range(256)) * 100

    def dribble(fd: int, chunk: bytes) -> int:
        return os.write(fd, bytes(chunk[:1000]))  # partial writes are resumed

    atomic_write_bytes(path, data, write=dribble)
    assert path.read_bytes() == data
    assert leftovers(path.parent) == []


def test_no_persist_path_means_memory_only() -> None:
    s = store(None)
    r = s.set("RAC_Z_GAMMA", 42.0)
    assert r.ok and r.persisted


def test_default_persist_path() -> None:
    p = P.default_persist_path(VEHICLE.autopilot)
    assert p.name == "params.json" and "~" not in str(p)


# --------------------------------------------------------------------------- docs


def test_docs_match_the_table() -> None:
    shipped = load_vehicle("leonard")  # the doc lists the shipped vehicle's defaults
    specs = build_param_table(shipped.autopilot, shipped.thrusters)
    committed = (REPO / "docs" / "parameters.md").read_text(encoding="utf-8")
    assert committed == render_markdown(specs, shipped.name), (
        "docs/parameters.md is stale: python -m autopilot.gcs.params > docs/parameters.md"
    )
    for s in specs:
        assert f"`{s.name}`" in committed


def test_failsafe_values_fit_the_failsafe_module() -> None:
    failsafe = pytest.importorskip("autopilot.gcs.failsafe")
    s = store()
    assert s.set("FS_GCS_ENABLE", 3).ok and s.set("FS_BATT_VOLT", 40.0).ok
    p = failsafe.FailsafeParams(**s.failsafe_kwargs())
    assert p.fs_gcs_enable == 3 and p.fs_batt_volt == 40.0
