"""The emulated microcontroller firmware: the firmware-link contract (docs/firmware-link.md) in
front of the simulated plant.

:class:`FirmwareEmulator` is sans-IO: it is fed bytes and ``now_s`` (monotonic wall seconds,
for the watchdogs) and says what to send; the plant only moves when :meth:`FirmwareEmulator.step`
is called. :func:`run_firmware` is the asyncio shell, in one of two paces:

- ``lockstep`` (as ArduPilot's JSON SITL): once the topside has been heard from (any good
  frame, e.g. its HEARTBEAT), send sample k, wait for the SERVO_OUTPUT_RAW stamped
  with sample k's time, apply it, advance the plant one sample period, send sample k+1. A command
  that does not come within ``watchdog_s`` of wall time is a fault: outputs go neutral and the
  plant advances anyway, so a dead autopilot does not freeze the simulation. Seeded, a lockstep
  run puts the same bytes on the wire for the same autopilot, bit for bit.
- ``realtime``: a monotonic timer at ``rate_hz × speed``; at each tick the latest command (if
  armed and fresh) is held over the period just ended, the plant advances one period and the next
  sample goes out. A command answering sample k is therefore applied over [t_k, t_k+1], as in
  lockstep, provided it arrives within the period.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from autopilot.config import PwmRange
from firmware_bridge.budget import BITS_PER_BYTE, link_budget
from firmware_bridge.link import DEFAULT_SAMPLE_COPIES, FirmwareLink, LinkHealth, command_stamp_ms
from firmware_bridge.messages import (
    FirmwareHeartbeat,
    FirmwareStatus,
    ImuSample,
    PositionSample,
    PressureSample,
    ThrusterCommand,
)
from firmware_bridge.transport import ByteStream
from sitl.linkfaults import LinkFaults
from sitl.simulator import Simulator

__all__ = [
    "HEARTBEAT_TIMEOUT_S",
    "FirmwareEmulator",
    "FirmwareRunStats",
    "Pace",
    "UartPacedStream",
    "link_budget",
    "run_firmware",
]

log = logging.getLogger("sitl.firmware")

Pace = Literal["lockstep", "realtime"]
HEARTBEAT_TIMEOUT_S = 3.0
"""No topside HEARTBEAT for this long (wall clock) → disarmed."""
TELEMETRY_HZ = 1.0
"""HEARTBEAT and SYS_STATUS rate, in plant time."""
ANSWER_WINDOW = 16
"""samples a late command may still answer (``FirmwareRunStats.unanswered_samples``)."""

# Illustrative battery draw: ~0.2 A per newton at 48 V (BTD150-class thruster), 0.3 A idle.
_IDLE_CURRENT_A = 0.3
_CURRENT_PER_N_A = 0.2


@dataclass
class FirmwareRunStats:
    """What the emulated firmware did (returned by :func:`run_firmware`)."""

    samples_sent: int = 0
    commands_received: int = 0
    commanded_periods: int = 0
    """plant periods advanced with commanded outputs (armed, fresh command)."""
    neutral_periods: int = 0
    """plant periods advanced with every output neutral (disarmed, watchdog, no command)."""
    lockstep_timeouts: int = 0
    """lockstep: the command for a sample did not come within ``watchdog_s``."""
    unmatched_commands: int = 0
    """commands stamped with another sample than the last one sent (late answers)."""
    unanswered_samples: int = 0
    """samples no command ever answered (lost on the way, or never sent), counted once a sample
    is ``ANSWER_WINDOW`` samples old, for the samples sent after the first command arrived; the
    last few still in flight at the end are not counted."""
    watchdog_trips: int = 0
    """transitions from applying commands to neutral (commands stopped, disarmed, heartbeat lost)."""
    events_started_s: float | None = None
    sim_time_s: float = 0.0
    wall_s: float = 0.0
    bytes_sent: int = 0
    bytes_received: int = 0
    dropped_writes: int = 0
    """realtime: samples the link did not take within a period (nobody reading), cut off."""
    stop_reason: str = ""
    """duration, eof, stopped, link error or cancelled."""
    link: LinkHealth = field(default_factory=LinkHealth)


class FirmwareEmulator:
    """Sans-IO firmware: decides what to send and which PWM the plant gets.

    Outputs are commanded only while the topside's last HEARTBEAT (≤ 3 s old) says armed and the
    last SERVO_OUTPUT_RAW is ≤ ``watchdog_s`` old; otherwise every output is ``pwm.neutral_us``.
    Commanded values are clamped to [min_us, max_us]; a raw 0 (output unused) is neutral.
    """

    def __init__(
        self,
        sim: Simulator,
        *,
        rate_hz: float,
        pwm: PwmRange,
        watchdog_s: float,
        system_id: int = 1,
        heartbeat_timeout_s: float = HEARTBEAT_TIMEOUT_S,
        link_faults: LinkFaults | None = None,
        sample_copies: int = DEFAULT_SAMPLE_COPIES,
    ) -> None:
        if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= 1000.0):
            raise ValueError(f"rate_hz must be in (0, 1000], got {rate_hz!r}")
        if not (math.isfinite(watchdog_s) and watchdog_s > 0.0):
            raise ValueError(f"watchdog_s must be a positive number, got {watchdog_s!r}")
        if not pwm.min_us < pwm.neutral_us < pwm.max_us:
            raise ValueError(f"pwm: expected min_us < neutral_us < max_us, got {pwm}")
        self.sim = sim
        self.rate_hz = float(rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self.pwm = pwm
        self.watchdog_s = float(watchdog_s)
        self.heartbeat_timeout_s = float(heartbeat_timeout_s)
        n = sim.thruster_count
        self.link = FirmwareLink(system_id, output_count=n, sample_copies=sample_copies)
        self._neutral = np.full(n, float(pwm.neutral_us))
        self.outputs_us = self._neutral.copy()
        """PWM the plant gets over the next period."""
        self.applying = False
        """True while outputs come from commands (reported as armed in the firmware HEARTBEAT)."""
        self.stats = FirmwareRunStats(link=self.link.health)
        self.faults = link_faults
        """the tether's faults (sitl.linkfaults), between this firmware and its stream."""
        self._cmd: ThrusterCommand | None = None
        self._cmd_s: float | None = None
        self._hb_armed = False
        self._hb_s: float | None = None
        self._sample_ms: int | None = None
        self._answered = False
        self._recent: collections.OrderedDict[int, bool | None] = collections.OrderedDict()
        """stamps (as commands carry them back) of the last ANSWER_WINDOW samples → answered."""
        self._next_telemetry_s = sim.time_s
        self._periods = 0
        self._t0_s = sim.time_s

    # ------------------------------------------------------------------ inputs

    def receive(self, data: bytes, now_s: float) -> None:
        """Bytes from the topside (any chunking); through the tether's faults when there are any."""
        self.stats.bytes_received += len(data)
        if self.faults is not None:
            self.faults.uplink(data, self.sim.time_s)
            data = self.faults.uplink_due(self.sim.time_s)
        self._decode(data, now_s)

    def _decode(self, data: bytes, now_s: float) -> None:
        for m in self.link.receive(data, now_s):
            if isinstance(m, ThrusterCommand):
                self.stats.commands_received += 1
                self._cmd, self._cmd_s = m, now_s
                if self._recent.get(m.sample_time_ms) is False:
                    self._recent[m.sample_time_ms] = True
                if self._sample_ms is not None and m.sample_time_ms == command_stamp_ms(self._sample_ms):
                    self._answered = True
                else:
                    self.stats.unmatched_commands += 1
            else:
                self._hb_armed, self._hb_s = m.armed, now_s

    @property
    def answered(self) -> bool:
        """True once the command stamped with the last sample sent has arrived."""
        return self._answered

    def awaiting_answer(self) -> bool:
        """Lockstep: whether an answer to the last sample may still come. With link faults, not
        when the topside never decoded a sample this period, nor once its answer entered the wire
        (delivered, delayed or eaten by it): waiting for it would only stall the plant."""
        f = self.faults
        if f is None or self._answered:
            return not self._answered
        return f.delivered_imu_ms is not None and not f.command_sent_for(f.delivered_imu_ms)

    def topside_armed(self, now_s: float) -> bool:
        hb_s = self._hb_s
        return self._hb_armed and hb_s is not None and now_s - hb_s <= self.heartbeat_timeout_s

    def command_fresh(self, now_s: float) -> bool:
        return self._cmd_s is not None and now_s - self._cmd_s <= self.watchdog_s

    # ------------------------------------------------------------------ decisions

    def update_outputs(self, now_s: float, *, lockstep: bool = False) -> np.ndarray:
        """Choose the PWM for the coming period (the watchdog lives here).

        ``lockstep``: the command answering the last sample, when it came; otherwise the last
        command is held while fresh, as in realtime: a command lost on the wire is no reason to
        go neutral before ``watchdog_s`` (a lockstep timeout has waited that long already).
        """
        if self.faults is not None:
            self._decode(self.faults.uplink_due(self.sim.time_s), now_s)  # delayed commands
        cmd = self._cmd
        ok = cmd is not None and self.topside_armed(now_s) and self.command_fresh(now_s)
        if ok:
            assert cmd is not None
            raw = np.asarray(cmd.pwm_us, dtype=float)
            clamped = np.clip(raw, self.pwm.min_us, self.pwm.max_us)
            self.outputs_us = np.where(raw == 0.0, self._neutral, clamped)
            if self.stats.events_started_s is None:
                self.sim.start_events()  # disturbance times count from the first armed command
                if self.faults is not None:
                    self.faults.start(self.sim.time_s)
                self.stats.events_started_s = self.sim.time_s
        else:
            if self.applying:
                self.stats.watchdog_trips += 1
                log.info("outputs neutral at t=%.3f s (disarmed or commands stopped)", self.sim.time_s)
            self.outputs_us = self._neutral.copy()
        self.applying = ok
        return self.outputs_us

    def neutralise(self) -> None:
        """Every output neutral now (shutdown, faults)."""
        self.outputs_us = self._neutral.copy()
        self.applying = False

    def step(self) -> None:
        """Advance the plant one sample period with the current outputs."""
        if self.applying:
            self.stats.commanded_periods += 1
        else:
            self.stats.neutral_periods += 1
        self._periods += 1
        # t from the period count, not a running sum, so stamps stay on the sample grid
        target_s = self._t0_s + self._periods * self.period_s
        self.sim.advance(self.outputs_us, max(target_s - self.sim.time_s, 0.0))
        self.stats.sim_time_s = self.sim.time_s - self._t0_s

    # ------------------------------------------------------------------ outputs

    def sample(self) -> bytes:
        """Bytes for the sample at the current plant time: [HEARTBEAT, SYS_STATUS when due],
        SCALED_PRESSURE, [LOCAL_POSITION_NED], SCALED_IMU (last: it closes the sample)."""
        sim = self.sim
        t_ms = round(sim.time_s * 1000.0)
        parts: list[bytes] = []
        if sim.time_s + 1e-9 >= self._next_telemetry_s:
            self._next_telemetry_s += 1.0 / TELEMETRY_HZ
            parts.append(self.telemetry())
        r = sim.read_sensors()
        imu = ImuSample(t_ms, r.accel_m_s2, r.gyro_rad_s, r.mag_gauss)
        pressure = PressureSample(t_ms, r.pressure_pa, r.temperature_c)
        position = PositionSample(t_ms, r.position_m) if r.position_m is not None else None
        faults = self.faults
        if faults is None or not faults.drop_sample(sim.time_s):
            parts.append(self.link.encode_sample(imu, pressure, position))
        self._sample_ms = t_ms
        self._answered = False
        recent = self._recent
        # None: sent before the topside answered anything (nobody to count it against)
        recent[command_stamp_ms(t_ms)] = False if self.stats.commands_received else None
        if len(recent) > ANSWER_WINDOW:
            _, answered = recent.popitem(last=False)
            if answered is False:
                self.stats.unanswered_samples += 1
        data = b"".join(parts)
        if faults is not None:
            data = faults.downlink(data, sim.time_s)
        self.stats.samples_sent += 1
        self.stats.bytes_sent += len(data)
        return data

    def telemetry(self) -> bytes:
        """HEARTBEAT (armed = applying commands) and SYS_STATUS (battery, leak)."""
        sensors = self.sim.cfg.sensors
        thrust_n = np.abs(self.sim.truth.thrust_n).sum()
        status = FirmwareStatus(
            voltage_v=sensors.battery_v,
            current_a=_IDLE_CURRENT_A + _CURRENT_PER_N_A * float(thrust_n),
            leak=sensors.leak,
        )
        return self.link.encode_heartbeat(FirmwareHeartbeat(self.applying)) + self.link.encode_status(status)


# --------------------------------------------------------------------------- asyncio shell


class _Wake:
    """A one-waiter wake-up with an optional timeout: a future and a timer handle, no task (an
    ``asyncio.wait_for`` per sample would make a task per sample). ``set()`` before ``wait()``
    makes the next wait return at once."""

    def __init__(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._fut: asyncio.Future[None] | None = None
        self._pending = False

    def set(self) -> None:
        fut = self._fut
        if fut is not None:
            if not fut.done():
                fut.set_result(None)
        else:
            self._pending = True

    def clear(self) -> None:
        self._pending = False

    async def wait(self, timeout_s: float | None = None) -> None:
        if self._pending:
            self._pending = False
            return
        fut = self._fut = self._loop.create_future()
        timer = None if timeout_s is None else self._loop.call_later(max(timeout_s, 0.0), _resolve, fut)
        try:
            await fut
        finally:
            self._fut = None
            if timer is not None:
                timer.cancel()


def _resolve(fut: asyncio.Future[None]) -> None:
    if not fut.done():
        fut.set_result(None)


class UartPacedStream:
    """The firmware's writes at a UART's pace (``autopilot-sitl --uart-pacing``): a pty moves
    bytes as fast as they are written, a 115200-baud tether at 11 520 bytes a second.

    ``write`` never blocks the firmware (a UART's DMA sends while the CPU goes on): each write
    is queued behind what is still on the wire and handed to ``inner`` when its last byte would
    arrive, ``len × 10 / baud`` seconds after the wire was free. A write finding more than
    ``max_backlog_s`` of bytes still waiting is dropped (a transmit FIFO overrun; counted in
    ``overruns``): a rate above the link's capacity loses samples rather than delaying them
    without bound. One drain task for the stream's life; reads go straight to ``inner``.
    """

    def __init__(
        self,
        inner: ByteStream,
        baud: int,
        *,
        max_backlog_s: float = 0.05,
        clock: Callable[[], float] | None = None,
    ) -> None:
        if not (isinstance(baud, int) and baud > 0):
            raise ValueError(f"baud must be a positive integer, got {baud!r}")
        self.inner = inner
        self.description = f"{inner.description} (paced at {baud} baud)"
        self.baud = baud
        self.byte_s = BITS_PER_BYTE / baud
        self.max_backlog_s = max_backlog_s
        loop = asyncio.get_running_loop()
        self._clock = clock or loop.time
        self._free_s = 0.0
        self._queue: collections.deque[tuple[float, bytes]] = collections.deque()
        self._wake = _Wake()
        self._closed = False
        self._error: BaseException | None = None
        self.overruns = 0
        self.bytes_paced = 0
        self._task = loop.create_task(self._drain())

    async def read(self) -> bytes:
        return await self.inner.read()

    async def write(self, data: bytes) -> None:
        if self._error is not None:
            raise ConnectionError(f"{self.description}: {self._error}")
        if self._closed:
            raise ConnectionError(f"{self.description}: closed")
        now = self._clock()
        start = max(now, self._free_s)
        if start - now > self.max_backlog_s:
            self.overruns += 1
            return
        self._free_s = start + len(data) * self.byte_s
        self.bytes_paced += len(data)
        self._queue.append((self._free_s, data))
        self._wake.set()

    async def _drain(self) -> None:
        queue = self._queue
        try:
            while True:
                if not queue:
                    await self._wake.wait()
                    continue
                due_s, data = queue[0]
                delay = due_s - self._clock()
                if delay > 0.0:
                    await asyncio.sleep(delay)
                queue.popleft()
                await self.inner.write(data)
        except (ConnectionError, OSError) as exc:
            self._error = exc

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._queue and self._error is None:  # the last words (neutral, disarmed) still go out
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._until_drained(), 0.5)
        self._task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await self._task
        await self.inner.close()

    async def _until_drained(self) -> None:
        while self._queue and not self._task.done():
            await asyncio.sleep(self.byte_s * 64)


async def run_firmware(
    stream: ByteStream,
    sim: Simulator,
    *,
    pace: Pace,
    rate_hz: float,
    pwm: PwmRange,
    watchdog_s: float,
    duration_s: float | None = None,
    speed: float = 1.0,
    system_id: int = 1,
    stop: asyncio.Event | None = None,
    on_sample: Callable[[Simulator], None] | None = None,
    clock: Callable[[], float] = time.monotonic,
    link_faults: LinkFaults | None = None,
    sample_copies: int = DEFAULT_SAMPLE_COPIES,
) -> FirmwareRunStats:
    """Run the emulated firmware on ``stream`` until ``duration_s`` of plant time, EOF, a link
    error or ``stop``; then outputs go neutral, a last (disarmed) HEARTBEAT is attempted and the
    stream is closed. Cancellation does the same and re-raises.

    ``on_sample(sim)`` is called after each sample is sent (the truth log's hook). Waiting costs
    no task per sample: the reader wakes the pace loop through a future, timeouts are timer
    handles, and in realtime one writer task takes each sample from a one-sample slot.
    """
    if pace not in ("lockstep", "realtime"):
        raise ValueError(f"pace must be 'lockstep' or 'realtime', got {pace!r}")
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"speed must be a positive number, got {speed!r}")
    emu = FirmwareEmulator(
        sim, rate_hz=rate_hz, pwm=pwm, watchdog_s=watchdog_s, system_id=system_id, link_faults=link_faults,
        sample_copies=sample_copies,
    )  # fmt: skip
    stats = emu.stats
    got = _Wake()  # bytes arrived (or EOF/stop): the lockstep wait re-checks
    tick = _Wake()  # EOF or stop: the realtime wait ends early
    halt = asyncio.Event()  # EOF or stop: the pace loop ends
    state = {"eof": False}
    t_end = None if duration_s is None else sim.time_s + duration_s - 1e-9
    wall0 = clock()
    period_wall_s = emu.period_s / speed

    def halt_all() -> None:
        halt.set()
        got.set()
        tick.set()

    async def reader() -> None:
        try:
            while data := await stream.read():
                emu.receive(data, clock())
                got.set()
        except OSError as exc:
            log.warning("firmware link read failed: %s", exc)
        state["eof"] = True
        halt_all()

    def done() -> str | None:
        if halt.is_set():
            return "eof" if state["eof"] else "stopped"
        if t_end is not None and sim.time_s >= t_end:
            return "duration"
        return None

    async def lockstep() -> None:
        # Sample 0 waits for the topside's first frame (its 1 Hz HEARTBEAT at the latest): sent
        # earlier it would be lost to a peer that opens the port later (pyserial flushes on open).
        while emu.link.health.last_seen_s is None and not halt.is_set():
            await got.wait()
        while done() is None:
            got.clear()
            await stream.write(emu.sample())
            if on_sample is not None:
                on_sample(sim)
            deadline = clock() + watchdog_s
            while emu.awaiting_answer() and not halt.is_set():
                remaining = deadline - clock()
                if remaining <= 0.0:
                    break
                await got.wait(remaining)
            if halt.is_set():
                break
            if emu.awaiting_answer():
                stats.lockstep_timeouts += 1
            emu.update_outputs(clock(), lockstep=True)
            emu.step()

    async def realtime() -> None:
        # A UART never stalls the vehicle: a sample the link has not taken by the next tick is
        # lost (the receiver drops a cut frame), and the plant keeps its clock.
        slot: list[bytes] = []
        ready = _Wake()
        failure: list[BaseException] = []

        async def writer() -> None:
            try:
                while True:
                    if not slot:
                        await ready.wait()
                        continue
                    await stream.write(slot[0])
                    slot.clear()
            except ConnectionError as exc:
                failure.append(exc)
                halt_all()

        write_task = asyncio.get_running_loop().create_task(writer())
        try:
            next_tick = clock()
            while done() is None:
                data = emu.sample()
                if slot:
                    stats.dropped_writes += 1  # the last one is still not on the wire
                else:
                    slot.append(data)
                    ready.set()
                if on_sample is not None:
                    on_sample(sim)
                next_tick += period_wall_s
                now = clock()
                if next_tick < now - period_wall_s:
                    next_tick = now  # fell behind (slow host): skip ticks, never burst
                await tick.wait(next_tick - now)
                if halt.is_set():
                    break
                emu.update_outputs(clock())
                emu.step()
        finally:
            write_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await write_task
        if failure:
            raise failure[0]

    async def pace_loop() -> None:
        try:
            await (lockstep() if pace == "lockstep" else realtime())
        except ConnectionError as exc:
            log.warning("firmware link write failed: %s", exc)
            state["link_error"] = True

    async def supervise(loop_task: asyncio.Task[None], read_task: asyncio.Task[None]) -> None:
        """End the pace loop on stop or EOF even while it is blocked in a write."""
        waits = [asyncio.ensure_future(halt.wait())]
        if stop is not None:
            waits.append(asyncio.ensure_future(stop.wait()))
        try:
            await asyncio.wait([loop_task, *waits], return_when=asyncio.FIRST_COMPLETED)
        finally:
            for w in waits:
                w.cancel()
        if not loop_task.done():
            halt_all()
            loop_task.cancel()
        read_task.cancel()

    try:
        async with asyncio.TaskGroup() as tg:
            read_task = tg.create_task(reader())
            loop_task = tg.create_task(pace_loop())
            tg.create_task(supervise(loop_task, read_task))
        if state.get("link_error"):
            stats.stop_reason = "link error"
        else:
            stats.stop_reason = done() or "stopped"
    except asyncio.CancelledError:
        stats.stop_reason = "cancelled"
        raise
    finally:
        emu.neutralise()
        with contextlib.suppress(Exception):
            await asyncio.wait_for(stream.write(emu.telemetry()), 0.2)  # tell the topside: neutral
        with contextlib.suppress(Exception):
            await stream.close()
        stats.wall_s = clock() - wall0
    return stats
