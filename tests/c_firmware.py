"""Builds the C reference firmware (firmware/) for the tests, once per session, cached in
firmware/build (git-ignored; make rebuilds only what changed)."""

from __future__ import annotations

import fcntl
import functools
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
FIRMWARE_DIR = REPO / "firmware"
BUILD_DIR = FIRMWARE_DIR / "build"


def run_make(target: str) -> subprocess.CompletedProcess[str]:
    """``make target`` in firmware/, holding a lock on the build folder: pytest-xdist's workers
    each build what their tests need, and one must not read the MAVLink headers that another
    is still generating."""
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    with open(BUILD_DIR / ".make.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        return subprocess.run(
            ["make", "-s", "-C", str(FIRMWARE_DIR), target, f"PYTHON={sys.executable}", f"BUILD={BUILD_DIR}"],
            capture_output=True,
            text=True,
            timeout=300,
        )


@functools.cache
def _make(target: str) -> tuple[Path | None, str]:
    if shutil.which("cc") is None:
        return None, "no C compiler (cc) on this machine"
    if shutil.which("make") is None:
        return None, "no make on this machine"
    done = run_make(target)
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
