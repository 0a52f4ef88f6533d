"""``autopilot-sitl`` as a real subprocess on a pty, read by independent MAVLink clients."""

from __future__ import annotations

import csv
import importlib
import itertools
import os
import select
import signal
import subprocess
import sys
import time
import tty
from pathlib import Path
from types import ModuleType

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sitl.cli import TRUTH_COLUMNS, build_parser, main

TIMEOUT_S = 10.0
SITL = [sys.executable, "-m", "sitl"]


def start(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*SITL, *args], cwd=cwd, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True
    )


def stderr_line(proc: subprocess.Popen[str]) -> str:
    """The next line of the child's stderr, waiting at most TIMEOUT_S for it."""
    assert proc.stderr is not None
    ready, _, _ = select.select([proc.stderr], [], [], TIMEOUT_S)
    assert ready, "no output from autopilot-sitl"
    return proc.stderr.readline()


def finish(proc: subprocess.Popen[str]) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f"autopilot-sitl did not exit: {err}")
    return proc.returncode, err


def mavutil_v2(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    """pymavlink's mavutil (a test client independent of the code under test), speaking MAVLink 2."""
    monkeypatch.setenv("MAVLINK20", "1")  # mavutil picks MAVLink 1 otherwise
    mavutil = importlib.import_module("pymavlink.mavutil")
    mavutil.set_dialect("common")  # re-reads MAVLINK20 if mavutil was imported before
    return mavutil


def test_lockstep_over_pty_link_with_a_mavutil_client(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    mavutil = mavutil_v2(monkeypatch)
    proc = start(
        ["--link", "pty:./ttyV0", "--pace", "lockstep", "--seed", "3", "--duration-s", "1.5",
         "--scenario", "S1-C1", "--truth-log", "truth.csv"],
        tmp_path,
    )  # fmt: skip
    try:
        banner = stderr_line(proc)
        assert "link pty:./ttyV0" in banner and "pace lockstep" in banner and "seed 3" in banner
        client = mavutil.mavlink_connection(
            str(tmp_path / "ttyV0"), baud=115200, source_system=1, source_component=1
        )
        client.mav.heartbeat_send(
            mavlink.MAV_TYPE_SUBMARINE,
            mavlink.MAV_AUTOPILOT_GENERIC,
            mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
            0,
            4,
        )
        stamps: list[int] = []
        seen: set[str] = set()
        armed_heartbeat = False
        while len(stamps) < 30:
            msg = client.recv_match(blocking=True, timeout=TIMEOUT_S)
            assert msg is not None, "no sample from autopilot-sitl"
            seen.add(msg.get_type())
            assert (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 158)
            if msg.get_type() == "HEARTBEAT":
                armed_heartbeat |= bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if msg.get_type() == "SCALED_IMU" and (not stamps or msg.time_boot_ms != stamps[-1]):
                stamps.append(msg.time_boot_ms)  # each sample frame comes twice: answer the first
                client.mav.servo_output_raw_send(
                    msg.time_boot_ms * 1000, 0, *[1500, 1500, 1600, 1600, 1600, 1500, 0, 0]
                )
        client.close()
    finally:
        rc, err = finish(proc)
    assert stamps == [50 * k for k in range(30)]  # lockstep: one period per answered sample
    assert {"SCALED_IMU", "SCALED_PRESSURE", "HEARTBEAT", "SYS_STATUS"} <= seen
    assert armed_heartbeat  # the 1 Hz heartbeat at t = 1 s: applying commands
    assert rc == 0, err
    assert "duration: 30 samples" in err and "Traceback" not in err
    assert not (tmp_path / "ttyV0").is_symlink()  # cleaned up
    rows = list(csv.reader((tmp_path / "truth.csv").open()))
    assert tuple(rows[0]) == TRUTH_COLUMNS and len(rows) == 31
    assert float(rows[-1][0]) == pytest.approx(1.45)
    assert float(rows[-1][6]) == pytest.approx(-0.349066, abs=1e-3)  # S1-C1 starts at ψ = −20°


def test_realtime_on_a_serial_pty_slave_and_sigint(tmp_path: Path) -> None:
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    slave_path = os.ttyname(slave)  # kept open here so the master never reads EIO
    proc = start(
        ["--link", f"serial:{slave_path}:115200", "--speed", "4", "--initial-depth-m", "2"], tmp_path
    )
    try:
        assert f"serial:{slave_path}:115200" in stderr_line(proc)
        mav = mavlink.MAVLink(None)
        mav.robust_parsing = True
        imus, pressures = [], []
        deadline = time.monotonic() + TIMEOUT_S
        while len(imus) < 10:
            ready, _, _ = select.select([master], [], [], max(deadline - time.monotonic(), 0.0))
            assert ready, "no samples from autopilot-sitl"
            for m in mav.parse_buffer(os.read(master, 4096)) or []:
                if m.get_type() == "SCALED_IMU":
                    if not imus or m.time_boot_ms != imus[-1].time_boot_ms:  # each frame comes twice
                        imus.append(m)
                elif m.get_type() == "SCALED_PRESSURE":
                    pressures.append(m)
        proc.send_signal(signal.SIGINT)
        rc, err = finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
        os.close(slave)
    assert rc == 0, err
    assert "stopped" in err and "Traceback" not in err
    dts = [b.time_boot_ms - a.time_boot_ms for a, b in itertools.pairwise(imus)]
    assert dts and all(dt == 50 for dt in dts)
    assert pressures[0].press_abs == pytest.approx(1013.25 + 2 * 98.1, abs=1.0)  # 2 m of fresh water


def test_bad_vehicle_file_exits_2_naming_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "broken.yaml"
    bad.write_text("name: x\nthrusters: [1, 2\n")
    proc = start(["--link", "pty:./ttyV0", "--vehicle", str(bad)], tmp_path)
    rc, err = finish(proc)
    assert rc == 2
    assert str(bad) in err and "Traceback" not in err
    assert not (tmp_path / "ttyV0").exists()  # nothing was opened


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--link", "bogus"], "--link: bad connection string"),
        (["--link", "pty:./x", "--scenario", "S9"], "unknown scenario 'S9'"),
        (["--link", "pty:./x", "--vehicle", "no-such-vehicle"], "no-such-vehicle.yaml"),
        (["--link", "pty:./x", "--plant", "/nonexistent/plant.yaml"], "/nonexistent/plant.yaml"),
    ],
)
def test_argument_errors_exit_2(
    args: list[str],
    message: str,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "args", [["--link", "pty:x", "--rate-hz", "0"], ["--link", "pty:x", "--speed", "nan"], []]
)
def test_argparse_rejects_bad_values(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 2
    assert "error" in capsys.readouterr().err


def test_help_is_complete() -> None:
    text = build_parser().format_help()
    for option in (
        "--link", "--vehicle", "--plant", "--seed", "--pace", "--speed", "--rate-hz", "--watchdog-s",
        "--initial-yaw-deg", "--initial-depth-m", "--duration-s", "--scenario", "--truth-log",
    ):  # fmt: skip
        assert option in text
    assert "lockstep" in text and "realtime" in text and "Exit status" in text
