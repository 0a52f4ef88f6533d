"""The ground-station side of the vehicle, sans-IO: every GCS protocol wired to the vehicle.

Messages from ground stations come in with the sender and the monotonic wall time; what to
send comes out as :class:`~autopilot.gcs.base.Send` items for the endpoint to route. This
class is the :class:`~autopilot.gcs.commands.VehicleControl` the command handler drives, and
it applies parameter changes, failsafe actions and accepted missions to the vehicle.

Wall time (``now_s``) drives protocol timeouts, telemetry rates and failsafes; the vehicle's
own time (firmware sample time) drives everything that flies.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

from autopilot.config import AXES
from autopilot.core import StepResult
from autopilot.gcs.accel_cal import AccelCalibration, AccelCalResult
from autopilot.gcs.arming import PrearmInputs, arm_decision
from autopilot.gcs.base import MAVLinkMessage, Peer, Send, statustext
from autopilot.gcs.buttons import MODE_OF, ButtonAction, ButtonFunction, JoystickButtons, next_gain
from autopilot.gcs.commands import (
    CommandHandler,
    MotorTest,
    MotorTestLimits,
    RepositionTarget,
    SpeedKind,
    ThrusterCheckRequest,
    YawTarget,
    vehicle_capabilities,
)
from autopilot.gcs.failsafe import FailsafeAction, FailsafeInputs, FailsafeMonitor, FailsafeParams
from autopilot.gcs.ftp import FtpServer
from autopilot.gcs.home import Home, HomeTracker, flown_seq, wire_seq
from autopilot.gcs.identity import GcsGate
from autopilot.gcs.linkquality import LinkCounters, LinkQualityMonitor
from autopilot.gcs.mission import VehicleLimits, save_mission
from autopilot.gcs.mission_protocol import MissionAccepted, MissionCleared, MissionServer, SetCurrent
from autopilot.gcs.modes import MavResult, Mode, VehicleFacts, forced_mode, request_mode
from autopilot.gcs.param_protocol import ParamServer
from autopilot.gcs.params import ParamStore, param_group
from autopilot.gcs.pilot import PilotParams, RcOverride, pilot_input_timed_out
from autopilot.gcs.statefiles import StateReport
from autopilot.gcs.telemetry import TelemetryScheduler, TelemetrySnapshot
from autopilot.guidance import Setpoint
from autopilot.kinematics import euler_from_quaternion
from autopilot.mission_runner import CurrentChanged, ItemReached, MissionFinished
from autopilot.thruster_check import CheckResult, CheckSettings, ThrusterCheck
from autopilot.vehicle import Vehicle
from firmware_bridge.link import LinkHealth
from firmware_bridge.messages import FirmwareStatus, ImuSample, PressureSample

log = logging.getLogger("autopilot.groundstation")

COMPONENT_ID = mav.MAV_COMP_ID_AUTOPILOT1
PLAUSIBLE_PRESSURE_PA = (50_000.0, 2_000_000.0)
HOME_INTERVAL_S = 2.0
"""HOME_POSITION is streamed at 0.5 Hz once home is known (and sent at once when it changes)."""
VELOCITY_LOOKAHEAD_S = 2.0
"""A velocity target moves the depth target this far ahead (see ``_velocity_target``)."""
THRUSTER_CHECK_LEASE_S = 0.5
"""The thruster check renews its motor test every sample for this long: samples stop, spin stops."""

_SENSORS = (
    mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mav.MAV_SYS_STATUS_SENSOR_BATTERY
)


_GUIDED_GLOBAL_FRAMES = frozenset(
    {
        mav.MAV_FRAME_GLOBAL,
        mav.MAV_FRAME_GLOBAL_INT,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    }
)
"""Frames of SET_POSITION_TARGET_GLOBAL_INT whose altitude gives a depth (surface = 0 m AMSL)."""


STREAMED_NOTICE_PERIOD_S = 5.0
"""A streamed setpoint's refusal is said at most this often (as the identity gate's notices)."""
STREAM_GAP_S = 0.6
"""Setpoints of one kind closer than this are a stream (scripts send 2–50 Hz; a slower sender
gets every answer)."""


def _warning(text: str) -> Send:
    return Send(statustext(text[:50], mav.MAV_SEVERITY_WARNING))


@dataclass
class FirmwareTimes:
    """Monotonic wall times of the last firmware frames (for freshness and failsafes)."""

    link_s: float | None = None
    imu_s: float | None = None
    pressure_s: float | None = None


class GroundStation:
    """Mission, parameter and command protocols, telemetry and failsafes for one vehicle."""

    def __init__(
        self,
        vehicle: Vehicle,
        store: ParamStore,
        *,
        mission_path: Path | None,
        wall_time_us: Callable[[], int] = lambda: time.time_ns() // 1000,
        gate: GcsGate | None = None,
        state_report: StateReport | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.store = store
        self.system_id = int(store.get("SYSID_THISMAV")) if "SYSID_THISMAV" in store else 1
        self.mission_path = mission_path
        cfg = vehicle.config
        self.limits = VehicleLimits(
            max_depth_m=self._max_depth_m(), has_position=cfg.autopilot.position_source
        )
        sid, cid = self.system_id, COMPONENT_ID
        self.home = HomeTracker(cfg.autopilot.origin_lat_lon_deg)
        """home (ArduPilot's seq 0), streamed as HOME_POSITION once known (autopilot.gcs.home)."""
        self._home_next_s = 0.0
        self.missions = MissionServer(
            system_id=sid,
            component_id=cid,
            limits=self.limits,
            items=vehicle.mission,
            persist=self._persist,
            home=lambda: self.home.home.item() if self.home.home is not None else None,
        )
        self.gate = gate if gate is not None else GcsGate(system_id=sid, component_id=cid)
        """who may change the vehicle, and the per-peer rate limits (docs/security.md)."""
        self.state_report = state_report if state_report is not None else StateReport()
        """state files refused at start: told to the first GCS, and in SYS_STATUS health."""
        self._state_told = False
        self.signing_drops: Callable[[], int] = lambda: 0
        """frames the hub's signing policy dropped (set by the composition root)."""
        self.params = ParamServer(store, system_id=sid, component_id=cid)
        self.buttons = JoystickButtons(lambda name: store.get(name) if name in store else 0.0)
        """MANUAL_CONTROL.buttons through BTNn_FUNCTION/SFUNCTION (autopilot.gcs.buttons)."""
        self.ftp = FtpServer(
            system_id=sid,
            component_id=cid,
            params=lambda: [(n, store.get(n)) for n in store.names()],
            defaults=lambda: {n: store.spec(n).default for n in store.names()},
        )
        """MAVLink FTP: @PARAM/param.pck for QGC and MAVProxy, NAK for the rest (autopilot.gcs.ftp)."""
        self.commands = CommandHandler(
            system_id=sid,
            component_id=cid,
            vehicle=self,
            capabilities=vehicle_capabilities(
                set_position_target_local_ned=True, set_position_target_global_int=True
            )
            | mav.MAV_PROTOCOL_CAPABILITY_FTP,
        )
        pwm = cfg.thrusters.pwm
        self.telemetry = TelemetryScheduler(
            system_id=sid,
            component_id=cid,
            wall_time_us=wall_time_us,
            pwm_neutral_us=pwm.neutral_us,
            pwm_half_range_us=(pwm.max_us - pwm.min_us) / 2.0,
        )
        self.failsafe = FailsafeMonitor(FailsafeParams(**store.failsafe_kwargs()))
        self.firmware = FirmwareTimes()
        self.firmware_health: LinkHealth | None = None
        """the firmware link's counters (set by the service), for the link quality."""
        self.link_quality = LinkQualityMonitor()
        """loss and CRC-error rates of the firmware link, and its warning (autopilot.gcs.linkquality)."""
        self.commands_sent = 0
        """commands written to the firmware: one per :meth:`after_step`."""
        self.restart_supported = False
        """set by a composition root that restarts the service when asked (``autopilot run``)."""
        self.restart_requested = False
        """a ground station asked for a restart (PREFLIGHT_REBOOT_SHUTDOWN): the service ends
        this run once the ACK is sent, and its composition root starts a new one."""
        self.gcs_last_s: float | None = None
        self.pilot_last_s: float | None = None
        self._told_s: dict[str, float] = {}
        self._setpoint_last_s: dict[str, float] = {}
        """when each streamed-setpoint refusal was last said (:meth:`_once_per_period`)."""
        self.rc_override = RcOverride()
        """channels held by RC_CHANNELS_OVERRIDE (scripts written for ArduSub pilot this way)."""
        self._now_s = 0.0
        self._outbox: list[Send] = []
        self._pilot_armed_s: float | None = None
        """the last MANUAL_CONTROL heard while armed (the pilot-input failsafe's clock)."""
        self._accel_cal: tuple[AccelCalibration, Peer] | None = None
        """the simple accelerometer calibration running, and who asked for it."""
        self._thruster_check: tuple[ThrusterCheck, ThrusterCheckRequest, Peer] | None = None
        """the thruster check running (autopilot.thruster_check), its request and who asked."""
        self.apply_all_params()

    def _param(self, name: str, default: float) -> float:
        return self.store.get(name) if name in self.store else default

    # -- inputs --------------------------------------------------------------------------------

    def note_firmware(self, msg: object, now_s: float) -> None:
        """Every decoded firmware frame, with its arrival time (monotonic)."""
        self.firmware.link_s = now_s
        if isinstance(msg, ImuSample):
            self.firmware.imu_s = now_s
            if self._accel_cal is not None:
                self._feed_accel_cal(msg)
            if self._thruster_check is not None:
                self._tick_thruster_check(msg)
        elif isinstance(msg, PressureSample):
            self.firmware.pressure_s = now_s
        elif isinstance(msg, FirmwareStatus):
            if self._thruster_check is not None:
                self._thruster_check[0].feed_current(msg.current_a)
            if self.firmware_health is None:
                return
            h = self.firmware_health
            counters = LinkCounters(
                h.samples, h.gaps, h.frames, h.crc_errors, self.commands_sent,
                msg.commands_received, msg.crc_errors,
            )  # fmt: skip
            for t in self.link_quality.update(counters):
                self._say(t.text, t.severity)

    def handle(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        """One message from a ground station."""
        self._now_s = now_s
        kind = msg.get_type()
        out: list[Send] = []
        authenticated = bool(getattr(msg, "_signed", False))
        admitted, refusal = self.gate.admit(msg, peer, authenticated, now_s)
        if not admitted:
            return refusal
        if kind == "HEARTBEAT":
            out += self.gate.greet(msg, peer)
            if self.gate.keeps_gcs_alive(msg, peer, authenticated):
                self.gcs_last_s = now_s
                if not self._state_told and self.state_report:
                    self._state_told = True  # the first ground station hears what was refused
                    out += [
                        Send(statustext(p.statustext(), mav.MAV_SEVERITY_ERROR))
                        for p in self.state_report.problems
                    ]
            return out
        if kind == "MANUAL_CONTROL":
            if msg.target in (0, self.system_id):
                self._pilot_heard(now_s)
                self.vehicle.set_pilot_input(msg.x, msg.y, msg.z, msg.r)
                before = (self.vehicle.armed, self.vehicle.mode)
                for action in self.buttons.update(msg.buttons):
                    self._button(action)
                out += self._heartbeat_if_changed(before)
            return out + self._drain()
        if kind == "RC_CHANNELS_OVERRIDE":
            if self._addressed(msg):
                self.rc_override.update(msg)
                self._pilot_heard(now_s)  # pilot input as MANUAL_CONTROL is, failsafe included
                if self.rc_override.active:
                    self.vehicle.set_pilot_input(*self.rc_override.sticks(), full_gain=True)
                else:
                    self.vehicle.clear_pilot_input()  # every stick channel released
            return out + self._drain()
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            return self._once_per_period(kind, self._guided_local(msg, peer), now_s)
        if kind == "SET_POSITION_TARGET_GLOBAL_INT":
            return self._once_per_period(kind, self._guided_global(msg, peer), now_s)
        if kind == "SET_ATTITUDE_TARGET":
            return self._once_per_period(kind, self._attitude_target(msg), now_s)
        if kind == "FILE_TRANSFER_PROTOCOL":
            return self.ftp.handle(msg, peer, now_s)
        if kind == "SET_HOME_POSITION":
            return self._set_home_position(msg, peer)
        if kind in ("MISSION_ITEM", "MISSION_ITEM_INT") and int(msg.current) == 2:
            if self.missions.uploading_peer != peer:
                return self._guided_item(msg, peer) + self._drain()
        if kind.startswith("MISSION_"):
            out += self.missions.handle(msg, peer, now_s)
            self._mission_events()
        elif kind.startswith("PARAM_"):
            out += self.params.handle(msg, peer, now_s)
            self.apply_pending_params()
        elif kind in ("COMMAND_LONG", "COMMAND_INT", "SET_MODE"):
            before = (self.vehicle.armed, self.vehicle.mode)
            sends = self.commands.handle(msg, peer, now_s)
            # what the vehicle said while doing it goes before the ACK, like the handler's own texts
            return self._drain() + sends + self._heartbeat_if_changed(before)
        elif kind in ("REQUEST_DATA_STREAM", "TIMESYNC", "SYSTEM_TIME"):
            out += self.telemetry.handle(msg, peer, now_s)
        return out + self._drain()

    def poll(self, now_s: float) -> list[Send]:
        """Timeouts, retries, telemetry and failsafes due at ``now_s``."""
        self._now_s = now_s
        out = self.missions.poll(now_s) + self.params.poll(now_s)
        self._mission_events()
        out += self._failsafes(now_s)
        if self._thruster_check is not None and not self._link_alive():
            self._end_thruster_check(self._thruster_check[0].abort("firmware link lost"))
        if self.pilot_last_s is not None and pilot_input_timed_out(
            self.pilot_last_s, now_s, self.vehicle.pilot_params.timeout_s
        ):
            self.pilot_last_s = None
            self.rc_override.clear()  # overrides expire with the sticks (ArduPilot RC_OVERRIDE_TIME)
            self.vehicle.clear_pilot_input()
        out += self.telemetry.poll(now_s, self.snapshot())
        out += self._home_stream(now_s)
        return out + self._drain()

    def next_deadline(self) -> float | None:
        ds = [
            d
            for d in (
                self.missions.next_deadline(),
                self.params.next_deadline(),
                self.telemetry.next_deadline(),
                self._home_next_s if self.home.known else None,
            )
            if d is not None
        ]
        return min(ds) if ds else None

    def apply_pending_params(self) -> None:
        """Accepted PARAM_SETs, applied as they arrive: the next control step, the next upload
        and the next guided target all see them (the loop is single-threaded: no step is cut)."""
        changes = self.store.take_changes()
        if changes:
            self.apply_params([name for name, _ in changes])

    def after_step(self, result: StepResult) -> list[Send]:
        """Mission progress of the step just flown, as MISSION_ITEM_REACHED / MISSION_CURRENT."""
        self.commands_sent += 1  # the service calls this once per command written
        out: list[Send] = []
        for ev in self.vehicle.take_events():
            if isinstance(ev, ItemReached):
                seq = wire_seq(ev.seq)  # ArduSub numbers from 1 (home is 0)
                out.append(Send(mav.MAVLink_mission_item_reached_message(seq)))
                self._say(f"Reached item #{seq}", mav.MAV_SEVERITY_INFO)
            elif isinstance(ev, CurrentChanged):
                out.append(Send(self.telemetry.build(mav.MAVLINK_MSG_ID_MISSION_CURRENT, self.snapshot())))
            elif isinstance(ev, MissionFinished):
                self._say("Mission complete", mav.MAV_SEVERITY_INFO)
        return [s for s in out if s.msg is not None] + self._drain()

    # -- parameters --------------------------------------------------------------------------------

    def apply_all_params(self) -> None:
        """At start-up: every stored value, except the controller choice, which the vehicle
        was built with (CTRL_TYPE, unless the command line chose another for this run)."""
        self.apply_params([n for n in self.store.names() if param_group(n)[0] != "controller"])
        self._apply_controller_gains()

    def apply_params(self, names: list[str]) -> None:
        v, s = self.vehicle, self.store
        groups = {param_group(n) for n in names}
        for group, axis in groups:
            if axis is not None and group == v.core.controller_name:
                try:
                    v.core.controller.set_axis_params(axis, self._gains(axis))
                except ValueError as exc:
                    self._say(f"{group} {axis}: {exc}"[:50], mav.MAV_SEVERITY_WARNING)
            elif group == "controller" and s.controller() != v.core.controller_name:
                v.core.set_controller(s.controller())
                self._apply_controller_gains()
                self._say(f"Controller {s.controller().upper()}", mav.MAV_SEVERITY_INFO)
            elif group == "trajectory":
                v.trajectory_limits = s.trajectory_limits()
                if v.trajectory is not None:
                    v.trajectory.set_limits(v.trajectory_limits)  # from the next move on
            elif group == "failsafe":
                self.failsafe.set_params(FailsafeParams(**s.failsafe_kwargs()))
                v.pilot_params = replace(v.pilot_params, timeout_s=self._pilot_timeout_s())
            elif group == "motors":
                v.core.direction[:] = s.motor_directions()
                v.core.set_pwm_limits(s.get("MOT_PWM_MIN"), s.get("MOT_PWM_MAX"))
                v.set_thruster_health(s.motor_health())  # the lost axes go out with _drain
            elif group == "pilot":
                v.pilot_params = PilotParams(
                    gain=self._param("PILOT_GAIN", 0.5),
                    speed_z_m_s=self._param("PILOT_SPEED_Z", 0.25),
                    timeout_s=self._pilot_timeout_s(),
                )
                # MAX_DEPTH bounds the vehicle's holds, mission validation and guided targets
                v.max_depth_m = self._max_depth_m()
                self.limits = replace(self.limits, max_depth_m=v.max_depth_m)
                self.missions.limits = self.limits

        if any(n.startswith("INS_ACCOFFS_") for n in names) and "INS_ACCOFFS_X" in s:
            v.core.estimator.accel_offset_m_s2 = (
                s.get("INS_ACCOFFS_X"),
                s.get("INS_ACCOFFS_Y"),
                s.get("INS_ACCOFFS_Z"),
            )

    def _pilot_timeout_s(self) -> float:
        """The sticks go neutral after 1 s without MANUAL_CONTROL, sooner if FS_PILOT_TIMEOUT is."""
        return min(PilotParams().timeout_s, self.failsafe.params.fs_pilot_timeout)

    def _max_depth_m(self) -> float:
        """MAX_DEPTH, never beyond the vehicle file's rating."""
        rated = self.vehicle.config.autopilot.max_depth_m
        return min(rated, self._param("MAX_DEPTH", rated))

    def _gains(self, axis: str) -> object:
        """The current controller's parameters for ``axis``, assembled from the store."""
        return self.store.gains(self.vehicle.core.controller_name, axis)

    def _apply_controller_gains(self) -> None:
        ap = self.vehicle.config.autopilot
        section = getattr(ap, self.vehicle.core.controller_name)
        for axis in section:
            try:
                self.vehicle.core.controller.set_axis_params(axis, self._gains(axis))
            except (ValueError, KeyError) as exc:
                log.warning("parameters for %s: %s", axis, exc)

    # -- missions ----------------------------------------------------------------------------------

    def _mission_events(self) -> None:
        for ev in self.missions.take_events():
            if isinstance(ev, MissionAccepted):
                self.vehicle.set_mission(ev.items)
                self._say(f"Mission of {len(ev.items)} items accepted", mav.MAV_SEVERITY_INFO)
            elif isinstance(ev, MissionCleared):
                self.vehicle.set_mission(())
                if self.vehicle.mode == Mode.AUTO:
                    self._set_mode_forced(Mode.DEPTH_HOLD, "Mission cleared: depth hold")
            elif isinstance(ev, SetCurrent):
                self.vehicle.set_current(ev.seq)
                self._outbox.append(
                    Send(self.telemetry.build(mav.MAVLINK_MSG_ID_MISSION_CURRENT, self.snapshot()))
                )

    def _persist(self, items: tuple) -> str | None:
        """Save the mission before it is accepted: None, or why it could not be saved (the
        upload is then ACKed MAV_MISSION_ERROR and the last saved mission stays)."""
        if self.mission_path is None:
            return None
        try:
            save_mission(self.mission_path, items)
        except (OSError, ValueError) as exc:
            log.warning("mission not saved to %s: %s", self.mission_path, exc)
            return f"not saved ({getattr(exc, 'strerror', None) or exc})"
        return None

    # -- guided -----------------------------------------------------------------------------------

    def _addressed(self, msg: MAVLinkMessage) -> bool:
        """For this vehicle: its system id or 0 (broadcast), and its component or 0 (all)."""
        return msg.target_system in (0, self.system_id) and msg.target_component in (0, COMPONENT_ID)

    def _guided_local(self, msg: MAVLinkMessage, peer: Peer) -> list[Send]:
        if not self._addressed(msg):
            return []
        if msg.coordinate_frame != mav.MAV_FRAME_LOCAL_NED:
            # offset and body frames are relative targets: taken as absolute they would fly elsewhere
            return [_warning(f"Guided target: frame {msg.coordinate_frame} not supported")]
        mask = msg.type_mask
        ignore_pos = bool(mask & mav.POSITION_TARGET_TYPEMASK_Z_IGNORE)
        ignore_yaw = bool(mask & mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE)
        depth = None if ignore_pos else float(msg.z)
        yaw = None if ignore_yaw else float(msg.yaw)
        x = y = None
        if self.limits.has_position and not mask & mav.POSITION_TARGET_TYPEMASK_X_IGNORE:
            x, y = float(msg.x), float(msg.y)
        speed = None
        if ignore_pos and not mask & mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE:
            depth, speed = self._velocity_target(float(msg.vz))
        return self._guided(
            Setpoint(depth_m=depth, yaw_rad=yaw, x_m=x, y_m=y, max_speed_m_s=speed),
            "SET_POSITION_TARGET_LOCAL_NED",
        )

    def _velocity_target(self, vz_m_s: float) -> tuple[float | None, float | None]:
        """A vertical-velocity target as a moving depth target: where the reference would be
        ``VELOCITY_LOOKAHEAD_S`` from now at that speed. A sender streams these (ArduPilot
        expects ≥ 1 Hz); when it stops, the vehicle comes to rest at the last target."""
        if not math.isfinite(vz_m_s):
            return math.nan, None  # refused with a reason by _guided
        traj = self.vehicle.trajectory
        if traj is None or self.vehicle.last is None or abs(vz_m_s) < 1e-3:
            return None, None
        z_ref = float(traj.sample(self.vehicle.last.time_s).eta_d[2])
        z = min(max(z_ref + vz_m_s * VELOCITY_LOOKAHEAD_S, 0.0), self.limits.max_depth_m)
        return z, min(abs(vz_m_s), self.vehicle.trajectory_limits.max_speed_m_s)

    def _guided_global(self, msg: MAVLinkMessage, peer: Peer) -> list[Send]:
        if not self._addressed(msg):
            return []
        if msg.coordinate_frame not in _GUIDED_GLOBAL_FRAMES:
            # terrain frames need an altitude above the bottom, which the vehicle does not know
            return [_warning(f"Guided target: frame {msg.coordinate_frame} not supported")]
        mask = msg.type_mask
        depth = None if mask & mav.POSITION_TARGET_TYPEMASK_Z_IGNORE else -float(msg.alt)
        if self.vehicle.mode == Mode.DEPTH_HOLD:
            # ArduSub's ALT_HOLD takes the altitude alone as the depth to hold (what scripts
            # written for a BlueROV2 send to "set target depth"); the rest is ignored there
            refused = None if depth is None else self.vehicle.depth_hold_target(depth)
            return [] if refused is None else [_warning(refused)]
        yaw = None if mask & mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE else float(msg.yaw)
        return self._guided(Setpoint(depth_m=depth, yaw_rad=yaw), "SET_POSITION_TARGET_GLOBAL_INT")

    def _pilot_heard(self, now_s: float) -> None:
        """Pilot input arrived (MANUAL_CONTROL or RC_CHANNELS_OVERRIDE): the sticks' timeout and
        the pilot-input failsafe count from now."""
        self.pilot_last_s = now_s
        self._pilot_armed_s = now_s if self.vehicle.armed else None

    def _once_per_period(self, kind: str, sends: list[Send], now_s: float) -> list[Send]:
        """A streamed setpoint's refusal: while the setpoints come as a stream (the last one of
        ``kind`` less than :data:`STREAM_GAP_S` ago; scripts send them at 10 Hz or more), each
        text at most once per :data:`STREAMED_NOTICE_PERIOD_S`, so a wrong mode is said, not
        flooded; a lone setpoint always gets its answer."""
        previous = self._setpoint_last_s.get(kind)
        self._setpoint_last_s[kind] = now_s
        streaming = previous is not None and now_s - previous < STREAM_GAP_S
        out = []
        for s in sends:
            text = getattr(s.msg, "text", None)
            last = self._told_s.get(text) if text is not None else None
            if streaming and last is not None and now_s - last < STREAMED_NOTICE_PERIOD_S:
                continue
            if text is not None:
                self._told_s[text] = now_s
            out.append(s)
        return out

    def _attitude_target(self, msg: MAVLinkMessage) -> list[Send]:
        """SET_ATTITUDE_TARGET: in DEPTH_HOLD, the roll, pitch and heading to hold (ArduSub's
        ALT_HOLD; the thrust is ignored, depth stays held); elsewhere refused with a text."""
        if not self._addressed(msg) or msg.type_mask & mav.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            return []
        try:
            angles = euler_from_quaternion(tuple(msg.q))
        except ValueError:
            angles = (math.nan, math.nan, math.nan)  # refused by the vehicle as not a rotation
        refused = self.vehicle.attitude_hold_target(*angles)
        return [] if refused is None else [_warning(refused)]

    def _guided(self, sp: Setpoint, what: str) -> list[Send]:
        """Validate a guided target like a mission item; refusals are explained, never applied."""
        v = self.vehicle
        reason = None
        if v.mode != Mode.GUIDED:
            reason = f"{what}: not in GUIDED"
        elif sp.depth_m is not None and not (
            math.isfinite(sp.depth_m) and 0.0 <= sp.depth_m <= self.limits.max_depth_m
        ):
            reason = f"Guided depth {sp.depth_m:.1f} m outside 0..{self.limits.max_depth_m:g}"
        elif sp.yaw_rad is not None and not (math.isfinite(sp.yaw_rad) and abs(sp.yaw_rad) <= 2 * math.pi):
            reason = "Guided yaw not finite or beyond 2 pi"
        elif any(a is not None and not math.isfinite(a) for a in (sp.x_m, sp.y_m)):
            reason = "Guided x/y not finite"
        elif sp == Setpoint():
            return []
        elif not v.guided_target(sp):
            reason = "Guided target refused: vehicle not flying"
        if reason:
            return [_warning(reason)]
        return []

    # -- failsafes ------------------------------------------------------------------------------

    def _failsafes(self, now_s: float) -> list[Send]:
        if self.firmware.link_s is None:
            return []  # the link never came up: a pre-arm failure, not a failsafe in flight
        st = self.vehicle.sensors.status
        inputs = FailsafeInputs(
            link_last_s=self.firmware.link_s,
            gcs_last_s=self.gcs_last_s,
            imu_last_s=self.firmware.imu_s,
            pressure_last_s=self.firmware.pressure_s,
            leak=bool(st.leak) if st is not None else False,
            battery_v=st.voltage_v if st is not None else None,
            pilot_last_s=self._pilot_armed_s if self.vehicle.armed else None,
        )
        if not self.vehicle.armed:
            self._pilot_armed_s = None  # only input heard since arming counts
        out: list[Send] = []
        for ev in self.failsafe.update(now_s, inputs):
            out.append(Send(ev.statustext()))
            if not ev.active or not self.vehicle.armed:
                continue
            if ev.action == FailsafeAction.DISARM:
                self.vehicle.disarm()
            elif ev.action == FailsafeAction.SURFACE:
                self._set_mode_forced(Mode.SURFACE, None)
            elif ev.action == FailsafeAction.DEPTH_HOLD:
                self._set_mode_forced(Mode.DEPTH_HOLD, None)
        return out

    def _set_mode_forced(self, mode: Mode, text: str | None) -> None:
        decision = forced_mode(self.vehicle.mode, mode, self.facts())
        if decision.mode is not None:
            self.vehicle.set_mode(decision.mode)
        if text:
            self._say(text, mav.MAV_SEVERITY_WARNING)

    # -- VehicleControl (what the command handler drives) -------------------------------------

    def mode(self) -> Mode:
        return self.vehicle.mode

    def _link_alive(self) -> bool:
        t = self.firmware.link_s
        return t is not None and self._now_s - t <= self.failsafe.params.fs_link_tout

    def _fresh(self, t: float | None) -> bool:
        return t is not None and self._now_s - t <= self.failsafe.params.fs_sensor_tout

    def facts(self) -> VehicleFacts:
        est = self.vehicle.last_estimate
        return VehicleFacts(
            armed=self.vehicle.armed,
            depth_valid=bool(est is not None and est.depth_valid and self._fresh(self.firmware.pressure_s)),
            attitude_valid=bool(est is not None and est.attitude_valid and self._fresh(self.firmware.imu_s)),
            position_valid=bool(est is not None and est.position_valid),
            mission_count=len(self.vehicle.mission),
            link_alive=self._link_alive(),
        )

    def prearm_inputs(self) -> PrearmInputs:
        v = self.vehicle
        est = v.last_estimate
        p = v.sensors.last_pressure
        st = v.sensors.status
        plausible = est is not None and all(math.isfinite(x) for x in est.eta) and est.attitude_valid
        if p is not None:
            plausible = plausible and PLAUSIBLE_PRESSURE_PA[0] <= p.pressure_pa <= PLAUSIBLE_PRESSURE_PA[1]
        return PrearmInputs(
            link_alive=self._link_alive(),
            imu_fresh=self._fresh(self.firmware.imu_s),
            pressure_fresh=self._fresh(self.firmware.pressure_s),
            sensors_plausible=plausible,
            depth_calibrated=v.core.estimator.calibrated,
            leak=bool(st is not None and st.leak),
            battery_v=st.voltage_v if st is not None else None,
            battery_floor_v=self.failsafe.params.fs_batt_volt,
            mode=v.mode,
            position_valid=bool(est is not None and est.position_valid),
            mission_count=len(v.mission),
        )

    def arm(self, force: bool) -> MavResult:
        if self._thruster_check is not None:
            self._end_thruster_check(self._thruster_check[0].abort("armed"))
        self.vehicle.arm()
        self._say("Armed" + (" (forced)" if force else ""), mav.MAV_SEVERITY_INFO)
        return MavResult.ACCEPTED

    def disarm(self) -> MavResult:
        if self._thruster_check is not None:  # disarm is the operator's stop
            self._end_thruster_check(self._thruster_check[0].abort("disarm"))
        if self.vehicle.armed:
            self._say("Disarmed", mav.MAV_SEVERITY_INFO)
        self.vehicle.disarm()
        return MavResult.ACCEPTED

    def set_mode(self, mode: Mode) -> MavResult:
        self.vehicle.set_mode(mode)
        return MavResult.ACCEPTED

    def start_mission(self, first: int, last: int) -> MavResult:
        if not self.vehicle.mission:
            return MavResult.FAILED
        self.vehicle.start_mission(max(0, min(flown_seq(first), len(self.vehicle.mission) - 1)))
        return MavResult.ACCEPTED

    def set_yaw_target(self, target: YawTarget) -> MavResult:
        v = self.vehicle
        if v.mode != Mode.GUIDED or v.trajectory is None:
            self._say("CONDITION_YAW: only when flying in GUIDED", mav.MAV_SEVERITY_WARNING)
            return MavResult.DENIED
        yaw = target.angle_rad
        if target.relative:
            yaw += float(v.trajectory.target.yaw_rad or 0.0)
        sp = Setpoint(
            yaw_rad=math.remainder(yaw, 2 * math.pi),
            max_yaw_rate_rad_s=target.rate_rad_s,
            yaw_direction=target.direction,
        )
        return MavResult.ACCEPTED if v.guided_target(sp) else MavResult.TEMPORARILY_REJECTED

    def set_speed(self, kind: SpeedKind, speed_m_s: float | None) -> MavResult:
        self.vehicle.set_speed(speed_m_s)
        return MavResult.ACCEPTED

    def reposition(self, target: RepositionTarget) -> MavResult:
        v = self.vehicle
        if target.depth_m is not None and not 0.0 <= target.depth_m <= self.limits.max_depth_m:
            self._say(
                f"DO_REPOSITION: depth {target.depth_m:.1f} m outside 0..{self.limits.max_depth_m:g}",
                mav.MAV_SEVERITY_WARNING,
            )
            return MavResult.DENIED
        if v.mode != Mode.GUIDED:
            v.set_mode(Mode.GUIDED)  # DO_REPOSITION switches to GUIDED, as in ArduSub
        sp = Setpoint(depth_m=target.depth_m, yaw_rad=target.yaw_rad, max_speed_m_s=target.speed_m_s)
        return MavResult.ACCEPTED if v.guided_target(sp) else MavResult.FAILED

    def surface_alt_amsl_m(self) -> float:
        return 0.0

    def motor_test_limits(self) -> MotorTestLimits:
        c = self.vehicle.core
        return MotorTestLimits(
            count=len(c.neutral_pwm), min_us=c.pwm_min_us, max_us=c.pwm_max_us, neutral_us=c.neutral_pwm[0]
        )

    def motor_test(self, test: MotorTest) -> MavResult:
        if self._thruster_check is not None:
            self._say("Motor test: thruster check running", mav.MAV_SEVERITY_WARNING)
            return MavResult.TEMPORARILY_REJECTED
        self.vehicle.motor_test(test.first - 1, test.count, test.pwm_us, test.timeout_s)
        self._say(f"Motor test: motor {test.first}, {test.pwm_us:.0f} us", mav.MAV_SEVERITY_INFO)
        return MavResult.ACCEPTED

    def set_message_interval(self, msg_id: int, interval_us: int, peer: Peer | None) -> MavResult:
        return MavResult(self.telemetry.set_message_interval(msg_id, interval_us, peer))

    def request_message(
        self, msg_id: int, params: tuple[float, ...], peer: Peer
    ) -> list[MAVLinkMessage] | None:
        if msg_id == mav.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            return [self.telemetry.message_interval(int(params[0]))] if params else None
        if msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION:
            home = self._home_message()
            return [home] if home is not None else []  # unknown home: MAV_RESULT_FAILED
        built = self.telemetry.build_all(msg_id, self.snapshot())
        return built or None

    def request_restart(self) -> MavResult:
        if not self.restart_supported:
            self._say("Reboot: not here; restart the program", mav.MAV_SEVERITY_WARNING)
            return MavResult.UNSUPPORTED
        self.restart_requested = True
        self._say("Restarting the autopilot", mav.MAV_SEVERITY_NOTICE)
        log.warning("restart asked for by a ground station")
        return MavResult.ACCEPTED

    def calibrate_pressure(self) -> MavResult:
        self.vehicle.calibrate_pressure()
        self._say("Calibrating depth at the surface", mav.MAV_SEVERITY_INFO)
        return MavResult.ACCEPTED

    def start_accel_calibration(self, peer: Peer) -> MavResult:
        if self._accel_cal is not None:
            self._say("Accel calibration already running", mav.MAV_SEVERITY_WARNING)
            return MavResult.TEMPORARILY_REJECTED
        if not self._fresh(self.firmware.imu_s):
            self._say("Accel calibration: no IMU samples", mav.MAV_SEVERITY_WARNING)
            return MavResult.FAILED
        self._accel_cal = (AccelCalibration(self.vehicle.core.estimator.gravity_m_s2), peer)
        self._say("Accel calibration: hold the vehicle level, still", mav.MAV_SEVERITY_INFO)
        return MavResult.IN_PROGRESS

    def _feed_accel_cal(self, imu: ImuSample) -> None:
        """One raw IMU sample into the running calibration; at its end the offsets go into
        INS_ACCOFFS_X/Y/Z (saved, applied to the estimator, PARAM_VALUE to every station), then
        the result as STATUSTEXT and the final COMMAND_ACK to the station that asked."""
        assert self._accel_cal is not None
        cal, peer = self._accel_cal
        if self.vehicle.armed:
            result: AccelCalResult | None = AccelCalResult(False, None, "Accel calibration FAILED: armed")
        else:
            result = cal.feed(imu.accel_m_s2)
        if result is None:
            return
        self._accel_cal = None
        ok = result.ok and result.offsets_m_s2 is not None
        if ok and result.offsets_m_s2 is not None:
            names = [f"INS_ACCOFFS_{a}" for a in "XYZ"]
            for name, value in zip(names, result.offsets_m_s2, strict=True):
                r = self.store.set(name, value)
                if not r.ok:
                    ok = False
                    self._say(f"{name}: {r.reason}"[:50], mav.MAV_SEVERITY_WARNING)
                elif not r.persisted:
                    self._say(f"{name} not saved: {r.save_error}"[:50], mav.MAV_SEVERITY_WARNING)
            self.apply_pending_params()
            count = len(self.store)
            for name in names:
                value = mav.MAVLink_param_value_message(
                    name.encode("ascii"),
                    float(self.store.get(name)),
                    mav.MAV_PARAM_TYPE_REAL32,
                    count,
                    self.store.index_of(name),
                )
                self._outbox.append(Send(value))
        log.info("accelerometer calibration: %s", result.text)
        self._say(result.text, mav.MAV_SEVERITY_INFO if ok else mav.MAV_SEVERITY_WARNING)
        result_code = MavResult.ACCEPTED if ok else MavResult.FAILED
        ack = mav.MAVLink_command_ack_message(
            mav.MAV_CMD_PREFLIGHT_CALIBRATION, int(result_code), 0, 0, peer[0], peer[1]
        )
        self._outbox.append(Send(ack, to=peer))

    def start_thruster_check(self, request: ThrusterCheckRequest, peer: Peer) -> MavResult:
        if self._thruster_check is not None:
            self._say("Thruster check already running", mav.MAV_SEVERITY_WARNING)
            return MavResult.TEMPORARILY_REJECTED
        if self._accel_cal is not None:
            self._say("Thruster check: accel calibration running", mav.MAV_SEVERITY_WARNING)
            return MavResult.TEMPORARILY_REJECTED
        if not self._fresh(self.firmware.imu_s):
            self._say("Thruster check: no IMU samples", mav.MAV_SEVERITY_WARNING)
            return MavResult.FAILED
        st = self.vehicle.sensors.status
        if st is None or not math.isfinite(st.current_a):
            self._say("Thruster check: firmware reports no current", mav.MAV_SEVERITY_WARNING)
            return MavResult.FAILED
        n = len(self.vehicle.core.neutral_pwm)
        check = ThrusterCheck(n, CheckSettings(pwm_us=request.pwm_us, spin_s=request.spin_s))
        self._thruster_check = (check, request, peer)
        self._say(
            f"Thruster check: {n} at {request.pwm_us:.0f} us, {check.duration_s:.0f} s", mav.MAV_SEVERITY_INFO
        )
        return MavResult.IN_PROGRESS

    def _tick_thruster_check(self, imu: ImuSample) -> None:
        """One IMU sample (before the vehicle's step): which thruster this step spins, or the end."""
        assert self._thruster_check is not None
        check = self._thruster_check[0]
        if self.vehicle.armed:
            result = check.abort("armed")
        else:
            step = check.tick(imu.time_boot_ms * 1e-3)
            if step.result is None:
                if step.spin is None:
                    self.vehicle.stop_motor_test()
                else:
                    self.vehicle.motor_test(step.spin, 1, step.pwm_us, THRUSTER_CHECK_LEASE_S)
                return
            result = step.result
        self._end_thruster_check(result)

    def _end_thruster_check(self, result: CheckResult) -> None:
        """Outputs neutral; each thruster's share and the summary as STATUSTEXT; MOT_n_HEALTH set for
        the flagged ones only when the request said so (param3 1); the final COMMAND_ACK."""
        assert self._thruster_check is not None
        _, request, peer = self._thruster_check
        self._thruster_check = None
        if not self.vehicle.armed:
            self.vehicle.stop_motor_test()
        for v in result.verdicts:
            flagged = v.verdict != "ok"
            self._say(v.text(), mav.MAV_SEVERITY_WARNING if flagged else mav.MAV_SEVERITY_INFO)
        ok = result.ok
        quiet = ok and not result.flagged
        self._say(result.text, mav.MAV_SEVERITY_INFO if quiet else mav.MAV_SEVERITY_WARNING)
        log.info(
            "thruster check: %s; %s",
            result.text,
            ", ".join(f"T{v.thruster} {v.rise_a:.3f} A {100 * v.share:.0f} %" for v in result.verdicts),
        )
        if ok and request.apply:
            for v in result.flagged:
                health = v.health
                if health is None:
                    continue
                name = f"MOT_{v.thruster}_HEALTH"
                r = self.store.set(name, health)
                if not r.ok:
                    ok = False
                    self._say(f"{name}: {r.reason}"[:50], mav.MAV_SEVERITY_WARNING)
                    continue
                if not r.persisted:
                    self._say(f"{name} not saved: {r.save_error}"[:50], mav.MAV_SEVERITY_WARNING)
                self._say(f"Thruster check: {name} set to {health:g}", mav.MAV_SEVERITY_WARNING)
                value = mav.MAVLink_param_value_message(
                    name.encode("ascii"),
                    float(self.store.get(name)),
                    mav.MAV_PARAM_TYPE_REAL32,
                    len(self.store),
                    self.store.index_of(name),
                )
                self._outbox.append(Send(value))
            self.apply_pending_params()  # the allocation rebuilt; the lost axes go out with _drain
        result_code = MavResult.ACCEPTED if ok else MavResult.FAILED
        ack = mav.MAVLink_command_ack_message(mav.MAV_CMD_USER_1, int(result_code), 0, 0, peer[0], peer[1])
        self._outbox.append(Send(ack, to=peer))

    # -- telemetry --------------------------------------------------------------------------------

    def snapshot(self) -> TelemetrySnapshot:
        v = self.vehicle
        r = v.last
        est = v.last_estimate
        eta = tuple(float(x) for x in est.eta) if est is not None else (0.0,) * 6
        eta_dot = tuple(float(x) for x in est.eta_dot) if est is not None else (0.0,) * 6
        nu = tuple(float(x) for x in est.nu_angular) if est is not None else (0.0, 0.0, 0.0)
        p = v.sensors.last_pressure
        st = v.sensors.status
        health = _SENSORS
        if not self._fresh(self.firmware.pressure_s):
            health &= ~mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        if not self._fresh(self.firmware.imu_s):
            health &= ~(mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL)
        present = _SENSORS | mav.MAV_SYS_STATUS_LOGGING  # persistent state (docs/bad-inputs.md)
        if not self.state_report:
            health |= mav.MAV_SYS_STATUS_LOGGING
        # QGC's Ready / Not Ready: the same pre-arm checks an arm request runs (ArduPilot sets it
        # present and enabled always, healthy when they pass)
        present |= mav.MAV_SYS_STATUS_PREARM_CHECK
        if arm_decision(self.prearm_inputs(), force=False).accepted:
            health |= mav.MAV_SYS_STATUS_PREARM_CHECK
        leak = bool(st is not None and st.leak)
        tel = v.core.controller.telemetry() if v.core.controller_name == "rac" else {}
        held = v.core.held_axes
        sigma = {a: float(tel["sigma"][i]) for i, a in enumerate(AXES) if held[i] and "sigma" in tel}
        lam = {a: float(tel["Lambda"][i]) for i, a in enumerate(AXES) if held[i] and "Lambda" in tel}
        runner = v.runner
        total = len(v.mission)
        if not total:
            state = mav.MISSION_STATE_NO_MISSION
        elif v.mode == Mode.AUTO and runner is not None and not v.mission_finished:
            state = mav.MISSION_STATE_ACTIVE
        elif v.mission_finished:
            state = mav.MISSION_STATE_COMPLETE
        else:
            state = mav.MISSION_STATE_NOT_STARTED
        return TelemetrySnapshot(
            time_boot_ms=round(r.time_s * 1000) if r is not None else 0,
            armed=v.armed,
            custom_mode=int(v.mode),
            system_status=self.failsafe.system_status(v.armed),
            eta=eta,
            eta_dot=eta_dot,
            nu_angular=nu,  # type: ignore[arg-type]
            position_valid=bool(est is not None and est.position_valid),
            pressure_pa=p.pressure_pa if p is not None else None,
            temperature_c=p.temperature_c if p is not None else None,
            surface_pressure_pa=v.core.estimator.surface_pressure_pa,
            servo_pwm_us=r.pwm_us if r is not None else v.core.neutral_pwm,
            battery_v=st.voltage_v if st is not None else None,
            battery_a=st.current_a if st is not None else None,
            battery_remaining_pct=None,
            sensors_present=present,
            sensors_enabled=present,
            sensors_health=health,
            sensors_present_ext=mav.MAV_SYS_STATUS_SENSOR_LEAK,
            sensors_enabled_ext=mav.MAV_SYS_STATUS_SENSOR_LEAK,
            sensors_health_ext=0 if leak else mav.MAV_SYS_STATUS_SENSOR_LEAK,
            mission_seq=wire_seq(v.current_seq()) if total else 0,  # ArduSub's numbering
            mission_total=total + 1 if total else 0,  # home and the items, as ArduSub counts

            mission_state=state,
            sigma=sigma,
            Lambda=lam,
            heading_deg=math.degrees(eta[5]) % 360.0,
            depth_m=eta[2],
            lat_lon_deg=self._lat_lon(eta) if est is not None and est.position_valid else None,
            panel_values={"PilotGain": v.pilot_params.gain},
            firmware_link_drop_rate=round(10000 * self.link_quality.quality.loss),
            errors_comm=self.firmware_health.crc_errors if self.firmware_health is not None else 0,
            link_quality=self.link_quality.quality if self.link_quality.reports > 1 else None,
            errors_count=(
                self.signing_drops(),
                sum(self.gate.refused.values()),
                sum(self.gate.rate_limited.values()),
                0,
            ),
        )

    # -- home -----------------------------------------------------------------------------------

    def _lat_lon(self, eta: tuple[float, ...]) -> tuple[float, float] | None:
        here = self.home.current_location(eta[0], eta[1], eta[2])
        return None if here is None else (here.lat_deg, here.lon_deg)

    def _home_message(self) -> MAVLinkMessage | None:
        return self.home.message(self.telemetry_time_usec())

    def telemetry_time_usec(self) -> int:
        r = self.vehicle.last
        return round(r.time_s * 1e6) if r is not None else 0

    def _home_stream(self, now_s: float) -> list[Send]:
        """HOME_POSITION at once when home changes, then every HOME_INTERVAL_S (QGC never asks a
        Sub for it, docs/telemetry.md)."""
        if not self.home.known or not (self.home.changed or now_s >= self._home_next_s):
            return []
        self.home.changed = False
        self._home_next_s = now_s + HOME_INTERVAL_S
        msg = self._home_message()
        return [Send(msg)] if msg is not None else []

    def set_home(self, location: tuple[float, float, float] | None) -> MavResult:
        """DO_SET_HOME / SET_HOME_POSITION: (lat°, lon°, alt m AMSL), or None for "here"."""
        if location is None:
            est = self.vehicle.last_estimate
            eta = est.eta if est is not None else (0.0,) * 6
            here = self.home.current_location(float(eta[0]), float(eta[1]), float(eta[2]))
            if here is None:
                self._say("Set home: no position source (no origin)", mav.MAV_SEVERITY_WARNING)
                return MavResult.FAILED
            home = here
        else:
            home = Home(*location)
        if not self.home.set(home):
            self._say("Set home: location out of range", mav.MAV_SEVERITY_WARNING)
            return MavResult.DENIED
        self._home_next_s = self._now_s  # send it with the next poll
        return MavResult.ACCEPTED

    def _set_home_position(self, msg: MAVLinkMessage, peer: Peer) -> list[Send]:
        if getattr(msg, "target_system", 0) not in (0, self.system_id):
            return []
        result = self.set_home((msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0))
        if result != MavResult.ACCEPTED:
            return self._drain()
        return self._home_stream(self._now_s)

    def _guided_item(self, msg: MAVLinkMessage, peer: Peer) -> list[Send]:
        """QGC's "Go to location" on a Sub: a MISSION_ITEM with current = 2 in GUIDED
        (MissionManager::writeArduPilotGuidedMissionItem), answered MISSION_ACK."""
        if not self._addressed(msg):
            return []
        ack_type = int(getattr(msg, "mission_type", 0))
        frame = int(msg.frame)
        reason = None
        depth = None
        if frame in (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            depth = -float(msg.z)
        elif frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT):
            depth = self.surface_alt_amsl_m() - float(msg.z)
        elif frame == mav.MAV_FRAME_LOCAL_NED:
            depth = float(msg.z)
        else:
            reason = f"Go to: frame {frame} not supported"
        if reason is None:
            refusals = self._guided(Setpoint(depth_m=depth), "Go to")
            reason = refusals[0].msg.text if refusals else None
        result = mav.MAV_MISSION_ACCEPTED if reason is None else mav.MAV_MISSION_ERROR
        ack = Send(mav.MAVLink_mission_ack_message(peer[0], peer[1], result, ack_type), to=peer)
        return [ack] if reason is None else [_warning(reason), ack]

    def _heartbeat_if_changed(self, before: tuple[bool, Mode]) -> list[Send]:
        """A HEARTBEAT at once when arming or the mode changed: QGC validates an arm within 1 s
        and a mode within 1.3 s, and the 1 Hz stream alone can just miss that."""
        if (self.vehicle.armed, self.vehicle.mode) == before:
            return []
        msg = self.telemetry.build(mav.MAVLINK_MSG_ID_HEARTBEAT, self.snapshot())
        return [Send(msg)] if msg is not None else []

    # -- joystick buttons -------------------------------------------------------------------------

    def _button(self, action: ButtonAction) -> None:
        """One press, as Sub::handle_jsbutton_press acts on it; what cannot be done is said."""
        f, v = action.function, self.vehicle
        if f == ButtonFunction.ARM_TOGGLE:
            f = ButtonFunction.DISARM if v.armed else ButtonFunction.ARM
        if f == ButtonFunction.ARM:
            if not v.armed:
                decision = arm_decision(self.prearm_inputs(), force=False)
                for text in decision.failures:
                    self._say(text, mav.MAV_SEVERITY_CRITICAL)
                if decision.accepted:
                    self.arm(False)
        elif f == ButtonFunction.DISARM:
            self.disarm()
        elif f in MODE_OF:
            try:
                wanted = Mode(MODE_OF[f])
            except ValueError:
                self._say(f"Button {action.button}: {f.name.lower()} not available", mav.MAV_SEVERITY_WARNING)
                return
            decision = request_mode(v.mode, wanted, self.facts())
            if not decision.accepted:
                self._say(decision.reason, mav.MAV_SEVERITY_WARNING)
            elif wanted != v.mode:
                v.set_mode(wanted)
        elif f in (ButtonFunction.GAIN_INC, ButtonFunction.GAIN_DEC, ButtonFunction.GAIN_TOGGLE):
            v.pilot_params = replace(v.pilot_params, gain=next_gain(v.pilot_params.gain, f))
            self._say(f"Pilot gain {v.pilot_params.gain:.2f}", mav.MAV_SEVERITY_INFO)
        else:
            self._say(f"Button {action.button}: {f.name.lower()}: not fitted", mav.MAV_SEVERITY_INFO)

    # -- helpers --------------------------------------------------------------------------------

    def _say(self, text: str, severity: int) -> None:
        self._outbox.append(Send(statustext(text, severity)))

    def _drain(self) -> list[Send]:
        for text, severity in self.vehicle.take_notices():  # sensor faults, lost axes
            self._say(text, severity)
        out, self._outbox = self._outbox, []
        return out
