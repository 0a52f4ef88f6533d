"""The firmware-link contract (docs/firmware-link.md), vehicle side, against every firmware:
the emulated one (sitl.firmware) and the C reference firmware (firmware/, its host port behind
the plant-only side sitl.hil). The same test code, the firmware as a parameter.

Each test runs a scripted topside on the master of a real pty; the firmware owns the slave.
What the thrusters got is read where it lands: the PWM of every period the plant advanced.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.config import PlantConfig, load_vehicle
from firmware_bridge.link import LinkHealth, MavlinkFramer, TopsideLink
from firmware_bridge.messages import FirmwareHeartbeat, ImuSample, ThrusterCommand
from firmware_bridge.transport import open_pty_pair, open_stream, stream_from_fd
from sitl.firmware import run_firmware
from sitl.hil import firmware_command, run_hil
from sitl.simulator import Simulator
from tests.c_firmware import host_firmware

TIMEOUT_S = 20.0
VEHICLE = load_vehicle("leonard")
PLANT = VEHICLE.plant
PWM = PLANT.thrusters.pwm
N = PLANT.thrusters.count
NEUTRAL = [1500.0] * N
RATE_HZ = 20.0
FIRMWARES = ["emulated", "c"]


class RecordingSimulator(Simulator):
    """The plant, keeping the PWM of every period it advances and the wall time it did."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.periods: list[tuple[float, list[float]]] = []

    def advance(self, pwm_us: Any, duration_s: float) -> None:
        self.periods.append((time.monotonic(), [float(v) for v in np.asarray(pwm_us)]))
        super().advance(pwm_us, duration_s)


# --------------------------------------------------------------------------- the topside


def frame(msg: mavlink.MAVLink_message, seq: int = 0, sysid: int = 1, compid: int = 1) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.seq = seq
    return msg.pack(mav)


def servo(t_ms: int, *pwm: int) -> bytes:
    """A raw SERVO_OUTPUT_RAW (TopsideLink would sanitise what the firmware must clamp)."""
    raw = [*pwm, *[0] * (16 - len(pwm))]
    return frame(mavlink.MAVLink_servo_output_raw_message(t_ms * 1000, 0, *raw))


def heartbeat(armed: bool) -> bytes:
    return frame(mavlink.MAVLink_heartbeat_message(12, 0, 128 if armed else 0, 0, 4, 3))


Script = Callable[[int, ImuSample], list[bytes]]
"""(sample index, its IMU) → the writes that answer it (each one write, in order)."""


@dataclass
class Topside:
    script: Script
    first: bytes = field(default_factory=lambda: heartbeat(False))
    stop_after: int | None = None
    link: TopsideLink = field(default_factory=TopsideLink)
    imus: list[ImuSample] = field(default_factory=list)
    heartbeats: list[tuple[int, FirmwareHeartbeat]] = field(default_factory=list)
    status_frames: list[Any] = field(default_factory=list)
    sent: bytearray = field(default_factory=bytearray)
    received: bytearray = field(default_factory=bytearray)
    writes: list[tuple[float, bytes]] = field(default_factory=list)
    stop: asyncio.Event = field(default_factory=asyncio.Event)
    until: Callable[[Topside], bool] | None = None
    tell_firmware: bool = True
    """False: the firmware is not stopped when the topside stops (it must notice by itself)."""

    def __post_init__(self) -> None:
        parser = mavlink.MAVLink(None)
        self.link.on_frame = lambda f: self._keep(parser, f)

    def _keep(self, parser: mavlink.MAVLink, f: bytes) -> None:
        if f[7] == mavlink.MAVLINK_MSG_ID_SYS_STATUS and f[6] == 158:  # a frame in from the firmware
            self.status_frames.append(parser.decode(bytearray(f)))

    async def write(self, stream: Any, data: bytes) -> None:
        self.sent += data
        self.writes.append((time.monotonic(), data))
        await stream.write(data)

    async def run(self, stream: Any) -> None:
        await self.write(stream, self.first)  # a lockstep firmware waits to hear the topside
        while data := await stream.read():
            self.received += data
            for m in self.link.receive(data, time.monotonic()):
                if isinstance(m, FirmwareHeartbeat):
                    self.heartbeats.append((len(self.imus), m))
                elif isinstance(m, ImuSample):
                    k = len(self.imus)
                    self.imus.append(m)
                    for chunk in self.script(k, m):
                        await self.write(stream, chunk)
            if (self.stop_after is not None and len(self.imus) >= self.stop_after) or (
                self.until is not None and self.until(self)
            ):
                self.stop.set()
                return

    def last_write_s(self, pred: Callable[[bytes], bool]) -> float:
        return max(t for t, d in self.writes if pred(d))


def is_servo(d: bytes) -> bool:
    return len(d) > 9 and d[7] == mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW


def is_armed_hb(d: bytes) -> bool:
    return d == heartbeat(True)


@dataclass
class Flight:
    sim: RecordingSimulator
    top: Topside
    result: Any


async def fly(
    kind: str,
    top: Topside,
    *,
    watchdog_s: float = 0.5,
    duration_s: float | None = None,
    plant: PlantConfig = PLANT,
) -> Flight:
    """Fly ``top`` against firmware ``kind`` on a real pty until it stops (or the duration)."""
    sim = RecordingSimulator(plant, seed=1)
    master, slave_path = open_pty_pair()
    top_stream = await stream_from_fd(master)
    exe = host_firmware() if kind == "c" else None
    try:
        async with asyncio.timeout(TIMEOUT_S):
            top_task = asyncio.create_task(top.run(top_stream))
            if kind == "emulated":
                fw_stream = await open_stream(f"serial:{slave_path}", flush_input=False)
                result: Any = await run_firmware(
                    fw_stream, sim, pace="lockstep", rate_hz=RATE_HZ, pwm=PWM, watchdog_s=watchdog_s,
                    duration_s=duration_s, stop=top.stop if top.tell_firmware else None,
                )  # fmt: skip
            else:
                assert exe is not None

                def cmd(port: int) -> list[str]:
                    return firmware_command(
                        str(exe), slave_path, port, outputs=N, rate_hz=RATE_HZ, watchdog_s=watchdog_s, pwm=PWM
                    )

                result = await run_hil(
                    sim,
                    rate_hz=RATE_HZ,
                    pwm=PWM,
                    duration_s=duration_s,
                    stop=top.stop if top.tell_firmware else None,
                    firmware=cmd,
                )
            top_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await top_task
    finally:
        await top_stream.close()
    return Flight(sim, top, result)


def armed_constant(*pwm: int) -> Script:
    def script(k: int, imu: ImuSample) -> list[bytes]:
        return (
            [heartbeat(True) + servo(imu.time_boot_ms, *pwm)]
            if k % 20 == 0
            else [servo(imu.time_boot_ms, *pwm)]
        )

    return script


# --------------------------------------------------------------------------- the contract


@pytest.mark.parametrize("kind", FIRMWARES)
async def test_out_of_range_is_clamped_and_zero_is_neutral(kind: str) -> None:
    f = await fly(kind, Topside(armed_constant(2500, 900, 0, 1600, 1500, 1400), stop_after=10))
    pwm = [p for _, p in f.sim.periods]
    assert len(pwm) >= 9
    assert all(p == [1900, 1100, 1500, 1600, 1500, 1400] for p in pwm)  # 0 → neutral, not full reverse


@pytest.mark.parametrize("kind", FIRMWARES)
@pytest.mark.parametrize("armed", [None, False])  # no topside heartbeat at all; heartbeat disarmed
async def test_disarmed_means_neutral(kind: str, armed: bool | None) -> None:
    def script(k: int, imu: ImuSample) -> list[bytes]:
        hb = heartbeat(False) if armed is False and k % 20 == 0 else b""
        return [hb + servo(imu.time_boot_ms, *[1850] * N)]

    first = servo(0, *[1500] * N) if armed is None else heartbeat(False)
    f = await fly(kind, Topside(script, first=first, stop_after=30))
    assert len(f.sim.periods) >= 29
    assert all(p == NEUTRAL for _, p in f.sim.periods)
    assert np.all(f.sim.truth.thrust_n == 0.0) and f.sim.events_start_s is None
    assert f.top.heartbeats and all(not hb.armed for _, hb in f.top.heartbeats)


@pytest.mark.parametrize("kind", FIRMWARES)
async def test_disarm_gives_neutral_at_once(kind: str) -> None:
    def script(k: int, imu: ImuSample) -> list[bytes]:
        armed = k < 25
        hb = heartbeat(armed) if k in (0, 25) or k % 20 == 0 else b""
        return [hb + servo(imu.time_boot_ms, *[1700] * N)]

    f = await fly(kind, Topside(script, first=heartbeat(True), stop_after=45))
    pwm = [p for _, p in f.sim.periods]
    assert all(p == [1700] * N for p in pwm[:25])  # period k follows the answer to sample k
    assert all(p == NEUTRAL for p in pwm[25:]) and len(pwm) >= 44
    assert [hb.armed for _, hb in f.top.heartbeats] == [False, True, False]  # at 0, 20 and 40 samples


@pytest.mark.parametrize("kind", FIRMWARES)
async def test_watchdog_neutral_within_watchdog_s_of_the_last_command(kind: str) -> None:
    watchdog_s = 0.2

    def script(k: int, imu: ImuSample) -> list[bytes]:
        hb = heartbeat(True) if k % 20 == 0 else b""
        cmd = servo(imu.time_boot_ms, *[1750] * N) if k < 10 else b""  # the commands stop at sample 10
        return [hb + cmd] if hb or cmd else []

    f = await fly(kind, Topside(script, first=heartbeat(True), stop_after=16), watchdog_s=watchdog_s)
    pwm = [p for _, p in f.sim.periods]
    assert all(p == [1750] * N for p in pwm[:10]) and all(p == NEUTRAL for p in pwm[10:])
    assert [s.time_boot_ms for s in f.top.imus] == [50 * k for k in range(len(f.top.imus))]  # kept its pace
    first_neutral_s = f.sim.periods[10][0]
    age_s = first_neutral_s - f.top.last_write_s(is_servo)
    assert watchdog_s - 0.02 <= age_s <= watchdog_s + 0.3


@pytest.mark.parametrize("kind", FIRMWARES)
async def test_watchdog_neutral_within_3_s_of_the_last_armed_heartbeat(kind: str) -> None:
    def script(k: int, imu: ImuSample) -> list[bytes]:
        return [servo(imu.time_boot_ms, *[1650] * N)]  # commands go on; heartbeats do not

    def until(top: Topside) -> bool:
        return any(not hb.armed for k, hb in top.heartbeats if k > 0)

    f = await fly(kind, Topside(script, first=heartbeat(True), until=until))
    first_neutral = next(i for i, (_, p) in enumerate(f.sim.periods) if p == NEUTRAL)
    assert first_neutral > 0 and all(p == [1650] * N for _, p in f.sim.periods[:first_neutral])
    age_s = f.sim.periods[first_neutral][0] - f.top.last_write_s(is_armed_hb)
    assert 3.0 - 0.02 <= age_s <= 3.0 + 0.5  # slack for a loaded CI host, not the firmware


@pytest.mark.parametrize("kind", FIRMWARES)
async def test_corrupted_and_truncated_frames_are_counted_and_never_acted_on(kind: str) -> None:
    def script(k: int, imu: ImuSample) -> list[bytes]:
        t = imu.time_boot_ms
        cmd = servo(t, *[1600] * N)
        hb = heartbeat(True) if k % 20 == 0 else b""
        if k == 5:  # only a command with a bit flipped in its payload (then a good heartbeat)
            bad = bytearray(servo(t, *[1900] * N))
            bad[14] ^= 0x04
            return [bytes(bad) + heartbeat(True)]
        if k == 6:  # noise, a truncated command, then the good one
            return [b"\x00noise\xfe\x03" + servo(t, *[1900] * N)[:17], cmd]
        return [hb + cmd]

    f = await fly(kind, Topside(script, first=heartbeat(True), stop_after=45), watchdog_s=0.2)
    pwm = [p for _, p in f.sim.periods]
    assert pwm[5] == NEUTRAL  # the damaged command was never applied: that sample timed out
    assert all(p == [1600] * N for i, p in enumerate(pwm[:40]) if i != 5)
    # what the firmware reports is what the contract's framer counts on the same bytes
    health = LinkHealth()
    MavlinkFramer(health).feed(bytes(f.top.sent))
    assert health.crc_errors == 2 and health.dropped_bytes >= 17 + 30
    status = f.top.status_frames[-1]  # the SYS_STATUS at 2 s of plant time
    assert (status.errors_comm, status.errors_count1) == (health.crc_errors, health.dropped_bytes)


@pytest.mark.parametrize("kind", FIRMWARES)
async def test_each_command_twice_a_copy_is_ignored_and_a_damaged_first_copy_costs_nothing(kind: str) -> None:
    """The topside sends every command twice (TopsideLink's default): the firmware applies the
    second copy when the first is damaged, ignores it otherwise, and counts commands, not copies,
    in SYS_STATUS errors_count2."""
    top_link = TopsideLink(pwm=PWM)
    assert top_link.copies == 2

    def script(k: int, imu: ImuSample) -> list[bytes]:
        pwm = (1600 + k,) * N
        cmd = top_link.encode_command(ThrusterCommand(imu.time_boot_ms, pwm))
        if k == 5:
            bad = bytearray(cmd)
            bad[14] ^= 0x04  # the first copy's payload: a CRC error, the second copy answers
            cmd = bytes(bad)
        return [(heartbeat(True) if k % 20 == 0 else b"") + cmd]

    f = await fly(kind, Topside(script, first=heartbeat(True), stop_after=45), watchdog_s=0.2)
    pwm = [p for _, p in f.sim.periods]
    assert all(p == [1600 + i] * N for i, p in enumerate(pwm[:40]))  # sample 5 too: never neutral
    status = f.top.status_frames[-1]  # the SYS_STATUS at 2 s of plant time: 40 commands before it
    assert status.errors_comm == 1 and status.errors_count2 == 40


@pytest.mark.parametrize("kind", FIRMWARES)
async def test_topside_that_dies_mid_flight_leaves_the_thrusters_neutral(kind: str) -> None:
    """The topside stops answering at sample 10 and then closes its end: neutral, the plant kept
    its pace until then, and the firmware shuts down."""
    state = {"dead_at": 0.0}

    def script(k: int, imu: ImuSample) -> list[bytes]:
        if k < 10:
            return [(heartbeat(True) if k == 0 else b"") + servo(imu.time_boot_ms, *[1800] * N)]
        if not state["dead_at"]:
            state["dead_at"] = time.monotonic()
        return []

    top = Topside(script, first=heartbeat(True), stop_after=14)
    f = await fly(kind, top, watchdog_s=0.1)
    pwm = [p for _, p in f.sim.periods]
    assert all(p == [1800] * N for p in pwm[:10])
    assert all(p == NEUTRAL for t, p in f.sim.periods if t > state["dead_at"]) and len(pwm) >= 13
    assert f.result.stop_reason in ("stopped", "bye")
    # and when the link itself goes away (the topside process is killed), the firmware ends
    eof = await _fly_until_eof(kind)
    assert all(p == NEUTRAL for p in eof.sim.periods[10:])


async def _fly_until_eof(kind: str) -> Flight:
    """Armed for 10 samples, then the topside closes the pty master."""
    closed = asyncio.Event()

    class Dying(Topside):
        async def run(self, stream: Any) -> None:
            await super().run(stream)
            await stream.close()
            closed.set()

    top = Dying(armed_constant(*[1800] * N), first=heartbeat(True), stop_after=10, tell_firmware=False)
    f = await fly(kind, top, watchdog_s=0.5)
    assert closed.is_set()
    assert f.result.stop_reason in ("eof", "bye")
    return f
