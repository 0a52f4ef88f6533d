"""`autopilot install-unit`: a unit with this installation's real paths, a dedicated user, systemd's
folders and hardening that systemd-analyze verifies and rates <= 2.5."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from autopilot.config import CONFIG_DIR
from autopilot.install_unit import render_unit
from tests.helpers import REPO, run_cli

SCORE_MAX = 2.5
MEASURED = 1.3
"""systemd 252 (Debian 12) rates the unit 1.3; what is left: see docs/install.md."""
needs_analyze = pytest.mark.skipif(
    shutil.which("systemd-analyze") is None,
    reason="systemd-analyze not installed (apt-get install systemd); the project does not install it",
)


def _unit(tmp_path: Path, *extra: str) -> tuple[Path, str]:
    out = tmp_path / "autopilot.service"
    proc = run_cli("install-unit", "--config", "configs/leonard.yaml", "--out", str(out), *extra)
    assert proc.returncode == 0, proc.stderr
    return out, out.read_text()


def _keys(text: str) -> dict[str, list[str]]:
    keys: dict[str, list[str]] = {}
    for line in text.splitlines():
        if "=" in line and not line.startswith("#"):
            k, _, v = line.partition("=")
            keys.setdefault(k, []).append(v)
    return keys


def test_unit_names_the_real_installation(tmp_path: Path) -> None:
    _, text = _unit(tmp_path, "--user", "rov", "--device", "/dev/ttyUSB3")
    k = _keys(text)
    exe = Path(sys.executable).parent / "autopilot"
    config = (REPO / "configs" / "leonard.yaml").absolute()
    assert k["ExecStart"] == [f"{exe} run --config {config} --link serial:/dev/ttyUSB3:115200"]
    assert k["User"] == ["rov"] and k["Group"] == ["rov"] and k["SupplementaryGroups"] == ["dialout"]
    assert k["Type"] == ["notify"] and k["WatchdogSec"] == ["5"] and k["Restart"] == ["on-failure"]
    for d in ("StateDirectory", "LogsDirectory", "ConfigurationDirectory"):
        assert k[d] == ["autopilot"]
    assert k["DevicePolicy"] == ["closed"]
    assert k["DeviceAllow"] == ["/dev/ttyUSB3 rw", "char-ttyUSB rw"]
    expected = {
        "NoNewPrivileges": "yes",
        "ProtectSystem": "strict",
        "ProtectHome": "yes",
        "PrivateTmp": "yes",
        "RestrictAddressFamilies": "AF_UNIX AF_INET AF_INET6",
        "CapabilityBoundingSet": "",
    }
    for key, value in expected.items():
        assert k[key] == [value], key
    assert "@system-service" in k["SystemCallFilter"]


def test_device_from_the_config(tmp_path: Path) -> None:
    """Without --device: the config's serial firmware link (leonard: /dev/ttyACM0)."""
    _, text = _unit(tmp_path)
    assert _keys(text)["DeviceAllow"] == ["/dev/ttyACM0 rw", "char-ttyACM rw"]


@needs_analyze
def test_systemd_analyze_verify_and_security(tmp_path: Path) -> None:
    out, _ = _unit(tmp_path, "--device", "/dev/rov-firmware")
    verify = subprocess.run(
        ["systemd-analyze", "verify", str(out)], capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert verify.returncode == 0 and verify.stderr == "", verify.stderr
    sec = subprocess.run(
        ["systemd-analyze", "security", "--offline=yes", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    m = re.search(r"Overall exposure level for \S+: (\d+\.\d)", sec.stdout)
    assert m, sec.stdout + sec.stderr
    assert float(m.group(1)) <= SCORE_MAX, sec.stdout
    assert float(m.group(1)) <= MEASURED + 0.05, sec.stdout  # no regression from what we measured


def test_shipped_unit_is_the_generated_one() -> None:
    shipped = (CONFIG_DIR / "autopilot.service").read_text()
    assert shipped == render_unit(
        config=Path("/etc/autopilot/vehicle.yaml"),
        user="autopilot",
        device="/dev/rov-firmware",
        exe=["/opt/autopilot/.venv/bin/autopilot"],
    )


def test_udev_rule_names_the_device() -> None:
    rule = (CONFIG_DIR / "99-rov-firmware.rules").read_text()
    active = [x for x in rule.splitlines() if x and not x.startswith("#")]
    assert active and all('SUBSYSTEM=="tty"' in x and 'SYMLINK+="rov-firmware"' in x for x in active)


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (("--user", "Root!"), "--user"),
        (("--device", "ttyUSB0"), "--device ttyUSB0"),
        (("--out", "/no/such/folder/a.service"), "--out"),
        (("--config", "/no/such/vehicle.yaml"), "/no/such/vehicle.yaml"),
    ],
)
def test_bad_arguments(args: tuple[str, ...], fragment: str) -> None:
    base = () if "--config" in args else ("--config", "configs/leonard.yaml")
    proc = run_cli("install-unit", *base, *args)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith("autopilot: error: ") and fragment in line
