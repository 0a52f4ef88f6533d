"""The emulated firmware (sitl.firmware): the sans-IO core, and the asyncio runner over a real pty
with a minimal topside loop written here (receive a sample → send a command)."""

from __future__ import annotations

import asyncio
import dataclasses
import select
import time
from collections.abc import Callable

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.config import PlantConfig, PwmRange, load_vehicle
from firmware_bridge.link import TopsideLink
from firmware_bridge.messages import (
    FirmwareHeartbeat,
    FirmwareStatus,
    ImuSample,
    PressureSample,
    ThrusterCommand,
    TopsideHeartbeat,
)
from firmware_bridge.transport import ByteStream, FdStream, open_pty_pair, open_stream, stream_from_fd
from sitl.firmware import FirmwareEmulator, FirmwareRunStats, link_budget, run_firmware
from sitl.scenarios import get_scenario
from sitl.simulator import Simulator

TIMEOUT_S = 10.0
VEHICLE = load_vehicle("leonard")
PLANT = VEHICLE.plant
PWM = PLANT.thrusters.pwm
N = PLANT.thrusters.count
NEUTRAL = (1500,) * N
PERIOD_S = 0.05


# --------------------------------------------------------------------------- sans-IO core


def topside_bytes(*msgs: mavlink.MAVLink_message) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    return b"".join(m.pack(mav) for m in msgs)


def servo(t_ms: int, *pwm: int) -> mavlink.MAVLink_message:
    raw = [*pwm, *[0] * (16 - len(pwm))]
    return mavlink.MAVLink_servo_output_raw_message(t_ms * 1000, 0, *raw)


def heartbeat(armed: bool) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_heartbeat_message(12, 0, 128 if armed else 0, 0, 4, 3)


def emulator(cfg: PlantConfig = PLANT, **kw: object) -> FirmwareEmulator:
    sim = Simulator(cfg, seed=1)
    args: dict[str, object] = {"rate_hz": 20.0, "pwm": PWM, "watchdog_s": 0.5}
    args.update(kw)
    return FirmwareEmulator(sim, **args)  # type: ignore[arg-type]


def test_commanded_pwm_is_clamped_and_zero_means_neutral() -> None:
    emu = emulator()
    emu.sample()
    emu.receive(topside_bytes(heartbeat(True), servo(0, 2500, 900, 0, 1600, 1500, 1400)), now_s=10.0)
    out = emu.update_outputs(10.0, lockstep=True)
    assert out.tolist() == [1900, 1100, 1500, 1600, 1500, 1400]
    assert emu.applying and emu.stats.events_started_s == 0.0


@pytest.mark.parametrize(
    ("hb_armed", "hb_age_s", "cmd_age_s"),
    [
        (None, 0.0, 0.0),  # no topside heartbeat yet
        (False, 0.0, 0.0),  # disarmed
        (True, 3.5, 0.0),  # heartbeat lost (> 3 s)
        (True, 0.0, 0.6),  # commands stopped (> watchdog_s)
    ],
)
def test_outputs_neutral_unless_armed_and_fresh(
    hb_armed: bool | None, hb_age_s: float, cmd_age_s: float
) -> None:
    emu = emulator()
    emu.sample()
    if hb_armed is not None:
        emu.receive(topside_bytes(heartbeat(hb_armed)), now_s=100.0 - hb_age_s)
    emu.receive(topside_bytes(servo(0, *[1800] * N)), now_s=100.0 - cmd_age_s)
    assert emu.update_outputs(100.0).tolist() == list(NEUTRAL)
    assert not emu.applying and emu.stats.events_started_s is None


def test_watchdog_trips_once_when_commands_stop() -> None:
    emu = emulator(watchdog_s=0.2)
    emu.receive(topside_bytes(heartbeat(True), servo(0, *[1700] * N)), now_s=0.0)
    assert emu.update_outputs(0.1).tolist() == [1700] * N
    assert emu.update_outputs(0.25).tolist() == list(NEUTRAL)
    emu.update_outputs(0.3)
    assert emu.stats.watchdog_trips == 1


def test_lockstep_holds_the_last_command_until_the_watchdog() -> None:
    emu = emulator()
    emu.sample()  # t = 0
    emu.receive(topside_bytes(heartbeat(True), servo(0, *[1700] * N)), 1.0)
    assert emu.answered
    emu.update_outputs(1.0, lockstep=True)
    emu.step()
    emu.sample()  # t = 50 ms
    emu.receive(topside_bytes(servo(0, *[1600] * N)), 1.01)  # a late answer to the previous sample
    assert not emu.answered and emu.stats.unmatched_commands == 1
    # the answer to this sample was lost: the last command holds while fresh (watchdog_s 0.5 s)
    assert emu.update_outputs(1.02, lockstep=True).tolist() == [1600] * N
    emu.step()
    emu.sample()
    assert emu.update_outputs(1.52, lockstep=True).tolist() == list(NEUTRAL)


def frame_types(data: bytes) -> list[str]:
    return [m.get_type() for m in mavlink.MAVLink(None).parse_buffer(data) or []]


def test_sample_order_and_telemetry_rate() -> None:
    sensors = dataclasses.replace(
        PLANT.sensors, position=dataclasses.replace(PLANT.sensors.position, enabled=True)
    )
    emu = emulator(dataclasses.replace(PLANT, sensors=sensors))
    kinds = []
    for _ in range(21):
        kinds.append(frame_types(emu.sample()))
        emu.step()
    p, pos, imu = ["SCALED_PRESSURE"] * 2, ["LOCAL_POSITION_NED"] * 2, ["SCALED_IMU"] * 2  # twice each
    assert kinds[0] == ["HEARTBEAT", "SYS_STATUS", *p, *pos, *imu]
    assert kinds[1] == [*p, *imu]  # IMU last: it closes the sample
    assert kinds[10] == [*p, *pos, *imu]  # position at 2 Hz
    assert kinds[20][:2] == ["HEARTBEAT", "SYS_STATUS"]  # 1 Hz of plant time
    assert sum("HEARTBEAT" in k for k in kinds) == 2


def test_status_reports_battery_and_leak() -> None:
    sensors = dataclasses.replace(PLANT.sensors, leak=True, battery_v=47.5)
    emu = emulator(dataclasses.replace(PLANT, sensors=sensors))
    hb, status, *_ = TopsideLink().receive(emu.sample(), 0.0)
    assert hb == FirmwareHeartbeat(armed=False)
    assert isinstance(status, FirmwareStatus) and status.leak and status.voltage_v == 47.5


def test_bad_settings_are_rejected() -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        emulator(rate_hz=0.0)
    with pytest.raises(ValueError, match="watchdog_s"):
        emulator(watchdog_s=float("nan"))
    with pytest.raises(ValueError, match="min_us < neutral_us"):
        emulator(pwm=PwmRange(1500, 1900, 1100))


def test_link_budget_matches_the_architecture_figures() -> None:
    one = link_budget(20.0, 115200, sample_copies=1, command_copies=1)
    assert one["sample_s"] == pytest.approx(0.0053, abs=1e-4)
    assert one["command_s"] == pytest.approx(0.0028, abs=1e-4)
    assert 180 < one["max_rate_hz"] < 190
    b = link_budget(20.0, 115200)  # every sample frame and command twice (docs/firmware-link.md)
    assert b["sample_s"] == pytest.approx(0.0106, abs=1e-4)
    assert b["command_s"] == pytest.approx(0.0056, abs=1e-4)
    assert 90 < b["max_rate_hz"] < 95 and b["load"] == pytest.approx(0.21, abs=0.01)
    assert link_budget(100.0, 115200)["load"] > 1.0


# --------------------------------------------------------------------------- over a real pty


class RecordingStream:
    """Wraps the firmware's stream to keep every byte it puts on the wire."""

    def __init__(self, inner: ByteStream) -> None:
        self.inner = inner
        self.description = inner.description
        self.sent = bytearray()

    async def read(self) -> bytes:
        return await self.inner.read()

    async def write(self, data: bytes) -> None:
        self.sent += data
        await self.inner.write(data)

    async def close(self) -> None:
        await self.inner.close()


Policy = Callable[[ImuSample, PressureSample | None, int], tuple[int, ...] | None]
"""(IMU, pressure of that sample, sample index) → PWM to answer with, or None (do not answer)."""


class Topside:
    """A minimal topside: one command per IMU sample, armed heartbeat at start and every 20 samples."""

    def __init__(
        self, stream: FdStream, policy: Policy, *, armed: bool | None = True, arm_at: int = 0
    ) -> None:
        self.stream = stream
        self.policy = policy
        self.armed = armed
        self.arm_at = arm_at
        self.link = TopsideLink()
        self.imus: list[ImuSample] = []
        self.firmware_heartbeats: list[tuple[int, FirmwareHeartbeat]] = []
        self.unanswered = 0
        self.max_unanswered = 0
        self.sim_time_at_sample: list[float] = []
        self.sim: Simulator | None = None

    async def run(self) -> None:
        # speak first: a lockstep firmware sends sample 0 once it has heard the topside
        if self.armed is None:
            await self.stream.write(self.link.encode_command(ThrusterCommand(0, NEUTRAL)))
        else:
            await self.stream.write(
                self.link.encode_heartbeat(TopsideHeartbeat(self.armed and self.arm_at == 0))
            )
        pressure: PressureSample | None = None
        while data := await self.stream.read():
            for m in self.link.receive(data, time.monotonic()):
                if isinstance(m, FirmwareHeartbeat):
                    self.firmware_heartbeats.append((len(self.imus), m))
                elif isinstance(m, PressureSample):
                    pressure = m
                elif isinstance(m, ImuSample):
                    await self._answer(m, pressure)

    async def _answer(self, imu: ImuSample, pressure: PressureSample | None) -> None:
        k = len(self.imus)
        self.imus.append(imu)
        if self.sim is not None:
            self.sim_time_at_sample.append(self.sim.time_s)
        self.unanswered += 1
        self.max_unanswered = max(self.max_unanswered, self.unanswered)
        out = b""
        if self.armed is not None and (k % 20 == 0 or k == self.arm_at):
            out += self.link.encode_heartbeat(TopsideHeartbeat(self.armed and k >= self.arm_at))
        pwm = self.policy(imu, pressure, k)
        if pwm is not None:
            out += self.link.encode_command(ThrusterCommand(imu.time_boot_ms, pwm))
            self.unanswered = 0
        if out:
            await self.stream.write(out)


async def fly(
    policy: Policy,
    *,
    pace: str = "lockstep",
    seed: int = 1,
    events: tuple = (),
    duration_s: float | None = 2.0,
    watchdog_s: float = 2.0,
    speed: float = 1.0,
    armed: bool | None = True,
    arm_at: int = 0,
    stop_when: Callable[[Topside], bool] | None = None,
) -> tuple[FirmwareRunStats, Topside, Simulator, bytes]:
    """Run the firmware on the slave of a real pty (opened as ``serial:``) and the topside on its master."""
    master, slave_path = open_pty_pair()
    top_stream = await stream_from_fd(master)
    fw_stream = RecordingStream(await open_stream(f"serial:{slave_path}"))
    sim = Simulator(PLANT, seed=seed, events=events)
    topside = Topside(top_stream, policy, armed=armed, arm_at=arm_at)
    topside.sim = sim
    stop = asyncio.Event()
    on_sample = None
    if stop_when is not None:

        def on_sample(_: Simulator) -> None:
            if stop_when(topside):
                stop.set()

    try:
        async with asyncio.timeout(TIMEOUT_S):
            top_task = asyncio.create_task(topside.run())
            stats = await run_firmware(
                fw_stream,
                sim,
                pace=pace,  # type: ignore[arg-type]
                rate_hz=1 / PERIOD_S,
                pwm=PWM,
                watchdog_s=watchdog_s,
                duration_s=duration_s,
                speed=speed,
                stop=stop,
                on_sample=on_sample,
            )
            top_task.cancel()
    finally:
        await top_stream.close()
    return stats, topside, sim, bytes(fw_stream.sent)


def constant(pwm: tuple[int, ...]) -> Policy:
    return lambda imu, p, k: pwm


async def test_lockstep_waits_for_the_topside_before_sample_0() -> None:
    master, slave_path = open_pty_pair()
    top_stream = await stream_from_fd(master)
    fw_stream = await open_stream(f"serial:{slave_path}")
    sim = Simulator(PLANT, seed=1)
    task = asyncio.create_task(
        run_firmware(fw_stream, sim, pace="lockstep", rate_hz=20, pwm=PWM, watchdog_s=0.01)
    )
    try:
        # Nothing is sent, and the plant stays at t = 0, until the topside speaks: then sample 0.
        for _ in range(10):
            await asyncio.sleep(0)  # let the firmware task run its start-up (yields, not a timed wait)
        assert select.select([master], [], [], 0)[0] == [] and sim.time_s == 0.0
        await top_stream.write(TopsideLink().encode_heartbeat(TopsideHeartbeat(False)))
        link = TopsideLink()
        first: list[object] = []
        while not any(isinstance(m, ImuSample) for m in first):
            first += link.receive(await asyncio.wait_for(top_stream.read(), TIMEOUT_S), 0.0)
        imu = next(m for m in first if isinstance(m, ImuSample))
        assert imu.time_boot_ms == 0
    finally:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
        await top_stream.close()


async def test_lockstep_advances_exactly_one_period_per_command() -> None:
    stats, top, sim, _ = await fly(constant((1500, 1500, 1620, 1620, 1620, 1500)), duration_s=2.0)
    assert stats.stop_reason == "duration"
    assert stats.samples_sent == stats.commands_received == stats.commanded_periods == 40
    assert stats.lockstep_timeouts == 0 and stats.neutral_periods == 0
    assert [s.time_boot_ms for s in top.imus] == [50 * k for k in range(40)]
    # when the topside holds sample k, the plant sits at t_k: it never runs ahead of the commands
    assert top.sim_time_at_sample == pytest.approx([PERIOD_S * k for k in range(40)], abs=1e-12)
    assert top.max_unanswered == 1
    assert sim.time_s == pytest.approx(2.0, abs=1e-12)
    assert sim.truth.thrust_n[2:5].min() > 1.0  # the vertical thrusters were driven
    assert top.link.health.crc_errors == 0 and top.link.health.gaps == 0


async def test_lockstep_does_not_freeze_when_the_autopilot_dies() -> None:
    def policy(imu: ImuSample, p: PressureSample | None, k: int) -> tuple[int, ...] | None:
        return (1700,) * N if k < 10 else None  # the autopilot stops answering at sample 10

    stats, top, _, _ = await fly(
        policy, watchdog_s=0.02, duration_s=None, stop_when=lambda t: len(t.imus) >= 16
    )
    assert stats.stop_reason == "stopped"
    stamps = [s.time_boot_ms for s in top.imus]
    assert stamps == [50 * k for k in range(len(stamps))]  # the plant kept its pace through the timeouts
    assert stats.commanded_periods == 10 and stats.lockstep_timeouts >= 5
    assert stats.watchdog_trips == 1


async def test_realtime_watchdog_neutralises_outputs_when_commands_stop() -> None:
    state = {"disarmed_at": None}

    def policy(imu: ImuSample, p: PressureSample | None, k: int) -> tuple[int, ...] | None:
        return (1750,) * N if k < 30 else None

    def stop_when(top: Topside) -> bool:
        armed_seen = any(hb.armed for _, hb in top.firmware_heartbeats)
        later = [k for k, hb in top.firmware_heartbeats if not hb.armed and k > 30]
        if armed_seen and later and state["disarmed_at"] is None:
            state["disarmed_at"] = later[0]
        return state["disarmed_at"] is not None and len(top.imus) >= state["disarmed_at"] + 40

    stats, top, sim, _ = await fly(
        policy, pace="realtime", speed=10.0, watchdog_s=0.1, duration_s=None, stop_when=stop_when
    )
    assert stats.stop_reason == "stopped"
    assert stats.watchdog_trips == 1 and stats.commanded_periods >= 20
    assert np.abs(sim.truth.thrust_n).max() < 1e-3  # 2 s of neutral: the thrust has decayed to nothing
    assert top.firmware_heartbeats[-1][1] == FirmwareHeartbeat(armed=False)


@pytest.mark.parametrize("armed", [None, False])  # no topside heartbeat at all; heartbeat disarmed
async def test_disarmed_means_neutral(armed: bool | None) -> None:
    stats, top, sim, _ = await fly(constant((1850,) * N), armed=armed, duration_s=1.5)
    assert stats.samples_sent == 30 and stats.commanded_periods == 0
    assert np.all(sim.truth.thrust_n == 0.0)
    assert stats.events_started_s is None
    assert all(not hb.armed for _, hb in top.firmware_heartbeats)


def depth_controller(imu: ImuSample, p: PressureSample | None, k: int) -> tuple[int, ...]:
    """A P controller on depth from the pressure sample: its commands depend on the noise."""
    depth_m = 0.0 if p is None else (p.pressure_pa - 101325.0) / 9810.0
    u = int(np.clip(1500 - 2000 * (0.3 - depth_m), 1100, 1900))
    return (1500, 1500, u, u, u, 1500)


async def test_lockstep_is_bit_for_bit_repeatable() -> None:
    events = get_scenario("S1-C1").events_for(load_vehicle("leonard").plant)
    runs = [await fly(depth_controller, seed=s, events=events, arm_at=10, duration_s=3.0) for s in (7, 7, 8)]
    (s1, _, sim1, wire1), (s2, _, sim2, wire2), (_, _, sim3, wire3) = runs
    assert len(wire1) > 60 * 61
    assert wire1 == wire2
    assert np.array_equal(sim1.truth.eta, sim2.truth.eta) and np.array_equal(sim1.truth.nu, sim2.truth.nu)
    assert s1.events_started_s == s2.events_started_s == pytest.approx(0.5)  # the first armed command
    assert wire3 != wire1 and not np.array_equal(sim3.truth.eta, sim1.truth.eta)  # the seed matters


async def test_firmware_stops_cleanly_on_eof() -> None:
    master, slave_path = open_pty_pair()
    top_stream = await stream_from_fd(master)
    fw_stream = await open_stream(f"serial:{slave_path}")
    sim = Simulator(PLANT, seed=1)
    task = asyncio.create_task(
        run_firmware(fw_stream, sim, pace="lockstep", rate_hz=20, pwm=PWM, watchdog_s=30.0)
    )
    await top_stream.write(TopsideLink().encode_heartbeat(TopsideHeartbeat(False)))  # lockstep starts
    first = await asyncio.wait_for(top_stream.read(), TIMEOUT_S)
    assert first
    await top_stream.close()  # the topside goes away while the firmware waits for a command
    stats = await asyncio.wait_for(task, TIMEOUT_S)
    assert stats.stop_reason == "eof" and stats.samples_sent == 1
    assert await fw_stream.read() == b""  # closed


async def test_firmware_stops_cleanly_on_cancel_and_says_neutral() -> None:
    master, slave_path = open_pty_pair()
    top_stream = await stream_from_fd(master)
    fw_stream = await open_stream(f"serial:{slave_path}")
    sim = Simulator(PLANT, seed=1)
    top = TopsideLink()
    task = asyncio.create_task(
        run_firmware(fw_stream, sim, pace="realtime", speed=10.0, rate_hz=20, pwm=PWM, watchdog_s=0.5)
    )
    try:
        await top_stream.write(top.encode_heartbeat(TopsideHeartbeat(True)))
        armed_seen = False
        while not armed_seen:  # fly armed until the firmware reports it is applying commands
            for m in top.receive(await asyncio.wait_for(top_stream.read(), TIMEOUT_S), time.monotonic()):
                if isinstance(m, ImuSample):
                    await top_stream.write(top.encode_command(ThrusterCommand(m.time_boot_ms, (1700,) * N)))
                armed_seen |= m == FirmwareHeartbeat(armed=True)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
        last: list[object] = []
        while FirmwareHeartbeat(armed=False) not in last:  # the final word is "neutral"
            last = top.receive(await asyncio.wait_for(top_stream.read(), TIMEOUT_S), time.monotonic())
        with pytest.raises(ConnectionError):
            await fw_stream.write(b"x")
    finally:
        await top_stream.close()


async def test_realtime_keeps_its_clock_and_stops_when_nobody_reads() -> None:
    master, slave_path = open_pty_pair()
    top_stream = await stream_from_fd(master)  # never read: the pty buffer fills up
    fw_stream = await open_stream(f"serial:{slave_path}")
    sim = Simulator(PLANT, seed=1)
    stop = asyncio.Event()

    def on_sample(s: Simulator) -> None:
        if s.time_s >= 25.0:  # 500 samples, ~32 KB: more than a pty buffers (20 KB)
            stop.set()

    try:
        stats = await asyncio.wait_for(
            run_firmware(
                fw_stream, sim, pace="realtime", speed=200.0, rate_hz=20, pwm=PWM, watchdog_s=0.5,
                stop=stop, on_sample=on_sample,
            ),
            TIMEOUT_S,
        )  # fmt: skip
    finally:
        await top_stream.close()
    assert stats.stop_reason == "stopped"
    assert stats.dropped_writes > 0 and stats.samples_sent >= 500
