"""The command protocol, sans-IO: COMMAND_LONG, COMMAND_INT and SET_MODE in, COMMAND_ACK out.

Every command addressed to us (``target_system``/``target_component`` ours or 0) gets exactly one
COMMAND_ACK back to its sender, ArduSub-like:

- STATUSTEXTs that explain a refusal go out first, to every ground station (as ArduPilot's
  ``"PreArm: …"`` lines do); messages a command asks for (AUTOPILOT_VERSION, HOME_POSITION…)
  go out after the ACK.
- Unknown commands: MAV_RESULT_UNSUPPORTED, silently (ground stations probe many).
- A parameter that is NaN where a number is needed, not an integer where one is needed, or out
  of range: MAV_RESULT_DENIED and a STATUSTEXT naming the parameter.
- A COMMAND_LONG retransmitted with ``confirmation`` > 0 (same sender, command and parameters,
  within :data:`REPEAT_WINDOW_S`) is not executed again: the first answer is sent again.

The vehicle is reached through :class:`VehicleControl`, which the composition root implements;
:class:`InMemoryVehicle` is a complete in-memory one for tests and tools.
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import IntEnum
from importlib import metadata
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.arming import FORCE_ARM_MAGIC, PrearmInputs, arm_decision
from autopilot.gcs.base import MAVLinkMessage, Peer, Send, statustext
from autopilot.gcs.modes import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MavResult,
    Mode,
    VehicleFacts,
    decode_mode,
    mode_name,
    request_mode,
)
from autopilot.thruster_check import DEFAULT_PWM_US, DEFAULT_SPIN_S

__all__ = [
    "DEFAULT_CAPABILITIES",
    "REPEAT_WINDOW_S",
    "THRUSTER_CHECK_COMMAND",
    "CommandHandler",
    "InMemoryVehicle",
    "MavResult",
    "MotorTest",
    "MotorTestLimits",
    "RepositionTarget",
    "SpeedKind",
    "ThrusterCheckRequest",
    "VehicleControl",
    "YawTarget",
    "autopilot_version_message",
    "vehicle_capabilities",
]

log = logging.getLogger(__name__)

REPEAT_WINDOW_S = 3.0
"""A retransmission (confirmation > 0) this soon after the first is answered, not re-executed."""

MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4

SET_MODE_MSG_ID = 11
"""COMMAND_ACK.command for the SET_MODE message (ArduPilot acknowledges it this way)."""

INT32_MAX = 2**31 - 1
MOTOR_TEST_THROTTLE_PERCENT = 0
MOTOR_TEST_THROTTLE_PWM = 1
MOTOR_TEST_MAX_TIMEOUT_S = 10.0
THRUSTER_CHECK_COMMAND = mavlink.MAV_CMD_USER_1
"""MAV_CMD_USER_1 (31010) is this autopilot's thruster check (docs/telemetry.md, autopilot.thruster_check)."""
THRUSTER_CHECK_MIN_OFFSET_US = 100.0
"""The check's PWM is at least this far from neutral (below, a healthy thruster barely draws)."""
THRUSTER_CHECK_SPIN_S = (3.0, 10.0)
"""Seconds per spin: 3 s keeps two 1 Hz current reports after the 1 s settling."""

_FRAMES_RELATIVE = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)
_FRAMES_AMSL = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})


# --------------------------------------------------------------------------- what commands carry


@dataclass(frozen=True)
class YawTarget:
    """MAV_CMD_CONDITION_YAW: turn to (or by) ``angle_rad``."""

    angle_rad: float
    rate_rad_s: float | None
    """None: the vehicle's default turn rate."""
    direction: int
    """-1 counter-clockwise, 1 clockwise, 0 shortest way."""
    relative: bool


class SpeedKind(IntEnum):
    """MAV_CMD_DO_CHANGE_SPEED param1 (SPEED_TYPE); for a submarine air/ground speed is horizontal."""

    AIRSPEED = 0
    GROUNDSPEED = 1
    CLIMB = 2
    DESCENT = 3


@dataclass(frozen=True)
class RepositionTarget:
    """MAV_CMD_DO_REPOSITION, in the vehicle's terms; None = keep the current value."""

    lat_deg: float | None
    lon_deg: float | None
    depth_m: float | None
    """positive down from the surface (= −altitude relative to home at the surface)."""
    yaw_rad: float | None
    speed_m_s: float | None


@dataclass(frozen=True)
class MotorTestLimits:
    count: int
    min_us: float
    max_us: float
    neutral_us: float
    max_timeout_s: float = MOTOR_TEST_MAX_TIMEOUT_S


@dataclass(frozen=True)
class MotorTest:
    """MAV_CMD_DO_MOTOR_TEST, checked: drive motors ``first``…``first + count − 1`` (1-based)."""

    first: int
    count: int
    pwm_us: float
    timeout_s: float


@dataclass(frozen=True)
class ThrusterCheckRequest:
    """The thruster check's command, checked (param1 PWM, param2 spin per thruster, param3 apply)."""

    pwm_us: float
    spin_s: float
    apply: bool
    """set MOT_n_HEALTH of the thrusters it flags (else it only reports)."""


class VehicleControl(Protocol):
    """What the command handler asks of the vehicle. Every method answers; none raises.

    The handler has already checked the parameters and the mode/arming rules; these methods do
    the thing and return MAV_RESULT_ACCEPTED, or another result if the vehicle cannot.
    """

    def mode(self) -> Mode: ...
    def facts(self) -> VehicleFacts: ...
    def prearm_inputs(self) -> PrearmInputs: ...
    def arm(self, force: bool) -> MavResult: ...
    def disarm(self) -> MavResult:
        """Always ACCEPTED: outputs to neutral and disarm."""
        ...

    def set_mode(self, mode: Mode) -> MavResult: ...
    def start_mission(self, first: int, last: int) -> MavResult:
        """Select the mission items ``first``…``last`` (wire seqs, home = 0; first 0 = from the
        start); the handler then calls ``set_mode(AUTO)``."""
        ...

    def set_yaw_target(self, target: YawTarget) -> MavResult: ...
    def set_speed(self, kind: SpeedKind, speed_m_s: float | None) -> MavResult:
        """``speed_m_s`` None: back to the configured default."""
        ...

    def reposition(self, target: RepositionTarget) -> MavResult: ...
    def surface_alt_amsl_m(self) -> float:
        """Altitude above mean sea level of the water surface (home), for AMSL frames; 0 at sea."""
        ...

    def motor_test_limits(self) -> MotorTestLimits: ...
    def motor_test(self, test: MotorTest) -> MavResult:
        """Drive the motors although disarmed (the firmware watchdog must be told it is a test)."""
        ...

    def start_thruster_check(self, request: ThrusterCheckRequest, peer: Peer) -> MavResult:
        """Spin each thruster in turn and judge its current (autopilot.thruster_check): IN_PROGRESS,
        and the final COMMAND_ACK goes to ``peer`` when it ends; TEMPORARILY_REJECTED if one runs."""
        ...

    def set_message_interval(self, msg_id: int, interval_us: int, peer: Peer | None) -> MavResult:
        """``interval_us`` −1 stops the stream, 0 restores the default; ``peer`` None = to all."""
        ...

    def request_message(
        self, msg_id: int, params: tuple[float, ...], peer: Peer
    ) -> list[MAVLinkMessage] | None:
        """The message(s) to send once; [] = known but not available now; None = never sent."""
        ...

    def calibrate_pressure(self) -> MavResult:
        """Zero the depth at the current (surface) pressure."""
        ...

    def start_accel_calibration(self, peer: Peer) -> MavResult:
        """Start the simple accelerometer calibration (autopilot.gcs.accel_cal): IN_PROGRESS, and
        the final COMMAND_ACK goes to ``peer`` when it ends; TEMPORARILY_REJECTED if one runs."""
        ...

    def request_restart(self) -> MavResult:
        """Restart the service once this command's ACK is out (disarmed: the handler checked):
        ACCEPTED, or UNSUPPORTED where the program cannot restart itself."""
        ...


# --------------------------------------------------------------------------- AUTOPILOT_VERSION


def vehicle_capabilities(
    *, set_position_target_local_ned: bool = False, set_position_target_global_int: bool = False
) -> int:
    """MAV_PROTOCOL_CAPABILITY bits this vehicle really has; the two guided messages only once
    the composition root handles them."""
    bits = (
        mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    )
    if set_position_target_local_ned:
        bits |= mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    if set_position_target_global_int:
        bits |= mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    return bits


DEFAULT_CAPABILITIES = vehicle_capabilities()

FIRMWARE_VERSION_TYPE_DEV = 0
FIRMWARE_VERSION_TYPE_ALPHA = 64
FIRMWARE_VERSION_TYPE_BETA = 128
FIRMWARE_VERSION_TYPE_RC = 192
FIRMWARE_VERSION_TYPE_OFFICIAL = 255
_PRE_RELEASE_TYPES = {
    "a": FIRMWARE_VERSION_TYPE_ALPHA,
    "alpha": FIRMWARE_VERSION_TYPE_ALPHA,
    "b": FIRMWARE_VERSION_TYPE_BETA,
    "beta": FIRMWARE_VERSION_TYPE_BETA,
    "c": FIRMWARE_VERSION_TYPE_RC,
    "rc": FIRMWARE_VERSION_TYPE_RC,
    "pre": FIRMWARE_VERSION_TYPE_RC,
    "preview": FIRMWARE_VERSION_TYPE_RC,
}
_PEP440 = re.compile(
    r"v?(\d+)(?:\.(\d+))?(?:\.(\d+))?(?:\.\d+)*"  # release (a 4th number and beyond are dropped)
    r"(?:[-_.]?(alpha|beta|preview|pre|rc|a|b|c)[-_.]?\d*)?"  # pre-release
    r"(?:(?:-\d+)|(?:[-_.]?(?:post|rev|r)[-_.]?\d*))?"  # post-release: still that release
    r"(?:[-_.]?(dev)[-_.]?\d*)?"  # development release
    r"(?:\+[a-z0-9.]+)?$"  # local label: a build of the version before it
)


def package_version() -> str:
    try:
        return metadata.version("rac-autopilot")
    except metadata.PackageNotFoundError:
        return "0.0.0"


def version_number(version: str) -> int:
    """A PEP 440 version → flight_sw_version: major, minor, patch, FIRMWARE_VERSION_TYPE, a byte each.

    The type byte is what QGroundControl reads (``Vehicle::firmwareVersionType``): a ``.devN``
    version is DEV, ``aN`` ALPHA, ``bN`` BETA, ``rcN`` RC, a final (or post) release OFFICIAL. Only
    OFFICIAL makes QGC compare against ArduSub's latest stable release ("Vehicle is not running
    latest stable firmware!"). Not a version: 0.
    """
    m = _PEP440.match(version.strip().lower())
    if m is None:
        return 0
    major, minor, patch = (min(int(g or 0), 255) for g in m.groups()[:3])
    pre, dev = m.group(4), m.group(5)
    if dev is not None:
        kind = FIRMWARE_VERSION_TYPE_DEV
    elif pre is not None:
        kind = _PRE_RELEASE_TYPES[pre]
    else:
        kind = FIRMWARE_VERSION_TYPE_OFFICIAL
    return (major << 24) | (minor << 16) | (patch << 8) | kind


def autopilot_version_message(
    system_id: int,
    *,
    capabilities: int = DEFAULT_CAPABILITIES,
    version: str | None = None,
    uid: int | None = None,
) -> MAVLinkMessage:
    """AUTOPILOT_VERSION with honest capabilities and flight_sw_version from the package version.

    ``uid`` defaults to a fixed prefix and the system id, so ground stations can tell two
    vehicles apart (0 would mean "no id").
    """
    sw = version_number(version if version is not None else package_version())
    uid_value = uid if uid is not None else (0x5241_4341 << 32) | (system_id & 0xFF)  # "RACA"
    return mavlink.MAVLink_autopilot_version_message(
        capabilities, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid_value
    )


# --------------------------------------------------------------------------- the handler


class _Denied(Exception):
    """A malformed parameter: MAV_RESULT_DENIED with this text."""


@dataclass(frozen=True)
class _Command:
    command: int
    params: tuple[float, float, float, float, float, float, float]
    """param1…param7; for COMMAND_INT, param5/6 are x/y (integers) and param7 is z."""
    frame: int | None
    """COMMAND_INT frame; None for COMMAND_LONG."""

    @property
    def name(self) -> str:
        entry = mavlink.enums["MAV_CMD"].get(self.command)
        return entry.name.removeprefix("MAV_CMD_") if entry is not None else f"CMD {self.command}"

    def p(self, i: int) -> float:
        return float(self.params[i - 1])

    def finite(self, i: int) -> float:
        v = self.p(i)
        if not math.isfinite(v):
            raise _Denied(f"{self.name}: param{i} is not a number")
        return v

    def integer(self, i: int, lo: int, hi: int, *, nan: int | None = None) -> int:
        """param``i`` as an integer in lo…hi; NaN gives ``nan`` if set (MAVLink's "unused")."""
        v = self.p(i)
        if nan is not None and math.isnan(v):
            return nan
        v = self.finite(i)
        if v != round(v) or not lo <= v <= hi:
            raise _Denied(f"{self.name}: param{i} {v:g} not in {lo}..{hi}")
        return int(v)


@dataclass
class _Reply:
    result: MavResult
    before: list[Send] = field(default_factory=list)
    after: list[Send] = field(default_factory=list)


def _text(text: str, severity: int = MAV_SEVERITY_WARNING) -> Send:
    return Send(statustext(text, severity))


def _result(value: object) -> MavResult:
    """A vehicle's answer as a MavResult; anything that is not one counts as FAILED."""
    try:
        return MavResult(int(value))  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return MavResult.FAILED


def _params_key(params: tuple[float, ...]) -> tuple[float | None, ...]:
    # NaN != NaN, so a retransmitted NaN "unused" parameter would never match without this
    return tuple(None if math.isnan(v) else v for v in params)


class CommandHandler:
    """Sans-IO command protocol: ``handle(msg, peer, now_s)`` → messages to send."""

    def __init__(
        self,
        *,
        system_id: int,
        component_id: int,
        vehicle: VehicleControl,
        capabilities: int = DEFAULT_CAPABILITIES,
        version: str | None = None,
    ) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self.vehicle = vehicle
        self.autopilot_version = autopilot_version_message(
            system_id, capabilities=capabilities, version=version
        )
        # (peer, command) → (parameters, time, what was sent without the STATUSTEXTs)
        self._recent: dict[tuple[Peer, int], tuple[tuple[float | None, ...], float, list[Send]]] = {}
        self._dispatch: dict[int, Callable[[_Command, Peer], _Reply]] = {
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink.MAV_CMD_DO_SET_MODE: self._do_set_mode,
            mavlink.MAV_CMD_MISSION_START: self._mission_start,
            mavlink.MAV_CMD_CONDITION_YAW: self._condition_yaw,
            mavlink.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            mavlink.MAV_CMD_DO_REPOSITION: self._reposition,
            mavlink.MAV_CMD_DO_MOTOR_TEST: self._motor_test,
            THRUSTER_CHECK_COMMAND: self._thruster_check,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._autopilot_capabilities,
            mavlink.MAV_CMD_GET_HOME_POSITION: self._get_home_position,
            mavlink.MAV_CMD_DO_SET_HOME: self._set_home,
            mavlink.MAV_CMD_PREFLIGHT_CALIBRATION: self._preflight_calibration,
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._surface,
            mavlink.MAV_CMD_NAV_LAND: self._surface,
            mavlink.MAV_CMD_NAV_LOITER_UNLIM: self._loiter,
            mavlink.MAV_CMD_DO_FLIGHTTERMINATION: self._terminate,
            mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._reboot,
        }

    # ----------------------------------------------------------------------- entry point

    def handle(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        """Answer a COMMAND_LONG, COMMAND_INT or SET_MODE addressed to us; anything else → []."""
        kind = msg.get_type()
        if kind == "SET_MODE":
            if msg.target_system not in (0, self.system_id):
                return []
            reply = self._guarded("SET_MODE", lambda: self._mode_request(msg.base_mode, msg.custom_mode))
            return self._answer(SET_MODE_MSG_ID, reply, peer)
        if kind not in ("COMMAND_LONG", "COMMAND_INT"):
            return []
        if msg.target_system not in (0, self.system_id) or msg.target_component not in (0, self.component_id):
            return []
        if kind == "COMMAND_LONG":
            cmd = _Command(
                msg.command,
                (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7),
                None,
            )
            return self._long(cmd, int(msg.confirmation), peer, now_s)
        cmd = _Command(
            msg.command,
            (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z),
            int(msg.frame),
        )
        return self._answer(cmd.command, self._execute(cmd, peer), peer)

    def _long(self, cmd: _Command, confirmation: int, peer: Peer, now_s: float) -> list[Send]:
        key = (peer, cmd.command)
        params = _params_key(cmd.params)
        self._recent = {k: v for k, v in self._recent.items() if now_s - v[1] <= REPEAT_WINDOW_S}
        recent = self._recent.get(key)
        if confirmation > 0 and recent is not None and recent[0] == params:
            return list(recent[2])  # our ACK was lost: say it again, do not do it again
        sends = self._answer(cmd.command, self._execute(cmd, peer), peer)
        self._recent[key] = (params, now_s, [s for s in sends if s.msg.get_type() != "STATUSTEXT"])
        return sends

    def _execute(self, cmd: _Command, peer: Peer) -> _Reply:
        handler = self._dispatch.get(cmd.command)
        if handler is None:
            return _Reply(MavResult.UNSUPPORTED)
        return self._guarded(cmd.name, lambda: handler(cmd, peer))

    def _guarded(self, name: str, run: Callable[[], _Reply]) -> _Reply:
        try:
            return run()
        except _Denied as denied:
            return _Reply(MavResult.DENIED, [_text(str(denied))])
        except Exception:
            # a bug in a handler or the vehicle must not take the GCS link down; say so and go on
            log.exception("command %s failed", name)
            return _Reply(MavResult.FAILED, [_text(f"{name}: internal error", MAV_SEVERITY_CRITICAL)])

    def _answer(self, command: int, reply: _Reply, peer: Peer) -> list[Send]:
        ack = mavlink.MAVLink_command_ack_message(command, int(reply.result), 0, 0, peer[0], peer[1])
        return [*reply.before, Send(ack, to=peer), *reply.after]

    # ----------------------------------------------------------------------- modes

    def _mode_request(self, base_mode: int, custom_mode: int) -> _Reply:
        if not int(base_mode) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            # standard MAV_MODE values do not map to our modes (ArduPilot answers DENIED too)
            return _Reply(MavResult.DENIED, [_text("Mode: base mode lacks CUSTOM_MODE_ENABLED")])
        wanted = decode_mode(int(base_mode), int(custom_mode))
        if wanted is None:
            return _Reply(MavResult.FAILED, [_text(f"Mode: {mode_name(int(custom_mode))} not available")])
        return self._enter(wanted)

    def _enter(self, wanted: Mode) -> _Reply:
        current = self.vehicle.mode()
        decision = request_mode(current, wanted, self.vehicle.facts())
        if not decision.accepted:
            return _Reply(decision.result, [_text(decision.reason)])
        if wanted == current:
            return _Reply(MavResult.ACCEPTED)
        return _Reply(_result(self.vehicle.set_mode(wanted)))

    def _do_set_mode(self, cmd: _Command, peer: Peer) -> _Reply:
        base = cmd.integer(1, 0, 255)
        custom = cmd.integer(2, 0, 2**32 - 1)
        return self._mode_request(base, custom)

    def _surface(self, cmd: _Command, peer: Peer) -> _Reply:
        # RTL and LAND make no sense under water: ArduSub-like, they mean "go up" (SURFACE)
        return self._enter(Mode.SURFACE)

    def _loiter(self, cmd: _Command, peer: Peer) -> _Reply:
        # ArduSub: "loiter here" is POSHOLD (which needs a position source)
        return self._enter(Mode.POSHOLD)

    # ----------------------------------------------------------------------- arming

    def _terminate(self, cmd: _Command, peer: Peer) -> _Reply:
        # ArduSub's flight termination: param1 > 0.5 disarms at once (every output neutral)
        if not cmd.finite(1) > 0.5:
            return _Reply(MavResult.FAILED, [_text(f"{cmd.name}: param1 must be 1 to terminate")])
        result = _result(self.vehicle.disarm())
        return _Reply(result, [_text("Flight termination: disarmed", MAV_SEVERITY_CRITICAL)])

    def _arm_disarm(self, cmd: _Command, peer: Peer) -> _Reply:
        action = cmd.finite(1)
        if action == 0.0:
            return _Reply(_result(self.vehicle.disarm()))  # always allowed, forced or not
        if action != 1.0:
            raise _Denied(f"{cmd.name}: param1 {action:g} not 0 or 1")
        if self.vehicle.facts().armed:
            return _Reply(MavResult.ACCEPTED)
        force = cmd.p(2) == FORCE_ARM_MAGIC
        decision = arm_decision(self.vehicle.prearm_inputs(), force=force)
        if not decision.accepted:
            return _Reply(decision.result, [_text(t, MAV_SEVERITY_CRITICAL) for t in decision.failures])
        return _Reply(_result(self.vehicle.arm(force)))

    # ----------------------------------------------------------------------- mission and guided

    def _mission_start(self, cmd: _Command, peer: Peer) -> _Reply:
        first = cmd.integer(1, 0, 65535, nan=0)
        last = cmd.integer(2, 0, 65535, nan=0)
        facts = self.vehicle.facts()
        current = self.vehicle.mode()
        decision = request_mode(current, Mode.AUTO, facts)
        if not decision.accepted:
            return _Reply(decision.result, [_text(decision.reason)])
        count = facts.mission_count
        # ArduPilot numbering: home is seq 0, the mission is seq 1..count (first 0 = from the start)
        if first > count:
            raise _Denied(f"{cmd.name}: param1 {first} beyond item {count}")
        if last == 0:
            last = count  # 0, 0 (what MAVProxy and QGC send) = the whole mission
        elif not max(first, 1) <= last <= count:
            raise _Denied(f"{cmd.name}: param2 {last} not in {max(first, 1)}..{count}")
        if not facts.armed:
            # ArduSub starts a mission only when armed
            return _Reply(MavResult.FAILED, [_text("Mission start: arm first")])
        result = _result(self.vehicle.start_mission(first, last))
        if result == MavResult.ACCEPTED and current != Mode.AUTO:
            result = _result(self.vehicle.set_mode(Mode.AUTO))
        return _Reply(result)

    def _condition_yaw(self, cmd: _Command, peer: Peer) -> _Reply:
        relative = cmd.integer(4, 0, 1, nan=0) == 1
        angle_deg = cmd.finite(1)
        lo = -360.0 if relative else 0.0
        if not lo <= angle_deg <= 360.0:
            raise _Denied(f"{cmd.name}: param1 {angle_deg:g} not in {lo:g}..360")
        rate_deg_s = cmd.finite(2) if not math.isnan(cmd.p(2)) else 0.0
        if rate_deg_s < 0.0:
            raise _Denied(f"{cmd.name}: param2 {rate_deg_s:g} below 0")
        direction = cmd.integer(3, -1, 1, nan=0)
        mode = self.vehicle.mode()
        if mode not in (Mode.GUIDED, Mode.AUTO):
            return _Reply(MavResult.DENIED, [_text(f"{cmd.name}: needs GUIDED or AUTO")])
        target = YawTarget(
            angle_rad=math.radians(angle_deg),
            rate_rad_s=math.radians(rate_deg_s) if rate_deg_s > 0.0 else None,
            direction=direction,
            relative=relative,
        )
        return _Reply(_result(self.vehicle.set_yaw_target(target)))

    def _change_speed(self, cmd: _Command, peer: Peer) -> _Reply:
        kind = SpeedKind(cmd.integer(1, 0, 3))
        speed = cmd.finite(2)
        if speed == -1.0:
            return _Reply(MavResult.ACCEPTED)  # −1: no change
        if speed == -2.0:
            return _Reply(_result(self.vehicle.set_speed(kind, None)))  # −2: back to the default
        if speed < 0.0:
            raise _Denied(f"{cmd.name}: param2 {speed:g} below 0")
        if speed == 0.0:  # 0 would stop every later move (the trajectory needs a speed > 0)
            raise _Denied(f"{cmd.name}: param2 0: a speed must be above 0")
        return _Reply(_result(self.vehicle.set_speed(kind, speed)))

    def _reposition(self, cmd: _Command, peer: Peer) -> _Reply:
        speed = cmd.p(1)
        if math.isnan(speed) or speed in (-1.0, 0.0):  # 0 too: the default (a move needs speed > 0)
            speed_m_s = None
        elif speed > 0.0 and math.isfinite(speed):
            speed_m_s = speed
        else:
            raise _Denied(f"{cmd.name}: param1 {speed:g} below 0")
        flags = cmd.integer(2, 0, 255, nan=0)
        yaw_deg = cmd.p(4)
        if math.isinf(yaw_deg):
            raise _Denied(f"{cmd.name}: param4 is not a number")
        lat_deg, lon_deg = self._reposition_lat_lon(cmd)
        depth_m = self._reposition_depth(cmd)
        if depth_m is not None and depth_m < 0.0:
            raise _Denied(f"{cmd.name}: altitude above the surface")
        target = RepositionTarget(
            lat_deg=lat_deg,
            lon_deg=lon_deg,
            depth_m=depth_m,
            yaw_rad=None if math.isnan(yaw_deg) else math.radians(yaw_deg),
            speed_m_s=speed_m_s,
        )
        facts = self.vehicle.facts()
        if lat_deg is not None and not facts.position_valid:
            return _Reply(MavResult.FAILED, [_text(f"{cmd.name}: needs a position source")])
        current = self.vehicle.mode()
        if current != Mode.GUIDED:
            if not flags & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:
                return _Reply(MavResult.DENIED, [_text(f"{cmd.name}: needs GUIDED")])
            entered = self._enter(Mode.GUIDED)
            if entered.result != MavResult.ACCEPTED:
                return entered
        return _Reply(_result(self.vehicle.reposition(target)))

    def _reposition_lat_lon(self, cmd: _Command) -> tuple[float | None, float | None]:
        x, y = cmd.p(5), cmd.p(6)
        if cmd.frame is not None:
            # COMMAND_INT: degE7; 0/0 or INT32_MAX = keep the current position
            if (x == 0 and y == 0) or INT32_MAX in (x, y):
                return None, None
            lat, lon = x / 1e7, y / 1e7
        else:
            # COMMAND_LONG: degrees as floats; NaN or 0/0 = keep the current position
            if math.isnan(x) or math.isnan(y) or (x == 0 and y == 0):
                return None, None
            lat, lon = x, y
        if not -90.0 <= lat <= 90.0:
            raise _Denied(f"{cmd.name}: param5 latitude {lat:g} out of range")
        if not -180.0 <= lon <= 180.0:
            raise _Denied(f"{cmd.name}: param6 longitude {lon:g} out of range")
        return lat, lon

    def _reposition_depth(self, cmd: _Command) -> float | None:
        alt = cmd.p(7)
        if math.isnan(alt):
            return None
        if not math.isfinite(alt):
            raise _Denied(f"{cmd.name}: param7 is not a number")
        # COMMAND_LONG carries no frame: relative to home, as ArduPilot assumes
        frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT if cmd.frame is None else cmd.frame
        if frame in _FRAMES_RELATIVE:
            return -alt
        if frame in _FRAMES_AMSL:
            return self.vehicle.surface_alt_amsl_m() - alt
        raise _Denied(f"{cmd.name}: frame {frame} not supported")

    # ----------------------------------------------------------------------- motors and sensors

    def _motor_test(self, cmd: _Command, peer: Peer) -> _Reply:
        limits = self.vehicle.motor_test_limits()
        first = cmd.integer(1, 1, limits.count)
        throttle_type = cmd.integer(2, MOTOR_TEST_THROTTLE_PERCENT, MOTOR_TEST_THROTTLE_PWM)
        value = cmd.finite(3)
        if throttle_type == MOTOR_TEST_THROTTLE_PERCENT:
            # bidirectional thrusters: −100…100 %, 0 % = neutral (so a spec-style 0…100 % is
            # never read as "full reverse at 0")
            if not -100.0 <= value <= 100.0:
                raise _Denied(f"{cmd.name}: param3 {value:g} % not in -100..100")
            span = (limits.max_us - limits.neutral_us) if value >= 0 else (limits.neutral_us - limits.min_us)
            pwm_us = limits.neutral_us + value / 100.0 * span
        else:
            if not limits.min_us <= value <= limits.max_us:
                raise _Denied(f"{cmd.name}: param3 {value:g} us not in {limits.min_us:g}..{limits.max_us:g}")
            pwm_us = value
        timeout_s = cmd.finite(4)
        if not 0.0 < timeout_s <= limits.max_timeout_s:
            raise _Denied(f"{cmd.name}: param4 {timeout_s:g} s not in 0..{limits.max_timeout_s:g}")
        count = max(cmd.integer(5, 0, limits.count - first + 1, nan=1), 1)
        if self.vehicle.facts().armed:
            return _Reply(MavResult.DENIED, [_text("Motor test: disarm first")])
        test = MotorTest(first=first, count=count, pwm_us=pwm_us, timeout_s=timeout_s)
        return _Reply(_result(self.vehicle.motor_test(test)))

    def _thruster_check(self, cmd: _Command, peer: Peer) -> _Reply:
        """param1 PWM µs (0 or NaN: 1700), param2 seconds per spin (0 or NaN: 3.5), param3 1 =
        set MOT_n_HEALTH of the thrusters it flags (0 or NaN: report only)."""
        limits = self.vehicle.motor_test_limits()
        pwm_us = 0.0 if math.isnan(cmd.p(1)) else cmd.finite(1)
        if pwm_us == 0.0:
            pwm_us = DEFAULT_PWM_US
        if not limits.min_us <= pwm_us <= limits.max_us:
            raise _Denied(f"Thruster check: param1 {pwm_us:g} us not in {limits.min_us:g}..{limits.max_us:g}")
        if abs(pwm_us - limits.neutral_us) < THRUSTER_CHECK_MIN_OFFSET_US:
            raise _Denied(f"Thruster check: param1 {pwm_us:g} us too near neutral")
        spin_s = 0.0 if math.isnan(cmd.p(2)) else cmd.finite(2)
        if spin_s == 0.0:
            spin_s = DEFAULT_SPIN_S
        lo, hi = THRUSTER_CHECK_SPIN_S
        if not lo <= spin_s <= hi:
            raise _Denied(f"Thruster check: param2 {spin_s:g} s not in {lo:g}..{hi:g}")
        apply = cmd.integer(3, 0, 1, nan=0) == 1
        if self.vehicle.facts().armed:
            return _Reply(MavResult.TEMPORARILY_REJECTED, [_text("Thruster check: disarm first")])
        request = ThrusterCheckRequest(pwm_us=pwm_us, spin_s=spin_s, apply=apply)
        return _Reply(_result(self.vehicle.start_thruster_check(request, peer)))

    def _preflight_calibration(self, cmd: _Command, peer: Peer) -> _Reply:
        """ArduSub's forms that this vehicle has: param3 = 1 zeroes the depth at the surface,
        param5 = 4 is the simple accelerometer calibration (QGC's "Simple Accelerometer
        Calibration"). The 6-position calibration (param5 = 1) and Level Horizon (param5 = 2,
        AHRS_TRIM) are refused with the reason; QGC shows the text in its calibration log."""
        values = [cmd.finite(i) for i in range(1, 8)]
        if not any(values):
            raise _Denied(f"{cmd.name}: no calibration chosen")
        if self.vehicle.facts().armed:
            # ArduPilot: "*preflight*, remember?"
            return _Reply(MavResult.TEMPORARILY_REJECTED, [_text("Calibration: disarm first")])
        others = [v for i, v in enumerate(values) if i not in (2, 4)]
        pressure, accel = values[2], values[4]
        if any(others) or (pressure and accel) or pressure not in (0.0, 1.0):
            return _Reply(MavResult.UNSUPPORTED, [_text("Calibration: pressure (p3 1) or accel (p5 4)")])
        if accel == 1.0:
            return _Reply(MavResult.UNSUPPORTED, [_text("Accel: 6-position not available; use simple")])
        if accel == 2.0:
            return _Reply(MavResult.UNSUPPORTED, [_text("Level: no AHRS trim here; use simple accel")])
        if accel == 4.0:
            return _Reply(_result(self.vehicle.start_accel_calibration(peer)))
        if accel:
            return _Reply(MavResult.UNSUPPORTED, [_text("Calibration: pressure (p3 1) or accel (p5 4)")])
        return _Reply(_result(self.vehicle.calibrate_pressure()))

    def _reboot(self, cmd: _Command, peer: Peer) -> _Reply:
        """PREFLIGHT_REBOOT_SHUTDOWN, ArduPilot's way: param1 1 restarts the autopilot (here the
        service on the topside computer: the vehicle file and the saved parameters are read again,
        e.g. SYSID_THISMAV), refused while armed; anything else is UNSUPPORTED (param1 2 shutdown,
        3 bootloader, param2 the onboard computer), with the reason for what QGC's menus send."""
        autopilot, computer = cmd.finite(1), cmd.finite(2)
        if autopilot == 0.0 and computer == 0.0:
            return _Reply(MavResult.ACCEPTED)  # "do nothing" for both
        if computer != 0.0:
            return _Reply(MavResult.UNSUPPORTED, [_text("Reboot: no onboard computer of ours to restart")])
        if autopilot != 1.0:
            why = {
                2.0: "Reboot: no shutdown; stop the topside service",
                3.0: "Reboot: no bootloader on a topside autopilot",
            }.get(autopilot, f"Reboot: param1 {autopilot:g}, expected 1 (restart)")
            return _Reply(MavResult.UNSUPPORTED, [_text(why)])
        if self.vehicle.facts().armed:
            return _Reply(MavResult.FAILED, [_text("Reboot: disarm first", MAV_SEVERITY_CRITICAL)])
        return _Reply(_result(self.vehicle.request_restart()))

    # ----------------------------------------------------------------------- messages on request

    def _message_reply(self, messages: list[MAVLinkMessage] | None, to: Peer | None) -> _Reply:
        if messages is None:
            return _Reply(MavResult.UNSUPPORTED)
        if not messages:
            return _Reply(MavResult.FAILED)
        return _Reply(MavResult.ACCEPTED, after=[Send(m, to=to) for m in messages])

    def _set_message_interval(self, cmd: _Command, peer: Peer) -> _Reply:
        msg_id = cmd.integer(1, 0, 2**24 - 1)
        interval = cmd.finite(2)
        if interval < -1.0 or interval > 2**31 - 1:
            raise _Denied(f"{cmd.name}: param2 {interval:g} us out of range")
        to = None if cmd.p(7) == 2.0 else peer  # param7 2 = broadcast
        return _Reply(_result(self.vehicle.set_message_interval(msg_id, round(interval), to)))

    def _get_message_interval(self, cmd: _Command, peer: Peer) -> _Reply:
        msg_id = cmd.integer(1, 0, 2**24 - 1)
        params = (float(msg_id), 0.0, 0.0, 0.0, 0.0, 0.0)
        return self._message_reply(
            self.vehicle.request_message(mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL, params, peer), peer
        )

    def _request_message(self, cmd: _Command, peer: Peer) -> _Reply:
        msg_id = cmd.integer(1, 0, 2**24 - 1)
        to = None if cmd.p(7) == 2.0 else peer  # param7 2 = broadcast
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return _Reply(MavResult.ACCEPTED, after=[Send(self.autopilot_version, to=to)])
        return self._message_reply(self.vehicle.request_message(msg_id, cmd.params[1:7], peer), to)

    def _autopilot_capabilities(self, cmd: _Command, peer: Peer) -> _Reply:
        return _Reply(MavResult.ACCEPTED, after=[Send(self.autopilot_version, to=peer)])

    def _get_home_position(self, cmd: _Command, peer: Peer) -> _Reply:
        # MAVProxy asks every 2 s until HOME_POSITION arrives: answer, never with a STATUSTEXT
        params = (0.0,) * 6
        return self._message_reply(
            self.vehicle.request_message(mavlink.MAVLINK_MSG_ID_HOME_POSITION, params, peer), peer
        )

    def _set_home(self, cmd: _Command, peer: Peer) -> _Reply:
        """DO_SET_HOME: param1 1 = here, else param5/6 lat/lon and param7 altitude AMSL (m)."""
        set_home = getattr(self.vehicle, "set_home", None)
        if set_home is None:
            return _Reply(MavResult.UNSUPPORTED)
        if cmd.p(1) == 1.0:
            return _Reply(_result(set_home(None)))
        lat, lon = self._reposition_lat_lon(cmd)
        if lat is None or lon is None:
            raise _Denied(f"{cmd.name}: param5/6 give no location")
        return _Reply(_result(set_home((lat, lon, cmd.finite(7)))))


# --------------------------------------------------------------------------- in-memory vehicle


@dataclass
class InMemoryVehicle:
    """A :class:`VehicleControl` that only records: for tests and protocol tools, not flight."""

    current_mode: Mode = Mode.MANUAL
    armed: bool = False
    depth_valid: bool = True
    attitude_valid: bool = True
    position_valid: bool = False
    mission_count: int = 0
    link_alive: bool = True
    prearm: PrearmInputs | None = None
    limits: MotorTestLimits = field(default_factory=lambda: MotorTestLimits(6, 1100.0, 1900.0, 1500.0))
    surface_alt_m: float = 0.0
    home: list[MAVLinkMessage] | None = field(default_factory=list)
    streams: dict[int, int] = field(default_factory=dict)
    calls: list[tuple[str, object]] = field(default_factory=list)
    result: MavResult = MavResult.ACCEPTED
    """what the recording methods answer."""

    def mode(self) -> Mode:
        return self.current_mode

    def facts(self) -> VehicleFacts:
        return VehicleFacts(
            armed=self.armed,
            depth_valid=self.depth_valid,
            attitude_valid=self.attitude_valid,
            position_valid=self.position_valid,
            mission_count=self.mission_count,
            link_alive=self.link_alive,
        )

    def prearm_inputs(self) -> PrearmInputs:
        if self.prearm is not None:
            return replace(self.prearm, mode=self.current_mode)
        return PrearmInputs(
            link_alive=self.link_alive,
            imu_fresh=self.attitude_valid,
            pressure_fresh=self.depth_valid,
            sensors_plausible=True,
            depth_calibrated=True,
            leak=False,
            battery_v=None,
            battery_floor_v=0.0,
            mode=self.current_mode,
            position_valid=self.position_valid,
            mission_count=self.mission_count,
        )

    def _record(self, name: str, arg: object = None) -> MavResult:
        self.calls.append((name, arg))
        return self.result

    def arm(self, force: bool) -> MavResult:
        self.armed = self.result == MavResult.ACCEPTED
        return self._record("arm", force)

    def disarm(self) -> MavResult:
        self.armed = False
        self.calls.append(("disarm", None))
        return MavResult.ACCEPTED

    def set_mode(self, mode: Mode) -> MavResult:
        if self.result == MavResult.ACCEPTED:
            self.current_mode = mode
        return self._record("set_mode", mode)

    def start_mission(self, first: int, last: int) -> MavResult:
        return self._record("start_mission", (first, last))

    def set_yaw_target(self, target: YawTarget) -> MavResult:
        return self._record("set_yaw_target", target)

    def set_speed(self, kind: SpeedKind, speed_m_s: float | None) -> MavResult:
        return self._record("set_speed", (kind, speed_m_s))

    def reposition(self, target: RepositionTarget) -> MavResult:
        return self._record("reposition", target)

    def surface_alt_amsl_m(self) -> float:
        return self.surface_alt_m

    def motor_test_limits(self) -> MotorTestLimits:
        return self.limits

    def motor_test(self, test: MotorTest) -> MavResult:
        return self._record("motor_test", test)

    def start_thruster_check(self, request: ThrusterCheckRequest, peer: Peer) -> MavResult:
        self._record("start_thruster_check", request)
        return MavResult.IN_PROGRESS

    def set_message_interval(self, msg_id: int, interval_us: int, peer: Peer | None) -> MavResult:
        self.streams[msg_id] = interval_us
        return self._record("set_message_interval", (msg_id, interval_us, peer))

    def request_message(
        self, msg_id: int, params: tuple[float, ...], peer: Peer
    ) -> list[MAVLinkMessage] | None:
        self.calls.append(("request_message", (msg_id, params, peer)))
        if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            return self.home
        if msg_id == mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            wanted = int(params[0])
            return [mavlink.MAVLink_message_interval_message(wanted, self.streams.get(wanted, -1))]
        return None

    def calibrate_pressure(self) -> MavResult:
        return self._record("calibrate_pressure")

    def start_accel_calibration(self, peer: Peer) -> MavResult:
        self._record("start_accel_calibration")
        return MavResult.IN_PROGRESS

    def request_restart(self) -> MavResult:
        return self._record("request_restart")
