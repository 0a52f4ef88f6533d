"""Operator logs: journald-friendly lines, the levels, and sim's progress line."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from autopilot.oplog import configure_logging, formatter, startup_line
from tests.helpers import run_cli


def _record(level: int) -> logging.LogRecord:
    return logging.LogRecord("autopilot.run", level, __file__, 1, "firmware link up on %s", ("/dev/x",), None)


@pytest.mark.parametrize(
    ("env", "expected"),
    [
        ({"JOURNAL_STREAM": "8:1"}, "<4>autopilot.run: firmware link up on /dev/x"),
        ({"INVOCATION_ID": "abc"}, "WARNING autopilot.run: firmware link up on /dev/x"),
    ],
)
def test_under_systemd_no_timestamp(env: dict[str, str], expected: str) -> None:
    assert formatter(env).format(_record(logging.WARNING)) == expected


def test_elsewhere_a_timestamp() -> None:
    line = formatter({}).format(_record(logging.INFO))
    assert line.endswith(" INFO autopilot.run: firmware link up on /dev/x") and line[:4].isdigit()


@pytest.mark.parametrize(
    ("level", "verbose", "service", "expected"),
    [
        (None, False, True, logging.INFO),
        (None, False, False, logging.WARNING),
        (None, True, False, logging.DEBUG),
        ("error", True, True, logging.ERROR),
    ],
)
def test_levels(level: str | None, verbose: bool, service: bool, expected: int) -> None:
    root = logging.getLogger()
    saved = root.level, list(root.handlers)
    try:
        configure_logging(level, verbose=verbose, service=service, environ={})
        assert root.level == expected and len(root.handlers) == 1
    finally:
        root.setLevel(saved[0])
        root.handlers[:] = saved[1]


def test_startup_line() -> None:
    line = startup_line(
        version="0.1.0",
        vehicle_path="/etc/autopilot/vehicle.yaml",
        vehicle_name="leonard",
        controller="rac",
        firmware_link="serial:/dev/rov-firmware:115200",
        gcs_links=["udpout:192.168.2.1:14550"],
        state_dir=Path("/var/lib/autopilot"),
        log_dir=None,
        signing=True,
    )
    assert line == (
        "autopilot 0.1.0 starting: vehicle /etc/autopilot/vehicle.yaml (leonard, rac), firmware "
        "serial:/dev/rov-firmware:115200, GCS udpout:192.168.2.1:14550, state /var/lib/autopilot, "
        "logs off, signing on"
    )


def test_log_level_option_is_checked() -> None:
    proc = run_cli("--log-level", "loud", "sim")
    assert proc.returncode == 2 and "--log-level" in proc.stderr


def test_sim_progress_shows_mode_and_mission_item() -> None:
    proc = run_cli("sim", "--mission", "configs/missions/five_items.txt", "--speed", "max")
    assert proc.returncode == 0, proc.stderr
    shown = [x for x in proc.stderr.split("\r") if x.strip().startswith("t ")]
    assert shown and all(" AUTO " in x and " item " in x for x in shown)
    assert "item   5" in shown[-1]
