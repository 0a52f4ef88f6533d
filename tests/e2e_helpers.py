"""Helpers for end-to-end tests of the service: real processes, real UDP, real MAVLink framing.

- :class:`Proc` runs a program and lets a test wait on its output lines (never on a sleep).
- :func:`start_sim` starts ``autopilot sim --serve`` (the service against the SITL on a pty).
- :class:`GcsClient` is a pymavlink ground station: a background thread sends the GCS HEARTBEAT
  every second (and MANUAL_CONTROL at 10 Hz while sticks are set), another reads everything the
  vehicle sends into a queue that :meth:`GcsClient.wait_for` consumes in arrival order.
"""

from __future__ import annotations

import math
import os
import queue
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

os.environ["MAVLINK20"] = "1"  # before mavutil's import: MAVLink 2 framing
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from tests.helpers import REPO, Proc, free_udp_port  # noqa: F401  (re-exported for the tests)

SERVE_BANNER = "serving leonard"
VEHICLE_SYSTEM = 1
VEHICLE_COMPONENT = mav.MAV_COMP_ID_AUTOPILOT1

# ArduSub custom_mode numbers (docs/modes.md)
MODE_STABILIZE = 0
MODE_DEPTH_HOLD = 2
MODE_AUTO = 3
MODE_GUIDED = 4
MODE_SURFACE = 9
MODE_POSHOLD = 16
MODE_MANUAL = 19


def wrap_pi(angle_rad: float) -> float:
    return math.remainder(angle_rad, 2.0 * math.pi)


def sim_args(
    port: int,
    state_dir: Path,
    *,
    speed: float = 5.0,
    log_dir: Path | None = None,
    extra: Sequence[str] = (),
) -> list[str]:
    """``autopilot sim --serve`` listening for ground stations on udpin:127.0.0.1:PORT."""
    args = [
        sys.executable,
        "-m",
        "autopilot.cli",
        "sim",
        "--serve",
        "--speed",
        repr(speed),
        "--gcs",
        f"udpin:127.0.0.1:{port}",
        "--state-dir",
        str(state_dir),
    ]
    args += ["--log-dir", str(log_dir)] if log_dir is not None else ["--no-tlog"]
    return [*args, *extra]


def start_sim(
    port: int,
    state_dir: Path,
    *,
    speed: float = 5.0,
    log_dir: Path | None = None,
    extra: Sequence[str] = (),
) -> Proc:
    """Start the service against the SITL; returns once it says it is serving."""
    proc = Proc(sim_args(port, state_dir, speed=speed, log_dir=log_dir, extra=extra))
    proc.wait_for(SERVE_BANNER, 30.0)
    return proc


def cli_args(*args: str) -> list[str]:
    return [sys.executable, "-m", "autopilot.cli", *args]


class CommandFailed(AssertionError):
    pass


class GcsClient:
    """A pymavlink ground station on ``url`` (e.g. ``udpout:127.0.0.1:PORT``).

    ``connect()`` waits for the vehicle's first HEARTBEAT. Everything received goes into
    ``inbox`` in arrival order; ``latest`` holds the newest message of each type.
    """

    def __init__(
        self,
        url: str,
        *,
        source_system: int = 255,
        source_component: int = 190,
        heartbeat_type: int = mav.MAV_TYPE_GCS,
    ) -> None:
        self.conn: Any = mavutil.mavlink_connection(
            url, source_system=source_system, source_component=source_component
        )
        self.source = (source_system, source_component)
        self.heartbeat_type = heartbeat_type
        """MAV_TYPE_GCS arms the vehicle's GCS failsafe; another type only makes us heard."""
        self.inbox: queue.Queue[Any] = queue.Queue()
        self.latest: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._sticks: tuple[int, int, int, int] | None = None
        self._threads = [
            threading.Thread(target=self._heartbeat_loop, daemon=True),
            threading.Thread(target=self._read_loop, daemon=True),
        ]
        for t in self._threads:
            t.start()

    # -- background -----------------------------------------------------------------------

    def _heartbeat_loop(self) -> None:
        next_hb = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                self.send(
                    "heartbeat", self.heartbeat_type, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE
                )
                next_hb = now + 1.0
            sticks = self._sticks
            if sticks is not None:
                self.send("manual_control", VEHICLE_SYSTEM, *sticks, 0)
            self._stop.wait(0.1)

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.1)
            except OSError:
                if self._stop.is_set():
                    return
                raise
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self.latest[msg.get_type()] = msg
            self.inbox.put(msg)

    # -- sending --------------------------------------------------------------------------

    def send(self, name: str, *args: Any) -> None:
        """``conn.mav.<name>_send(*args)``, serialised with the background sender."""
        with self._lock:
            getattr(self.conn.mav, f"{name}_send")(*args)

    def sticks(self, x: int = 0, y: int = 0, z: int = 500, r: int = 0) -> None:
        """MANUAL_CONTROL at 10 Hz from now on (ArduSub convention: z 500 is neutral)."""
        self._sticks = (x, y, z, r)

    def release_sticks(self) -> None:
        """Neutral sticks (still sent, so the vehicle sees a pilot at neutral)."""
        self._sticks = (0, 0, 500, 0)

    # -- receiving ------------------------------------------------------------------------

    def wait_for(
        self,
        kind: str | Sequence[str],
        condition: Callable[[Any], bool] | None = None,
        timeout_s: float = 10.0,
        system: int = VEHICLE_SYSTEM,
    ) -> Any:
        """The next message of ``kind`` (from the vehicle, MAVLink ``system``) for which
        ``condition`` holds.

        Messages are consumed in arrival order; the ones that do not match are dropped.
        """
        kinds = {kind} if isinstance(kind, str) else set(kind)
        end = time.monotonic() + timeout_s
        last = None
        while (left := end - time.monotonic()) > 0:
            try:
                msg = self.inbox.get(timeout=min(left, 0.2))
            except queue.Empty:
                continue
            if msg.get_type() not in kinds or msg.get_srcSystem() != system:
                continue
            last = msg
            if condition is None or condition(msg):
                return msg
        raise AssertionError(f"no {sorted(kinds)} matching within {timeout_s} s; last seen: {last}")

    def collect(self, kinds: Sequence[str], until: Callable[[Any], bool], timeout_s: float) -> list[Any]:
        """Every vehicle message of ``kinds`` up to and including the first ``until`` accepts."""
        out: list[Any] = []

        def take(m: Any) -> bool:
            out.append(m)
            return until(m)

        self.wait_for(kinds, take, timeout_s)
        return out

    def drain(self) -> None:
        """Forget everything received so far (wait only for what comes next)."""
        while True:
            try:
                self.inbox.get_nowait()
            except queue.Empty:
                return

    def connect(self, timeout_s: float = 30.0) -> Any:
        return self.wait_for("HEARTBEAT", lambda m: m.type == mav.MAV_TYPE_SUBMARINE, timeout_s)

    # -- commands -------------------------------------------------------------------------

    def command_long(self, command: int, *params: float, timeout_s: float = 5.0) -> int:
        """COMMAND_LONG to the autopilot; the COMMAND_ACK result."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self.send("command_long", VEHICLE_SYSTEM, VEHICLE_COMPONENT, command, 0, *p)
        return self._ack(command, timeout_s)

    def command_int(
        self,
        command: int,
        frame: int,
        params: Sequence[float] = (),
        x: int = 0,
        y: int = 0,
        z: float = 0.0,
        timeout_s: float = 5.0,
    ) -> int:
        """COMMAND_INT to the autopilot; the COMMAND_ACK result."""
        p = [float(v) for v in params] + [0.0] * (4 - len(params))
        self.send("command_int", VEHICLE_SYSTEM, VEHICLE_COMPONENT, frame, command, 0, 0, *p, x, y, z)
        return self._ack(command, timeout_s)

    def _ack(self, command: int, timeout_s: float) -> int:
        ack = self.wait_for("COMMAND_ACK", lambda m: m.command == command, timeout_s)
        return int(ack.result)

    def set_mode(self, custom_mode: int, timeout_s: float = 10.0) -> None:
        """SET_MODE, then wait until the HEARTBEAT shows the mode."""
        self.send("set_mode", VEHICLE_SYSTEM, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)
        ack = self.wait_for("COMMAND_ACK", lambda m: m.command == mav.MAVLINK_MSG_ID_SET_MODE, timeout_s)
        if ack.result != mav.MAV_RESULT_ACCEPTED:
            raise CommandFailed(f"SET_MODE {custom_mode}: result {ack.result}")
        self.wait_for("HEARTBEAT", lambda m: m.custom_mode == custom_mode, timeout_s)

    def arm(self, timeout_s: float = 20.0) -> None:
        """Arm, retrying at each vehicle HEARTBEAT until the pre-arm checks pass (depth zeroed)."""
        end = time.monotonic() + timeout_s
        result = None
        while time.monotonic() < end:
            result = self.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if result == mav.MAV_RESULT_ACCEPTED:
                self.wait_for("HEARTBEAT", lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED, timeout_s)
                return
            self.wait_for("HEARTBEAT", None, max(end - time.monotonic(), 0.1))
        raise CommandFailed(f"arm: last result {result}")

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=5.0)
        self.conn.close()

    def __enter__(self) -> GcsClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
