"""`autopilot run` as systemd runs it: it keeps the vehicle through an unplugged firmware link,
tells systemd the truth (READY, STATUS, WATCHDOG) and the operator one line per event.

Real boundaries only: the SITL on a real pseudo-terminal whose slave is exposed at a symlink
(as udev exposes /dev/rov-firmware), the ground station on loopback UDP, NOTIFY_SOCKET a real
AF_UNIX datagram socket. Every wait is on a line, a message or a datagram, with a timeout.
"""

from __future__ import annotations

import re
import signal
import socket
import sys
import time
from collections.abc import Callable
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

from tests.e2e_helpers import MODE_DEPTH_HOLD, VEHICLE_SYSTEM, GcsClient, Proc, cli_args, free_udp_port

RECONNECT_S = 1.0
"""the device back at its path → frames flowing again: measured 0.08–0.20 s; the back-off is at
most 0.5 s (the issue asks for 2 s)."""


def _sitl(link: Path, *extra: str) -> Proc:
    proc = Proc(
        [
            sys.executable,
            "-m",
            "sitl",
            "--link",
            f"pty:{link}",
            "--pace",
            "realtime",
            "--speed",
            "5",
            "-v",
            *extra,
        ]
    )
    proc.wait_for(f"link pty:{link}", 30.0)
    return proc


def _run(link: Path, port: int, state: Path, env: dict[str, str] | None = None, *extra: str) -> Proc:
    args = cli_args(
        "run", "--config", "configs/leonard.yaml", "--link", f"serial:{link}:115200",
        "--gcs", f"udpin:127.0.0.1:{port}", "--state-dir", str(state), *extra,
    )  # fmt: skip
    if env:
        args = ["env", *(f"{k}={v}" for k, v in env.items()), *args]
    return Proc(args)


def test_unplugged_link_fails_safe_reconnects_and_flies_on(tmp_path: Path) -> None:
    link = tmp_path / "rov-firmware"
    port = free_udp_port()
    sitl = _sitl(link)
    run = _run(link, port, tmp_path / "state")
    sitl2 = None
    try:
        run.wait_for("autopilot.run: autopilot ", 30.0)  # the start-up line
        run.wait_for(f"firmware link up on {link}", 30.0)
        with GcsClient(f"udpout:127.0.0.1:{port}") as c:
            c.connect()
            c.arm()
            c.set_mode(MODE_DEPTH_HOLD)
            run.wait_for("mode MANUAL -> DEPTH_HOLD", 10.0)

            assert sitl.stop() == 0, sitl.output()  # the device vanishes: pty closed, symlink gone
            assert not link.exists()
            run.wait_for(f"firmware link down on {link}", 5.0)
            c.wait_for("STATUSTEXT", lambda m: "Failsafe: firmware link lost" in m.text, 10.0)
            hb = c.wait_for("HEARTBEAT", None, 5.0)  # the service is still there, the vehicle kept
            assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == MODE_DEPTH_HOLD
            assert run.alive()

            sitl2 = _sitl(link)  # a new pty pair, exposed at the same path
            back_s = time.monotonic()
            run.wait_for(f"firmware link up on {link}", 10.0)
            assert time.monotonic() - back_s < RECONNECT_S, run.output()
            c.wait_for("STATUSTEXT", lambda m: "Failsafe cleared: firmware link back" in m.text, 10.0)
            # flies on: armed in DEPTH_HOLD, and the new firmware applies our commands
            hb = c.wait_for("HEARTBEAT", lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED, 5.0)
            assert hb.custom_mode == MODE_DEPTH_HOLD
            c.wait_for("VFR_HUD", None, 5.0)
            # fly on for 1.5 s of telemetry (ATTITUDE at 10 Hz) before stopping, about 30 commands
            # at 20 Hz: on a loaded machine the first VFR_HUD alone came 0.6 s after the link was
            # back (14 commands, CI), fewer than the count asserted below
            for _ in range(15):
                c.wait_for("ATTITUDE", None, 5.0)
        assert run.stop() == 0, run.output()  # SIGTERM: exit 0
        sitl2.wait_for("outputs neutral", 10.0)  # it was applying commands until we stopped
    finally:
        for p in (run, sitl, sitl2):
            if p is not None and p.alive():
                p.stop()
    assert sitl2.stop() == 0
    summary = sitl2.output()
    commands = int(re.search(r"(\d+) commands", summary).group(1))  # type: ignore[union-attr]
    assert commands > 20, summary


class NotifySocket:
    """A fake systemd: the datagrams of NOTIFY_SOCKET, in order."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.seen: list[str] = []

    def next(self, timeout_s: float) -> str | None:
        self.sock.settimeout(timeout_s)
        try:
            text = self.sock.recv(4096).decode()
        except TimeoutError:
            return None
        self.seen.append(text)
        return text

    def wait_for(self, test: Callable[[str], bool], timeout_s: float) -> str:
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            text = self.next(left)
            if text is not None and test(text):
                return text
        raise AssertionError(f"no matching notification within {timeout_s} s; seen {self.seen[-20:]}")

    def drain(self) -> None:
        while self.next(0.0001) is not None:
            pass

    def close(self) -> None:
        self.sock.close()


def test_notify_status_watchdog_and_state_directory(tmp_path: Path) -> None:
    link = tmp_path / "rov-firmware"
    notify = NotifySocket(tmp_path / "notify.sock")
    state, logs = tmp_path / "var-lib-autopilot", tmp_path / "var-log-autopilot"
    env = {
        "NOTIFY_SOCKET": str(notify.path),
        "WATCHDOG_USEC": "1000000",  # WATCHDOG=1 every 0.5 s
        "STATE_DIRECTORY": str(state),
        "LOGS_DIRECTORY": str(logs),
        "JOURNAL_STREAM": "8:12345",  # stderr is "the journal": priorities, no timestamps
        "AUTOPILOT_TEST_HOOKS": "1",
    }
    port = free_udp_port()
    run = Proc(["env", *(f"{k}={v}" for k, v in env.items()), *cli_args(
        "run", "--config", "configs/leonard.yaml", "--link", f"serial:{link}:115200",
        "--gcs", f"udpin:127.0.0.1:{port}",
    )])  # fmt: skip
    sitl = None
    try:
        first = notify.wait_for(lambda t: True, 30.0)
        assert first.startswith("READY=1\nSTATUS=waiting for firmware on "), first  # set up, no firmware
        assert str(link) in first
        sitl = _sitl(link)
        notify.wait_for(lambda t: t.startswith("STATUS=disarmed: MANUAL, link "), 15.0)
        notify.wait_for(lambda t: t == "WATCHDOG=1", 5.0)
        with GcsClient(f"udpout:127.0.0.1:{port}") as c:
            c.connect()
            c.send("param_set", VEHICLE_SYSTEM, 1, b"RAC_Z_BETA", 1.25, mav.MAV_PARAM_TYPE_REAL32)
            c.wait_for("PARAM_VALUE", lambda m: m.param_id == "RAC_Z_BETA" and m.param_value == 1.25)
            c.arm()
            c.set_mode(MODE_DEPTH_HOLD)
            notify.wait_for(lambda t: t.startswith("STATUS=flying: DEPTH_HOLD, link "), 10.0)
            run.wait_for("parameter RAC_Z_BETA", 5.0)
        assert "RAC_Z_BETA" in (state / "params.json").read_text()  # state where systemd said
        assert list(logs.glob("flight-*.tlog"))
        assert not (tmp_path / "home").exists()

        # the control task stalled on purpose: the watchdog stops, the loop itself still runs
        run.p.send_signal(signal.SIGUSR2)
        run.wait_for("watchdog withheld: control task has not read the firmware link", 5.0)
        notify.wait_for(lambda t: t.startswith("STATUS=stalled: control task has not read the firmware"), 5.0)
        quiet_until = time.monotonic() + 1.5  # three watchdog periods
        while (left := quiet_until - time.monotonic()) > 0:
            assert notify.next(left) != "WATCHDOG=1"
        assert run.stop() == 0, run.output()
        notify.drain()  # what it said on the way out
    finally:
        notify_seen = list(notify.seen)
        notify.close()
        if run.alive():
            run.stop()
        if sitl is not None:
            sitl.stop()
    assert notify_seen[-1] == "STOPPING=1"
    lines = run.output().splitlines()
    service = [x for x in lines if "autopilot.run:" in x]
    assert service[0].startswith("<6>autopilot.run: autopilot ") and "signing off" in service[0]
    assert f"state {state}" in service[0] and f"logs {logs}" in service[0]
    assert not [x for x in service if re.match(r"\d{4}-\d\d-\d\d", x)]  # the journal stamps lines
    for event in ("firmware link up on", "armed", "mode MANUAL -> DEPTH_HOLD", "parameter RAC_Z_BETA"):
        assert any(event in x for x in service), (event, service)


def test_reboot_from_the_ground_station_restarts_the_service(tmp_path: Path) -> None:
    """QGC's "Reboot Vehicle" (PREFLIGHT_REBOOT_SHUTDOWN 1) after a parameter that takes effect
    on restart: refused armed, then the service restarts in place (systemd's RELOADING=1, then
    READY=1), reads the saved parameters again and answers as system 7, disarmed, flying on."""
    link = tmp_path / "rov-firmware"
    notify = NotifySocket(tmp_path / "notify.sock")
    port = free_udp_port()
    sitl = _sitl(link)
    run = _run(link, port, tmp_path / "state", {"NOTIFY_SOCKET": str(notify.path)})
    reboot = mav.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN
    try:
        run.wait_for(f"firmware link up on {link}", 30.0)
        with GcsClient(f"udpout:127.0.0.1:{port}") as c:
            c.connect()
            c.arm()
            c.send("command_long", VEHICLE_SYSTEM, 1, reboot, 0, 1, 0, 0, 0, 0, 0, 0)
            got = c.collect(["STATUSTEXT", "COMMAND_ACK"], lambda m: m.get_type() == "COMMAND_ACK", 5.0)
            assert got[-1].result == mav.MAV_RESULT_FAILED  # the reason goes first, as ArduPilot's
            assert "Reboot: disarm first" in [m.text for m in got[:-1]]
            assert c.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0) == mav.MAV_RESULT_ACCEPTED
            assert c.command_long(reboot, 2) == mav.MAV_RESULT_UNSUPPORTED  # no shutdown
            c.send("param_set", VEHICLE_SYSTEM, 1, b"SYSID_THISMAV", 7.0, mav.MAV_PARAM_TYPE_INT32)
            c.wait_for("PARAM_VALUE", lambda m: m.param_id == "SYSID_THISMAV" and m.param_value == 7.0, 5.0)
            c.wait_for("STATUSTEXT", lambda m: m.text == "SYSID_THISMAV: takes effect after restart", 5.0)
            assert run.alive() and c.connect(5.0)  # still system 1: not yet
            notify.drain()
            assert c.command_long(reboot, 1) == mav.MAV_RESULT_ACCEPTED
            run.wait_for("restart asked for by a ground station", 5.0)
            reloading = notify.wait_for(lambda t: t.startswith("RELOADING=1"), 10.0)
            assert "\nMONOTONIC_USEC=" in reloading and "STATUS=restarting" in reloading
            notify.wait_for(lambda t: t.startswith("READY=1"), 30.0)
            # the same process, its new identity
            hb = c.wait_for("HEARTBEAT", lambda m: m.type == mav.MAV_TYPE_SUBMARINE, 15.0, system=7)
            assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        run.wait_for("firmware link up on", 15.0)  # the second run's link
        assert run.alive()
        assert run.stop() == 0, run.output()
    finally:
        notify.close()
        for p in (run, sitl):
            if p.alive():
                p.stop()
    lines = [x for x in run.output().splitlines() if "autopilot.run: autopilot " in x]
    assert len(lines) == 2, run.output()  # the start-up line of each run
