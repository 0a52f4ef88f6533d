"""sd_notify over a real unix datagram socket, and the shipped systemd unit."""

from __future__ import annotations

import shutil
import socket
import subprocess
from pathlib import Path

import pytest

from autopilot.config import CONFIG_DIR
from autopilot.sdnotify import Notifier


def test_notify_reaches_the_socket(tmp_path: Path) -> None:
    path = tmp_path / "notify.sock"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as srv:
        srv.bind(str(path))
        srv.settimeout(5)
        n = Notifier({"NOTIFY_SOCKET": str(path), "WATCHDOG_USEC": "4000000"})
        assert n.enabled and n.watchdog_period_s == 2.0
        assert n.notify("READY=1", "STATUS=flying")
        assert srv.recv(100) == b"READY=1\nSTATUS=flying"


@pytest.mark.timeout(20)
def test_a_receiver_that_does_not_read_never_blocks_the_sender(tmp_path: Path) -> None:
    """A full queue (a manager that stopped reading, or a test that reads late) drops the
    notification: the old blocking send stopped the whole service there (the event loop with
    it), which a restart test found when its notify socket went unread for a few seconds."""
    path = tmp_path / "notify.sock"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as srv:
        srv.bind(str(path))
        n = Notifier({"NOTIFY_SOCKET": str(path)})
        sent = [n.notify("WATCHDOG=1") for _ in range(5000)]  # far beyond any queue length
        assert sent[0] and not all(sent)  # some went, the rest were dropped, none blocked
        srv.settimeout(5)
        assert srv.recv(100) == b"WATCHDOG=1"
        while True:  # once read, the queue takes notifications again
            srv.settimeout(0.0)
            try:
                srv.recv(100)
            except BlockingIOError:
                break
        assert n.notify("READY=1")


def test_without_systemd_nothing_happens() -> None:
    n = Notifier({})
    assert not n.enabled and n.watchdog_period_s is None
    assert n.notify("READY=1") is False
    assert Notifier({"NOTIFY_SOCKET": "/nonexistent/sock"}).notify("READY=1") is False


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
def test_unit_file_verifies(tmp_path: Path) -> None:
    unit = (CONFIG_DIR / "autopilot.service").read_text()
    exe = shutil.which("autopilot") or shutil.which("python3")
    assert exe
    unit = unit.replace("/opt/autopilot/.venv/bin/autopilot", exe)
    path = tmp_path / "autopilot.service"
    path.write_text(unit)
    proc = subprocess.run(
        ["systemd-analyze", "verify", str(path)], capture_output=True, text=True, timeout=60
    )
    # verify only *warns* on unknown keys, so read stderr for this unit's name too
    problems = [line for line in proc.stderr.splitlines() if "autopilot.service" in line]
    assert proc.returncode == 0 and not problems, proc.stderr
