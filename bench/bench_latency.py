"""Benchmark: the sample → command round trip on a pty, `autopilot run` against a bare echo peer.

The firmware side is played here, over a pty per peer, by the emulated firmware's sans-IO core
(``sitl.firmware.FirmwareEmulator``: the real firmware codec, a real plant behind it). Each
round trip is timed from writing the sample whose SCALED_IMU closes it (``perf_counter_ns`` just
before the ``os.write``) to reading the first whole SERVO_OUTPUT_RAW stamped with it.

Two peers, both in the same run, their samples interleaved in blocks so they share the load:

- ``autopilot run --config configs/leonard.yaml --link serial:PTY:115200`` with a ground-station
  link to this script, which arms it and puts it in DEPTH_HOLD (COMMAND_LONG
  DO_SET_MODE + COMPONENT_ARM_DISARM, GCS HEARTBEAT at 1 Hz) before anything is timed: every
  timed step is estimation + depth/heading hold + allocation + encode, then its telemetry;
- a bare asyncio process (``--echo PTY``, this file) that parses the link with pymavlink's
  ``parse_buffer`` and answers each new SCALED_IMU with a SERVO_OUTPUT_RAW (the frame twice, as
  the autopilot sends it with ``copies: 2``), and does nothing else.

Paced at 20 Hz and 100 Hz of wall time (``--rate-hz``), and back to back (0). Plant time
advances 50 ms per sample whatever the pace (the vehicle file's rate; the autopilot takes its dt
from the stamps). Prints p50, p99 and max of each, the ratios autopilot ÷ echo, and the load
average before and after.

    python bench/bench_latency.py [--samples 500] [--rate-hz 20 --rate-hz 100 --rate-hz 0]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import shutil
import signal
import statistics
import sys
import tempfile
import time
import tty
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

BLOCK = 50
"""samples per peer before switching to the other (they see the same load)."""


# --------------------------------------------------------------------------- the echo peer


async def echo_peer(path: str, copies: int) -> None:
    from pymavlink.dialects.v20 import common as mavlink

    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd)
    rx = mavlink.MAVLink(None)
    rx.robust_parsing = True
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    last = [-1]
    done = asyncio.get_running_loop().create_future()

    def readable() -> None:
        try:
            data = os.read(fd, 65536)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            if not done.done():
                done.set_result(None)
            return
        for m in rx.parse_buffer(data) or ():
            if m.get_msgId() == mavlink.MAVLINK_MSG_ID_SCALED_IMU and m.time_boot_ms != last[0]:
                last[0] = m.time_boot_ms
                msg = mavlink.MAVLink_servo_output_raw_message(
                    (m.time_boot_ms * 1000) % (1 << 32), 0, *([1500] * 6), *([0] * 10)
                )
                os.write(fd, msg.pack(tx) * copies)
                tx.seq = (tx.seq + 1) & 0xFF

    loop = asyncio.get_running_loop()
    loop.add_reader(fd, readable)
    loop.add_signal_handler(signal.SIGTERM, lambda: done.done() or done.set_result(None))
    await done


# --------------------------------------------------------------------------- the firmware side


class FirmwareSide:
    """One peer's pty master and the emulated firmware in front of its own plant."""

    def __init__(self, name: str, config: object, fd: int) -> None:
        from sitl.firmware import FirmwareEmulator
        from sitl.simulator import Simulator

        self.name = name
        plant = config.plant  # type: ignore[attr-defined]
        ap = config.autopilot  # type: ignore[attr-defined]
        self.sim = Simulator(plant, seed=1)
        self.emu = FirmwareEmulator(
            self.sim, rate_hz=plant.sensors.rate_hz, pwm=plant.thrusters.pwm, watchdog_s=5.0,
            sample_copies=ap.firmware_copies,
        )  # fmt: skip
        self.fd = fd
        self.stream: object = None

    async def open(self) -> None:
        from firmware_bridge.transport import stream_from_fd

        self.stream = await stream_from_fd(self.fd, self.name)

    async def round_trip(self) -> int:
        """One sample out, its command back: nanoseconds."""
        emu, stream = self.emu, self.stream
        data = emu.sample()
        t0 = time.perf_counter_ns()
        await stream.write(data)  # type: ignore[attr-defined]
        while not emu.answered:
            chunk = await stream.read()  # type: ignore[attr-defined]
            if not chunk:
                raise ConnectionError(f"{self.name}: the peer closed the link")
            emu.receive(chunk, time.monotonic())
        t1 = time.perf_counter_ns()
        emu.update_outputs(time.monotonic(), lockstep=True)
        emu.step()
        return t1 - t0

    async def warm_up(self, until: object, limit_s: float = 60.0) -> None:
        """Samples (lost ones re-sent after 0.3 s) until ``until()`` says the peer is ready."""
        emu, stream = self.emu, self.stream
        deadline = time.monotonic() + limit_s
        while not until():  # type: ignore[operator]
            if time.monotonic() > deadline:
                raise TimeoutError(f"{self.name}: not ready after {limit_s:g} s")
            await stream.write(emu.sample())  # type: ignore[attr-defined]
            t_end = time.monotonic() + 0.3
            while not emu.answered and time.monotonic() < t_end:
                with contextlib.suppress(TimeoutError):
                    chunk = await asyncio.wait_for(stream.read(), t_end - time.monotonic())  # type: ignore[attr-defined]
                    emu.receive(chunk, time.monotonic())
            emu.update_outputs(time.monotonic(), lockstep=True)
            emu.step()


class Gcs:
    """The ground station that arms the autopilot in DEPTH_HOLD and keeps its heartbeat going."""

    def __init__(self, port: int) -> None:
        from pymavlink import mavutil

        self.m = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.mav = mavutil.mavlink
        self.armed = False
        self.mode = -1
        self._hb_s = 0.0
        self._cmd_s = 0.0

    def poll(self, *, ask: bool) -> None:
        now = time.monotonic()
        if now - self._hb_s >= 0.5:
            self._hb_s = now
            self.m.mav.heartbeat_send(self.mav.MAV_TYPE_GCS, self.mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        while (msg := self.m.recv_match(blocking=False)) is not None:
            if msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1:
                self.armed = bool(msg.base_mode & self.mav.MAV_MODE_FLAG_SAFETY_ARMED)
                self.mode = msg.custom_mode
        if ask and now - self._cmd_s >= 0.5 and self.m.target_system:
            self._cmd_s = now
            self.m.mav.command_long_send(1, 1, self.mav.MAV_CMD_DO_SET_MODE, 0, 1, 2, 0, 0, 0, 0, 0)
            if self.mode == 2:
                self.m.mav.command_long_send(
                    1, 1, self.mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
                )

    def ready(self) -> bool:
        self.poll(ask=True)
        return self.armed and self.mode == 2  # ArduSub ALT_HOLD = DEPTH_HOLD


def free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def percentile(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]


def autopilot_command() -> list[str]:
    exe = shutil.which("autopilot")
    return [exe] if exe else [sys.executable, "-m", "autopilot.cli"]


async def bench(args: argparse.Namespace) -> int:
    from autopilot.config import load_vehicle
    from firmware_bridge.transport import open_pty_pair

    config = load_vehicle(args.config)
    copies = config.autopilot.firmware_copies
    load0 = os.getloadavg()
    print(
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}  nproc {os.cpu_count()}  python {sys.version.split()[0]}"
        f"  loadavg {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}  vehicle {config.name}, copies {copies}"
    )
    ap_fd, ap_slave = open_pty_pair()
    echo_fd, echo_slave = open_pty_pair()
    port = free_udp_port()
    gcs = Gcs(port)
    with tempfile.TemporaryDirectory(prefix="bench-latency-") as state:
        ap_cmd = [
            *autopilot_command(), "run", "--config", args.config, "--link", f"serial:{ap_slave}:115200",
            "--gcs", f"udpout:127.0.0.1:{port}", "--state-dir", state, "--no-tlog",
        ]  # fmt: skip
        procs = [
            await asyncio.create_subprocess_exec(
                *ap_cmd, stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.DEVNULL,
                stderr=asyncio.subprocess.DEVNULL,
            ),
            await asyncio.create_subprocess_exec(
                sys.executable, __file__, "--echo", echo_slave, "--copies", str(copies),
                stdin=asyncio.subprocess.DEVNULL,
            ),
        ]  # fmt: skip
        sides = [FirmwareSide("autopilot", config, ap_fd), FirmwareSide("echo", config, echo_fd)]
        try:
            for side in sides:
                await side.open()
            await sides[0].warm_up(gcs.ready)
            ticks = {"n": 0}

            def answered_once() -> bool:
                ticks["n"] += 1
                return sides[1].emu.stats.commands_received > 0 and ticks["n"] > 3

            await sides[1].warm_up(answered_once)
            print(f"autopilot armed in DEPTH_HOLD (custom_mode {gcs.mode}); echo answering")
            rows = []
            for rate in args.rate_hz:
                got: dict[str, list[float]] = {s.name: [] for s in sides}
                period = 1.0 / rate if rate > 0 else 0.0
                next_s = time.monotonic()
                while min(len(v) for v in got.values()) < args.samples:
                    for side in sides:
                        for _ in range(min(BLOCK, args.samples - len(got[side.name]))):
                            if period:
                                next_s += period
                                delay = next_s - time.monotonic()
                                if delay > 0:
                                    await asyncio.sleep(delay)
                                else:
                                    next_s = time.monotonic()
                            got[side.name].append(await side.round_trip() / 1e6)
                            gcs.poll(ask=False)
                rows.append((rate, got))
            still = "armed" if gcs.armed else "DISARMED"
            print(f"after the runs: autopilot {still}, custom_mode {gcs.mode}")
        finally:
            for side in sides:
                with contextlib.suppress(Exception):
                    await side.stream.close()  # type: ignore[attr-defined]
            for p in procs:
                with contextlib.suppress(ProcessLookupError):
                    p.send_signal(signal.SIGTERM)
            for p in procs:
                try:
                    await asyncio.wait_for(p.wait(), 5.0)
                except TimeoutError:
                    p.kill()
                    await p.wait()
    load1 = os.getloadavg()
    print(
        f"\nround trip, ms ({args.samples} samples per peer and pace; "
        "SCALED_IMU written → SERVO_OUTPUT_RAW read)"
    )
    print(
        "| pace | autopilot p50 | p99 | max | bare echo p50 | p99 | max | ratio p50 | ratio p99 | ratio max |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for rate, got in rows:
        a, e = got["autopilot"], got["echo"]
        pa = (statistics.median(a), percentile(a, 0.99), max(a))
        pe = (statistics.median(e), percentile(e, 0.99), max(e))
        pace = f"{rate:g} Hz" if rate > 0 else "back to back"
        print(
            f"| {pace} | {pa[0]:.3f} | {pa[1]:.3f} | {pa[2]:.3f} | {pe[0]:.3f} | {pe[1]:.3f} | {pe[2]:.3f} "
            f"| {pa[0] / pe[0]:.2f}× | {pa[1] / pe[1]:.2f}× | {pa[2] / pe[2]:.2f}× |"
        )
    print(
        f"loadavg before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
        f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--samples", type=int, default=500, help="round trips per peer and pace (default 500)")
    p.add_argument(
        "--rate-hz",
        type=float,
        action="append",
        help="wall-clock pace; 0 = back to back (default: 20, 100, 0)",
    )
    p.add_argument("--config", default=str(ROOT / "configs" / "leonard.yaml"), help="vehicle file")
    p.add_argument("--echo", metavar="PTY", help=argparse.SUPPRESS)
    p.add_argument("--copies", type=int, default=2, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.echo:
        asyncio.run(echo_peer(args.echo, args.copies))
        return 0
    args.rate_hz = args.rate_hz or [20.0, 100.0, 0.0]
    return asyncio.run(bench(args))


if __name__ == "__main__":
    sys.exit(main())
