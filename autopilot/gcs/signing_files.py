"""Signing key files and the persisted signing state (the file edge of ``autopilot.gcs.signing``).

Key file: exactly 32 raw bytes (what ``autopilot keygen`` writes, mode 0600), or the same 32
bytes as 64 hexadecimal characters (one line). Refused, with the file and what was expected:
another size, a key of all zeros, a file others may read (mode & 0o077).

Signing state (``STATE_DIR/signing.json``): ``{"version": 1, "timestamp": T, "streams":
[[link_id, sysid, compid, T], ...]}``, written atomically. A bad file is moved aside
(``autopilot.gcs.statefiles``); the timestamp then restarts from the wall clock, which the
spec allows when a clock is known good.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile
from pathlib import Path

from autopilot.gcs.signing import KEY_BYTES, MAX_STREAMS, MAX_TIMESTAMP, SigningState
from autopilot.gcs.statefiles import StateFileError, StateReport, finite_int, quarantine, read_json

__all__ = ["KeyFileError", "load_signing_state", "read_key_file", "save_signing_state", "write_key_file"]

STATE_VERSION = 1
SIGNING_STATE_FILE = "signing.json"


class KeyFileError(ValueError):
    """A key file that cannot be used: the message names the file and what was expected."""


def read_key_file(path: Path) -> bytes:
    path = Path(path).expanduser()
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise KeyFileError(f"{path}: expected a regular file holding a {KEY_BYTES}-byte key")
        data = path.read_bytes()
    except FileNotFoundError:
        raise KeyFileError(
            f"{path}: no such key file (make one with `autopilot keygen --out {path}`)"
        ) from None
    except OSError as exc:
        raise KeyFileError(f"{path}: cannot read the key file ({exc.strerror or exc})") from None
    if info.st_mode & 0o077:
        raise KeyFileError(
            f"{path}: expected owner-only permissions (chmod 600), got {stat.filemode(info.st_mode)}"
        )
    key = data
    if len(data) != KEY_BYTES:
        text = data.strip()
        try:
            key = bytes.fromhex(text.decode("ascii")) if len(text) == 2 * KEY_BYTES else b""
        except (UnicodeDecodeError, ValueError):
            key = b""
    if len(key) != KEY_BYTES:
        raise KeyFileError(
            f"{path}: expected {KEY_BYTES} raw bytes or {2 * KEY_BYTES} hex digits, got {len(data)} bytes"
        )
    if not any(key):
        raise KeyFileError(f"{path}: expected a secret key, got {KEY_BYTES} zero bytes")
    return key


def write_key_file(path: Path, key: bytes, *, overwrite: bool) -> None:
    """Write ``key`` (raw) owner-only (0600), atomically; FileExistsError unless ``overwrite``."""
    path = Path(path).expanduser()
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists")
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")  # mode 0600
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, key)
        os.fsync(fd)
        os.close(fd)
        fd = -1
        os.replace(tmp, path)
    except BaseException:
        if fd >= 0:
            os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def load_signing_state(path: Path, report: StateReport | None) -> SigningState:
    """The persisted state; a missing file gives the empty state, a bad one is moved aside."""
    try:
        doc = read_json(path)
    except StateFileError as exc:
        quarantine(path, str(exc), report)
        return SigningState()
    if doc is None:
        return SigningState()
    reason = None
    if not isinstance(doc, dict) or doc.get("version") != STATE_VERSION:
        reason = f"expected a version-{STATE_VERSION} object"
    else:
        timestamp = finite_int(doc.get("timestamp"), 0, MAX_TIMESTAMP)
        raw = doc.get("streams", [])
        if timestamp is None:
            reason = "timestamp not an integer in 0..2^48-1"
        elif not isinstance(raw, list):
            reason = "streams not a list"
        else:
            streams = []
            for entry in raw[: 4 * MAX_STREAMS]:
                ok = isinstance(entry, list) and len(entry) == 4
                vals = (
                    [
                        finite_int(v, 0, hi)
                        for v, hi in zip(entry, (255, 255, 255, MAX_TIMESTAMP), strict=True)
                    ]
                    if ok
                    else []
                )
                if not ok or any(v is None for v in vals):
                    reason = f"bad stream entry {str(entry)[:20]}"
                    continue  # refused per entry; the others still count
                streams.append(tuple(vals))
            state = SigningState(timestamp, tuple(streams))  # type: ignore[arg-type]
            if reason is not None:
                quarantine(path, reason, report)
            return state
    quarantine(path, reason, report)
    return SigningState()


def save_signing_state(path: Path, state: SigningState) -> None:
    """Atomically (OSError if the disk refuses; the caller logs it and tries again later)."""
    from autopilot.gcs.params import atomic_write_bytes

    doc = {
        "version": STATE_VERSION,
        "timestamp": state.timestamp,
        "streams": [list(s) for s in state.streams],
    }
    atomic_write_bytes(path, (json.dumps(doc) + "\n").encode("ascii"))
