"""Pilot input: MANUAL_CONTROL (or RC_CHANNELS_OVERRIDE) → a pilot demand per mode (pure).

ArduSub's joystick convention: ``x`` forward, ``y`` right, ``r`` yaw right, each −1000…1000;
``z`` throttle 0…1000 with 500 neutral (above 500 = up). 0x7FFF (INT16_MAX) marks an axis as
unused (MAVLink), and so does anything that is not a finite number; both read as neutral. Values
out of range are clamped. No NaN leaves this module.

What the demand means depends on :data:`autopilot.gcs.modes.HELD_AXES`: the pilot drives, as a
fraction of the vehicle's maximum wrench, only the axes the controller does not hold (and, in
POSHOLD, x and y as an override of the hold, as in ArduSub); on held axes the sticks become rates
(yaw rate, climb rate) or are ignored (AUTO, GUIDED).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.gcs.base import MAVLinkMessage
from autopilot.gcs.modes import Mode

UNUSED = 0x7FFF
"""MANUAL_CONTROL value for "this axis is not used" (INT16_MAX)."""

Wrench = tuple[float, float, float, float, float, float]
ZERO_WRENCH: Wrench = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PilotParams:
    gain: float = 0.5
    """PILOT_GAIN: stick → fraction of the maximum wrench (ArduSub JS_GAIN_DEFAULT 0.5)."""
    speed_z_m_s: float = 0.25
    """PILOT_SPEED_Z: climb/descent rate at full throttle stick in DEPTH_HOLD and POSHOLD."""
    yaw_rate_max_rad_s: float = 0.35
    """yaw rate at full ``r`` stick in the modes that hold heading."""
    z_dead_zone: int = 100
    """half-width of the throttle band around 500 that means "hold depth" (ArduSub THR_DZ)."""
    timeout_s: float = 1.0
    """no MANUAL_CONTROL for this long → zero demand."""


@dataclass(frozen=True)
class PilotDemand:
    """What the sticks ask for, in body axes [x y z roll pitch yaw] (z down, SNAME)."""

    wrench: Wrench
    """fraction (−1…1) of the maximum body wrench on the axes the controller does not hold; in
    POSHOLD, a non-zero x or y overrides the horizontal hold on that axis."""
    yaw_rate_rad_s: float = 0.0
    """heading-rate demand in modes that hold yaw (0 = hold the current heading)."""
    climb_rate_m_s: float = 0.0
    """positive up; in DEPTH_HOLD and POSHOLD (0 inside the dead zone = hold depth)."""
    hold_depth: bool = False
    """the throttle is inside the dead zone: hold the current depth target."""


def _axis(value: float, lo: float, hi: float, neutral: float) -> float:
    """One stick value, clamped to lo…hi; unused (0x7FFF) or not a finite number → neutral."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return neutral
    if v == UNUSED or not math.isfinite(v):
        return neutral
    return min(max(v, lo), hi)


def _finite(value: float, default: float) -> float:
    return value if math.isfinite(value) else default


def neutral_demand(mode: Mode) -> PilotDemand:
    """Sticks centred: zero wrench and rates; in DEPTH_HOLD and POSHOLD, hold depth."""
    return PilotDemand(ZERO_WRENCH, hold_depth=mode in (Mode.DEPTH_HOLD, Mode.POSHOLD))


def pilot_demand(x: float, y: float, z: float, r: float, mode: Mode, params: PilotParams) -> PilotDemand:
    """The demand of one MANUAL_CONTROL (x, y, r in −1000…1000; z in 0…1000, 500 neutral).

    - MANUAL: wrench fractions x, y, heave, yaw moment = gain × stick; no roll/pitch input.
    - STABILIZE: x, y and heave as wrench fractions; yaw rate from ``r``; roll, pitch held level.
    - DEPTH_HOLD, POSHOLD: x, y as wrench fractions (in POSHOLD a non-zero stick overrides the
      horizontal hold, as in ArduSub); yaw rate from ``r``; climb rate from ``z`` outside the
      dead zone, scaled from its edge (0) to full stick (PILOT_SPEED_Z); inside it, hold depth.
    - SURFACE: x, y as wrench fractions and yaw rate (ArduSub: horizontal control while it rises).
    - AUTO, GUIDED: the sticks are ignored (neutral demand).

    Heave: throttle above 500 pushes up, i.e. negative body z.
    """
    gain = min(max(_finite(params.gain, 0.0), 0.0), 1.0)
    fx = _axis(x, -1000.0, 1000.0, 0.0) / 1000.0
    fy = _axis(y, -1000.0, 1000.0, 0.0) / 1000.0
    fr = _axis(r, -1000.0, 1000.0, 0.0) / 1000.0
    throttle = _axis(z, 0.0, 1000.0, 500.0) - 500.0  # −500…500, positive up
    heave = -throttle / 500.0  # body z is down
    yaw_rate = gain * fr * max(_finite(params.yaw_rate_max_rad_s, 0.0), 0.0)

    if mode == Mode.MANUAL:
        return PilotDemand((gain * fx, gain * fy, gain * heave, 0.0, 0.0, gain * fr))
    if mode == Mode.STABILIZE:
        return PilotDemand((gain * fx, gain * fy, gain * heave, 0.0, 0.0, 0.0), yaw_rate_rad_s=yaw_rate)
    horizontal: Wrench = (gain * fx, gain * fy, 0.0, 0.0, 0.0, 0.0)
    if mode in (Mode.DEPTH_HOLD, Mode.POSHOLD):
        dz = min(max(_finite(float(params.z_dead_zone), 0.0), 0.0), 499.0)
        speed = max(_finite(params.speed_z_m_s, 0.0), 0.0)
        if abs(throttle) <= dz:
            return PilotDemand(horizontal, yaw_rate_rad_s=yaw_rate, hold_depth=True)
        climb = math.copysign((abs(throttle) - dz) / (500.0 - dz), throttle) * speed
        return PilotDemand(horizontal, yaw_rate_rad_s=yaw_rate, climb_rate_m_s=climb)
    if mode == Mode.SURFACE:
        return PilotDemand(horizontal, yaw_rate_rad_s=yaw_rate)
    return neutral_demand(mode)


def pilot_demand_from_msg(
    msg: MAVLinkMessage, system_id: int, mode: Mode, params: PilotParams
) -> PilotDemand | None:
    """:func:`pilot_demand` of a MANUAL_CONTROL message; None if it is not for us (``target``)."""
    if msg.get_type() != "MANUAL_CONTROL" or msg.target not in (0, system_id):
        return None
    return pilot_demand(msg.x, msg.y, msg.z, msg.r, mode, params)


RC_FORWARD, RC_LATERAL, RC_THROTTLE, RC_YAW = 5, 6, 3, 4
"""ArduSub's channels (RCMAP_* defaults, 1-based) for what this autopilot takes from the sticks;
channels 1 and 2 (pitch, roll) and 7 on (camera, lights) are accepted and not used: the pilot
flies no roll or pitch here (the modes hold them level)."""
RC_NEUTRAL_US = 1500
RC_SPAN_US = 400.0
"""1100 … 1900 µs is full stick each way, as ArduSub maps MANUAL_CONTROL onto its channels."""
RC_IGNORE = 0xFFFF
"""RC_CHANNELS_OVERRIDE: "ignore this field" (keep the channel as it is)."""
RC_RELEASE = 0
"""RC_CHANNELS_OVERRIDE: "release the channel back to the RC radio" (a sub has none: neutral)."""


class RcOverride:
    """The channels an RC_CHANNELS_OVERRIDE holds, as ArduSub keeps them (channels 1–8).

    Each message updates the channels it names: a PWM sets one, UINT16_MAX leaves it as it was,
    0 releases it. :meth:`sticks` gives them as MANUAL_CONTROL values at full gain: ArduSub
    applies its joystick gain when it turns MANUAL_CONTROL into channels, not to a channel
    overridden directly, so 1900 µs on channel 5 is full forward whatever the pilot gain.
    """

    def __init__(self) -> None:
        self.pwm_us: dict[int, int] = {}

    def update(self, msg: MAVLinkMessage) -> None:
        for ch in range(1, 9):
            v = int(getattr(msg, f"chan{ch}_raw"))
            if v == RC_IGNORE:
                continue
            if v == RC_RELEASE:
                self.pwm_us.pop(ch, None)
            else:
                self.pwm_us[ch] = v

    @property
    def active(self) -> bool:
        """Some channel the sticks use is overridden."""
        return any(ch in self.pwm_us for ch in (RC_FORWARD, RC_LATERAL, RC_THROTTLE, RC_YAW))

    def clear(self) -> None:
        self.pwm_us.clear()

    def sticks(self) -> tuple[float, float, float, float]:
        """(x, y, z, r) in MANUAL_CONTROL units (z 0…1000, 500 neutral); a released channel is
        neutral, a PWM beyond 1100 … 1900 µs full stick."""

        def frac(ch: int) -> float:
            return min(max((self.pwm_us.get(ch, RC_NEUTRAL_US) - RC_NEUTRAL_US) / RC_SPAN_US, -1.0), 1.0)

        return (
            1000.0 * frac(RC_FORWARD),
            1000.0 * frac(RC_LATERAL),
            500.0 + 500.0 * frac(RC_THROTTLE),
            1000.0 * frac(RC_YAW),
        )


def pilot_input_timed_out(last_s: float | None, now_s: float, timeout_s: float) -> bool:
    """No MANUAL_CONTROL since ``last_s`` (None = never) for longer than ``timeout_s``."""
    if last_s is None or not math.isfinite(last_s):
        return True
    return now_s - last_s > timeout_s


def current_demand(
    sticks: tuple[float, float, float, float] | None,
    last_s: float | None,
    now_s: float,
    mode: Mode,
    params: PilotParams,
) -> PilotDemand:
    """The demand to fly now from the last (x, y, z, r) received at ``last_s``: neutral when
    there is none or it is older than ``params.timeout_s``. It is mapped in the current mode,
    so a mode change between two MANUAL_CONTROLs takes effect at once."""
    if sticks is None or pilot_input_timed_out(last_s, now_s, params.timeout_s):
        return neutral_demand(mode)
    return pilot_demand(*sticks, mode, params)
