"""Builds the C reference firmware (firmware/) for the tests, once per session, cached in
firmware/build (git-ignored; make rebuilds only what changed)."""

from __future__ import annotations

import functools
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
FIRMWARE_DIR = REPO / "firmware"
BUILD_DIR = FIRMWARE_DIR / "build"


@functools.cache
def _make(target: str) -> tuple[Path | None, str]:
    if shutil.which("cc") is None:
        return None, "no C compiler (cc) on this machine"
    if shutil.which("make") is None:
        return None, "no make on this machine"
    done = subprocess.run(
        ["make", "-s", "-C", str(FIRMWARE_DIR), target, f"PYTHON={sys.executable}", f"BUILD={BUILD_DIR}"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if done.returncode != 0:
        raise RuntimeError(f"make {target} failed:\n{done.stdout}\n{done.stderr}")
    return BUILD_DIR, done.stdout


def build(target: str, binary: str) -> Path:
    """Build ``make target`` and return ``BUILD_DIR / binary``; skip the test without ``cc``."""
    build_dir, why = _make(target)
    if build_dir is None:
        pytest.skip(why)
    return build_dir / binary


def host_firmware() -> Path:
    return build("host", "host/rovfw-host")
