"""The plant-only side of firmware-in-the-loop: the SITL plant behind a real firmware.

``autopilot-sitl --hil udpin:127.0.0.1:PORT`` runs the same :class:`~sitl.simulator.Simulator`
as the emulated firmware, but the firmware-link contract is kept by a separate firmware, the C
reference firmware's host port (``firmware/``, ``rovfw-host``), which owns the tether (a pty or
serial device) and gets its sensors from, and gives its PWM to, this plant over UDP on loopback
(the ArduPilot "JSON SITL" pattern, with fixed binary structs; docs/firmware.md).

Lockstep with the firmware's sample clock, deterministic: the firmware asks for sample k and
sends the PWM it chose for period k-1 → k; the plant advances exactly one period with that PWM
and answers with the readings of sample k. The same seed and the same PWM sequence give the same
readings as the emulated firmware, bit for bit (the same Simulator calls, in the same order).

:class:`HilPlant` is sans-IO (datagram in, datagram out); :func:`run_hil` is the asyncio shell.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import os
import signal
import struct
import sys
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, cast

import numpy as np

from autopilot.config import PwmRange
from sitl.firmware import _CURRENT_PER_N_A, _IDLE_CURRENT_A
from sitl.simulator import Simulator

if TYPE_CHECKING:
    import argparse

    from autopilot.config import VehicleConfig
    from firmware_bridge.connection import ConnectionSpec

__all__ = [
    "REPLY",
    "REQUEST",
    "HilPlant",
    "HilStats",
    "firmware_command",
    "run_hil",
]

log = logging.getLogger("sitl.hil")

REQUEST = struct.Struct("<4sIIBBH16H")
"""firmware → plant: magic b"RFWP", type (1 step, 2 bye), sample k, applying, output count, 0,
PWM µs of the period k-1 → k (ignored for k = 0)."""
REPLY = struct.Struct("<4sIII16d")
"""plant → firmware: magic b"RPLT", k, time_boot_ms, flags (1 position, 2 leak, 4 stop),
pressure_pa, temperature_c, accel[3] m/s², gyro[3] rad/s, mag[3] gauss, position[3] m,
battery_v, current_a."""
REQ_STEP = 1
REQ_BYE = 2
FLAG_POSITION = 1
FLAG_LEAK = 2
FLAG_STOP = 4


@dataclass
class HilStats:
    """What the plant saw of the firmware."""

    samples_sent: int = 0
    commanded_periods: int = 0
    neutral_periods: int = 0
    ignored_datagrams: int = 0
    events_started_s: float | None = None
    sim_time_s: float = 0.0
    wall_s: float = 0.0
    stop_reason: str = ""
    """duration, bye (the firmware shut down), stopped, firmware exited."""
    firmware_returncode: int | None = None
    """exit status of the firmware started by :func:`run_hil` (None: none started)."""


class HilPlant:
    """Sans-IO plant side: a request datagram in, the reply datagram out (or None).

    ``on_period(pwm_us, applying)`` is called with the PWM of every period the plant advances
    (and with the firmware's last, neutral, outputs on its bye); ``on_sample(sim)`` after every
    sample sent, as the emulated firmware's truth-log hook.
    """

    def __init__(
        self,
        sim: Simulator,
        *,
        rate_hz: float,
        pwm: PwmRange,
        duration_s: float | None = None,
        on_sample: Callable[[Simulator], None] | None = None,
        on_period: Callable[[np.ndarray, bool], None] | None = None,
    ) -> None:
        if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= 1000.0):
            raise ValueError(f"rate_hz must be in (0, 1000], got {rate_hz!r}")
        self.sim = sim
        self.period_s = 1.0 / float(rate_hz)
        self.pwm = pwm
        self.stats = HilStats()
        self.done = False
        self._t0_s = sim.time_s
        self._t_end = None if duration_s is None else sim.time_s + duration_s - 1e-9
        self._k: int | None = None  # last sample answered
        self._last_reply = b""
        self._on_sample = on_sample
        self._on_period = on_period
        self.outputs_us = np.full(sim.thruster_count, float(pwm.neutral_us))

    def handle(self, datagram: bytes) -> bytes | None:
        if len(datagram) != REQUEST.size:
            self.stats.ignored_datagrams += 1
            return None
        magic, kind, k, applying, count, _, *raw = REQUEST.unpack(datagram)
        if magic != b"RFWP" or count != self.sim.thruster_count:
            self.stats.ignored_datagrams += 1
            return None
        pwm_us = np.asarray(raw[:count], dtype=float)
        if kind == REQ_BYE:
            self.outputs_us = pwm_us
            if self._on_period is not None:
                self._on_period(pwm_us, False)
            self.done = True
            self.stats.stop_reason = "bye"
            return None
        if kind != REQ_STEP:
            self.stats.ignored_datagrams += 1
            return None
        if self._k is not None and k == self._k:
            return self._last_reply  # a repeated request: the same answer, no second step
        if k != (0 if self._k is None else self._k + 1):
            self.stats.ignored_datagrams += 1
            return None
        if k > 0:
            self._step(pwm_us, bool(applying))
        self._k = k
        if self._t_end is not None and self.sim.time_s >= self._t_end:
            self.done = True
            self.stats.stop_reason = "duration"
            self._last_reply = REPLY.pack(b"RPLT", k, 0, FLAG_STOP, *([0.0] * 16))
            return self._last_reply
        self._last_reply = self._sample(k)
        return self._last_reply

    def _step(self, pwm_us: np.ndarray, applying: bool) -> None:
        """One period with the firmware's PWM (the order of FirmwareEmulator.update_outputs/step)."""
        sim = self.sim
        if applying and self.stats.events_started_s is None:
            sim.start_events()  # disturbance times count from the first armed command
            self.stats.events_started_s = sim.time_s
        if applying:
            self.stats.commanded_periods += 1
        else:
            self.stats.neutral_periods += 1
        self.outputs_us = pwm_us
        if self._on_period is not None:
            self._on_period(pwm_us, applying)
        periods = self.stats.commanded_periods + self.stats.neutral_periods
        target_s = self._t0_s + periods * self.period_s  # on the sample grid, not a running sum
        sim.advance(pwm_us, max(target_s - sim.time_s, 0.0))
        self.stats.sim_time_s = sim.time_s - self._t0_s

    def _sample(self, k: int) -> bytes:
        sim = self.sim
        t_ms = round(sim.time_s * 1000.0) & 0xFFFFFFFF
        sensors = sim.cfg.sensors
        current_a = _IDLE_CURRENT_A + _CURRENT_PER_N_A * float(np.abs(sim.truth.thrust_n).sum())
        r = sim.read_sensors()
        flags = (FLAG_LEAK if sensors.leak else 0) | (FLAG_POSITION if r.position_m is not None else 0)
        pos = r.position_m if r.position_m is not None else (0.0, 0.0, 0.0)
        data = REPLY.pack(
            b"RPLT",
            k,
            t_ms,
            flags,
            r.pressure_pa,
            r.temperature_c,
            *r.accel_m_s2,
            *r.gyro_rad_s,
            *r.mag_gauss,
            *pos,
            sensors.battery_v,
            current_a,
        )
        self.stats.samples_sent += 1
        if self._on_sample is not None:
            self._on_sample(sim)
        return data


def firmware_command(
    executable: str,
    serial_path: str,
    plant_port: int,
    *,
    outputs: int,
    rate_hz: float,
    watchdog_s: float,
    pwm: PwmRange,
    system_id: int = 1,
) -> list[str]:
    """The ``rovfw-host`` command line for a plant on udp:127.0.0.1:``plant_port``; the tether
    is a path, or an int: a file descriptor the firmware inherits."""
    tether = ["--serial-fd", str(serial_path)] if isinstance(serial_path, int) else ["--serial", serial_path]
    return [
        executable,
        *tether,
        "--plant", f"udp:127.0.0.1:{plant_port}",
        "--outputs", str(outputs),
        "--rate-hz", repr(float(rate_hz)),
        "--watchdog-s", repr(float(watchdog_s)),
        "--system-id", str(system_id),
        "--pwm", f"{round(pwm.min_us)},{round(pwm.neutral_us)},{round(pwm.max_us)}",
    ]  # fmt: skip


class _Endpoint(asyncio.DatagramProtocol):
    def __init__(self, plant: HilPlant, done: asyncio.Event) -> None:
        self.plant = plant
        self.done_event = done
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = cast(asyncio.DatagramTransport, transport)

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        reply = self.plant.handle(data)
        if reply is not None and self.transport is not None:
            self.transport.sendto(reply, addr)
        if self.plant.done:
            self.done_event.set()

    def error_received(self, exc: Exception) -> None:
        log.warning("plant socket: %s", exc)


async def run_hil(
    sim: Simulator,
    *,
    rate_hz: float,
    pwm: PwmRange,
    host: str = "127.0.0.1",
    port: int = 0,
    duration_s: float | None = None,
    stop: asyncio.Event | None = None,
    on_sample: Callable[[Simulator], None] | None = None,
    on_period: Callable[[np.ndarray, bool], None] | None = None,
    on_ready: Callable[[int], None] | None = None,
    firmware: Callable[[int], Sequence[str]] | None = None,
    firmware_fds: Sequence[int] = (),
    clock: Callable[[], float] = time.monotonic,
) -> HilStats:
    """Serve the plant on udp ``host:port`` until the firmware says bye (or exits), the
    duration is reached or ``stop``. ``on_ready(port)`` gets the bound port; ``firmware(port)``,
    if given, is the command line of a firmware to start against it (and stop at the end)."""
    plant = HilPlant(
        sim, rate_hz=rate_hz, pwm=pwm, duration_s=duration_s, on_sample=on_sample, on_period=on_period
    )
    done = asyncio.Event()
    loop = asyncio.get_running_loop()
    transport, _ = await loop.create_datagram_endpoint(
        lambda: _Endpoint(plant, done), local_addr=(host, port)
    )
    wall0 = clock()
    proc: asyncio.subprocess.Process | None = None
    waits: list[asyncio.Future[object]] = []
    try:
        bound = transport.get_extra_info("sockname")[1]
        if on_ready is not None:
            on_ready(bound)
        if firmware is not None:
            proc = await asyncio.create_subprocess_exec(
                *firmware(bound), stdin=asyncio.subprocess.DEVNULL, pass_fds=tuple(firmware_fds)
            )
            waits.append(asyncio.ensure_future(proc.wait()))
        waits.append(asyncio.ensure_future(done.wait()))
        if stop is not None:
            waits.append(asyncio.ensure_future(stop.wait()))
        await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
        if not plant.stats.stop_reason:
            plant.stats.stop_reason = (
                "stopped" if proc is None or proc.returncode is None else "firmware exited"
            )
        if proc is not None and proc.returncode is None:
            # the firmware's shutdown (neutral, bye, a last heartbeat) needs the plant still here
            if plant.stats.stop_reason not in ("duration", "bye"):  # else it is ending by itself
                with contextlib.suppress(ProcessLookupError):
                    proc.terminate()
            try:
                await asyncio.wait_for(proc.wait(), 5.0)  # told to stop, it exits by itself
            except TimeoutError:
                proc.kill()
                await proc.wait()
    finally:
        for w in waits:
            w.cancel()
        if proc is not None and proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            await proc.wait()
        if proc is not None:
            plant.stats.firmware_returncode = proc.returncode
        transport.close()
        plant.stats.wall_s = clock() - wall0
    return plant.stats


def parse_hil_url(url: str) -> tuple[str, int]:
    """``udpin:HOST:PORT`` (port 0: any free port) → (host, port)."""
    kind, _, rest = url.partition(":")
    host, _, port_s = rest.rpartition(":")
    if kind != "udpin" or not host or not port_s.isdigit() or not 0 <= int(port_s) <= 65535:
        raise ValueError(f"expected udpin:HOST:PORT (e.g. udpin:127.0.0.1:14600), got {url!r}")
    return host, int(port_s)


async def run_hil_cli(
    args: argparse.Namespace,
    vehicle: VehicleConfig,
    sim: Simulator,
    spec: ConnectionSpec,
    *,
    rate_hz: float,
    watchdog_s: float,
    system_id: int,
    truth_log: Callable[[IO[str]], Callable[[Simulator], None]],
) -> int:
    """``autopilot-sitl --hil URL [--firmware-exec PATH]`` (sitl/cli.py parsed the rest)."""
    prog = "autopilot-sitl"
    if args.hil is None:
        print(f"{prog}: error: --firmware-exec needs --hil udpin:HOST:PORT", file=sys.stderr)
        return 2
    try:
        host, port = parse_hil_url(args.hil)
    except ValueError as exc:
        print(f"{prog}: error: --hil: {exc}", file=sys.stderr)
        return 2
    if spec.kind not in ("serial", "pty") or spec.path is None:
        print(
            f"{prog}: error: --link: with --hil, the firmware's serial device or pty path "
            f"(serial:PATH), or pty:PATH with --firmware-exec, got {args.link!r}",
            file=sys.stderr,
        )
        return 2
    plant = vehicle.plant
    exe = args.firmware_exec
    serial_path: str | int = spec.path
    pty_link = None
    if spec.kind == "pty":
        if exe is None:
            print(f"{prog}: error: --link pty:PATH with --hil needs --firmware-exec", file=sys.stderr)
            return 2
        try:
            pty_link = _PtyLink(spec.path)
        except OSError as exc:
            print(f"{prog}: error: cannot open the link: {exc}", file=sys.stderr)
            return 1
        serial_path = pty_link.master  # the firmware inherits the master; the peer opens PATH

    def firmware(bound: int) -> list[str]:
        assert exe is not None
        return firmware_command(
            exe,
            serial_path,
            bound,
            outputs=plant.thrusters.count,
            rate_hz=rate_hz,
            watchdog_s=watchdog_s,
            pwm=plant.thrusters.pwm,
            system_id=system_id,
        )

    link_name = spec.path if pty_link is None else f"{spec.path} ({pty_link.slave_path})"

    def ready(bound: int) -> None:
        how = (
            f"starting {exe}"
            if exe
            else "start the firmware with: rovfw-host "
            + " ".join(
                firmware_command(
                    "",
                    serial_path,
                    bound,
                    outputs=plant.thrusters.count,
                    rate_hz=rate_hz,
                    watchdog_s=watchdog_s,
                    pwm=plant.thrusters.pwm,
                    system_id=system_id,
                )[1:]
            )
        )
        print(
            f"{prog}: plant on udp:{host}:{bound} for the firmware on {link_name}, seed {args.seed}, "
            f"vehicle {vehicle.name}, {rate_hz:g} Hz, watchdog {watchdog_s:g} s; {how}",
            file=sys.stderr,
            flush=True,
        )

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    fh: Any = None
    try:
        on_sample = None
        if args.truth_log:
            try:
                fh = open(args.truth_log, "w", newline="", encoding="utf-8")
            except OSError as exc:
                print(
                    f"{prog}: error: --truth-log: cannot write {args.truth_log}: {exc.strerror}",
                    file=sys.stderr,
                )
                return 2
            on_sample = truth_log(fh)
        try:
            stats = await run_hil(
                sim,
                rate_hz=rate_hz,
                pwm=plant.thrusters.pwm,
                host=host,
                port=port,
                duration_s=args.duration_s,
                stop=stop,
                on_sample=on_sample,
                on_ready=ready,
                firmware=firmware if exe else None,
                firmware_fds=() if pty_link is None else (pty_link.master,),
            )
        except OSError as exc:
            print(f"{prog}: error: --hil: {exc}", file=sys.stderr)
            return 1
    finally:
        if pty_link is not None:
            pty_link.close()
        if fh is not None:
            fh.close()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
    print(
        f"{prog}: {stats.stop_reason}: {stats.samples_sent} samples, {stats.sim_time_s:.2f} s of plant "
        f"time in {stats.wall_s:.2f} s, {stats.commanded_periods} commanded and "
        f"{stats.neutral_periods} neutral periods",
        file=sys.stderr,
    )
    rc = stats.firmware_returncode
    if rc not in (None, 0, -signal.SIGTERM):
        print(f"{prog}: error: the firmware exited with {rc}", file=sys.stderr)
        return 1
    return 0


class _PtyLink:
    """``pty:PATH`` for a firmware: a raw pty pair whose slave is symlinked at PATH for the
    topside; the master goes to the firmware process. The slave stays open here, so the
    firmware never reads a hang-up while no topside is there (nor between two)."""

    def __init__(self, path: str) -> None:
        link = Path(path)
        if link.is_symlink():
            link.unlink()  # left by an earlier run
        elif link.exists():
            raise FileExistsError(f"pty: {link} exists and is not a symlink; refusing to replace it")
        self.master, self._slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(self._slave)
        self.slave_path = os.ttyname(self._slave)
        self._link = link
        try:
            link.symlink_to(self.slave_path)
        except OSError:
            self.close()
            raise

    def close(self) -> None:
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        with contextlib.suppress(OSError):
            if self._link.is_symlink() and os.readlink(self._link) == self.slave_path:
                self._link.unlink()
