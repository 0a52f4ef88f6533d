"""The firmware-link codec (firmware_bridge.link), both sides, through real MAVLink bytes; no sockets."""

from __future__ import annotations

import itertools
import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from autopilot.config import PwmRange
from firmware_bridge.link import G0_M_S2, FirmwareLink, LinkHealth, MavlinkFramer, TopsideLink
from firmware_bridge.messages import (
    FirmwareHeartbeat,
    FirmwareStatus,
    ImuSample,
    PositionSample,
    PressureSample,
    ThrusterCommand,
    TopsideHeartbeat,
)

IMU = ImuSample(1050, (0.12, -0.3, -9.81), (0.011, -0.022, 0.5), (0.21, -0.05, 0.42))
PRESSURE = PressureSample(1050, 104268.5, 19.87)
POSITION = PositionSample(1050, (1.25, -0.5, 0.3))


def sample_bytes(fw: FirmwareLink, t_ms: int, *, position: bool = False) -> bytes:
    imu = ImuSample(t_ms, IMU.accel_m_s2, IMU.gyro_rad_s, IMU.mag_gauss)
    press = PressureSample(t_ms, PRESSURE.pressure_pa, PRESSURE.temperature_c)
    pos = PositionSample(t_ms, POSITION.position_m) if position else None
    return fw.encode_sample(imu, press, pos)


def frames_of(data: bytes) -> list[mavlink.MAVLink_message]:
    """Independent decoder: pymavlink's own parse_buffer."""
    mav = mavlink.MAVLink(None)
    return mav.parse_buffer(data) or []


def stream_of_samples(n: int, period_ms: int = 50) -> tuple[bytes, list[bytes]]:
    fw = FirmwareLink()
    chunks = [sample_bytes(fw, k * period_ms, position=k % 4 == 0) for k in range(n)]
    chunks.insert(3, fw.encode_heartbeat(FirmwareHeartbeat(True)))
    chunks.insert(5, fw.encode_status(FirmwareStatus(47.9, 2.5, False)))
    return b"".join(chunks), chunks


# --------------------------------------------------------------------------- firmware → topside


def test_sample_round_trip_in_si_units() -> None:
    fw, top = FirmwareLink(), TopsideLink()
    out = top.receive(fw.encode_sample(IMU, PRESSURE, POSITION), now_s=10.0)
    # each frame twice (P P L L I I); the copies are ignored, the IMU closes the sample
    assert [type(m) for m in out] == [PressureSample, PositionSample, ImuSample]
    press, pos, imu = out
    assert press.time_boot_ms == pos.time_boot_ms == imu.time_boot_ms == 1050
    assert press.pressure_pa == pytest.approx(PRESSURE.pressure_pa, abs=0.01)  # float32 hPa
    assert press.temperature_c == pytest.approx(19.87, abs=0.005)
    assert pos.position_m == pytest.approx(POSITION.position_m, abs=1e-6)
    mg = G0_M_S2 / 1000.0  # one LSB of the wire format
    assert imu.accel_m_s2 == pytest.approx(IMU.accel_m_s2, abs=mg / 2 + 1e-12)
    assert imu.gyro_rad_s == pytest.approx(IMU.gyro_rad_s, abs=0.0005 + 1e-12)
    assert imu.mag_gauss == pytest.approx(IMU.mag_gauss, abs=0.0005 + 1e-12)
    assert top.health.samples == 1 and top.health.frames == 6 and top.health.repeats == 3
    assert top.health.last_seen_s == 10.0


def test_wire_units_and_ids_read_by_an_independent_decoder() -> None:
    fw = FirmwareLink(system_id=7)
    frames = frames_of(fw.encode_sample(IMU, PRESSURE, None))
    kinds = [f.get_type() for f in frames]
    assert kinds == ["SCALED_PRESSURE", "SCALED_PRESSURE", "SCALED_IMU", "SCALED_IMU"]  # two copies
    assert [bytes(f.get_msgbuf()) for f in frames[::2]] == [bytes(f.get_msgbuf()) for f in frames[1::2]]
    press, _, imu, _ = frames
    assert len(FirmwareLink(sample_copies=1).encode_sample(IMU, PRESSURE, None)) == 26 + 35 - 1  # one copy
    for f in frames:
        assert (f.get_srcSystem(), f.get_srcComponent()) == (7, mavlink.MAV_COMP_ID_PERIPHERAL)
    assert press.press_abs == pytest.approx(1042.685, abs=1e-3)  # hPa
    assert press.temperature == 1987  # cdegC
    assert (imu.xacc, imu.yacc, imu.zacc) == (12, -31, -1000)  # mG
    assert (imu.xgyro, imu.ygyro, imu.zgyro) == (11, -22, 500)  # mrad/s
    assert (imu.xmag, imu.ymag, imu.zmag) == (210, -50, 420)  # mgauss


def test_out_of_range_and_nan_sensor_values_saturate_never_crash() -> None:
    fw, top = FirmwareLink(), TopsideLink()
    imu = ImuSample(0, (1e6, -1e6, math.nan), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    (_, decoded) = top.receive(fw.encode_sample(imu, PRESSURE, None), 0.0)
    assert decoded.accel_m_s2[0] == pytest.approx(32767 * G0_M_S2 / 1000)
    assert decoded.accel_m_s2[1] == pytest.approx(-32768 * G0_M_S2 / 1000)
    assert decoded.accel_m_s2[2] == 0.0
    bad_pressure = PressureSample(0, math.nan, 20.0)
    out = top.receive(fw.encode_sample(IMU, bad_pressure, None), 0.0)
    assert [type(m) for m in out] == [ImuSample]  # a NaN pressure is dropped, and counted
    assert top.health.invalid_frames == 1


@pytest.mark.parametrize("leak", [False, True])
def test_status_and_heartbeat_round_trip(leak: bool) -> None:
    fw, top = FirmwareLink(), TopsideLink()
    data = fw.encode_heartbeat(FirmwareHeartbeat(armed=leak)) + fw.encode_status(
        FirmwareStatus(48.0, 3.21, leak)
    )
    hb, status = top.receive(data, 1.0)
    assert hb == FirmwareHeartbeat(armed=leak)
    assert status == FirmwareStatus(48.0, pytest.approx(3.21), leak)
    raw_hb, raw_st = frames_of(data)
    assert raw_hb.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
    assert raw_hb.autopilot == mavlink.MAV_AUTOPILOT_INVALID
    assert bool(raw_hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED) == leak
    assert raw_st.voltage_battery == 48000 and raw_st.current_battery == 321
    assert raw_st.onboard_control_sensors_present_extended & mavlink.MAV_SYS_STATUS_SENSOR_LEAK
    healthy = bool(raw_st.onboard_control_sensors_health_extended & mavlink.MAV_SYS_STATUS_SENSOR_LEAK)
    assert healthy == (not leak)


# --------------------------------------------------------------------------- topside → firmware


def test_command_round_trip_and_wire_format() -> None:
    top, fw = TopsideLink(), FirmwareLink(output_count=6)
    pwm = (1500, 1620, 1380, 1500, 1900, 1100)
    data = top.encode_command(ThrusterCommand(2350, pwm)) + top.encode_heartbeat(TopsideHeartbeat(True))
    cmd, hb, hb_copy = fw.receive(data, 5.0)  # a heartbeat copy says the same again
    assert cmd == ThrusterCommand(2350, pwm) and hb == hb_copy == TopsideHeartbeat(True)
    raw, copy, raw_hb, _ = frames_of(data)  # each command and heartbeat goes twice, the same frame
    assert raw.get_type() == "SERVO_OUTPUT_RAW" and raw.time_usec == 2_350_000 and raw.port == 0
    assert (raw.get_srcSystem(), raw.get_srcComponent()) == (1, 1)
    assert copy.get_msgbuf() == raw.get_msgbuf()
    outputs = [getattr(raw, f"servo{k}_raw") for k in range(1, 17)]
    assert outputs == [*pwm, *[0] * 10]  # outputs beyond the thruster count are 0
    assert len(data) - 2 * len(raw_hb.get_msgbuf()) == 2 * 28  # the zero tail is trimmed: 6 outputs, 28 B
    assert raw_hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert fw.health.samples == 1 and fw.health.repeats == 1 and fw.health.last_seen_s == 5.0
    assert len(TopsideLink(copies=1).encode_command(ThrusterCommand(2350, pwm))) == 28


def test_a_repeated_command_is_ignored_once_decoded_and_used_when_the_first_copy_is_lost() -> None:
    """The firmware ignores a copy of the command it has just decoded (the same stamp and values),
    counts commands, not copies, and takes the second copy when the first was damaged."""
    top, fw = TopsideLink(pwm=PwmRange(1100, 1900, 1500)), FirmwareLink(output_count=6)
    pwm = (1500, 1620, 1380, 1500, 1900, 1100)
    first = top.encode_command(ThrusterCommand(50, pwm))
    assert [m.sample_time_ms for m in fw.receive(first, 0.0)] == [50]
    damaged = bytearray(top.encode_command(ThrusterCommand(100, pwm)))
    damaged[14] ^= 0x10  # a bit of the first copy's payload
    assert fw.receive(bytes(damaged), 0.1) == [ThrusterCommand(100, pwm)]  # the second copy
    neutral = top.encode_command(ThrusterCommand(100, (1500,) * 6))  # same stamp, other values
    assert fw.receive(neutral, 0.2) == [ThrusterCommand(100, (1500,) * 6)]
    assert (fw.health.samples, fw.health.repeats, fw.health.crc_errors) == (3, 2, 1)
    with pytest.raises(ValueError, match="copies"):
        TopsideLink(copies=0)


def test_encode_command_sanitises_values_and_rejects_structural_errors() -> None:
    top = TopsideLink(pwm=PwmRange(1100, 1900, 1500))
    fw = FirmwareLink(output_count=6)
    data = top.encode_command(ThrusterCommand(0, (math.nan, math.inf, -math.inf, 2500, 0, 1612.6)))  # type: ignore[arg-type]
    (cmd,) = fw.receive(data, 0.0)
    assert cmd.pwm_us == (1500, 1500, 1500, 1900, 1100, 1613)  # NaN/inf → neutral, else clamped
    assert top.sanitised_outputs == 5
    with pytest.raises(ValueError, match="at most 16"):
        top.encode_command(ThrusterCommand(0, (1500,) * 17))
    with pytest.raises(ValueError, match="non-negative"):
        top.encode_command(ThrusterCommand(-1, (1500,)))


def test_firmware_side_ignores_wrong_port_and_foreign_sources() -> None:
    fw = FirmwareLink()
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    other_comp = mavlink.MAVLink(None, srcSystem=1, srcComponent=2)
    topside = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    data = (
        mavlink.MAVLink_servo_output_raw_message(1000, 0, *[1700] * 8).pack(gcs)
        + mavlink.MAVLink_servo_output_raw_message(1000, 0, *[1700] * 8).pack(other_comp)
        + mavlink.MAVLink_servo_output_raw_message(1000, 1, *[1700] * 8).pack(topside)
        + mavlink.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0).pack(topside)
    )
    assert fw.receive(data, 0.0) == []
    assert fw.health.ignored_frames == 3 and fw.health.invalid_frames == 1


# --------------------------------------------------------------------------- framing


def decode_all(link: TopsideLink, chunks: list[bytes]) -> list[object]:
    out: list[object] = []
    for c in chunks:
        out += link.receive(c, 0.0)
    return out


def test_byte_at_a_time_equals_whole() -> None:
    data, _ = stream_of_samples(12)
    whole = TopsideLink().receive(data, 0.0)
    assert len(whole) == 12 * 2 + 3 + 2
    one_by_one = decode_all(TopsideLink(), [data[i : i + 1] for i in range(len(data))])
    assert one_by_one == whole


@settings(max_examples=60, deadline=None, derandomize=True)
@given(cuts=st.lists(st.integers(min_value=0, max_value=2000), max_size=40))
def test_random_chunking_equals_whole(cuts: list[int]) -> None:
    data, _ = stream_of_samples(12)
    bounds = sorted({min(c, len(data)) for c in cuts} | {0, len(data)})
    chunks = [data[a:b] for a, b in itertools.pairwise(bounds)]
    link = TopsideLink()
    assert decode_all(link, chunks) == TopsideLink().receive(data, 0.0)
    assert link.health.dropped_bytes == 0 and link.health.crc_errors == 0


@pytest.mark.parametrize("offset", [12, 20, 33])  # bytes into the IMU frame: payload and CRC
def test_flipped_bit_drops_only_that_frame(offset: int) -> None:
    fw = FirmwareLink(sample_copies=1)  # the framing of single frames
    good = [sample_bytes(fw, k * 50) for k in range(5)]
    damaged = bytearray(good[2])
    imu_start = len(damaged) - 34
    damaged[imu_start + offset] ^= 0x10
    link = TopsideLink()
    out = link.receive(b"".join([good[0], good[1], bytes(damaged), good[3], good[4]]), 0.0)
    imus = [m.time_boot_ms for m in out if isinstance(m, ImuSample)]
    assert imus == [0, 50, 150, 200]
    assert sum(isinstance(m, PressureSample) for m in out) == 5
    assert link.health.crc_errors == 1
    assert link.health.dropped_bytes == 34
    assert link.health.gaps == 1  # sample 100 ms has no IMU: one period missed


@pytest.mark.parametrize(
    ("claimed_len", "crc_errors"),
    [(16, 1), (60, 0)],  # plausible for SCALED_PRESSURE (CRC catches it); implausible (header check)
)
def test_corrupted_length_byte_does_not_swallow_the_next_frame(claimed_len: int, crc_errors: int) -> None:
    fw = FirmwareLink(sample_copies=1)
    a, b, c = (sample_bytes(fw, k * 50) for k in range(3))
    damaged = bytearray(a)
    assert damaged[1] < claimed_len
    damaged[1] = claimed_len  # the pressure frame now runs into the IMU frame behind it
    link = TopsideLink()
    out = link.receive(bytes(damaged) + b + c, 0.0)
    # pymavlink's parse_buffer consumes the claimed length and loses the IMU of sample 0 too;
    # resynchronising one byte after the bad start keeps it.
    assert [m.time_boot_ms for m in out if isinstance(m, ImuSample)] == [0, 50, 100]
    assert [m.time_boot_ms for m in out if isinstance(m, PressureSample)] == [50, 100]
    assert link.health.crc_errors == crc_errors
    assert link.health.dropped_bytes == len(frames_of(a)[0].get_msgbuf())


def test_truncated_frame_is_dropped_and_the_following_ones_decoded() -> None:
    fw = FirmwareLink(sample_copies=1)
    a, b, c = (sample_bytes(fw, k * 50) for k in range(3))
    truncated = a[:-7]  # the IMU frame lost its last 7 bytes on the wire
    link = TopsideLink()
    out: list[object] = []
    for chunk in (truncated, b, c):
        out += link.receive(chunk, 0.0)
    assert [m.time_boot_ms for m in out if isinstance(m, ImuSample)] == [50, 100]
    assert [m.time_boot_ms for m in out if isinstance(m, PressureSample)] == [0, 50, 100]
    assert link.health.crc_errors == 1 and link.health.dropped_bytes == 34 - 7


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_garbage_between_frames(seed: int) -> None:
    rng = random.Random(seed)
    _, chunks = stream_of_samples(8)
    noisy = bytearray()
    garbage_len = 0
    for c in chunks:
        junk = bytes(rng.choice([0xFD, 0xFE, 0x00, rng.randrange(256)]) for _ in range(rng.randrange(0, 30)))
        noisy += junk + c
        garbage_len += len(junk)
    link = TopsideLink()
    assert link.receive(bytes(noisy), 0.0) == TopsideLink().receive(b"".join(chunks), 0.0)
    assert link.health.dropped_bytes == garbage_len


def test_frames_from_another_system_are_ignored_and_counted() -> None:
    other = FirmwareLink(system_id=2, sample_copies=1)
    wrong_comp = FirmwareLink(component_id=100, sample_copies=1)
    mine = FirmwareLink(sample_copies=1)
    link = TopsideLink()
    out = link.receive(sample_bytes(other, 0) + sample_bytes(wrong_comp, 0) + sample_bytes(mine, 0), 0.0)
    assert len(out) == 2 and link.health.ignored_frames == 4 and link.health.samples == 1


def test_mavlink1_frames_are_not_part_of_the_contract() -> None:
    v1 = mavlink.MAVLink(None, srcSystem=1, srcComponent=158)
    frame = mavlink.MAVLink_heartbeat_message(18, 8, 0, 0, 3, 3).pack(v1, force_mavlink1=True)
    link = TopsideLink()
    assert link.receive(frame, 0.0) == []
    assert link.health.dropped_bytes == len(frame)


# --------------------------------------------------------------------------- health


def test_health_rate_gaps_and_liveness() -> None:
    fw, link = FirmwareLink(), TopsideLink()
    stamps = [k * 50 for k in range(40) if k not in (10, 20, 21)]  # three samples lost
    for i, t in enumerate(stamps):
        link.receive(sample_bytes(fw, t), now_s=100.0 + i * 0.05)
    h = link.health
    assert h.samples == len(stamps)
    assert h.gaps == 3
    assert 17.0 < h.sample_rate_hz < 20.5  # smoothed delivered rate, gaps included
    assert h.alive(h.last_seen_s + 0.2, timeout_s=0.5)
    assert not h.alive(h.last_seen_s + 0.6, timeout_s=0.5)
    assert not LinkHealth().alive(0.0, 10.0)


def test_health_steady_rate_and_restart() -> None:
    fw, link = FirmwareLink(), TopsideLink()
    for k in range(30):
        link.receive(sample_bytes(fw, 10_000 + k * 10), 0.0)  # 100 Hz
    assert link.health.sample_rate_hz == pytest.approx(100.0)
    link.receive(sample_bytes(fw, 0), 0.0)  # the firmware rebooted
    link.receive(sample_bytes(fw, 10), 0.0)
    assert link.health.time_resets == 1 and link.health.gaps == 0


def test_firmware_side_health_tracks_command_stamps() -> None:
    top, fw = TopsideLink(), FirmwareLink()
    for k in [0, 1, 2, 5, 6]:
        fw.receive(top.encode_command(ThrusterCommand(k * 50, (1500,) * 6)), 0.0)
    assert fw.health.samples == 5 and fw.health.gaps == 2


@given(st.binary(min_size=0, max_size=300), st.integers(0, 0xFFFF))
@settings(max_examples=300, deadline=None)
def test_the_fast_crc_of_the_fast_extra_gives_the_same_bytes(data: bytes, seed: int) -> None:
    """With fastcrc installed (the ``fast`` extra) pymavlink frames through its compiled
    CRC-16/MCRF4XX, else byte by byte in Python: the same checksum, so the same frames on the
    wire either way, from any starting value (a frame's CRC runs over header, payload and the
    message's CRC_EXTRA in steps)."""
    pytest.importorskip("fastcrc")
    slow, fast = mavlink._x25crc_slow(), mavlink._x25crc_fast()
    slow.crc = fast.crc = seed
    slow.accumulate(data)
    fast.accumulate(data)
    assert fast.crc == slow.crc
    assert mavlink.mcrf4xx is not None  # the test extra installs it: the codec uses it


def test_a_byte_identical_copy_is_not_decoded_again_and_a_damaged_one_is_refused() -> None:
    fw = FirmwareLink(sample_copies=1)
    frame = sample_bytes(fw, 2000)
    framer = MavlinkFramer(LinkHealth())
    first = framer.feed(frame)
    again = framer.feed(frame)  # the second copy of a link with copies: 2
    assert [m.get_type() for m in first] == ["SCALED_PRESSURE", "SCALED_IMU"]
    assert all(a is b for a, b in zip(first, again, strict=True))  # the same message, no decode
    damaged = bytearray(frame)
    damaged[12] ^= 0x01  # a payload bit of the first frame: its CRC no longer matches
    out = framer.feed(bytes(damaged))
    assert [m.get_type() for m in out] == ["SCALED_IMU"] and out[0] is first[1]
    assert framer.health.crc_errors == 1
    next_sample = framer.feed(sample_bytes(fw, 2050))  # a new sample: new frames, decoded
    assert [m.time_boot_ms for m in next_sample] == [2050, 2050]
