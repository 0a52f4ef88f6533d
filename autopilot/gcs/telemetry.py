"""Telemetry streams to the ground stations: a sans-IO rate scheduler (docs/telemetry.md).

The composition root fills one :class:`TelemetrySnapshot` per control step and calls
:meth:`TelemetryScheduler.poll` with the monotonic wall-clock ``now_s``; the scheduler answers
with every message whose interval has elapsed (HEARTBEAT at 1 Hz included), as :class:`Send`
items for every ground station (``to=None``). Rates are changed the two ways ground stations
ask: ``MAV_CMD_SET_MESSAGE_INTERVAL`` (through :meth:`set_message_interval`, called by the
command handler) and the legacy ``REQUEST_DATA_STREAM`` (MAVProxy, QGC on ArduPilot), handled
in :meth:`handle` together with ``TIMESYNC``.

Autopilot type: HEARTBEAT says ``MAV_TYPE_SUBMARINE`` and ``MAV_AUTOPILOT_ARDUPILOTMEGA``, and
``custom_mode`` carries ArduSub's mode numbers. mavutil (hence MAVProxy) picks its mode table by
``type`` alone for every autopilot but PX4 (``mode_mapping_bynumber(msg.type)`` in
``mode_string_v10`` and ``mode_mapping()``), so ``mode AUTO`` works with either GENERIC or
ARDUPILOTMEGA; QGroundControl, though, gives ArduSub's mode names and its REQUEST_DATA_STREAM
rate setup only to ARDUPILOTMEGA (its generic plugin knows no custom modes). Hence ARDUPILOTMEGA.

Never NaN where a field has no room for it: a message whose main quantity is unknown or not
finite is not sent (ATTITUDE, LOCAL_POSITION_NED, VFR_HUD, SCALED_PRESSURE), secondary
unknowns take the field's MAVLink "unknown" value (UINT16_MAX, −1, INT16_MAX) or 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import ClassVar

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.base import MAVLinkMessage, Peer, Send
from autopilot.gcs.linkquality import LinkQuality

__all__ = [
    "DEFAULT_RATES_HZ",
    "MAX_RATE_HZ",
    "STREAM_GROUPS",
    "TelemetryScheduler",
    "TelemetrySnapshot",
    "base_mode",
]

UINT16_MAX = 65535
INT16_MAX = 32767

MSG_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
MSG_SYS_STATUS = mavlink.MAVLINK_MSG_ID_SYS_STATUS
MSG_SYSTEM_TIME = mavlink.MAVLINK_MSG_ID_SYSTEM_TIME
MSG_SCALED_PRESSURE = mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE
MSG_ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
MSG_LOCAL_POSITION_NED = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
MSG_SERVO_OUTPUT_RAW = mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW
MSG_MISSION_CURRENT = mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
MSG_VFR_HUD = mavlink.MAVLINK_MSG_ID_VFR_HUD
MSG_BATTERY_STATUS = mavlink.MAVLINK_MSG_ID_BATTERY_STATUS
MSG_NAMED_VALUE_FLOAT = mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT
MSG_GLOBAL_POSITION_INT = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
MSG_RADIO_STATUS = mavlink.MAVLINK_MSG_ID_RADIO_STATUS

DEFAULT_RATES_HZ: dict[int, float] = {
    MSG_HEARTBEAT: 1.0,
    MSG_SYS_STATUS: 1.0,
    MSG_ATTITUDE: 10.0,
    MSG_LOCAL_POSITION_NED: 5.0,
    MSG_GLOBAL_POSITION_INT: 3.0,
    MSG_VFR_HUD: 4.0,
    MSG_SCALED_PRESSURE: 2.0,
    MSG_SERVO_OUTPUT_RAW: 2.0,
    MSG_BATTERY_STATUS: 1.0,
    MSG_MISSION_CURRENT: 1.0,
    MSG_SYSTEM_TIME: 0.5,
    MSG_NAMED_VALUE_FLOAT: 2.0,
    MSG_RADIO_STATUS: 1.0,
}
"""Default rate per message id, sized for a 115200-baud telemetry radio (docs/telemetry.md)."""

MAX_RATE_HZ = 50.0
"""Fastest rate a ground station may ask for; poll() runs once per control step anyway."""

STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: (MSG_SCALED_PRESSURE,),
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (MSG_SYS_STATUS, MSG_MISSION_CURRENT, MSG_RADIO_STATUS),
    mavlink.MAV_DATA_STREAM_RC_CHANNELS: (MSG_SERVO_OUTPUT_RAW,),
    mavlink.MAV_DATA_STREAM_RAW_CONTROLLER: (MSG_NAMED_VALUE_FLOAT,),
    mavlink.MAV_DATA_STREAM_POSITION: (MSG_LOCAL_POSITION_NED, MSG_GLOBAL_POSITION_INT),
    mavlink.MAV_DATA_STREAM_EXTRA1: (MSG_ATTITUDE,),
    mavlink.MAV_DATA_STREAM_EXTRA2: (MSG_VFR_HUD,),
    mavlink.MAV_DATA_STREAM_EXTRA3: (MSG_SYSTEM_TIME, MSG_BATTERY_STATUS),
}
"""REQUEST_DATA_STREAM groups → message ids, as ArduSub groups them (MAV_DATA_STREAM_ALL = all)."""

_FIXED = frozenset({MSG_HEARTBEAT})  # ground stations need the 1 Hz heartbeat to see the vehicle
_EPS_S = 1e-9  # float slack so k·interval deadlines on an exact fake clock are not missed
_GUIDED_MODES = frozenset({3, 4, 7, 16})  # ArduSub AUTO, GUIDED, CIRCLE, POSHOLD


@dataclass(frozen=True)
class TelemetrySnapshot:
    """What the vehicle knows at one control step; the composition root fills one per step."""

    time_boot_ms: int
    armed: bool
    custom_mode: int
    """ArduSub mode number (0 STABILIZE, 2 ALT_HOLD/DEPTH_HOLD, 3 AUTO, 4 GUIDED, 9 SURFACE,
    16 POSHOLD, 19 MANUAL)."""
    system_status: int
    """MAV_STATE_*."""
    eta: tuple[float, ...]
    """η = (x, y, z, φ, θ, ψ), NED position in m (z = depth) and Euler angles in rad."""
    eta_dot: tuple[float, ...]
    """η̇; the first three are the NED velocity in m/s."""
    nu_angular: tuple[float, float, float]
    """ν₂ = (p, q, r), body angular rates in rad/s."""
    position_valid: bool
    """x, y come from a position source (otherwise dead reckoning: not meaningful)."""
    pressure_pa: float | None
    temperature_c: float | None
    surface_pressure_pa: float | None
    servo_pwm_us: tuple[int, ...]
    battery_v: float | None
    battery_a: float | None
    battery_remaining_pct: int | None
    sensors_present: int
    sensors_enabled: int
    sensors_health: int
    sensors_present_ext: int
    sensors_enabled_ext: int
    sensors_health_ext: int
    """MAV_SYS_STATUS_SENSOR_EXTENDED bits: MAV_SYS_STATUS_SENSOR_LEAK lives here."""
    mission_seq: int
    mission_total: int
    mission_state: int
    """MISSION_STATE_*."""
    sigma: dict[str, float] = field(default_factory=dict)
    """RAC σ per controlled axis ("z", "yaw", …)."""
    Lambda: dict[str, float] = field(default_factory=dict)
    """RAC Λ per controlled axis."""
    heading_deg: float = 0.0
    depth_m: float = 0.0
    load_pct: float = 0.0
    firmware_link_drop_rate: int = 0
    """Control periods that lost their sample or command on the firmware link over the last
    window, in c% (0..10000), reported as SYS_STATUS drop_rate_comm (autopilot.gcs.linkquality)."""
    errors_comm: int = 0
    """Frames from the firmware rejected by their CRC (SYS_STATUS errors_comm, saturating)."""
    link_quality: LinkQuality | None = None
    """Rates of the firmware link (RADIO_STATUS); None until measured."""
    lat_lon_deg: tuple[float, float] | None = None
    """WGS84 position from the local origin when a position source is valid; None: 0/0 in
    GLOBAL_POSITION_INT (QGC still shows the depth from relative_alt)."""
    panel_values: dict[str, float] = field(default_factory=dict)
    """NAMED_VALUE_FLOATs the Sub panels of QGC read ("PilotGain", "InputHold", …)."""
    errors_count: tuple[int, int, int, int] = (0, 0, 0, 0)
    """SYS_STATUS errors_count1..4 (docs/security.md): ground-station frames dropped by signing,
    refused by the sysid allow-list, dropped by the per-peer rate limits; 4 is unused."""


def base_mode(armed: bool, custom_mode: int) -> int:
    """HEARTBEAT ``base_mode`` as ArduSub builds it (``GCS_MAVLINK_Sub::base_mode``).

    STABILIZE, MANUAL_INPUT and CUSTOM_MODE are always set, GUIDED in AUTO/GUIDED/CIRCLE/POSHOLD,
    SAFETY_ARMED when armed.
    """
    flags = (
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    )
    if custom_mode in _GUIDED_MODES:
        flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


# --------------------------------------------------------------------------- field helpers


def _finite(value: float | None) -> bool:
    return value is not None and isinstance(value, int | float) and math.isfinite(value)


def _f(value: float | None, default: float = 0.0) -> float:
    return float(value) if _finite(value) else default  # type: ignore[arg-type]


def _clamp_int(value: float | None, lo: int, hi: int, unknown: int) -> int:
    if not _finite(value):
        return unknown
    return int(min(max(round(value), lo), hi))  # type: ignore[arg-type]


def _scaled(value: float | None, k: float) -> float | None:
    return None if value is None else value * k


def _u32(value: int) -> int:
    return int(value) % 2**32 if _finite(value) and value >= 0 else 0


def _at(seq: tuple[float, ...], i: int) -> float | None:
    return seq[i] if len(seq) > i else None


def _wrap_pi(angle_rad: float) -> float:
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


def _battery_cells_mv(battery_v: float | None) -> list[int]:
    """BATTERY_STATUS.voltages: the total in cell 0 (cells unknown), overflow into cell 1, rest UINT16_MAX."""
    cells = [UINT16_MAX] * 10
    if not _finite(battery_v) or battery_v < 0:  # type: ignore[operator]
        return cells
    mv = round(battery_v * 1000.0)  # type: ignore[operator]
    if mv > UINT16_MAX - 1:
        cells[0] = UINT16_MAX - 1
        cells[1] = min(mv - (UINT16_MAX - 1), UINT16_MAX - 1)
    else:
        cells[0] = mv
    return cells


# --------------------------------------------------------------------------- scheduler


@dataclass
class _Stream:
    default_interval_s: float | None  # None: off unless asked for
    requests: dict[Peer | None, float | None] = field(default_factory=dict)  # None: disabled
    due_s: float | None = None  # None: send at the next poll

    def interval_s(self) -> float | None:
        """The fastest interval any ground station asked for (telemetry is broadcast, so one
        station's request serves all); disabled only if every request says so; else default."""
        if not self.requests:
            return self.default_interval_s
        enabled = [v for v in self.requests.values() if v is not None]
        return min(enabled) if enabled else None


class TelemetryScheduler:
    """Per-message rate scheduler; sans-IO (time comes in as ``now_s``)."""

    def __init__(
        self,
        *,
        system_id: int,
        component_id: int = 1,
        rates_hz: Mapping[int, float] | None = None,
        wall_time_us: Callable[[], int] | None = None,
        pwm_neutral_us: float = 1500.0,
        pwm_half_range_us: float = 400.0,
    ) -> None:
        """``rates_hz`` overrides :data:`DEFAULT_RATES_HZ` (0 = off until asked for);
        ``wall_time_us`` gives SYSTEM_TIME's Unix time (None: 0, the field's "unknown");
        the PWM range turns thruster outputs into VFR_HUD's throttle %."""
        self.system_id = system_id
        self.component_id = component_id
        self._wall_time_us = wall_time_us
        self._pwm_neutral_us = pwm_neutral_us
        self._pwm_half_range_us = pwm_half_range_us
        rates = dict(DEFAULT_RATES_HZ)
        for msg_id, hz in (rates_hz or {}).items():
            if msg_id not in DEFAULT_RATES_HZ:
                raise ValueError(f"telemetry rate for message id {msg_id}: not a telemetry stream")
            if not _finite(hz) or hz < 0 or hz > MAX_RATE_HZ:
                raise ValueError(
                    f"telemetry rate for message id {msg_id}: {hz!r} Hz, expected 0..{MAX_RATE_HZ}"
                )
            if msg_id in _FIXED and hz != DEFAULT_RATES_HZ[msg_id]:
                raise ValueError("the HEARTBEAT rate is fixed at 1 Hz")
            rates[msg_id] = hz
        self._streams = {msg_id: _Stream(1.0 / hz if hz > 0 else None) for msg_id, hz in rates.items()}
        self._last_now_s: float | None = None

    # ----------------------------------------------------------------- schedule

    def poll(self, now_s: float, snap: TelemetrySnapshot) -> list[Send]:
        """Every message whose interval has elapsed at ``now_s``, for every ground station."""
        self._last_now_s = now_s
        out: list[Send] = []
        for msg_id, stream in self._streams.items():
            interval = stream.interval_s()
            if interval is None:
                continue
            if stream.due_s is not None and now_s < stream.due_s - _EPS_S:
                continue
            out.extend(Send(m) for m in self._build_all(msg_id, snap))
            # keep the phase (exact counts); after a stall restart from now instead of bursting
            due = now_s if stream.due_s is None else stream.due_s
            due += interval
            stream.due_s = due if due > now_s + _EPS_S else now_s + interval
        return out

    def next_deadline(self) -> float | None:
        """When poll() next has something to send (None: nothing is scheduled)."""
        deadlines: list[float] = []
        for stream in self._streams.values():
            if stream.interval_s() is None:
                continue
            if stream.due_s is None:
                return self._last_now_s if self._last_now_s is not None else 0.0
            deadlines.append(stream.due_s)
        return min(deadlines) if deadlines else None

    def set_message_interval(self, msg_id: int, interval_us: float, peer: Peer | None) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: −1 disable, 0 default, > 0 interval in µs; returns MAV_RESULT.

        The request is ``peer``'s: the stream runs at the fastest interval any peer asked for,
        disabled only when every asking peer disabled it (see :meth:`forget_peer`). Unknown ids,
        a non-finite or < −1 interval, and disabling or changing HEARTBEAT are DENIED.
        """
        stream = self._streams.get(int(msg_id)) if _finite(msg_id) else None
        if stream is None or not _finite(interval_us) or interval_us < -1:
            return mavlink.MAV_RESULT_DENIED
        if int(msg_id) in _FIXED:
            return mavlink.MAV_RESULT_ACCEPTED if interval_us == 0 else mavlink.MAV_RESULT_DENIED
        before = stream.interval_s()
        if interval_us == 0:
            stream.requests.pop(peer, None)
        elif interval_us < 0:
            stream.requests[peer] = None
        else:
            stream.requests[peer] = max(interval_us * 1e-6, 1.0 / MAX_RATE_HZ)
        if stream.interval_s() != before:
            stream.due_s = None  # a new rate starts now; a repeated request (QGC every 10 s) changes nothing
        return mavlink.MAV_RESULT_ACCEPTED

    def forget_peer(self, peer: Peer | None) -> None:
        """Drop every rate request of a ground station that has gone away."""
        for stream in self._streams.values():
            if stream.requests.pop(peer, 0.0) != 0.0:
                stream.due_s = None

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL semantics: −1 disabled, 0 not available, > 0 the interval in µs."""
        stream = self._streams.get(msg_id)
        if stream is None:
            return 0
        interval = stream.interval_s()
        return -1 if interval is None else round(interval * 1e6)

    def message_interval(self, msg_id: int) -> MAVLinkMessage:
        """The MESSAGE_INTERVAL reply to MAV_CMD_GET_MESSAGE_INTERVAL (or REQUEST_MESSAGE 244)."""
        return mavlink.MAVLink_message_interval_message(
            _clamp_int(msg_id, 0, UINT16_MAX, 0), self.interval_us(msg_id)
        )

    # ----------------------------------------------------------------- requests

    def handle(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        """REQUEST_DATA_STREAM (legacy rates), TIMESYNC (answered to ``peer``); others: nothing."""
        kind = msg.get_type()
        if kind == "REQUEST_DATA_STREAM":
            if msg.target_system not in (0, self.system_id):
                return []
            self._request_data_stream(msg, peer)
            return []
        if kind == "TIMESYNC":
            if msg.tc1 != 0:
                return []  # a reply to someone else's request; we send none
            # timesync protocol: tc1 = our clock in ns, ts1 echoed so the sender gets its round trip
            reply = mavlink.MAVLink_timesync_message(round(now_s * 1e9), msg.ts1)
            return [Send(reply, to=peer)]
        return []  # SYSTEM_TIME from a GCS and everything else: not ours to act on

    def _request_data_stream(self, msg: MAVLinkMessage, peer: Peer) -> None:
        # ArduPilot: start_stop 0 or a rate of 0 stops the group
        hz = float(msg.req_message_rate) if msg.start_stop else 0.0
        interval_us = -1.0 if hz <= 0 else 1e6 / hz
        if msg.req_stream_id == mavlink.MAV_DATA_STREAM_ALL:
            ids: Iterable[int] = {i for group in STREAM_GROUPS.values() for i in group}
        else:
            ids = STREAM_GROUPS.get(msg.req_stream_id, ())
        for msg_id in ids:
            self.set_message_interval(msg_id, interval_us, peer)

    # ----------------------------------------------------------------- messages

    def heartbeat(self, snap: TelemetrySnapshot) -> MAVLinkMessage:
        """HEARTBEAT: MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_ARDUPILOTMEGA, ArduSub base_mode/custom_mode."""
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_SUBMARINE,
            mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode(bool(snap.armed), int(snap.custom_mode)),
            _u32(snap.custom_mode),
            _clamp_int(snap.system_status, 0, 255, mavlink.MAV_STATE_UNINIT),
            3,
        )

    def build(self, msg_id: int, snap: TelemetrySnapshot) -> MAVLinkMessage | None:
        """One message now (MAV_CMD_REQUEST_MESSAGE); None if unknown or not sendable (NaN).

        For NAMED_VALUE_FLOAT, the first value; :meth:`build_all` gives them all.
        """
        msgs = self.build_all(msg_id, snap)
        return msgs[0] if msgs else None

    def build_all(self, msg_id: int, snap: TelemetrySnapshot) -> list[MAVLinkMessage]:
        """Every instance of a message now (several NAMED_VALUE_FLOATs, one of anything else)."""
        return self._build_all(msg_id, snap)

    def _build_all(self, msg_id: int, snap: TelemetrySnapshot) -> list[MAVLinkMessage]:
        if msg_id == MSG_NAMED_VALUE_FLOAT:
            return self._named_values(snap)
        builder = self._builders.get(msg_id)
        if builder is None:
            return []
        msg = builder(self, snap)
        return [] if msg is None else [msg]

    def _sys_status(self, snap: TelemetrySnapshot) -> MAVLinkMessage:
        present = snap.sensors_present & 0xFFFFFFFF
        if snap.sensors_present_ext:
            present |= mavlink.MAV_SYS_STATUS_EXTENSION_USED  # tells readers to look at *_extended
        return mavlink.MAVLink_sys_status_message(
            present,
            snap.sensors_enabled & 0xFFFFFFFF,
            snap.sensors_health & 0xFFFFFFFF,
            _clamp_int(_f(snap.load_pct) * 10.0, 0, 1000, 0),
            _clamp_int(_scaled(snap.battery_v, 1000.0), 0, UINT16_MAX - 1, UINT16_MAX),
            _clamp_int(_scaled(snap.battery_a, 100.0), -1, INT16_MAX, -1),
            _clamp_int(snap.battery_remaining_pct, 0, 100, -1),
            _clamp_int(snap.firmware_link_drop_rate, 0, 10000, 0),
            _clamp_int(snap.errors_comm, 0, UINT16_MAX, UINT16_MAX),
            *(_clamp_int(n, 0, UINT16_MAX, UINT16_MAX) for n in snap.errors_count),
            snap.sensors_present_ext & 0xFFFFFFFF,
            snap.sensors_enabled_ext & 0xFFFFFFFF,
            snap.sensors_health_ext & 0xFFFFFFFF,
        )

    def _radio_status(self, snap: TelemetrySnapshot) -> MAVLinkMessage:
        """RADIO_STATUS of the tether (docs/telemetry.md): rssi / remrssi the share of samples /
        commands that got through and noise / remnoise the CRC-error rate of each direction, in %
        (255 unknown); rxerrors the topside's CRC errors."""
        q = snap.link_quality

        def pct(x: float | None) -> int:
            return 255 if x is None or not _finite(x) else _clamp_int(100.0 * x, 0, 100, 255)

        if q is None:
            rssi = remrssi = noise = remnoise = 255
        else:
            cmd_ok = None if q.command_loss is None else 1.0 - q.command_loss
            rssi, remrssi = pct(1.0 - q.sample_loss), pct(cmd_ok)
            noise, remnoise = pct(q.down_crc_rate), pct(q.up_crc_rate)
        rxerrors = _clamp_int(snap.errors_comm, 0, UINT16_MAX, UINT16_MAX)
        return mavlink.MAVLink_radio_status_message(rssi, remrssi, 100, noise, remnoise, rxerrors, 0)

    def _attitude(self, snap: TelemetrySnapshot) -> MAVLinkMessage | None:
        phi, theta, psi = (_at(snap.eta, i) for i in (3, 4, 5))
        if not (_finite(phi) and _finite(theta) and _finite(psi)):
            return None
        p, q, r = (_f(_at(tuple(snap.nu_angular), i)) for i in range(3))
        return mavlink.MAVLink_attitude_message(
            _u32(snap.time_boot_ms),
            _wrap_pi(phi),
            theta,
            _wrap_pi(psi),
            p,
            q,
            r,  # type: ignore[arg-type]
        )

    def _local_position_ned(self, snap: TelemetrySnapshot) -> MAVLinkMessage | None:
        z = _at(snap.eta, 2)
        if not _finite(z):
            return None
        x, y = (_f(_at(snap.eta, i)) for i in (0, 1))
        vx, vy, vz = (_f(_at(snap.eta_dot, i)) for i in (0, 1, 2))
        return mavlink.MAVLink_local_position_ned_message(_u32(snap.time_boot_ms), x, y, z, vx, vy, vz)

    def _global_position_int(self, snap: TelemetrySnapshot) -> MAVLinkMessage | None:
        """QGC's Sub depth display reads relative_alt (mm, = −depth); alt is AMSL with the
        surface at 0. lat/lon 0/0 without a position source."""
        depth = snap.depth_m
        if not _finite(depth):
            return None
        lat = lon = 0
        if snap.lat_lon_deg is not None and all(_finite(v) for v in snap.lat_lon_deg):
            lat = _clamp_int(snap.lat_lon_deg[0] * 1e7, -900_000_000, 900_000_000, 0)
            lon = _clamp_int(snap.lat_lon_deg[1] * 1e7, -1_800_000_000, 1_800_000_000, 0)
        alt_mm = _clamp_int(-depth * 1000.0, -(2**31), 2**31 - 1, 0)
        v_cm_s = [_clamp_int(_f(_at(snap.eta_dot, i)) * 100.0, -INT16_MAX, INT16_MAX, 0) for i in range(3)]
        vx, vy, vz = v_cm_s
        if not snap.position_valid:
            vx = vy = 0
        hdg = _clamp_int(snap.heading_deg * 100.0, 0, 35999, UINT16_MAX)
        return mavlink.MAVLink_global_position_int_message(
            _u32(snap.time_boot_ms), lat, lon, alt_mm, alt_mm, vx, vy, vz, hdg
        )

    def _vfr_hud(self, snap: TelemetrySnapshot) -> MAVLinkMessage | None:
        if not (_finite(snap.depth_m) and _finite(snap.heading_deg)):
            return None
        speed = math.hypot(_f(_at(snap.eta_dot, 0)), _f(_at(snap.eta_dot, 1))) if snap.position_valid else 0.0
        return mavlink.MAVLink_vfr_hud_message(
            speed,
            speed,
            round(snap.heading_deg) % 360,
            self._throttle_pct(snap.servo_pwm_us),
            -snap.depth_m,
            -_f(_at(snap.eta_dot, 2)),
        )

    def _throttle_pct(self, pwm_us: tuple[int, ...]) -> int:
        """Thruster effort for VFR_HUD: mean |PWM − neutral| over the outputs, in % of full range."""
        values = [abs(v - self._pwm_neutral_us) for v in pwm_us if _finite(v) and v > 0]
        if not values or self._pwm_half_range_us <= 0:
            return 0
        return _clamp_int(100.0 * sum(values) / len(values) / self._pwm_half_range_us, 0, 100, 0)

    def _scaled_pressure(self, snap: TelemetrySnapshot) -> MAVLinkMessage | None:
        if not _finite(snap.pressure_pa):
            return None
        press_hpa = snap.pressure_pa / 100.0  # type: ignore[operator]
        diff_hpa = (
            press_hpa - snap.surface_pressure_pa / 100.0  # type: ignore[operator]
            if _finite(snap.surface_pressure_pa)
            else 0.0
        )
        temp = None if snap.temperature_c is None else snap.temperature_c * 100.0
        return mavlink.MAVLink_scaled_pressure_message(
            _u32(snap.time_boot_ms), press_hpa, diff_hpa, _clamp_int(temp, -INT16_MAX, INT16_MAX, 0), 0
        )

    def _servo_output_raw(self, snap: TelemetrySnapshot) -> MAVLinkMessage:
        pwm = [_clamp_int(v, 0, UINT16_MAX, 0) for v in tuple(snap.servo_pwm_us)[:16]]
        pwm += [0] * (16 - len(pwm))  # 0: output not used
        return mavlink.MAVLink_servo_output_raw_message(_u32(snap.time_boot_ms * 1000), 0, *pwm)

    def _battery_status(self, snap: TelemetrySnapshot) -> MAVLinkMessage | None:
        if snap.battery_v is None and snap.battery_a is None and snap.battery_remaining_pct is None:
            return None  # no battery monitor: say nothing rather than a battery of unknowns
        return mavlink.MAVLink_battery_status_message(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_UNKNOWN,
            INT16_MAX,
            _battery_cells_mv(snap.battery_v),
            _clamp_int(_scaled(snap.battery_a, 100.0), -1, INT16_MAX, -1),
            -1,
            -1,
            _clamp_int(snap.battery_remaining_pct, 0, 100, -1),
        )

    def _mission_current(self, snap: TelemetrySnapshot) -> MAVLinkMessage:
        in_mission = 1 if snap.custom_mode == 3 else 0  # mission_mode: 1 = in mission mode (AUTO)
        return mavlink.MAVLink_mission_current_message(
            _clamp_int(snap.mission_seq, 0, UINT16_MAX, 0),
            _clamp_int(snap.mission_total, 0, UINT16_MAX, 0),
            _clamp_int(snap.mission_state, 0, 255, mavlink.MISSION_STATE_UNKNOWN),
            in_mission,
        )

    def _system_time(self, snap: TelemetrySnapshot) -> MAVLinkMessage:
        unix_us = self._wall_time_us() if self._wall_time_us is not None else 0
        return mavlink.MAVLink_system_time_message(max(int(unix_us), 0), _u32(snap.time_boot_ms))

    def _named_values(self, snap: TelemetrySnapshot) -> list[MAVLinkMessage]:
        """σ and Λ per controlled axis as NAMED_VALUE_FLOAT "SIG_Z", "LAM_Z", … (≤ 10 chars)."""
        out: list[MAVLinkMessage] = []
        t_ms = _u32(snap.time_boot_ms)
        for axis in sorted(set(snap.sigma) | set(snap.Lambda)):
            for prefix, table in (("SIG_", snap.sigma), ("LAM_", snap.Lambda)):
                value = table.get(axis)
                if not _finite(value):
                    continue
                name = (prefix + axis.upper()).encode("ascii", "replace")[:10]
                out.append(mavlink.MAVLink_named_value_float_message(t_ms, name, float(value)))  # type: ignore[arg-type]
        for name, value in sorted(snap.panel_values.items()):
            if _finite(value):
                key = name.encode("ascii")[:10]
                out.append(mavlink.MAVLink_named_value_float_message(t_ms, key, float(value)))
        return out

    _builders: ClassVar[
        dict[int, Callable[[TelemetryScheduler, TelemetrySnapshot], MAVLinkMessage | None]]
    ] = {
        MSG_HEARTBEAT: heartbeat,
        MSG_SYS_STATUS: _sys_status,
        MSG_ATTITUDE: _attitude,
        MSG_LOCAL_POSITION_NED: _local_position_ned,
        MSG_GLOBAL_POSITION_INT: _global_position_int,
        MSG_VFR_HUD: _vfr_hud,
        MSG_SCALED_PRESSURE: _scaled_pressure,
        MSG_SERVO_OUTPUT_RAW: _servo_output_raw,
        MSG_BATTERY_STATUS: _battery_status,
        MSG_MISSION_CURRENT: _mission_current,
        MSG_SYSTEM_TIME: _system_time,
        MSG_RADIO_STATUS: _radio_status,
    }
