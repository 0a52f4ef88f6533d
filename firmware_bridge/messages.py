"""Typed, decoded messages of the firmware link (see docs/firmware-link.md), in SI units.

Both sides of the link speak these: the topside decodes firmware frames into them and the
emulated firmware (``sitl``) decodes topside frames into them. No MAVLink types leak past
``firmware_bridge.link``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One IMU sample (SCALED_IMU on the wire), body frame, firmware boot time."""

    time_boot_ms: int
    accel_m_s2: Vec3  # specific force; reads (0, 0, −g) at rest, level
    gyro_rad_s: Vec3
    mag_gauss: Vec3


@dataclass(frozen=True, slots=True)
class PressureSample:
    """Absolute pressure (SCALED_PRESSURE on the wire)."""

    time_boot_ms: int
    pressure_pa: float
    temperature_c: float


@dataclass(frozen=True, slots=True)
class PositionSample:
    """Position fix from a USBL/DVL-like sensor (LOCAL_POSITION_NED on the wire), NED metres."""

    time_boot_ms: int
    position_m: Vec3


@dataclass(frozen=True, slots=True)
class FirmwareStatus:
    """Battery and leak (SYS_STATUS on the wire, leak in the extended health bits)."""

    voltage_v: float
    current_a: float
    leak: bool
    crc_errors: int | None = field(default=None, compare=False)
    """frames from the topside the firmware rejected by their CRC (SYS_STATUS errors_comm,
    saturating at 65535); None when not decoded from the wire."""
    commands_received: int | None = field(default=None, compare=False)
    """SERVO_OUTPUT_RAW commands the firmware decoded (a copy of the last one is not counted),
    modulo 65536 (SYS_STATUS errors_count2); 0 from a firmware that does not count them."""


@dataclass(frozen=True, slots=True)
class FirmwareHeartbeat:
    """The firmware's HEARTBEAT: whether it is applying commands (armed) or holding neutral."""

    armed: bool


@dataclass(frozen=True, slots=True)
class ThrusterCommand:
    """PWM for every output, stamped with the sample it answers (SERVO_OUTPUT_RAW on the wire)."""

    sample_time_ms: int
    pwm_us: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class TopsideHeartbeat:
    """The topside's HEARTBEAT: armed state (disarmed → the firmware holds every output neutral)."""

    armed: bool
