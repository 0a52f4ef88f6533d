"""Sans-IO codec and health of the firmware link, both sides (contract: docs/firmware-link.md).

Bytes in, typed messages out (``firmware_bridge.messages``, SI units); typed messages in, bytes
out. No sockets, no asyncio, no clock: the caller passes ``now_s`` (monotonic seconds).

pymavlink's generated ``MAVLink`` class is the codec (``decode`` verifies the CRC and unpacks,
``msg.pack`` frames). Framing is done here rather than by ``parse_buffer``: on a CRC error
``parse_buffer`` consumes the whole length the bad header claimed, so one corrupted or truncated
frame also swallows the good frame behind it. :class:`MavlinkFramer` instead resynchronises one
byte after a rejected start, so only the damaged frame is lost.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from autopilot.config import PwmRange
from firmware_bridge.messages import (
    FirmwareHeartbeat,
    FirmwareStatus,
    ImuSample,
    PositionSample,
    PressureSample,
    ThrusterCommand,
    TopsideHeartbeat,
)

__all__ = [
    "DEFAULT_SAMPLE_COPIES",
    "DEFAULT_UPLINK_COPIES",
    "FIRMWARE_COMPONENT_ID",
    "G0_M_S2",
    "MAX_OUTPUTS",
    "TOPSIDE_COMPONENT_ID",
    "FirmwareLink",
    "LinkHealth",
    "MavlinkFramer",
    "TopsideLink",
    "command_stamp_ms",
]

FIRMWARE_COMPONENT_ID = mavlink.MAV_COMP_ID_PERIPHERAL  # 158
TOPSIDE_COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1  # 1
MAX_OUTPUTS = 16  # SERVO_OUTPUT_RAW carries servo1..servo16
G0_M_S2 = 9.80665  # standard gravity: the MAVLink "mG" unit of SCALED_IMU

_STX_V2 = 0xFD
_HEADER_LEN = 10
_SIGNATURE_LEN = 13
_IFLAG_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_LEAK = mavlink.MAV_SYS_STATUS_SENSOR_LEAK
_INT16 = (-32768, 32767)
_USEC_WRAP = 1 << 32  # SERVO_OUTPUT_RAW.time_usec is a uint32: it wraps every 71.6 min
DEFAULT_UPLINK_COPIES = 2
"""Each SERVO_OUTPUT_RAW and HEARTBEAT goes on the wire twice (docs/firmware-link.md, "Topside →
firmware")."""
DEFAULT_SAMPLE_COPIES = 2
"""Each frame of a sample goes on the wire twice (docs/firmware-link.md, "Firmware → topside")."""

_ID_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
_ID_SYS_STATUS = mavlink.MAVLINK_MSG_ID_SYS_STATUS
_ID_SCALED_IMU = mavlink.MAVLINK_MSG_ID_SCALED_IMU
_ID_SCALED_PRESSURE = mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE
_ID_LOCAL_POSITION_NED = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
_ID_SERVO_OUTPUT_RAW = mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW

# Longest payload each known message may have on the wire: a header claiming more is not a frame.
_MAX_PAYLOAD = {msg_id: cls.unpacker.size for msg_id, cls in mavlink.mavlink_map.items()}


# --------------------------------------------------------------------------- health


@dataclass
class LinkHealth:
    """What a pilot needs to know about the tether link, as seen by one side."""

    samples: int = 0
    """samples received: IMU samples on the topside, thruster commands on the firmware side."""
    sample_rate_hz: float = 0.0
    """smoothed rate of those samples, from their own timestamps (vehicle time, not arrival)."""
    gaps: int = 0
    """sample periods missed, from jumps in the samples' timestamps."""
    crc_errors: int = 0
    """frames rejected by their CRC (once per damaged stretch, not once per false start in it)."""
    dropped_bytes: int = 0
    """bytes that were not part of any good frame (noise, damaged or truncated frames)."""
    last_seen_s: float | None = None
    """monotonic ``now_s`` of the last good frame from the peer."""
    frames: int = 0
    """good frames from the peer."""
    ignored_frames: int = 0
    """good frames from another system or component, or of a type this side does not use."""
    invalid_frames: int = 0
    """good frames whose contents fail validation (non-finite values, wrong servo port)."""
    time_resets: int = 0
    """timestamps that went backwards (a peer restart)."""
    repeats: int = 0
    """firmware side: copies of the last command (the same stamp and values) ignored."""

    def alive(self, now_s: float, timeout_s: float) -> bool:
        """True when a good frame from the peer arrived within ``timeout_s`` of ``now_s``."""
        return self.last_seen_s is not None and now_s - self.last_seen_s <= timeout_s


class _StampTracker:
    """Rate and gaps from sample timestamps (ms); feeds a :class:`LinkHealth`."""

    _ALPHA = 0.1  # EMA weight: ~10 samples of memory
    _GAP_FACTOR = 1.5  # an interval this many periods long has lost at least one sample

    def __init__(self, health: LinkHealth, wrap_ms: int | None) -> None:
        self._health = health
        self._wrap_ms = wrap_ms
        self._last_ms: int | None = None
        self._period_ms: float | None = None
        self._dt_ema_ms: float | None = None

    def update(self, stamp_ms: int) -> None:
        h = self._health
        h.samples += 1
        last, self._last_ms = self._last_ms, stamp_ms
        if last is None:
            return
        dt = stamp_ms - last
        if self._wrap_ms is not None and dt < -self._wrap_ms // 2:
            dt += self._wrap_ms  # uint32 time_boot_ms wraps after 49.7 days
        if dt < 0:
            h.time_resets += 1
            self._period_ms = None
            return
        if dt == 0:
            return  # a repeated stamp says nothing about the rate
        period = self._period_ms
        if period is None or dt < 0.75 * period:
            self._period_ms = float(dt)  # a shorter interval reveals the true period at once
        elif dt > self._GAP_FACTOR * period:
            h.gaps += max(1, round(dt / period) - 1)
        else:
            self._period_ms = period + self._ALPHA * (dt - period)
        ema = self._dt_ema_ms
        self._dt_ema_ms = float(dt) if ema is None else ema + self._ALPHA * (dt - ema)
        h.sample_rate_hz = 1000.0 / self._dt_ema_ms


# --------------------------------------------------------------------------- framing


class MavlinkFramer:
    """Splits a MAVLink 2 byte stream into verified messages; never raises on bad bytes.

    A candidate frame starts at 0xFD with a plausible header (known message id, length within
    that message's size, no unknown incompat flag). ``MAVLink.decode`` checks its CRC. A rejected
    candidate costs one byte and the scan resumes right after its start byte, so a damaged or
    truncated frame never hides the good frame that follows it. MAVLink 1 frames are not part of
    the contract and count as dropped bytes.

    A frame byte for byte equal to the last one decoded of its message id (the second copy of a
    link with ``copies: 2``: same sequence number, same CRC) is not decoded again: the message
    decoded from the first is returned a second time, and the caller counts it a repeat.
    """

    def __init__(self, health: LinkHealth) -> None:
        self.health = health
        self._mav = mavlink.MAVLink(None)
        self._mav.robust_parsing = True
        self._buf = bytearray()
        self._resyncing = False
        self._last: dict[int, tuple[bytes, mavlink.MAVLink_message]] = {}

    def feed(self, data: bytes) -> list[mavlink.MAVLink_message]:
        buf = self._buf
        buf += data
        n = len(buf)
        out: list[mavlink.MAVLink_message] = []
        dropped = 0
        i = 0
        while i < n:
            j = buf.find(_STX_V2, i)
            if j < 0:
                dropped += n - i
                i = n
                break
            dropped += j - i
            i = j
            if n - i < _HEADER_LEN:
                break  # wait for the rest of the header
            plen = buf[i + 1]
            incompat = buf[i + 2]
            msg_id = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)
            max_len = _MAX_PAYLOAD.get(msg_id)
            if max_len is None or plen > max_len or incompat & ~_IFLAG_SIGNED:
                i += 1
                dropped += 1
                continue
            flen = _HEADER_LEN + plen + 2 + (_SIGNATURE_LEN if incompat & _IFLAG_SIGNED else 0)
            if n - i < flen:
                break  # wait for the rest of the frame
            raw = buf[i : i + flen]  # a bytearray: pymavlink's decode appends to it (zero padding)
            frame = bytes(raw)  # hashable, immutable: what a copy is compared against
            last = self._last.get(msg_id)
            if last is not None and last[0] == frame:
                msg = last[1]  # an exact copy of a frame whose CRC was checked: same message
            else:
                try:
                    msg = self._mav.decode(raw)
                except mavlink.MAVError:
                    if not self._resyncing:
                        self.health.crc_errors += 1
                        self._resyncing = True
                    i += 1
                    dropped += 1
                    continue
                self._last[msg_id] = (frame, msg)
            self._resyncing = False
            i += flen
            out.append(msg)
        if i:
            del buf[:i]
        self.health.dropped_bytes += dropped
        return out


class _Encoder:
    """Frames messages from one (system, component), keeping MAVLink's sequence number."""

    def __init__(self, system_id: int, component_id: int) -> None:
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)

    def pack(self, msg: mavlink.MAVLink_message) -> bytes:
        mav = self._mav
        data = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        return data


def command_stamp_ms(sample_time_ms: int) -> int:
    """The sample time (ms) a command answering ``sample_time_ms`` carries back, as the firmware
    decodes it: ``time_usec`` is a uint32 of microseconds, so it wraps every 2³² µs (71.6 min)."""
    return ((sample_time_ms * 1000) % _USEC_WRAP) // 1000


def _check_id(name: str, value: int) -> int:
    if not isinstance(value, int) or not 1 <= value <= 255:
        raise ValueError(f"{name} must be an integer in [1, 255], got {value!r}")
    return value


def _i16(x: float) -> int:
    """Round to int16, saturating; non-finite → 0 (never let NaN into a frame)."""
    if not math.isfinite(x):
        return 0
    return min(max(round(x), _INT16[0]), _INT16[1])


def _finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)


# --------------------------------------------------------------------------- topside side


_TOPSIDE_USES = frozenset(
    (_ID_SCALED_IMU, _ID_SCALED_PRESSURE, _ID_LOCAL_POSITION_NED, _ID_SYS_STATUS, _ID_HEARTBEAT)
)

_SAMPLE_FRAMES = frozenset((_ID_SCALED_IMU, _ID_SCALED_PRESSURE, _ID_LOCAL_POSITION_NED))
"""Frames the firmware sends more than once; a copy (the same bytes) of the last one is ignored."""

TopsideInbound = ImuSample | PressureSample | PositionSample | FirmwareStatus | FirmwareHeartbeat


class TopsideLink:
    """The autopilot's side: decodes firmware frames, encodes commands and heartbeats.

    ``encode_command`` sanitises every PWM value (non-finite → ``pwm.neutral_us``, then clamped
    to ``[pwm.min_us, pwm.max_us]`` and rounded), counts each change in ``sanitised_outputs``,
    and raises ``ValueError`` only for a structural error (more than 16 outputs, a negative or
    non-integer sample time), which is a programming error, not bad data.

    Each command and heartbeat goes on the wire ``copies`` times (default 2), the same frame back
    to back: a noisy tether loses one only when it damages every copy (at a 1 % byte error rate,
    25 % of single 28-byte commands but 6 % of pairs; a lone 21-byte heartbeat is lost 19 % of
    the time, three in a row, the firmware's 3 s, once in 150 s). The firmware ignores a copy of
    the command it has just decoded (``FirmwareLink``: the same stamp and values); a heartbeat
    copy says the same thing again. In the other
    direction the firmware sends each sample frame twice; ``receive`` ignores a frame whose bytes
    equal the last one of its type (counted in ``health.repeats``), so each sample reaches the
    vehicle once, from the first copy that survived.
    """

    def __init__(
        self,
        system_id: int = 1,
        component_id: int = TOPSIDE_COMPONENT_ID,
        firmware_component_id: int = FIRMWARE_COMPONENT_ID,
        *,
        pwm: PwmRange | None = None,
        copies: int = DEFAULT_UPLINK_COPIES,
    ) -> None:
        if type(copies) is not int or not 1 <= copies <= 4:
            raise ValueError(f"copies must be an integer in [1, 4], got {copies!r}")
        self.copies = copies
        self.system_id = _check_id("system_id", system_id)
        self.component_id = _check_id("component_id", component_id)
        self.firmware_component_id = _check_id("firmware_component_id", firmware_component_id)
        self.pwm = pwm if pwm is not None else PwmRange()
        self.health = LinkHealth()
        self.sanitised_outputs = 0
        self._framer = MavlinkFramer(self.health)
        self._encoder = _Encoder(system_id, component_id)
        self._stamps = _StampTracker(self.health, wrap_ms=1 << 32)
        self._servo_cls = mavlink.MAVLink_servo_output_raw_message
        self._hb_cls = mavlink.MAVLink_heartbeat_message
        self.on_frame: Callable[[bytes], None] | None = None
        """Called with every whole frame in (CRC checked) and out: a .tlog of the firmware link."""
        self._last_sample: dict[int, mavlink.MAVLink_message] = {}

    def receive(self, data: bytes, now_s: float) -> list[TopsideInbound]:
        """Decode one read's worth of bytes; partial frames wait for the next read."""
        out: list[TopsideInbound] = []
        h = self.health
        for m in self._framer.feed(data):
            if self.on_frame is not None:
                self.on_frame(bytes(m.get_msgbuf()))
            header = m.get_header()
            if header.srcSystem != self.system_id or header.srcComponent != self.firmware_component_id:
                h.ignored_frames += 1
                continue
            if m.get_msgId() not in _TOPSIDE_USES:
                h.ignored_frames += 1
                continue
            h.frames += 1
            h.last_seen_s = now_s
            msg_id = m.get_msgId()
            if msg_id in _SAMPLE_FRAMES:
                # the framer hands back the same message for a byte-identical frame
                if m is self._last_sample.get(msg_id):
                    h.repeats += 1  # a copy of the frame just decoded (the firmware sends two)
                    continue
                self._last_sample[msg_id] = m
            decoded = self._decode(m)
            if decoded is not None:
                out.append(decoded)
        return out

    def _decode(self, m: mavlink.MAVLink_message) -> TopsideInbound | None:
        h = self.health
        msg_id = m.get_msgId()
        if msg_id == _ID_SCALED_IMU:
            self._stamps.update(m.time_boot_ms)
            s = G0_M_S2 / 1000.0
            return ImuSample(
                time_boot_ms=m.time_boot_ms,
                accel_m_s2=(m.xacc * s, m.yacc * s, m.zacc * s),
                gyro_rad_s=(m.xgyro / 1000.0, m.ygyro / 1000.0, m.zgyro / 1000.0),
                mag_gauss=(m.xmag / 1000.0, m.ymag / 1000.0, m.zmag / 1000.0),
            )
        if msg_id == _ID_SCALED_PRESSURE:
            if not _finite(m.press_abs) or m.press_abs < 0:
                h.invalid_frames += 1
                return None
            return PressureSample(m.time_boot_ms, m.press_abs * 100.0, m.temperature / 100.0)
        if msg_id == _ID_LOCAL_POSITION_NED:
            if not _finite(m.x, m.y, m.z):
                h.invalid_frames += 1
                return None
            return PositionSample(m.time_boot_ms, (m.x, m.y, m.z))
        if msg_id == _ID_SYS_STATUS:
            leak = bool(
                m.onboard_control_sensors_present_extended & _LEAK
                and not m.onboard_control_sensors_health_extended & _LEAK
            )
            current_a = math.nan if m.current_battery < 0 else m.current_battery / 100.0
            return FirmwareStatus(
                m.voltage_battery / 1000.0,
                current_a,
                leak,
                crc_errors=m.errors_comm,
                commands_received=m.errors_count2,
            )
        return FirmwareHeartbeat(armed=bool(m.base_mode & _ARMED))  # the only one left: HEARTBEAT

    def encode_command(self, cmd: ThrusterCommand) -> bytes:
        """SERVO_OUTPUT_RAW: time_usec = answered sample's time_boot_ms × 1000 (mod 2³²), port 0;
        the frame ``copies`` times (the same bytes, the same sequence number)."""
        t_ms = cmd.sample_time_ms
        if isinstance(t_ms, bool) or not isinstance(t_ms, int) or t_ms < 0:
            raise ValueError(f"sample_time_ms must be a non-negative integer, got {t_ms!r}")
        values = cmd.pwm_us
        if len(values) > MAX_OUTPUTS:
            raise ValueError(f"at most {MAX_OUTPUTS} outputs fit SERVO_OUTPUT_RAW, got {len(values)}")
        lo, hi, neutral = self.pwm.min_us, self.pwm.max_us, self.pwm.neutral_us
        raw = [0] * MAX_OUTPUTS
        for k, v in enumerate(values):
            if lo <= v <= hi:  # False for NaN
                raw[k] = round(v)
            else:
                self.sanitised_outputs += 1
                raw[k] = round(min(max(v, lo), hi) if math.isfinite(v) else neutral)
        frame = self._encoder.pack(self._servo_cls((t_ms * 1000) % _USEC_WRAP, 0, *raw))
        return self._copies(frame)

    def encode_heartbeat(self, hb: TopsideHeartbeat) -> bytes:
        """HEARTBEAT from the autopilot component; SAFETY_ARMED in base_mode when armed; ``copies``
        times."""
        base_mode = _ARMED if hb.armed else 0
        status = mavlink.MAV_STATE_ACTIVE if hb.armed else mavlink.MAV_STATE_STANDBY
        msg = self._hb_cls(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC, base_mode, 0, status, 3)
        return self._copies(self._encoder.pack(msg))

    def _copies(self, frame: bytes) -> bytes:
        if self.on_frame is not None:
            for _ in range(self.copies):
                self.on_frame(frame)
        return frame * self.copies


# --------------------------------------------------------------------------- firmware side


FirmwareInbound = ThrusterCommand | TopsideHeartbeat


class FirmwareLink:
    """The firmware's side (what the real microcontroller implements in C).

    Decodes SERVO_OUTPUT_RAW (port 0) and HEARTBEAT from the topside component into
    :class:`ThrusterCommand` (the first ``output_count`` raw values, 0 = output unused) and
    :class:`TopsideHeartbeat`; encodes samples, heartbeats and status. Range checks of the PWM
    values are the firmware's job (it clamps), not the codec's. A command equal to the last one
    decoded (the same ``time_usec`` and servo values: the topside sends each one twice) is a
    repeat: counted in ``health.repeats`` and not returned, so ``health.samples`` (SYS_STATUS
    ``errors_count2``) counts commands, not copies.
    """

    def __init__(
        self,
        system_id: int = 1,
        component_id: int = FIRMWARE_COMPONENT_ID,
        topside_component_id: int = TOPSIDE_COMPONENT_ID,
        *,
        output_count: int = MAX_OUTPUTS,
        sample_copies: int = DEFAULT_SAMPLE_COPIES,
    ) -> None:
        if type(sample_copies) is not int or not 1 <= sample_copies <= 4:
            raise ValueError(f"sample_copies must be an integer in [1, 4], got {sample_copies!r}")
        self.sample_copies = sample_copies
        self.system_id = _check_id("system_id", system_id)
        self.component_id = _check_id("component_id", component_id)
        self.topside_component_id = _check_id("topside_component_id", topside_component_id)
        if not 1 <= output_count <= MAX_OUTPUTS:
            raise ValueError(f"output_count must be in [1, {MAX_OUTPUTS}], got {output_count}")
        self.output_count = output_count
        self.health = LinkHealth()
        self._framer = MavlinkFramer(self.health)
        self._encoder = _Encoder(system_id, component_id)
        self._stamps = _StampTracker(self.health, wrap_ms=None)
        self._imu_cls = mavlink.MAVLink_scaled_imu_message
        self._press_cls = mavlink.MAVLink_scaled_pressure_message
        self._pos_cls = mavlink.MAVLink_local_position_ned_message
        self._servo_fields = tuple(f"servo{k}_raw" for k in range(1, output_count + 1))
        self._servo_all = tuple(f"servo{k}_raw" for k in range(1, MAX_OUTPUTS + 1))
        self._last_command: tuple[int, ...] | None = None

    def receive(self, data: bytes, now_s: float) -> list[FirmwareInbound]:
        out: list[FirmwareInbound] = []
        h = self.health
        for m in self._framer.feed(data):
            header = m.get_header()
            if header.srcSystem != self.system_id or header.srcComponent != self.topside_component_id:
                h.ignored_frames += 1
                continue
            msg_id = m.get_msgId()
            if msg_id == _ID_SERVO_OUTPUT_RAW:
                h.frames += 1
                h.last_seen_s = now_s
                if m.port != 0:
                    h.invalid_frames += 1
                    continue
                key = (m.time_usec, *(getattr(m, name) for name in self._servo_all))
                if key == self._last_command:
                    h.repeats += 1  # a copy of the command just decoded
                    continue
                self._last_command = key
                t_ms = m.time_usec // 1000
                self._stamps.update(t_ms)
                raw = tuple(getattr(m, name) for name in self._servo_fields)
                out.append(ThrusterCommand(t_ms, raw))
            elif msg_id == _ID_HEARTBEAT:
                h.frames += 1
                h.last_seen_s = now_s
                out.append(TopsideHeartbeat(armed=bool(m.base_mode & _ARMED)))
            else:
                h.ignored_frames += 1
        return out

    def encode_sample(
        self, imu: ImuSample, pressure: PressureSample, position: PositionSample | None
    ) -> bytes:
        """SCALED_PRESSURE, [LOCAL_POSITION_NED], then SCALED_IMU last: the IMU closes the sample.
        Each frame ``sample_copies`` times in a row (the same bytes): P P [L L] I I by default."""
        t = pressure.time_boot_ms & 0xFFFFFFFF
        parts = [
            self._encoder.pack(
                self._press_cls(t, pressure.pressure_pa / 100.0, 0.0, _i16(pressure.temperature_c * 100.0))
            )
        ]
        if position is not None:
            x, y, z = position.position_m
            tp = position.time_boot_ms & 0xFFFFFFFF
            parts.append(self._encoder.pack(self._pos_cls(tp, x, y, z, 0.0, 0.0, 0.0)))
        k = 1000.0 / G0_M_S2  # m/s² → mG
        acc = [_i16(v * k) for v in imu.accel_m_s2]
        gyro = [_i16(v * 1000.0) for v in imu.gyro_rad_s]  # rad/s → mrad/s
        mag = [_i16(v * 1000.0) for v in imu.mag_gauss]  # gauss → mgauss
        parts.append(self._encoder.pack(self._imu_cls(imu.time_boot_ms & 0xFFFFFFFF, *acc, *gyro, *mag)))
        return b"".join(p * self.sample_copies for p in parts)

    def encode_heartbeat(self, hb: FirmwareHeartbeat) -> bytes:
        """HEARTBEAT: onboard controller, autopilot INVALID, SAFETY_ARMED while applying commands."""
        base_mode = _ARMED if hb.armed else 0
        status = mavlink.MAV_STATE_ACTIVE if hb.armed else mavlink.MAV_STATE_STANDBY
        msg = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, base_mode, 0, status, 3
        )
        return self._encoder.pack(msg)

    def encode_status(self, st: FirmwareStatus) -> bytes:
        """SYS_STATUS: battery in mV and cA; leak = LEAK present with its extended health bit cleared;
        ``errors_comm`` the CRC errors and ``errors_count1`` the dropped bytes this side has counted
        (saturating), ``errors_count2`` the commands it decoded (modulo 65536: the topside takes
        differences, to tell commands lost on the way up)."""
        volt_mv = round(st.voltage_v * 1000.0) if math.isfinite(st.voltage_v) else 0xFFFF
        volt_mv = min(max(volt_mv, 0), 0xFFFF)
        current_ca = _i16(st.current_a * 100.0) if math.isfinite(st.current_a) else -1
        health_ext = 0 if st.leak else _LEAK
        # errors_comm: CRC errors, errors_count1: dropped bytes, of what the topside sent (saturating)
        crc_errors = min(self.health.crc_errors, 0xFFFF)
        dropped = min(self.health.dropped_bytes, 0xFFFF)
        commands = self.health.samples & 0xFFFF
        msg = mavlink.MAVLink_sys_status_message(
            0, 0, 0, 0, volt_mv, current_ca, -1, 0, crc_errors, dropped, commands, 0, 0,
            _LEAK, _LEAK, health_ext,
        )  # fmt: skip
        return self._encoder.pack(msg)
