"""The command protocol, in memory: every command's ACK, parameters checked, retransmissions."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.arming import PrearmInputs
from autopilot.gcs.base import Send
from autopilot.gcs.commands import (
    DEFAULT_CAPABILITIES,
    REPEAT_WINDOW_S,
    CommandHandler,
    InMemoryVehicle,
    MotorTest,
    RepositionTarget,
    SpeedKind,
    YawTarget,
    autopilot_version_message,
    package_version,
    vehicle_capabilities,
    version_number,
)
from autopilot.gcs.modes import MavResult, Mode

GCS = (255, 190)
NAN = float("nan")
SYS, COMP = 1, 1
REPO = mavlink.MAV_CMD_DO_REPOSITION
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def long(command: int, *params: float, target: tuple[int, int] = (SYS, COMP), confirmation: int = 0):
    p = [*params, *([0.0] * (7 - len(params)))]
    return mavlink.MAVLink_command_long_message(target[0], target[1], command, confirmation, *p)


def cint(command: int, frame: int, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0):
    return mavlink.MAVLink_command_int_message(SYS, COMP, frame, command, 0, 0, p1, p2, p3, p4, x, y, z)


@pytest.fixture
def vehicle() -> InMemoryVehicle:
    return InMemoryVehicle()


@pytest.fixture
def handler(vehicle: InMemoryVehicle) -> CommandHandler:
    return CommandHandler(system_id=SYS, component_id=COMP, vehicle=vehicle, version="0.1.0")


_codec = mavlink.MAVLink(None, srcSystem=SYS, srcComponent=COMP)


def answer(
    handler: CommandHandler, msg, now_s: float = 0.0
) -> tuple[int, list[Send], list[Send], list[Send]]:
    """(result, STATUSTEXTs before the ACK, the ACKs, messages after), checking the ACK's form."""
    sends = handler.handle(msg, GCS, now_s)
    for s in sends:  # every answer survives real MAVLink 2 framing
        assert _codec.parse_buffer(s.msg.pack(_codec)) is not None
    acks = [i for i, s in enumerate(sends) if s.msg.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1, [s.msg for s in sends]
    i = acks[0]
    ack = sends[i]
    assert ack.to == GCS
    assert (ack.msg.target_system, ack.msg.target_component) == GCS
    expected_cmd = 11 if msg.get_type() == "SET_MODE" else msg.command
    assert ack.msg.command == expected_cmd
    before, after = sends[:i], sends[i + 1 :]
    assert all(s.msg.get_type() == "STATUSTEXT" and s.to is None for s in before)
    return ack.msg.result, before, sends[i : i + 1], after


def texts(sends: list[Send]) -> list[str]:
    return [s.msg.text for s in sends]


# --------------------------------------------------------------------------- addressing


@pytest.mark.parametrize(
    "msg",
    [
        long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(2, 1)),
        long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(1, 5)),
        mavlink.MAVLink_command_int_message(2, 1, REL, REPO, 0, 0, 0, 0, 0, 0, 0, 0, 0),
        mavlink.MAVLink_set_mode_message(7, 1, 19),
        mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
    ],
    ids=["other-system", "other-component", "int-other-system", "set-mode-other", "heartbeat"],
)
def test_not_for_us_gives_nothing(handler: CommandHandler, vehicle: InMemoryVehicle, msg) -> None:
    assert handler.handle(msg, GCS, 0.0) == []
    assert vehicle.calls == []


def test_broadcast_is_for_us(handler: CommandHandler) -> None:
    result, *_ = answer(handler, long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, target=(0, 0)))
    assert result == MavResult.ACCEPTED


@pytest.mark.parametrize("command", [179, 519, 243, 31000, 42424])
def test_unknown_commands_unsupported_silently(handler: CommandHandler, command: int) -> None:
    result, before, _, after = answer(handler, long(command, 1, 2, 3))
    assert result == MavResult.UNSUPPORTED and before == [] and after == []


# --------------------------------------------------------------------------- arming

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def test_arm_and_disarm(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    assert answer(handler, long(ARM, 1))[0] == MavResult.ACCEPTED
    assert vehicle.armed and vehicle.calls == [("arm", False)]
    assert answer(handler, long(ARM, 1))[0] == MavResult.ACCEPTED  # already armed
    assert answer(handler, long(ARM, 0))[0] == MavResult.ACCEPTED
    assert not vehicle.armed


def test_prearm_failures_each_a_statustext(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.prearm = replace(vehicle.prearm_inputs(), leak=True, depth_calibrated=False)
    result, before, _, _ = answer(handler, long(ARM, 1))
    assert result == MavResult.FAILED
    assert texts(before) == ["PreArm: depth not calibrated", "PreArm: leak detected"]
    assert not vehicle.armed and vehicle.calls == []


def test_force_arm_skips_checks(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.prearm = replace(vehicle.prearm_inputs(), leak=True)
    result, before, _, _ = answer(handler, long(ARM, 1, 21196))
    assert result == MavResult.ACCEPTED and before == []
    assert vehicle.calls == [("arm", True)]


def test_force_arm_denied_without_firmware_link(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.link_alive = False
    result, before, _, _ = answer(handler, long(ARM, 1, 21196))
    assert result == MavResult.DENIED
    assert texts(before) == ["Arm: firmware link lost, cannot drive thrusters"]


def test_disarm_always_accepted(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.armed, vehicle.link_alive = True, False
    vehicle.prearm = replace(vehicle.prearm_inputs(), leak=True)
    assert answer(handler, long(ARM, 0))[0] == MavResult.ACCEPTED
    assert answer(handler, long(ARM, 0, 21196))[0] == MavResult.ACCEPTED
    assert not vehicle.armed


@pytest.mark.parametrize("p1", [NAN, 2.0, 0.5, -1.0, math.inf])
def test_arm_bad_param1_denied(handler: CommandHandler, vehicle: InMemoryVehicle, p1: float) -> None:
    result, before, _, _ = answer(handler, long(ARM, p1))
    assert result == MavResult.DENIED
    assert len(before) == 1 and "param1" in before[0].msg.text
    assert vehicle.calls == []


# --------------------------------------------------------------------------- modes

SET_MODE_CMD = mavlink.MAV_CMD_DO_SET_MODE


@pytest.mark.parametrize("mode", list(Mode), ids=lambda m: m.name)
def test_do_set_mode_every_mode(handler: CommandHandler, vehicle: InMemoryVehicle, mode: Mode) -> None:
    vehicle.position_valid, vehicle.mission_count = True, 2
    result, before, _, _ = answer(handler, long(SET_MODE_CMD, 1, mode.value))
    assert result == MavResult.ACCEPTED and before == []
    assert vehicle.current_mode == mode


@pytest.mark.parametrize(
    ("params", "result", "text"),
    [
        ((1, Mode.POSHOLD), MavResult.FAILED, "POSHOLD needs a position source"),
        ((1, Mode.AUTO), MavResult.FAILED, "AUTO needs a mission"),
        ((1, 1), MavResult.FAILED, "Mode: ACRO not available"),
        ((1, 55), MavResult.FAILED, "Mode: mode 55 not available"),
        ((0, Mode.STABILIZE), MavResult.DENIED, "Mode: base mode lacks CUSTOM_MODE_ENABLED"),
        ((1, NAN), MavResult.DENIED, "DO_SET_MODE: param2 is not a number"),
        ((1, 2.5), MavResult.DENIED, "DO_SET_MODE: param2 2.5 not in 0..4294967295"),
        ((NAN, 2), MavResult.DENIED, "DO_SET_MODE: param1 is not a number"),
    ],
)
def test_do_set_mode_refused(
    handler: CommandHandler, vehicle: InMemoryVehicle, params: tuple, result: MavResult, text: str
) -> None:
    got, before, _, _ = answer(handler, long(SET_MODE_CMD, *params))
    assert got == result and texts(before) == [text]
    assert vehicle.current_mode == Mode.MANUAL


def test_set_mode_message_acked_with_command_11(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    result, *_ = answer(handler, mavlink.MAVLink_set_mode_message(SYS, 1 | 128, Mode.DEPTH_HOLD))
    assert result == MavResult.ACCEPTED and vehicle.current_mode == Mode.DEPTH_HOLD
    vehicle.depth_valid = False
    result, before, _, _ = answer(handler, mavlink.MAVLink_set_mode_message(0, 1, Mode.GUIDED))
    assert result == MavResult.FAILED and texts(before) == ["GUIDED needs a depth sensor"]
    result, before, _, _ = answer(handler, mavlink.MAVLink_set_mode_message(SYS, 0, Mode.MANUAL))
    assert result == MavResult.DENIED


def test_same_mode_is_accepted_without_a_switch(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.depth_valid = False
    vehicle.current_mode = Mode.DEPTH_HOLD
    assert answer(handler, long(SET_MODE_CMD, 1, Mode.DEPTH_HOLD))[0] == MavResult.ACCEPTED
    assert vehicle.calls == []


@pytest.mark.parametrize("command", [mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_NAV_LAND])
def test_rtl_and_land_mean_surface(handler: CommandHandler, vehicle: InMemoryVehicle, command: int) -> None:
    vehicle.depth_valid = vehicle.attitude_valid = False  # SURFACE needs nothing
    assert answer(handler, long(command))[0] == MavResult.ACCEPTED
    assert vehicle.current_mode == Mode.SURFACE


def test_loiter_unlimited_means_poshold_and_needs_a_position(
    handler: CommandHandler, vehicle: InMemoryVehicle
) -> None:
    vehicle.position_valid = False
    result, before, _, _ = answer(handler, long(mavlink.MAV_CMD_NAV_LOITER_UNLIM))
    assert result == MavResult.FAILED and texts(before) == ["POSHOLD needs a position source"]
    vehicle.position_valid = True
    assert answer(handler, long(mavlink.MAV_CMD_NAV_LOITER_UNLIM))[0] == MavResult.ACCEPTED
    assert vehicle.current_mode == Mode.POSHOLD


def test_flight_termination_disarms_at_once(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    term = mavlink.MAV_CMD_DO_FLIGHTTERMINATION
    vehicle.armed, vehicle.current_mode = True, Mode.AUTO
    for p1 in (0.0, NAN):  # not a termination: refused, still armed
        result, before, _, _ = answer(handler, long(term, p1))
        assert result in (MavResult.FAILED, MavResult.DENIED) and vehicle.armed and len(before) == 1
    result, before, _, _ = answer(handler, long(term, 1.0))
    assert result == MavResult.ACCEPTED and not vehicle.armed
    assert texts(before) == ["Flight termination: disarmed"]


REBOOT = mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN


def test_reboot_restarts_the_autopilot_only_when_disarmed(
    handler: CommandHandler, vehicle: InMemoryVehicle
) -> None:
    vehicle.armed = True
    result, before, _, _ = answer(handler, long(REBOOT, 1))
    assert result == MavResult.FAILED and texts(before) == ["Reboot: disarm first"]
    assert vehicle.calls == []
    vehicle.armed = False
    assert answer(handler, long(REBOOT, 1), now_s=10.0)[0] == MavResult.ACCEPTED
    assert vehicle.calls == [("request_restart", None)]
    vehicle.result = MavResult.UNSUPPORTED  # a program that cannot restart itself says so
    assert answer(handler, long(REBOOT, 1), now_s=20.0)[0] == MavResult.UNSUPPORTED


@pytest.mark.parametrize(
    ("params", "result", "text"),
    [
        ((0, 0), MavResult.ACCEPTED, None),  # "do nothing" for both
        ((2,), MavResult.UNSUPPORTED, "Reboot: no shutdown; stop the topside service"),
        ((3,), MavResult.UNSUPPORTED, "Reboot: no bootloader on a topside autopilot"),
        ((4,), MavResult.UNSUPPORTED, "Reboot: param1 4, expected 1 (restart)"),
        ((0, 1), MavResult.UNSUPPORTED, "Reboot: no onboard computer of ours to restart"),
        ((1, 1), MavResult.UNSUPPORTED, "Reboot: no onboard computer of ours to restart"),
        ((NAN,), MavResult.DENIED, "PREFLIGHT_REBOOT_SHUTDOWN: param1 is not a number"),
    ],
)
def test_reboot_forms_that_are_not_a_restart(
    handler: CommandHandler,
    vehicle: InMemoryVehicle,
    params: tuple[float, ...],
    result: MavResult,
    text: str | None,
) -> None:
    got, before, _, _ = answer(handler, long(REBOOT, *params))
    assert got == result and texts(before) == ([] if text is None else [text])
    assert vehicle.calls == []


# --------------------------------------------------------------------------- mission start

START = mavlink.MAV_CMD_MISSION_START


def test_mission_start(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.armed, vehicle.mission_count = True, 5
    assert answer(handler, long(START, 0, 0))[0] == MavResult.ACCEPTED
    # ArduPilot numbering: home is 0, the five items are 1..5
    assert vehicle.calls == [("start_mission", (0, 5)), ("set_mode", Mode.AUTO)]
    assert vehicle.current_mode == Mode.AUTO
    vehicle.calls.clear()
    assert answer(handler, long(START, 1, 3), now_s=10.0)[0] == MavResult.ACCEPTED
    assert vehicle.calls == [("start_mission", (1, 3))]  # already in AUTO


@pytest.mark.parametrize(
    ("count", "armed", "params", "result", "text"),
    [
        (0, True, (0, 0), MavResult.FAILED, "AUTO needs a mission"),
        (3, False, (0, 0), MavResult.FAILED, "Mission start: arm first"),
        (3, True, (4, 0), MavResult.DENIED, "MISSION_START: param1 4 beyond item 3"),
        (3, True, (2, 1), MavResult.DENIED, "MISSION_START: param2 1 not in 2..3"),
        (3, True, (0, 7), MavResult.DENIED, "MISSION_START: param2 7 not in 1..3"),
        (3, True, (-1, 0), MavResult.DENIED, "MISSION_START: param1 -1 not in 0..65535"),
        (3, True, (0.5, 0), MavResult.DENIED, "MISSION_START: param1 0.5 not in 0..65535"),
    ],
)
def test_mission_start_refused(
    handler: CommandHandler, vehicle: InMemoryVehicle, count, armed, params, result, text
) -> None:
    vehicle.armed, vehicle.mission_count = armed, count
    got, before, _, _ = answer(handler, long(START, *params))
    assert got == result and texts(before) == [text]
    assert vehicle.calls == []


# --------------------------------------------------------------------------- guided commands

YAW = mavlink.MAV_CMD_CONDITION_YAW


def test_condition_yaw(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.current_mode = Mode.GUIDED
    assert answer(handler, long(YAW, 90, 10, 1, 0))[0] == MavResult.ACCEPTED
    assert vehicle.calls == [("set_yaw_target", YawTarget(math.pi / 2, math.radians(10), 1, False))]
    vehicle.current_mode = Mode.AUTO
    assert answer(handler, long(YAW, -30, 0, -1, 1), now_s=5.0)[0] == MavResult.ACCEPTED
    assert vehicle.calls[-1] == ("set_yaw_target", YawTarget(math.radians(-30), None, -1, True))


@pytest.mark.parametrize(
    ("mode", "params", "result", "text"),
    [
        (Mode.MANUAL, (90, 0, 1, 0), MavResult.DENIED, "CONDITION_YAW: needs GUIDED or AUTO"),
        (Mode.DEPTH_HOLD, (90, 0, 1, 0), MavResult.DENIED, "CONDITION_YAW: needs GUIDED or AUTO"),
        (Mode.GUIDED, (400, 0, 1, 0), MavResult.DENIED, "CONDITION_YAW: param1 400 not in 0..360"),
        (Mode.GUIDED, (-10, 0, 1, 0), MavResult.DENIED, "CONDITION_YAW: param1 -10 not in 0..360"),
        (Mode.GUIDED, (NAN, 0, 1, 0), MavResult.DENIED, "CONDITION_YAW: param1 is not a number"),
        (Mode.GUIDED, (90, -5, 1, 0), MavResult.DENIED, "CONDITION_YAW: param2 -5 below 0"),
        (Mode.GUIDED, (90, 0, 2, 0), MavResult.DENIED, "CONDITION_YAW: param3 2 not in -1..1"),
        (Mode.GUIDED, (90, 0, 1, 3), MavResult.DENIED, "CONDITION_YAW: param4 3 not in 0..1"),
    ],
)
def test_condition_yaw_refused(handler, vehicle, mode, params, result, text) -> None:
    vehicle.current_mode = mode
    got, before, _, _ = answer(handler, long(YAW, *params))
    assert got == result and texts(before) == [text]
    assert vehicle.calls == []


SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED


@pytest.mark.parametrize(
    ("params", "call"),
    [
        ((1, 0.2), ("set_speed", (SpeedKind.GROUNDSPEED, 0.2))),
        ((0, 0.3), ("set_speed", (SpeedKind.AIRSPEED, 0.3))),
        ((2, 0.1), ("set_speed", (SpeedKind.CLIMB, 0.1))),
        ((3, -2), ("set_speed", (SpeedKind.DESCENT, None))),
        ((1, -1), None),
    ],
)
def test_change_speed(handler, vehicle, params, call) -> None:
    assert answer(handler, long(SPEED, *params))[0] == MavResult.ACCEPTED
    assert vehicle.calls == ([call] if call else [])


@pytest.mark.parametrize(
    ("params", "text"),
    [
        ((1, NAN), "DO_CHANGE_SPEED: param2 is not a number"),
        ((1, -3), "DO_CHANGE_SPEED: param2 -3 below 0"),
        ((4, 1), "DO_CHANGE_SPEED: param1 4 not in 0..3"),
        ((NAN, 1), "DO_CHANGE_SPEED: param1 is not a number"),
    ],
)
def test_change_speed_denied(handler, vehicle, params, text) -> None:
    got, before, _, _ = answer(handler, long(SPEED, *params))
    assert got == MavResult.DENIED and texts(before) == [text]


def test_reposition_int_relative(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.current_mode, vehicle.position_valid = Mode.GUIDED, True
    msg = cint(REPO, REL, p1=0.2, p4=45.0, x=435_000_000, y=39_000_000, z=-5.0)
    assert answer(handler, msg)[0] == MavResult.ACCEPTED
    assert vehicle.calls == [("reposition", RepositionTarget(43.5, 3.9, 5.0, math.radians(45.0), 0.2))]


def test_reposition_depth_only_needs_no_position(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.current_mode = Mode.GUIDED
    msg = cint(REPO, REL, p1=-1, p4=NAN, x=2**31 - 1, y=2**31 - 1, z=-2.5)
    assert answer(handler, msg)[0] == MavResult.ACCEPTED
    assert vehicle.calls == [("reposition", RepositionTarget(None, None, 2.5, None, None))]


def test_reposition_amsl_uses_surface_altitude(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.current_mode, vehicle.surface_alt_m = Mode.GUIDED, 100.0
    msg = cint(REPO, mavlink.MAV_FRAME_GLOBAL_INT, p4=NAN, z=90.0)
    assert answer(handler, msg)[0] == MavResult.ACCEPTED
    assert vehicle.calls[-1][1].depth_m == pytest.approx(10.0)


def test_reposition_change_mode_flag_enters_guided(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    msg = cint(REPO, REL, p2=mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, p4=NAN, z=-1.0)
    assert answer(handler, msg)[0] == MavResult.ACCEPTED
    assert vehicle.calls[0] == ("set_mode", Mode.GUIDED) and vehicle.calls[1][0] == "reposition"
    vehicle.current_mode, vehicle.depth_valid = Mode.MANUAL, False
    result, before, _, _ = answer(handler, msg, now_s=1.0)
    assert result == MavResult.FAILED and texts(before) == ["GUIDED needs a depth sensor"]


def test_reposition_over_command_long(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.current_mode, vehicle.position_valid = Mode.GUIDED, True
    assert answer(handler, long(REPO, -1, 0, 0, NAN, 43.5, 3.9, -4.0))[0] == MavResult.ACCEPTED
    assert vehicle.calls == [("reposition", RepositionTarget(43.5, 3.9, 4.0, None, None))]


@pytest.mark.parametrize(
    ("mode", "position", "msg", "result", "text"),
    [
        (Mode.MANUAL, True, cint(REPO, REL, p4=NAN, z=-1.0), MavResult.DENIED, "DO_REPOSITION: needs GUIDED"),
        (
            Mode.GUIDED,
            False,
            cint(REPO, REL, p4=NAN, x=435_000_000, y=39_000_000, z=-1.0),
            MavResult.FAILED,
            "DO_REPOSITION: needs a position source",
        ),
        (
            Mode.GUIDED,
            True,
            cint(REPO, REL, p4=NAN, x=950_000_000, y=39_000_000),
            MavResult.DENIED,
            "DO_REPOSITION: param5 latitude 95 out of range",
        ),
        (
            Mode.GUIDED,
            True,
            cint(REPO, REL, p4=NAN, z=3.0),
            MavResult.DENIED,
            "DO_REPOSITION: altitude above the surface",
        ),
        (
            Mode.GUIDED,
            True,
            cint(REPO, mavlink.MAV_FRAME_LOCAL_NED, p4=NAN, z=-1.0),
            MavResult.DENIED,
            "DO_REPOSITION: frame 1 not supported",
        ),
        (
            Mode.GUIDED,
            True,
            cint(REPO, REL, p1=-3, p4=NAN, z=-1.0),
            MavResult.DENIED,
            "DO_REPOSITION: param1 -3 below 0",
        ),
    ],
)
def test_reposition_refused(handler, vehicle, mode, position, msg, result, text) -> None:
    vehicle.current_mode, vehicle.position_valid = mode, position
    got, before, _, _ = answer(handler, msg)
    assert got == result and texts(before) == [text]
    assert vehicle.calls == []


# --------------------------------------------------------------------------- motor test

MOTOR = mavlink.MAV_CMD_DO_MOTOR_TEST


@pytest.mark.parametrize(
    ("params", "test"),
    [
        ((1, 1, 1600, 2, 0), MotorTest(1, 1, 1600.0, 2.0)),
        ((6, 1, 1100, 10, 1), MotorTest(6, 1, 1100.0, 10.0)),
        ((2, 0, 50, 1, 0), MotorTest(2, 1, 1700.0, 1.0)),
        ((2, 0, -50, 1, 0), MotorTest(2, 1, 1300.0, 1.0)),
        ((3, 0, 0, 1, 0), MotorTest(3, 1, 1500.0, 1.0)),
        ((4, 0, 100, 1, 3), MotorTest(4, 3, 1900.0, 1.0)),
    ],
)
def test_motor_test(handler, vehicle, params, test) -> None:
    assert answer(handler, long(MOTOR, *params))[0] == MavResult.ACCEPTED
    assert vehicle.calls == [("motor_test", test)]


@pytest.mark.parametrize(
    ("params", "text"),
    [
        ((0, 1, 1600, 2), "DO_MOTOR_TEST: param1 0 not in 1..6"),
        ((7, 1, 1600, 2), "DO_MOTOR_TEST: param1 7 not in 1..6"),
        ((NAN, 1, 1600, 2), "DO_MOTOR_TEST: param1 is not a number"),
        ((1, 2, 1600, 2), "DO_MOTOR_TEST: param2 2 not in 0..1"),
        ((1, 1, 2000, 2), "DO_MOTOR_TEST: param3 2000 us not in 1100..1900"),
        ((1, 1, 1000, 2), "DO_MOTOR_TEST: param3 1000 us not in 1100..1900"),
        ((1, 0, 101, 2), "DO_MOTOR_TEST: param3 101 % not in -100..100"),
        ((1, 1, NAN, 2), "DO_MOTOR_TEST: param3 is not a number"),
        ((1, 1, 1600, 0), "DO_MOTOR_TEST: param4 0 s not in 0..10"),
        ((1, 1, 1600, 11), "DO_MOTOR_TEST: param4 11 s not in 0..10"),
        ((1, 1, 1600, 2, 7), "DO_MOTOR_TEST: param5 7 not in 0..6"),
        ((5, 1, 1600, 2, 3), "DO_MOTOR_TEST: param5 3 not in 0..2"),
    ],
)
def test_motor_test_bounds(handler, vehicle, params, text) -> None:
    got, before, _, _ = answer(handler, long(MOTOR, *params))
    assert got == MavResult.DENIED and texts(before) == [text]
    assert vehicle.calls == []


def test_motor_test_only_disarmed(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.armed = True
    got, before, _, _ = answer(handler, long(MOTOR, 1, 1, 1600, 2))
    assert got == MavResult.DENIED and texts(before) == ["Motor test: disarm first"]


def test_vehicle_failure_is_passed_on(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.result = MavResult.FAILED  # e.g. the firmware link is down
    assert answer(handler, long(MOTOR, 1, 1, 1600, 2))[0] == MavResult.FAILED


# --------------------------------------------------------------------------- messages


def test_set_message_interval(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    cmd = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    assert answer(handler, long(cmd, 30, 100_000))[0] == MavResult.ACCEPTED
    assert answer(handler, long(cmd, 33, -1, 0, 0, 0, 0, 2))[0] == MavResult.ACCEPTED
    assert vehicle.calls == [
        ("set_message_interval", (30, 100_000, GCS)),
        ("set_message_interval", (33, -1, None)),
    ]
    result, _, _, after = answer(handler, long(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 30))
    assert result == MavResult.ACCEPTED
    assert [(s.msg.message_id, s.msg.interval_us, s.to) for s in after] == [(30, 100_000, GCS)]


@pytest.mark.parametrize(
    ("params", "text"),
    [
        ((NAN, 1000), "SET_MESSAGE_INTERVAL: param1 is not a number"),
        ((-1, 1000), "SET_MESSAGE_INTERVAL: param1 -1 not in 0..16777215"),
        ((30, -2), "SET_MESSAGE_INTERVAL: param2 -2 us out of range"),
        ((30, NAN), "SET_MESSAGE_INTERVAL: param2 is not a number"),
    ],
)
def test_set_message_interval_denied(handler, vehicle, params, text) -> None:
    got, before, _, _ = answer(handler, long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, *params))
    assert got == MavResult.DENIED and texts(before) == [text]


def test_request_autopilot_version(handler: CommandHandler) -> None:
    for msg in (
        long(mavlink.MAV_CMD_REQUEST_MESSAGE, 148),
        long(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1),
    ):
        result, before, _, after = answer(handler, msg)
        assert result == MavResult.ACCEPTED and before == []
        assert [s.msg.get_type() for s in after] == ["AUTOPILOT_VERSION"]
        assert after[0].to == GCS
        assert after[0].msg.flight_sw_version == version_number("0.1.0")


@pytest.mark.parametrize(
    ("home", "result", "count"),
    [(None, MavResult.UNSUPPORTED, 0), ([], MavResult.FAILED, 0), ("msg", MavResult.ACCEPTED, 1)],
)
def test_home_position_quietly(handler, vehicle, home, result, count) -> None:
    if home == "msg":
        home = [mavlink.MAVLink_home_position_message(0, 0, 0, 0.0, 0.0, 0.0, [1, 0, 0, 0], 0, 0, 0)]
    vehicle.home = home
    for i in range(5):  # MAVProxy asks every 2 s: never a STATUSTEXT
        for msg in (
            long(mavlink.MAV_CMD_GET_HOME_POSITION),
            long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION),
        ):
            got, before, _, after = answer(handler, msg, now_s=2.0 * i)
            assert got == result and before == [] and len(after) == count


def test_request_message_unknown_and_bad(handler: CommandHandler) -> None:
    result, before, _, after = answer(handler, long(mavlink.MAV_CMD_REQUEST_MESSAGE, 12345))
    assert result == MavResult.UNSUPPORTED and before == after == []
    result, before, _, _ = answer(handler, long(mavlink.MAV_CMD_REQUEST_MESSAGE, NAN))
    assert result == MavResult.DENIED and texts(before) == ["REQUEST_MESSAGE: param1 is not a number"]


def test_request_message_broadcast_target(handler: CommandHandler) -> None:
    _, _, _, after = answer(handler, long(mavlink.MAV_CMD_REQUEST_MESSAGE, 148, 0, 0, 0, 0, 0, 2))
    assert after[0].to is None


# --------------------------------------------------------------------------- calibration

CAL = mavlink.MAV_CMD_PREFLIGHT_CALIBRATION


def test_pressure_calibration(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    assert answer(handler, long(CAL, 0, 0, 1))[0] == MavResult.ACCEPTED
    assert vehicle.calls == [("calibrate_pressure", None)]


def test_simple_accel_calibration_in_progress(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    # QGC's "Simple Accelerometer Calibration": param5 = 4; the final ACK comes when it ends
    assert answer(handler, long(CAL, 0, 0, 0, 0, 4))[0] == MavResult.IN_PROGRESS
    assert vehicle.calls == [("start_accel_calibration", None)]


@pytest.mark.parametrize(
    ("armed", "params", "result", "text"),
    [
        (True, (0, 0, 1), MavResult.TEMPORARILY_REJECTED, "Calibration: disarm first"),
        (True, (0, 0, 0, 0, 4), MavResult.TEMPORARILY_REJECTED, "Calibration: disarm first"),
        (False, (1, 0, 0), MavResult.UNSUPPORTED, "Calibration: pressure (p3 1) or accel (p5 4)"),
        (False, (0, 0, 0, 0, 1), MavResult.UNSUPPORTED, "Accel: 6-position not available; use simple"),
        (False, (0, 0, 0, 0, 2), MavResult.UNSUPPORTED, "Level: no AHRS trim here; use simple accel"),
        (False, (0, 0, 0, 0, 3), MavResult.UNSUPPORTED, "Calibration: pressure (p3 1) or accel (p5 4)"),
        (False, (0, 0, 1, 0, 4), MavResult.UNSUPPORTED, "Calibration: pressure (p3 1) or accel (p5 4)"),
        (False, (0, 0, 2), MavResult.UNSUPPORTED, "Calibration: pressure (p3 1) or accel (p5 4)"),
        (False, (0, 0, 0), MavResult.DENIED, "PREFLIGHT_CALIBRATION: no calibration chosen"),
        (False, (0, 0, NAN), MavResult.DENIED, "PREFLIGHT_CALIBRATION: param3 is not a number"),
    ],
)
def test_calibration_refused(handler, vehicle, armed, params, result, text) -> None:
    vehicle.armed = armed
    got, before, _, _ = answer(handler, long(CAL, *params))
    assert got == result and texts(before) == [text]
    assert vehicle.calls == []


# --------------------------------------------------------------------------- retransmissions


def test_retransmission_answered_not_repeated(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.armed, vehicle.mission_count = True, 3
    first = handler.handle(long(START, 0, 0, confirmation=0), GCS, 100.0)
    again = handler.handle(long(START, 0, 0, confirmation=1), GCS, 100.5)
    assert [s.msg.result for s in again] == [s.msg.result for s in first] == [MavResult.ACCEPTED]
    assert [c for c in vehicle.calls if c[0] == "start_mission"] == [("start_mission", (0, 3))]
    # a new command (confirmation 0), other parameters, or too late: executed again
    handler.handle(long(START, 0, 0, confirmation=0), GCS, 101.0)
    handler.handle(long(START, 1, 0, confirmation=1), GCS, 101.5)
    handler.handle(long(START, 1, 0, confirmation=1), GCS, 101.5 + REPEAT_WINDOW_S + 0.1)
    assert len([c for c in vehicle.calls if c[0] == "start_mission"]) == 4


def test_retransmitted_refusal_keeps_its_nan_params(
    handler: CommandHandler, vehicle: InMemoryVehicle
) -> None:
    first = handler.handle(long(ARM, NAN, confirmation=0), GCS, 0.0)
    again = handler.handle(long(ARM, NAN, confirmation=1), GCS, 0.1)
    assert [s.msg.get_type() for s in first] == ["STATUSTEXT", "COMMAND_ACK"]
    assert [s.msg.get_type() for s in again] == ["COMMAND_ACK"]  # the text was already sent


# --------------------------------------------------------------------------- robustness


def test_vehicle_exception_becomes_failed(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    def boom() -> object:
        raise RuntimeError("bug")

    vehicle.calibrate_pressure = boom  # type: ignore[method-assign]
    result, before, _, _ = answer(handler, long(CAL, 0, 0, 1))
    assert result == MavResult.FAILED
    assert texts(before) == ["PREFLIGHT_CALIBRATION: internal error"]


def test_vehicle_returning_garbage_is_failed(handler: CommandHandler, vehicle: InMemoryVehicle) -> None:
    vehicle.calibrate_pressure = lambda: 99  # type: ignore[method-assign,assignment,return-value]
    assert answer(handler, long(CAL, 0, 0, 1))[0] == MavResult.FAILED


def test_prearm_inputs_override_mode(vehicle: InMemoryVehicle) -> None:
    vehicle.prearm = PrearmInputs(True, True, True, True, True, False, None, 0.0, Mode.MANUAL)
    vehicle.current_mode = Mode.STABILIZE
    assert vehicle.prearm_inputs().mode == Mode.STABILIZE


# --------------------------------------------------------------------------- AUTOPILOT_VERSION


def test_capabilities_are_honest() -> None:
    caps = DEFAULT_CAPABILITIES
    for bit in ("MAVLINK2", "MISSION_INT", "COMMAND_INT", "PARAM_FLOAT"):
        assert caps & getattr(mavlink, f"MAV_PROTOCOL_CAPABILITY_{bit}")
    for bit in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "MISSION_FLOAT", "FTP"):
        assert not caps & getattr(mavlink, f"MAV_PROTOCOL_CAPABILITY_{bit}")
    both = vehicle_capabilities(set_position_target_local_ned=True, set_position_target_global_int=True)
    assert both & mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    assert both & mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT


@pytest.mark.parametrize(
    ("version", "number"),
    [
        ("0.1.0", 0x000100FF),
        ("1.2.3", 0x010203FF),
        ("2.0.0rc1", 0x020000C0),
        ("1.4.0b2", 0x010400 << 8 | 128),
        ("0.2.0.dev3", 0x00020000),
        ("0.1.0.dev0", 0x00010000),  # DEV: QGC does not compare it with ArduSub's stable release
        ("1.0.0a1", 0x01000040),
        ("1.0.0a1.dev2", 0x01000000),
        ("1.0.0.post1", 0x010000FF),
        ("1.0.0+local.abc", 0x010000FF),  # a local label is no pre-release ("a", "b" in it)
        ("garbage", 0),
    ],
)
def test_version_number(version: str, number: int) -> None:
    assert version_number(version) == number


def test_autopilot_version_message() -> None:
    a = autopilot_version_message(1, version="1.2.3")
    b = autopilot_version_message(2, version="1.2.3")
    assert a.capabilities == DEFAULT_CAPABILITIES and a.flight_sw_version == 0x010203FF
    assert a.uid != 0 and a.uid != b.uid  # two vehicles can be told apart
    assert autopilot_version_message(1).flight_sw_version != 0  # from the installed package
    # the installed package is a development version: the type byte says DEV (§8 of qgc-ardusub.md)
    assert autopilot_version_message(1).flight_sw_version & 0xFF == version_number(package_version()) & 0xFF
