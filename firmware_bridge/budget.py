"""The firmware link's byte budget: what a sample rate costs on a UART of a given baud
(docs/firmware-link.md, "Budget"). Sans-IO arithmetic, shared by the vehicle-file check, the
SITL's command line and its emulated UART pacing.
"""

from __future__ import annotations

from typing import TypedDict, Unpack

from firmware_bridge.link import DEFAULT_SAMPLE_COPIES, DEFAULT_UPLINK_COPIES

__all__ = ["BITS_PER_BYTE", "FRAME_BYTES", "TELEMETRY_BYTES_PER_S", "LinkLayout", "link_budget", "rate_error"]

FRAME_BYTES = {
    "SCALED_IMU": 35,
    "SCALED_PRESSURE": 26,
    "LOCAL_POSITION_NED": 40,
    "SERVO_OUTPUT_RAW": 32,
    "HEARTBEAT": 21,
    "SYS_STATUS": 52,
}
"""MAVLink 2 frame sizes on the wire, at most (zero tails trimmed make some shorter)."""
BITS_PER_BYTE = 10
"""8N1: start + 8 data + stop."""
TELEMETRY_BYTES_PER_S = FRAME_BYTES["HEARTBEAT"] + FRAME_BYTES["SYS_STATUS"]
"""The firmware's 1 Hz HEARTBEAT and SYS_STATUS (sent once each)."""


def link_budget(
    rate_hz: float,
    baud: int,
    *,
    with_position: bool = False,
    position_hz: float = 0.0,
    sample_copies: int = DEFAULT_SAMPLE_COPIES,
    command_copies: int = DEFAULT_UPLINK_COPIES,
) -> dict[str, float]:
    """Wire time of one sample and one command at ``baud``, every copy included, the highest
    sample rate the busier direction carries, and its load at ``rate_hz``.

    At 115200 baud an IMU + pressure sample is 5.3 ms and an 8-output command 2.8 ms; each sent
    twice (the defaults), 10.6 ms and 5.6 ms, so the samples top out at 93.8 Hz (187.7 Hz with
    single copies), the firmware's 1 Hz HEARTBEAT + SYS_STATUS (73 B/s) counted; ``load`` > 1
    means ``rate_hz`` does not fit. ``with_position``: a LOCAL_POSITION_NED in every sample;
    ``position_hz``: one at that rate instead (the SITL's 2 Hz fix), counted as a share of the
    link.
    """
    sample_b = FRAME_BYTES["SCALED_IMU"] + FRAME_BYTES["SCALED_PRESSURE"]
    if with_position:
        sample_b += FRAME_BYTES["LOCAL_POSITION_NED"]
    bytes_per_s = baud / BITS_PER_BYTE
    byte_s = 1.0 / bytes_per_s
    sample_s = sample_copies * sample_b * byte_s
    command_s = command_copies * FRAME_BYTES["SERVO_OUTPUT_RAW"] * byte_s
    telemetry_share = (
        TELEMETRY_BYTES_PER_S + position_hz * sample_copies * FRAME_BYTES["LOCAL_POSITION_NED"]
    ) * byte_s
    uplink_hb_share = command_copies * FRAME_BYTES["HEARTBEAT"] * byte_s
    down = rate_hz * sample_s + telemetry_share
    up = rate_hz * command_s + uplink_hb_share
    return {
        "sample_s": sample_s,
        "command_s": command_s,
        "sample_bytes": float(sample_copies * sample_b),
        "command_bytes": float(command_copies * FRAME_BYTES["SERVO_OUTPUT_RAW"]),
        "bytes_per_s": bytes_per_s,
        "telemetry_share": telemetry_share,
        "max_rate_hz": min((1.0 - telemetry_share) / sample_s, (1.0 - uplink_hb_share) / command_s),
        "load": max(down, up),
    }


class LinkLayout(TypedDict, total=False):
    """:func:`link_budget`'s keywords: what goes on the wire besides the rate."""

    with_position: bool
    position_hz: float
    sample_copies: int
    command_copies: int


def rate_error(rate_hz: float, baud: int, **layout: Unpack[LinkLayout]) -> str | None:
    """None when ``rate_hz`` fits ``baud``; otherwise why not, with the arithmetic."""
    b = link_budget(rate_hz, baud, **layout)
    if b["load"] <= 1.0:
        return None
    sample_copies = layout.get("sample_copies", DEFAULT_SAMPLE_COPIES)
    frames = "pressure + position + IMU" if layout.get("with_position") else "pressure + IMU"
    per_sample = int(b["sample_bytes"])
    other = round((b["telemetry_share"]) * b["bytes_per_s"])
    need = rate_hz * per_sample + other
    text = (
        f"{rate_hz:g} Hz does not fit {baud} baud: "
        f"{baud} / {BITS_PER_BYTE} bits = {b['bytes_per_s']:.0f} B/s; "
        f"a sample ({frames}, each frame ×{sample_copies}) is {per_sample} B = {b['sample_s'] * 1e3:.2f} ms, "
        f"{rate_hz:g} Hz × {per_sample} B + {other} B/s of heartbeat, status and position fixes = "
        f"{need:.0f} B/s, {b['load']:.0%} of the link; at most {b['max_rate_hz']:.1f} Hz"
    )
    if sample_copies > 1:
        one = link_budget(rate_hz, baud, **{**layout, "sample_copies": 1, "command_copies": 1})
        text += f" ({one['max_rate_hz']:.1f} Hz with copies: 1)"
    return text
