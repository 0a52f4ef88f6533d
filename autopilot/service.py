"""The asyncio composition root: the firmware link pumped into the sans-IO vehicle.

One control step per IMU sample, answered on the same link with SERVO_OUTPUT_RAW stamped with
the sample's time. The wall clock appears only here (heartbeats, link-loss timeouts).
On every way out — the mission ends, the link closes, SIGINT/SIGTERM, an exception — the last
thing sent to the firmware is neutral PWM and a disarmed heartbeat.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from autopilot.core import StepResult
from autopilot.vehicle import Vehicle
from firmware_bridge.link import TopsideLink
from firmware_bridge.messages import ThrusterCommand, TopsideHeartbeat
from firmware_bridge.transport import ByteStream

if TYPE_CHECKING:
    from autopilot.gcs.endpoint import GcsHub
    from autopilot.gcs.tlog import TlogWriter
    from autopilot.groundstation import GroundStation

log = logging.getLogger("autopilot.service")

HEARTBEAT_PERIOD_S = 1.0


@dataclass
class FlightOptions:
    auto_arm: bool = False
    """Arm and start the mission as soon as depth is calibrated (SITL runs and bench tests)."""
    stop_when_mission_done: bool = False
    stop_at_mission_time_s: float | None = None
    """End the flight at this much mission time (a scenario's fixed duration)."""
    link_timeout_s: float = 3.0
    """No firmware frame for this long (wall clock) ends the flight when stop_on_link_loss."""
    stop_on_link_loss: bool = False


class FirmwarePump:
    """Reads the firmware link, steps the vehicle, writes the commands."""

    def __init__(
        self,
        vehicle: Vehicle,
        stream: ByteStream,
        *,
        options: FlightOptions,
        on_step: Callable[[StepResult], None] | None = None,
        on_tick: Callable[[], None] | None = None,
        on_ready: Callable[[], None] | None = None,
        ground: GroundStation | None = None,
        hub: GcsHub | None = None,
        firmware_tlog: TlogWriter | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        ap = vehicle.config.autopilot
        self.vehicle = vehicle
        self.stream = stream
        self.options = options
        self.on_step = on_step
        self.on_tick = on_tick
        self.on_ready = on_ready
        self.ground = ground
        self.hub = hub
        self.clock = clock
        self.link = TopsideLink(
            system_id=ap.system_id, pwm=vehicle.config.thrusters.pwm, copies=ap.firmware_copies
        )
        if firmware_tlog is not None:
            self.link.on_frame = firmware_tlog.record
        if ground is not None:
            ground.firmware_health = self.link.health
        self.done = asyncio.Event()
        self._sent_armed: bool | None = None
        self.commands_sent = 0

    async def run(self, stop: asyncio.Event | None = None) -> None:
        """Pump until the link closes, ``done`` or ``stop`` (SIGTERM) is set; always leave the
        thrusters neutral."""
        try:
            async with asyncio.TaskGroup() as tg:
                tasks = [tg.create_task(self._read_loop()), tg.create_task(self._heartbeat_loop())]
                if self.ground is not None and self.hub is not None:
                    tasks += [tg.create_task(self._gcs_read_loop()), tg.create_task(self._gcs_poll_loop())]
                if stop is not None:
                    tasks.append(tg.create_task(self._stop_on(stop)))
                await self.done.wait()
                for task in tasks:
                    task.cancel()
        finally:
            await self._go_neutral()

    def peer_changed(self) -> None:
        """The link was reopened (maybe to a rebooted firmware): the next command goes with a
        heartbeat saying whether to apply it, rather than up to a second later."""
        self._sent_armed = None

    async def _stop_on(self, stop: asyncio.Event) -> None:
        await stop.wait()
        self.done.set()

    async def _read_loop(self) -> None:
        try:
            while True:
                data = await self.stream.read()
                if not data:
                    log.warning("firmware link closed")
                    break
                now = self.clock()
                for msg in self.link.receive(data, now):
                    if self.ground is not None:
                        self.ground.note_firmware(msg, now)
                    result = self.vehicle.on_firmware_message(msg)
                    if result is not None:
                        await self._after_step(result)
                if self.done.is_set():
                    break
        finally:
            self.done.set()

    async def _after_step(self, result: StepResult) -> None:
        """The command first, in one write with the armed-state heartbeat it needs; everything
        for the ground station (telemetry encoding, mission events) only once it is written."""
        v = self.vehicle
        if self.options.auto_arm and not v.armed and v.core.estimator.calibrated:
            v.arm()
            v.start_mission()
        heartbeat = self._heartbeat_bytes() if v.outputs_enabled != self._sent_armed else b""
        stamp = round(result.time_s * 1000.0)
        await self.stream.write(heartbeat + self.link.encode_command(ThrusterCommand(stamp, result.pwm_us)))
        self.commands_sent += 1
        if self.commands_sent == 1 and self.on_ready is not None:
            self.on_ready()  # the firmware link carries samples and commands: ready to fly
        if self.on_step is not None:
            self.on_step(result)
        if self.ground is not None and self.hub is not None:
            self.hub.send(self.ground.after_step(result))
        if self.options.stop_when_mission_done and v.mission_finished:
            self.done.set()
        limit = self.options.stop_at_mission_time_s
        if limit is not None and v.mission_started_s is not None and v.mission_time_s >= limit - 1e-9:
            self.done.set()

    async def _heartbeat_loop(self) -> None:
        while True:
            await self._send_heartbeat()
            if self.on_tick is not None:
                self.on_tick()
            if self.options.stop_on_link_loss and self.link.health.last_seen_s is not None:
                if not self.link.health.alive(self.clock(), self.options.link_timeout_s):
                    log.error("firmware link lost for %.1f s", self.options.link_timeout_s)
                    self.done.set()
            await asyncio.sleep(HEARTBEAT_PERIOD_S)

    async def _send_heartbeat(self) -> None:
        await self.stream.write(self._heartbeat_bytes())

    def _heartbeat_bytes(self) -> bytes:
        # "armed" on the firmware link means "apply my commands": armed, or a motor test
        self._sent_armed = enabled = self.vehicle.outputs_enabled
        return self.link.encode_heartbeat(TopsideHeartbeat(armed=enabled))

    async def _gcs_read_loop(self) -> None:
        assert self.ground is not None and self.hub is not None
        while True:
            msg, peer = await self.hub.recv()
            try:
                self.hub.send(self.ground.handle(msg, peer, self.clock()))
            except Exception:  # a bad message must never take the vehicle down
                log.exception("handling %s from %s", msg.get_type(), peer)
            if self.ground.restart_requested:
                self.done.set()  # its ACK is sent: this run ends (neutral), the root starts anew
                return

    async def _gcs_poll_loop(self) -> None:
        assert self.ground is not None and self.hub is not None
        while True:
            now = self.clock()
            self.hub.send(self.ground.poll(now))
            deadline = self.ground.next_deadline()
            wait = 0.05 if deadline is None else min(max(deadline - now, 0.005), 0.05)
            await asyncio.sleep(wait)

    async def _go_neutral(self) -> None:
        """Neutral on every output, then a disarmed heartbeat; best effort on a dying link."""
        self.vehicle.disarm()
        last = self.vehicle.last
        stamp = round(last.time_s * 1000.0) if last is not None else 0
        neutral = self.vehicle.core.neutral_pwm
        with contextlib.suppress(Exception):
            await asyncio.wait_for(
                self.stream.write(self.link.encode_command(ThrusterCommand(stamp, neutral))), 1.0
            )
            await asyncio.wait_for(
                self.stream.write(self.link.encode_heartbeat(TopsideHeartbeat(armed=False))), 1.0
            )
