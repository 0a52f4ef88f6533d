"""Every bad input gets a clear answer, and fault paths leave the thrusters neutral.

Against one running SITL service (`autopilot sim --serve`, real UDP, real MAVLink framing), each
case sends one bad thing and checks the exact answer: the MAV_RESULT / MAV_MISSION_* code, the
STATUSTEXT that explains it, and that nothing changed. The observed answers are tabled in
docs/bad-inputs.md.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest
from pymavlink.dialects.v10 import common as mav1
from pymavlink.dialects.v20 import common as mav

from autopilot.gcs.params import CTRL_TYPE_VALUES
from autopilot.mission_runner import MissionItem
from tests.gcs_helpers import (
    TIMEOUT_S,
    VEHICLE_COMPONENT,
    VEHICLE_SYSTEM,
    SimService,
    Station,
    servo_pwm,
    start_sim,
    texts_of,
    waypoint,
)

MANUAL, DEPTH_HOLD, AUTO, GUIDED, SURFACE, POSHOLD, ACRO = 19, 2, 3, 4, 9, 16, 1
PWM_MIN_US, PWM_NEUTRAL_US, PWM_MAX_US = 1100, 1500, 1900
MAX_DEPTH_M = 100.0  # leonard autopilot.max_depth_m
GUIDED_MOVED_M = 0.05


@dataclass
class Vehicle:
    sim: SimService
    gcs: Station

    def ensure(self, mode: int, armed: bool) -> None:
        """Disarmed, in ``mode``, then armed if asked (each case starts from a known state)."""
        assert self.gcs.arm(False)[0].result == mav.MAV_RESULT_ACCEPTED
        ack, texts = self.gcs.set_mode(mode)
        assert ack.result == mav.MAV_RESULT_ACCEPTED, texts
        if armed:
            ack, texts = self.gcs.arm()
            assert ack.result == mav.MAV_RESULT_ACCEPTED, texts


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Vehicle]:
    sim = start_sim(tmp_path_factory.mktemp("bad_inputs"))
    gcs = Station(sim.port, 255)
    try:
        gcs.connect()
        gcs.wait_ready()
        # 20 Hz: outputs and depth are watched closely without waiting long
        gcs.set_interval(mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, 50_000)
        gcs.set_interval(mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 50_000)
        yield Vehicle(sim, gcs)
        assert sim.alive(), sim.output()
        gcs.arm(False)
    finally:
        gcs.close()
        code = sim.stop()
    assert code == 0, sim.output()
    assert "Traceback" not in sim.output()


# --------------------------------------------------------------------------- commands


def cmd(
    name: str,
    command: int,
    params: tuple[float, ...],
    result: int,
    text: str | None = None,
    *,
    mode: int = MANUAL,
    armed: bool = False,
    mission: list[MissionItem] | None = None,
) -> Any:
    """One command case: the state it starts from (mission None: as it is, []: cleared), the
    COMMAND_LONG, the MAV_RESULT and the one STATUSTEXT before the ACK (None: no text at all)."""
    return pytest.param(mode, armed, mission, command, params, result, text, id=name)


NO_MISSION: list[MissionItem] = []
A_MISSION = [waypoint(0, 0.5, hold_s=30.0)]
R = mav
COMMAND_CASES = [
    cmd("unknown-command", 31999, (), R.MAV_RESULT_UNSUPPORTED),
    cmd("do-set-home-here-without-origin", R.MAV_CMD_DO_SET_HOME, (1.0,), R.MAV_RESULT_FAILED,
        "Set home: no position source (no origin)"),
    cmd("do-set-home-nowhere", R.MAV_CMD_DO_SET_HOME, (0.0, 0, 0, 0, 0.0, 0.0, 0.0), R.MAV_RESULT_DENIED,
        "DO_SET_HOME: param5/6 give no location"),
    cmd("arm-nan", R.MAV_CMD_COMPONENT_ARM_DISARM, (math.nan,), R.MAV_RESULT_DENIED,
        "COMPONENT_ARM_DISARM: param1 is not a number"),
    cmd("arm-param1-2", R.MAV_CMD_COMPONENT_ARM_DISARM, (2.0,), R.MAV_RESULT_DENIED,
        "COMPONENT_ARM_DISARM: param1 2 not 0 or 1"),
    cmd("mode-unknown-number", R.MAV_CMD_DO_SET_MODE, (1.0, 77.0), R.MAV_RESULT_FAILED,
        "Mode: mode 77 not available"),
    cmd("mode-acro", R.MAV_CMD_DO_SET_MODE, (1.0, ACRO), R.MAV_RESULT_FAILED, "Mode: ACRO not available"),
    cmd("mode-without-custom-flag", R.MAV_CMD_DO_SET_MODE, (0.0, DEPTH_HOLD), R.MAV_RESULT_DENIED,
        "Mode: base mode lacks CUSTOM_MODE_ENABLED"),
    cmd("mode-nan", R.MAV_CMD_DO_SET_MODE, (1.0, math.nan), R.MAV_RESULT_DENIED,
        "DO_SET_MODE: param2 is not a number"),
    cmd("poshold-without-position", R.MAV_CMD_DO_SET_MODE, (1.0, POSHOLD), R.MAV_RESULT_FAILED,
        "POSHOLD needs a position source"),
    cmd("auto-without-mission", R.MAV_CMD_DO_SET_MODE, (1.0, AUTO), R.MAV_RESULT_FAILED,
        "AUTO needs a mission", mission=NO_MISSION),
    cmd("mission-start-without-mission", R.MAV_CMD_MISSION_START, (0.0, 0.0), R.MAV_RESULT_FAILED,
        "AUTO needs a mission", armed=True, mission=NO_MISSION),
    cmd("mission-start-disarmed", R.MAV_CMD_MISSION_START, (0.0, 0.0), R.MAV_RESULT_FAILED,
        "Mission start: arm first", mission=A_MISSION),
    cmd("mission-start-beyond-last", R.MAV_CMD_MISSION_START, (5.0, 0.0), R.MAV_RESULT_DENIED,
        "MISSION_START: param1 5 beyond item 1", armed=True, mission=A_MISSION),
    cmd("motor-test-armed", R.MAV_CMD_DO_MOTOR_TEST, (1.0, 1.0, 1600.0, 1.0), R.MAV_RESULT_DENIED,
        "Motor test: disarm first", armed=True),
    cmd("motor-number-7", R.MAV_CMD_DO_MOTOR_TEST, (7.0, 1.0, 1600.0, 1.0), R.MAV_RESULT_DENIED,
        "DO_MOTOR_TEST: param1 7 not in 1..6"),
    cmd("motor-number-0", R.MAV_CMD_DO_MOTOR_TEST, (0.0, 1.0, 1600.0, 1.0), R.MAV_RESULT_DENIED,
        "DO_MOTOR_TEST: param1 0 not in 1..6"),
    cmd("motor-pwm-2500", R.MAV_CMD_DO_MOTOR_TEST, (1.0, 1.0, 2500.0, 1.0), R.MAV_RESULT_DENIED,
        "DO_MOTOR_TEST: param3 2500 us not in 1100..1900"),
    cmd("motor-percent-nan", R.MAV_CMD_DO_MOTOR_TEST, (1.0, 0.0, math.nan, 1.0), R.MAV_RESULT_DENIED,
        "DO_MOTOR_TEST: param3 is not a number"),
    cmd("motor-timeout-60", R.MAV_CMD_DO_MOTOR_TEST, (1.0, 1.0, 1600.0, 60.0), R.MAV_RESULT_DENIED,
        "DO_MOTOR_TEST: param4 60 s not in 0..10"),
    cmd("thruster-check-armed", R.MAV_CMD_USER_1, (0.0, 0.0, 0.0), R.MAV_RESULT_TEMPORARILY_REJECTED,
        "Thruster check: disarm first", armed=True),
    cmd("thruster-check-pwm-1550", R.MAV_CMD_USER_1, (1550.0,), R.MAV_RESULT_DENIED,
        "Thruster check: param1 1550 us too near neutral"),
    cmd("thruster-check-pwm-2000", R.MAV_CMD_USER_1, (2000.0,), R.MAV_RESULT_DENIED,
        "Thruster check: param1 2000 us not in 1100..1900"),
    cmd("thruster-check-pwm-inf", R.MAV_CMD_USER_1, (math.inf,), R.MAV_RESULT_DENIED,
        "USER_1: param1 is not a number"),
    cmd("thruster-check-spin-1", R.MAV_CMD_USER_1, (0.0, 1.0), R.MAV_RESULT_DENIED,
        "Thruster check: param2 1 s not in 3..10"),
    cmd("thruster-check-apply-2", R.MAV_CMD_USER_1, (0.0, 0.0, 2.0), R.MAV_RESULT_DENIED,
        "USER_1: param3 2 not in 0..1"),
    cmd("calibration-armed", R.MAV_CMD_PREFLIGHT_CALIBRATION, (0.0, 0.0, 1.0),
        R.MAV_RESULT_TEMPORARILY_REJECTED, "Calibration: disarm first", armed=True),
    cmd("calibration-gyro", R.MAV_CMD_PREFLIGHT_CALIBRATION, (1.0,), R.MAV_RESULT_UNSUPPORTED,
        "Calibration: pressure (p3 1) or accel (p5 4)"),
    cmd("calibration-nan", R.MAV_CMD_PREFLIGHT_CALIBRATION, (0.0, 0.0, math.nan), R.MAV_RESULT_DENIED,
        "PREFLIGHT_CALIBRATION: param3 is not a number"),
    cmd("condition-yaw-in-manual", R.MAV_CMD_CONDITION_YAW, (90.0, 0.0, 0.0, 0.0), R.MAV_RESULT_DENIED,
        "CONDITION_YAW: needs GUIDED or AUTO"),
    cmd("condition-yaw-in-auto", R.MAV_CMD_CONDITION_YAW, (90.0, 0.0, 0.0, 0.0), R.MAV_RESULT_DENIED,
        "CONDITION_YAW: only when flying in GUIDED", mode=AUTO, armed=True, mission=A_MISSION),
    cmd("reposition-150m", R.MAV_CMD_DO_REPOSITION, (-1.0, 0.0, 0.0, math.nan, 0.0, 0.0, -150.0),
        R.MAV_RESULT_DENIED, "DO_REPOSITION: depth 150.0 m outside 0..100", mode=GUIDED, armed=True),
    cmd("reposition-above-surface", R.MAV_CMD_DO_REPOSITION, (-1.0, 0.0, 0.0, math.nan, 0.0, 0.0, 2.0),
        R.MAV_RESULT_DENIED, "DO_REPOSITION: altitude above the surface", mode=GUIDED, armed=True),
    cmd("heartbeat-interval", R.MAV_CMD_SET_MESSAGE_INTERVAL, (R.MAVLINK_MSG_ID_HEARTBEAT, 100_000.0),
        R.MAV_RESULT_DENIED),
    cmd("request-unknown-message", R.MAV_CMD_REQUEST_MESSAGE, (9999.0,), R.MAV_RESULT_UNSUPPORTED),
]  # fmt: skip


@pytest.mark.parametrize(("mode", "armed", "mission", "command", "params", "result", "text"), COMMAND_CASES)
def test_bad_command(
    vehicle: Vehicle,
    mode: int,
    armed: bool,
    mission: list[MissionItem] | None,
    command: int,
    params: tuple[float, ...],
    result: int,
    text: str | None,
) -> None:
    gcs = vehicle.gcs
    if mission == []:
        assert gcs.clear_mission().type == mav.MAV_MISSION_ACCEPTED
    elif mission is not None:
        assert gcs.upload(mission)[0].type == mav.MAV_MISSION_ACCEPTED
    vehicle.ensure(mode, armed)
    try:
        ack, texts = gcs.command(command, *params)
        assert ack.result == result
        assert texts == ([] if text is None else [text])
        hb = gcs.request(mav.MAVLINK_MSG_ID_HEARTBEAT, "HEARTBEAT")
        assert hb.custom_mode == mode  # a refused command changes nothing
        assert bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED) == armed
    finally:
        vehicle.ensure(MANUAL, False)


# --------------------------------------------------------------------------- PARAM_SET


def _lmin_above_lmax(gcs: Station) -> tuple[float, str]:
    lmax = gcs.param_read("RAC_Z_LMAX").param_value
    return lmax + 1.0, f"RAC_Z_LMIN: {lmax + 1.0:g} above RAC_Z_LMAX {lmax:g}"


def _lmax_below_lmin(gcs: Station) -> tuple[float, str]:
    lmin = gcs.param_read("RAC_Z_LMIN").param_value
    return lmin / 2, f"RAC_Z_LMAX: {lmin / 2:g} below RAC_Z_LMIN {lmin:g}"


PARAM_CASES = [
    pytest.param("RAC_Z_GAMMA", math.nan, "RAC_Z_GAMMA: nan is not a finite number", id="nan"),
    pytest.param("RAC_Z_GAMMA", math.inf, "RAC_Z_GAMMA: inf is not a finite number", id="inf"),
    pytest.param("RAC_Z_GAMMA", -math.inf, "RAC_Z_GAMMA: -inf is not a finite number", id="minus-inf"),
    pytest.param("RAC_Z_GAMMA", 2e6, "RAC_Z_GAMMA: 2e+06 above max 1e+06", id="above-max"),
    pytest.param("RAC_Z_GAMMA", -1.0, "RAC_Z_GAMMA: -1 below min 0", id="below-min"),
    pytest.param("MOT_PWM_MIN", 1234.5, "MOT_PWM_MIN: 1234.5 is not a whole number", id="integer-not-whole"),
    pytest.param("MOT_PWM_MIN", 1000.0, "MOT_PWM_MIN: 1000 below min 1100", id="pwm-below-min"),
    pytest.param("FS_GCS_ENABLE", 1.5, "FS_GCS_ENABLE: 1.5 not one of 0, 1, 2, 3, 4", id="enum-not-listed"),
    pytest.param(
        "CTRL_TYPE",
        9.0,
        f"CTRL_TYPE: 9 not one of {', '.join(str(v) for v, _ in CTRL_TYPE_VALUES)}",
        id="controller-9",
    ),
    pytest.param("RAC_Z_LMIN", _lmin_above_lmax, None, id="lmin-above-lmax"),
    pytest.param("RAC_Z_LMAX", _lmax_below_lmin, None, id="lmax-below-lmin"),
]


@pytest.mark.parametrize(("name", "value", "reason"), PARAM_CASES)
def test_bad_param_set(vehicle: Vehicle, name: str, value: Any, reason: str | None) -> None:
    gcs = vehicle.gcs
    if callable(value):
        value, reason = value(gcs)
    old = gcs.param_read(name).param_value
    gcs.param_set_send(name, value)
    got = gcs.fence()
    answers = [m for m in got if m.get_type() == "PARAM_VALUE" and m.param_id == name]
    assert [m.param_value for m in answers] == [old]  # the old value, once
    assert texts_of(got) == [reason]
    assert gcs.param_read(name).param_value == old


def test_unknown_param_gets_a_statustext_and_no_param_value(vehicle: Vehicle) -> None:
    gcs = vehicle.gcs
    gcs.param_set_send("NO_SUCH_PARAM", 1.0)
    got = gcs.fence()
    assert [m.param_id for m in got if m.get_type() == "PARAM_VALUE"] == ["SYSID_THISMAV"]  # the fence only
    assert texts_of(got) == ["unknown parameter NO_SUCH_PARAM"]
    gcs.mav.param_request_read_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, b"NO_SUCH_PARAM", -1)
    got = gcs.fence()
    assert texts_of(got) == ["unknown parameter NO_SUCH_PARAM"]
    gcs.mav.param_request_read_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, b"", 9999)
    assert texts_of(gcs.fence()) == ["unknown parameter index 9999"]


# --------------------------------------------------------------------------- mission upload

GOOD_MISSION = [waypoint(0, 0.5, hold_s=2.0), waypoint(1, 1.0, hold_s=2.0, yaw_deg=90.0)]
LOCAL = mav.MAV_FRAME_LOCAL_NED
NAV_WP = mav.MAV_CMD_NAV_WAYPOINT

MISSION_CASES = [
    pytest.param(
        [waypoint(0, 150.0)],
        mav.MAV_MISSION_INVALID_PARAM7,
        "Mission: item 1: depth 150.00 m beyond max 100 m",
        id="deeper-than-max-depth",
    ),
    pytest.param(
        [waypoint(0, -1.0)],
        mav.MAV_MISSION_INVALID_PARAM7,
        "Mission: item 1: depth -1.00 m is above the surfac",  # STATUSTEXT holds 50 characters
        id="above-the-surface",
    ),
    pytest.param(
        [waypoint(0, math.nan)],
        mav.MAV_MISSION_INVALID_PARAM7,
        "Mission: item 1: z must be finite",
        id="depth-nan",
    ),
    pytest.param(
        [MissionItem(0, LOCAL, NAV_WP, param1=math.nan, z=0.5)],
        mav.MAV_MISSION_INVALID_PARAM1,
        "Mission: item 1: param1=nan, expected non-negative",
        id="hold-nan",
    ),
    pytest.param(
        [MissionItem(0, LOCAL, NAV_WP, param2=math.inf, z=0.5)],
        mav.MAV_MISSION_INVALID_PARAM2,
        "Mission: item 1: param2=inf, expected finite (non-",
        id="radius-inf",
    ),
    pytest.param(
        [MissionItem(0, LOCAL, mav.MAV_CMD_NAV_TAKEOFF, z=0.5)],
        mav.MAV_MISSION_UNSUPPORTED,
        "Mission: item 1: command 22 not supported",
        id="nav-takeoff",
    ),
    pytest.param(
        [MissionItem(0, mav.MAV_FRAME_BODY_FRD, NAV_WP, z=0.5)],
        mav.MAV_MISSION_UNSUPPORTED_FRAME,
        "Mission: item 1: frame 12 not supported",
        id="frame-body-frd",
    ),
    pytest.param(
        [
            waypoint(0, 0.5),
            MissionItem(1, mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_JUMP, param1=5.0, param2=1.0),
        ],
        mav.MAV_MISSION_INVALID_PARAM1,
        "Mission: item 2: param1=6, expected a seq in [1, 3",
        id="do-jump-to-missing-item",
    ),
    pytest.param(
        [MissionItem(0, LOCAL, NAV_WP, x=10_000, z=0.5)],
        mav.MAV_MISSION_INVALID_PARAM5_X,
        "Mission: item 1: x given but no position source",
        id="local-x-without-position",
    ),
]


@pytest.mark.parametrize(("items", "result", "text"), MISSION_CASES)
def test_bad_mission_upload(vehicle: Vehicle, items: list[MissionItem], result: int, text: str) -> None:
    gcs = vehicle.gcs
    ack, _ = gcs.upload(GOOD_MISSION)
    assert ack.type == mav.MAV_MISSION_ACCEPTED
    ack, texts = gcs.upload(items)
    assert ack.type == result
    assert texts == [text]  # STATUSTEXT holds 50 characters: some reasons are cut
    downloaded = gcs.download()
    assert [(i.command, round(i.z, 3)) for i in downloaded] == [(NAV_WP, 0.5), (NAV_WP, 1.0)]


def test_max_depth_parameter_bounds_the_next_upload(vehicle: Vehicle) -> None:
    gcs = vehicle.gcs
    assert gcs.param_set("MAX_DEPTH", 10.0).param_value == pytest.approx(10.0)
    try:
        ack, texts = gcs.upload([waypoint(0, 50.0)])
        assert ack.type == mav.MAV_MISSION_INVALID_PARAM7
        assert texts == ["Mission: item 1: depth 50.00 m beyond max 10 m"]  # wire seq: home is 0
    finally:
        assert gcs.param_set("MAX_DEPTH", MAX_DEPTH_M).param_value == pytest.approx(MAX_DEPTH_M)
    assert gcs.upload([waypoint(0, 50.0)])[0].type == mav.MAV_MISSION_ACCEPTED


# --------------------------------------------------------------------------- malformed bytes


def _frame(msg: Any, mavlink: Any = mav) -> bytes:
    return bytes(msg.pack(mavlink.MAVLink(None, srcSystem=253, srcComponent=190)))


def _read_request(name: bytes, mavlink: Any = mav) -> Any:
    return mavlink.MAVLink_param_request_read_message(VEHICLE_SYSTEM, VEHICLE_COMPONENT, name, -1)


DECOY = b"FS_GCS_TOUT"  # what a bad frame asks for: answered only if the frame was taken
GOOD = _frame(_read_request(b"SYSID_THISMAV"))
BAD_CRC = bytearray(_frame(_read_request(DECOY)))
BAD_CRC[-1] ^= 0xFF
OWN_ID = bytes(_read_request(DECOY).pack(mav.MAVLink(None, srcSystem=VEHICLE_SYSTEM, srcComponent=1)))

MALFORMED_CASES = [
    pytest.param(bytes(range(256)) * 4, False, id="garbage"),
    pytest.param(bytes(BAD_CRC), False, id="bad-crc"),
    pytest.param(_frame(_read_request(DECOY))[:9], False, id="truncated"),
    pytest.param(b"\xfd" * 300, False, id="frame-starts-only"),
    pytest.param(b"\xfd\xff" + b"\x00" * 8, False, id="length-255-header"),
    pytest.param(b"", False, id="empty-datagram"),
    pytest.param(b"\x00" * 60_000, False, id="60k-zeros"),
    pytest.param(OWN_ID, False, id="our-own-system-id"),
    pytest.param(_frame(_read_request(DECOY, mav1), mav1), True, id="mavlink1-frame"),
]


@pytest.mark.parametrize(("data", "answered"), MALFORMED_CASES)
def test_malformed_bytes(vehicle: Vehicle, data: bytes, answered: bool) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        raw.bind(("127.0.0.1", 0))
        raw.settimeout(TIMEOUT_S)
        raw.sendto(data, ("127.0.0.1", vehicle.sim.port))
        raw.sendto(GOOD, ("127.0.0.1", vehicle.sim.port))
        names: list[str] = []
        parser = mav.MAVLink(None)
        parser.robust_parsing = True
        while "SYSID_THISMAV" not in names:
            datagram, _ = raw.recvfrom(65_536)  # socket.timeout fails the test
            for m in parser.parse_buffer(datagram) or []:
                if m.get_type() == "PARAM_VALUE":
                    names.append(m.param_id)
    assert ("FS_GCS_TOUT" in names) == answered
    assert vehicle.sim.alive()
    assert vehicle.gcs.fence()[-1].param_value == 1.0


# --------------------------------------------------------------------------- guided targets

IGNORE_ALL_BUT_Z_YAW = (
    mav.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)

GLOBAL_REL = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def guided(
    name: str,
    frame: int,
    depth_m: float,
    text: str,
    *,
    yaw_rad: float = 0.0,
    mode: int = GUIDED,
    armed: bool = True,
) -> Any:
    """One guided-target case: LOCAL_NED-family frames go in SET_POSITION_TARGET_LOCAL_NED (z =
    depth), global frames in SET_POSITION_TARGET_GLOBAL_INT (alt = −depth)."""
    return pytest.param(mode, armed, frame, depth_m, yaw_rad, text, id=name)


GUIDED_CASES = [
    guided("not-in-guided", LOCAL, 0.5, "SET_POSITION_TARGET_LOCAL_NED: not in GUIDED", mode=MANUAL),
    guided("guided-disarmed", LOCAL, 0.5, "Guided target refused: vehicle not flying", armed=False),
    guided("depth-nan", LOCAL, math.nan, "Guided depth nan m outside 0..100"),
    guided("depth-150m", LOCAL, 150.0, "Guided depth 150.0 m outside 0..100"),
    guided("above-surface", LOCAL, -1.0, "Guided depth -1.0 m outside 0..100"),
    guided("yaw-inf", LOCAL, 0.5, "Guided yaw not finite or beyond 2 pi", yaw_rad=math.inf),
    guided("yaw-nan", LOCAL, 0.5, "Guided yaw not finite or beyond 2 pi", yaw_rad=math.nan),
    guided("body-offset-frame", mav.MAV_FRAME_BODY_OFFSET_NED, 0.5, "Guided target: frame 9 not supported"),
    guided("global-150m", GLOBAL_REL, 150.0, "Guided depth 150.0 m outside 0..100"),
    guided("global-terrain-frame", mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 0.5,
           "Guided target: frame 11 not supported"),
]  # fmt: skip


def _send_target(gcs: Station, frame: int, depth_m: float, yaw_rad: float) -> None:
    if frame in (GLOBAL_REL, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT):
        gcs.mav.set_position_target_global_int_send(
            0, VEHICLE_SYSTEM, VEHICLE_COMPONENT, frame, IGNORE_ALL_BUT_Z_YAW,
            0, 0, -depth_m, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_rad, 0.0,
        )  # fmt: skip
        return
    gcs.mav.set_position_target_local_ned_send(
        0, VEHICLE_SYSTEM, VEHICLE_COMPONENT, frame, IGNORE_ALL_BUT_Z_YAW,
        0.0, 0.0, depth_m, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_rad, 0.0,
    )  # fmt: skip


def _depths_over(gcs: Station, vehicle_s: float) -> list[float]:
    """Depths (LOCAL_POSITION_NED z) over the next ``vehicle_s`` of vehicle time."""
    first = gcs.wait_for("LOCAL_POSITION_NED")
    got = gcs.collect("LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= first.time_boot_ms + 1000 * vehicle_s)
    return [first.z] + [m.z for m in got if m.get_type() == "LOCAL_POSITION_NED"]


@pytest.mark.parametrize(("mode", "armed", "frame", "depth_m", "yaw_rad", "text"), GUIDED_CASES)
def test_bad_guided_target(
    vehicle: Vehicle, mode: int, armed: bool, frame: int, depth_m: float, yaw_rad: float, text: str
) -> None:
    gcs = vehicle.gcs
    vehicle.ensure(mode, armed)
    try:
        start_m = gcs.wait_for("LOCAL_POSITION_NED").z
        _send_target(gcs, frame, depth_m, yaw_rad)
        assert texts_of(gcs.fence()) == [text]
        # not applied: over 4 s of vehicle time an accepted 0.5 m target moves the vehicle by more
        # than this (test_good_guided_target_moves_the_vehicle)
        assert max(abs(z - start_m) for z in _depths_over(gcs, 4.0)) < GUIDED_MOVED_M
    finally:
        vehicle.ensure(MANUAL, False)


def test_good_guided_target_moves_the_vehicle(vehicle: Vehicle) -> None:
    """The control case of the one above: the same check sees an accepted target."""
    gcs = vehicle.gcs
    vehicle.ensure(GUIDED, True)
    try:
        start_m = gcs.wait_for("LOCAL_POSITION_NED").z
        _send_target(gcs, LOCAL, 0.5, 0.0)
        assert texts_of(gcs.fence()) == []
        assert max(abs(z - start_m) for z in _depths_over(gcs, 4.0)) > GUIDED_MOVED_M
    finally:
        vehicle.ensure(MANUAL, False)


# --------------------------------------------------------------------------- pilot input

MANUAL_CONTROL_CASES = [
    pytest.param((5000, 0, -7, 0), False, id="x5000-z-7"),
    pytest.param((-32768, 32767, 32767, -32768), False, id="int16-extremes"),
    pytest.param((5000, -3000, -7, 9999), False, id="all-out-of-range"),
    pytest.param((0x7FFF, 0x7FFF, 0x7FFF, 0x7FFF), True, id="all-unused-0x7fff"),
]


@pytest.mark.parametrize(("sticks", "neutral"), MANUAL_CONTROL_CASES)
def test_out_of_range_pilot_input(vehicle: Vehicle, sticks: tuple[int, int, int, int], neutral: bool) -> None:
    gcs = vehicle.gcs
    vehicle.ensure(MANUAL, True)
    try:
        start_ms = gcs.wait_for("SERVO_OUTPUT_RAW").time_usec // 1000
        now_ms, pwm = start_ms, []
        while now_ms < start_ms + 2000:  # 2 s of vehicle time with the sticks held
            gcs.mav.manual_control_send(VEHICLE_SYSTEM, *sticks, 0)
            msg = gcs.wait_for("SERVO_OUTPUT_RAW")
            now_ms, pwm = msg.time_usec // 1000, servo_pwm(msg)
            assert all(PWM_MIN_US <= p <= PWM_MAX_US for p in pwm), pwm
        if neutral:
            assert pwm == [PWM_NEUTRAL_US] * 6
        else:
            assert any(abs(p - PWM_NEUTRAL_US) > 100 for p in pwm), pwm  # clamped, not ignored
        gcs.arm(False)
        assert_neutral_after_disarm(gcs)
    finally:
        vehicle.ensure(MANUAL, False)


def assert_neutral_after_disarm(gcs: Station) -> None:
    """Every output at neutral within 2 s of the disarm, and it stays there."""
    gcs.wait_for("SERVO_OUTPUT_RAW", lambda m: servo_pwm(m) == [PWM_NEUTRAL_US] * 6, timeout_s=2.0)
    for _ in range(5):
        assert servo_pwm(gcs.wait_for("SERVO_OUTPUT_RAW")) == [PWM_NEUTRAL_US] * 6


# --------------------------------------------------------------------------- the GCS failsafe


def test_gcs_heartbeat_loss_surfaces_then_disarm_is_neutral(vehicle: Vehicle) -> None:
    gcs = vehicle.gcs
    old = {n: gcs.param_read(n).param_value for n in ("FS_GCS_TOUT", "FS_GCS_ENABLE")}
    try:
        assert gcs.param_set("FS_GCS_TOUT", 1.0).param_value == 1.0
        assert gcs.param_set("FS_GCS_ENABLE", 4.0).param_value == 4.0  # surface (ArduSub's 4)
        vehicle.ensure(DEPTH_HOLD, True)
        gcs.heartbeats = False
        got = gcs.collect("HEARTBEAT", lambda m: m.custom_mode == SURFACE, timeout_s=TIMEOUT_S)
        assert texts_of(got) == ["Failsafe: GCS heartbeat lost"]
        hb = got[-1]
        assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.system_status == mav.MAV_STATE_CRITICAL
        gcs.heartbeats = True
        got = gcs.collect("STATUSTEXT", lambda m: m.text.startswith("Failsafe cleared"))
        ack, _ = gcs.arm(False)
        assert ack.result == mav.MAV_RESULT_ACCEPTED
        assert_neutral_after_disarm(gcs)
        hb = gcs.wait_for("HEARTBEAT")
        assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        gcs.heartbeats = True
        for name, value in old.items():
            gcs.param_set(name, value)
        vehicle.ensure(MANUAL, False)
