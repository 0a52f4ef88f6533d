"""`autopilot run` as a service that keeps the vehicle: link supervision, status, logs, watchdog.

- The firmware link is a :class:`~firmware_bridge.reconnect.ReconnectingStream`: when the
  serial device disappears, the pump sees no frames (the ground station's firmware-link
  failsafe fires, the firmware's own watchdog puts its outputs neutral), the device is opened
  again by path with back-off, and control resumes where it was (armed, in the same mode).
- :class:`Supervisor` watches the vehicle ten times a second (wall clock) and turns changes into
  one log line each: firmware link up/down, arm/disarm, mode, failsafes, an accepted mission, a
  parameter change. It keeps systemd's ``STATUS=`` true ("waiting for firmware on /dev/…",
  "flying: DEPTH_HOLD, link 20.0 Hz") and sends ``WATCHDOG=1`` only while the event loop wakes
  on time and the control task takes the firmware's data as it comes.
- Exit: 0 at SIGTERM/SIGINT (or ``--exit-when-done``); an exception in a task propagates, so the
  process exits non-zero and systemd restarts it. A missing device is never a reason to exit.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from firmware_bridge.connection import parse_connection
from firmware_bridge.reconnect import ReconnectingStream

if TYPE_CHECKING:
    from autopilot.app import ServiceParts
    from autopilot.sdnotify import Notifier
    from autopilot.service import FlightOptions

log = logging.getLogger("autopilot.run")

SUPERVISE_PERIOD_S = 0.1
LOOP_LATE_S = 0.5
"""the supervisor waking this much later than asked means the event loop is not on time."""
CONTROL_LATE_S = 0.5
"""firmware data waiting this long for the control task means the control task is stalled."""
TEST_HOOKS_ENV = "AUTOPILOT_TEST_HOOKS"
"""=1: SIGUSR2 holds the firmware data back from the control task (the watchdog's test)."""


def device_of(url: str) -> str:
    """What an operator recognises: the device path, or the socket address."""
    spec = parse_connection(url)
    return spec.path or f"{spec.host}:{spec.port}"


@dataclass
class Observed:
    """What the supervisor last saw (so each change is told once)."""

    link_up: bool = False
    armed: bool | None = None
    mode: str | None = None
    failsafes: frozenset[str] = frozenset()
    mission: Any = None
    params: dict[str, float] = field(default_factory=dict)


class Supervisor:
    """Status, event lines and the watchdog decision for one running service (wall clock in)."""

    def __init__(
        self,
        parts: ServiceParts,
        link: ReconnectingStream,
        pump: Any,
        notifier: Notifier,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.parts = parts
        self.link = link
        self.pump = pump
        self.notifier = notifier
        self.clock = clock
        self.device = device_of(link.url)
        self.seen = Observed(
            armed=parts.vehicle.armed,
            mode=parts.vehicle.mode.name,
            mission=parts.vehicle.mission,
            params=parts.store.values(),
        )
        self.status_sent = ""
        self.watchdog_period_s = notifier.watchdog_period_s or 1.0
        self.watchdogs_sent = 0
        self.withheld_reason = ""

    # -- what is true now ------------------------------------------------------------------------

    def link_up(self, now_s: float) -> bool:
        # bytes from the device, not frames decoded: a stalled control task is not a lost link
        timeout_s = self.parts.ground.failsafe.params.fs_link_tout
        last_s = self.link.last_data_s
        return self.link.connected.is_set() and last_s is not None and now_s - last_s <= timeout_s

    def status(self, now_s: float) -> str:
        v = self.parts.vehicle
        if self.withheld_reason:
            return f"stalled: {self.withheld_reason}"
        if not self.link_up(now_s):
            why = f" ({self.link.last_error})" if self.link.last_error and self.link.opens else ""
            state = "armed" if v.armed else "disarmed"
            return f"waiting for firmware on {self.device}{why}; {state}, {v.mode.name}"
        rate = self.pump.link.health.sample_rate_hz
        doing = "flying" if v.armed else "disarmed"
        text = f"{doing}: {v.mode.name}, link {rate:.1f} Hz"
        failsafes = self._failsafes()
        if failsafes:
            text += f", failsafe {' '.join(sorted(failsafes))}"
        return text

    def _failsafes(self) -> frozenset[str]:
        return frozenset(k.name for k in self.parts.ground.failsafe.active)

    def healthy(self, now_s: float, lateness_s: float) -> str:
        """The empty string when the watchdog may be fed, else why not."""
        if lateness_s > LOOP_LATE_S:
            return f"event loop {lateness_s:.2f} s late"
        if self.pump.done.is_set():
            return "control task ended"
        backlog_s = self.link.backlog_age_s(now_s)
        if backlog_s > CONTROL_LATE_S:
            return f"control task has not read the firmware link for {backlog_s:.2f} s"
        return ""

    # -- what changed ----------------------------------------------------------------------------

    def changes(self, now_s: float) -> list[tuple[int, str]]:
        """(log level, line) for each change since the last call."""
        v, seen, out = self.parts.vehicle, self.seen, []
        up = self.link_up(now_s)
        if up != seen.link_up:
            seen.link_up = up
            if up:
                rate = self.pump.link.health.sample_rate_hz
                out.append((logging.INFO, f"firmware link up on {self.device} ({rate:.1f} Hz)"))
            else:
                timeout_s = self.parts.ground.failsafe.params.fs_link_tout
                why = self.link.last_error or f"no frame for {timeout_s:g} s"
                out.append((logging.WARNING, f"firmware link down on {self.device}: {why}"))
        if v.armed != seen.armed:
            seen.armed = v.armed
            out.append((logging.INFO, "armed" if v.armed else "disarmed"))
        if v.mode.name != seen.mode:
            out.append((logging.INFO, f"mode {seen.mode} -> {v.mode.name}"))
            seen.mode = v.mode.name
        failsafes = self._failsafes()
        for name in sorted(failsafes - seen.failsafes):
            out.append((logging.WARNING, f"failsafe {name} on"))
        for name in sorted(seen.failsafes - failsafes):
            out.append((logging.INFO, f"failsafe {name} cleared"))
        seen.failsafes = failsafes
        if v.mission is not seen.mission:
            seen.mission = v.mission
            out.append((logging.INFO, f"mission accepted: {len(v.mission)} items"))
        params = self.parts.store.values()
        if params != seen.params:
            for name in sorted(params):
                old = seen.params.get(name)
                if old != params[name]:
                    out.append((logging.INFO, f"parameter {name} {old:g} -> {params[name]:g}"))
            seen.params = params
        return out

    # -- the task --------------------------------------------------------------------------------

    async def run(self) -> None:
        next_s = self.clock()
        next_watchdog_s = next_s
        while True:
            now = self.clock()
            lateness_s = max(now - next_s, 0.0)
            next_s = now + SUPERVISE_PERIOD_S
            for level, line in self.changes(now):
                log.log(level, "%s", line)
            why = self.healthy(now, lateness_s)
            if why != self.withheld_reason:
                if why:
                    log.error("watchdog withheld: %s", why)
                else:
                    log.info("watchdog resumed")
                self.withheld_reason = why
            text = self.status(now)
            if text != self.status_sent:
                self.status_sent = text
                self.notifier.notify(f"STATUS={text}")
            if not why and now >= next_watchdog_s:
                self.notifier.notify("WATCHDOG=1")
                self.watchdogs_sent += 1
                next_watchdog_s = now + self.watchdog_period_s
            await asyncio.sleep(max(next_s - self.clock(), 0.0))


async def fly_service(
    parts: ServiceParts,
    link_url: str,
    options: FlightOptions,
    stop: asyncio.Event,
    notifier: Notifier,
) -> bool:
    """Pump the firmware link (reconnecting) until ``stop``, the mission's end or a ground
    station's restart request; True for the last (the caller starts the service anew)."""
    pump: Any = None

    def opened(url: str) -> None:
        log.info("firmware device %s open", device_of(url))
        if pump is not None:
            pump.peer_changed()

    link = ReconnectingStream(
        link_url,
        on_open=opened,
        on_lost=lambda why: log.warning("firmware device %s lost (%s); reopening", device_of(link_url), why),
    )
    pump = parts.pump(link, options)
    supervisor = Supervisor(parts, link, pump, notifier)
    now = time.monotonic()
    supervisor.status_sent = supervisor.status(now)
    notifier.notify("READY=1", f"STATUS={supervisor.status_sent}")
    if os.environ.get(TEST_HOOKS_ENV) == "1":
        asyncio.get_running_loop().add_signal_handler(signal.SIGUSR2, link.hold_reads.set)
    try:
        async with asyncio.TaskGroup() as tg:
            device_task = tg.create_task(link.run())
            watch_task = tg.create_task(supervisor.run())
            try:
                await pump.run(stop)
            finally:
                watch_task.cancel()
                await link.close()
                with contextlib.suppress(asyncio.CancelledError):
                    await device_task
    finally:
        if parts.ground.restart_requested:
            # systemd's reload protocol: RELOADING=1 now, READY=1 from the next run
            usec = time.clock_gettime_ns(time.CLOCK_MONOTONIC) // 1000
            status = "STATUS=restarting (asked by a ground station)"
            notifier.notify("RELOADING=1", f"MONOTONIC_USEC={usec}", status)
        else:
            notifier.notify("STOPPING=1")
    return parts.ground.restart_requested
