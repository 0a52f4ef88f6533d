"""Ground-station security settings, read once: signing key, unsigned read-only links, allow-list.

From the vehicle file (``autopilot.gcs``)::

    gcs:
      links: [udpin:0.0.0.0:14550]
      signing:
        key_file: /etc/autopilot/signing.key    # relative paths: from the vehicle file's folder
        allow_unsigned_readonly: [udpin:0.0.0.0:14550]
      allowed_sysids: [255]

and from the command line (``--signing-key FILE``, which wins over ``key_file``). Errors are
:class:`~autopilot.config.ConfigError` naming the file, the key and what was expected. Signing
is off unless a key file is given (the SITL's default); docs/security.md.
"""

from __future__ import annotations

import ipaddress
import socket
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from autopilot.config import SAFE_LOADER, ConfigError, VehicleConfig
from autopilot.gcs.signing_files import KeyFileError, read_key_file
from firmware_bridge.connection import parse_connection

__all__ = ["GcsSecurity", "exposed_links", "load_security"]


@dataclass(frozen=True)
class GcsSecurity:
    key: bytes | None = None
    """the signing key (None: signing off)."""
    key_file: Path | None = None
    """where the key lives (a rotation by SETUP_SIGNING is written back here)."""
    unsigned_read_only: tuple[str, ...] = ()
    """links (as in ``gcs.links``/``--gcs``) whose unsigned peers may still read."""
    allowed_sysids: frozenset[int] | None = None
    """system ids whose writes are taken (None: any)."""

    @property
    def signing(self) -> bool:
        return self.key is not None


def _gcs_section(config: VehicleConfig) -> dict[str, Any]:
    path = Path(config.path)
    if not path.is_file():
        return {}
    try:
        doc = yaml.load(path.read_text(encoding="utf-8"), Loader=SAFE_LOADER)
    except (OSError, yaml.YAMLError):
        return {}  # load_vehicle read it a moment ago; it reports any such problem itself
    gcs = (doc or {}).get("autopilot", {}).get("gcs", {}) if isinstance(doc, dict) else {}
    return gcs if isinstance(gcs, dict) else {}


def load_security(config: VehicleConfig, *, key_file: str | None = None) -> GcsSecurity:
    """The settings of ``config``'s file, with ``--signing-key`` (``key_file``) over ``key_file:``."""
    gcs = _gcs_section(config)
    where = config.path
    signing = gcs.get("signing", {})
    if signing is None:
        signing = {}
    if not isinstance(signing, dict):
        raise ConfigError(
            where, "autopilot.gcs.signing", "a mapping with key_file, allow_unsigned_readonly", signing
        )
    unknown = set(signing) - {"key_file", "allow_unsigned_readonly"}
    if unknown:
        raise ConfigError(
            where,
            f"autopilot.gcs.signing.{sorted(unknown)[0]}",
            "a known key (key_file, allow_unsigned_readonly)",
        )
    path: Path | None = None
    key_key = "--signing-key"
    if key_file is not None:
        path = Path(key_file).expanduser()
    elif signing.get("key_file") is not None:
        raw = signing["key_file"]
        key_key = "autopilot.gcs.signing.key_file"
        if not isinstance(raw, str) or not raw:
            raise ConfigError(where, key_key, "a path to a key file (autopilot keygen --out FILE)", raw)
        path = Path(raw).expanduser()
        if not path.is_absolute():
            path = Path(where).parent / path
    key = None
    if path is not None:
        try:
            key = read_key_file(path)
        except KeyFileError as exc:
            raise ConfigError(where if key_file is None else key_file, key_key, str(exc)) from None
    ro = signing.get("allow_unsigned_readonly", [])
    if not isinstance(ro, list) or not all(isinstance(x, str) and x for x in ro):
        raise ConfigError(where, "autopilot.gcs.signing.allow_unsigned_readonly", "a list of links", ro)
    sysids = gcs.get("allowed_sysids")
    allowed = None
    if sysids is not None:
        if (
            not isinstance(sysids, list)
            or not sysids
            or not all(isinstance(x, int) and not isinstance(x, bool) and 1 <= x <= 255 for x in sysids)
        ):
            raise ConfigError(
                where, "autopilot.gcs.allowed_sysids", "a non-empty list of system ids 1..255", sysids
            )
        allowed = frozenset(sysids)
    return GcsSecurity(key=key, key_file=path, unsigned_read_only=tuple(ro), allowed_sysids=allowed)


def _loopback(host: str) -> bool:
    if host in ("localhost",):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        try:
            return all(ipaddress.ip_address(a[4][0]).is_loopback for a in socket.getaddrinfo(host, None))
        except (OSError, ValueError):
            return False


def exposed_links(urls: Sequence[str]) -> list[str]:
    """Links anyone but this computer can reach: a non-loopback address (0.0.0.0 included), or
    a serial port (a telemetry radio is the easiest way in)."""
    out = []
    for url in urls:
        try:
            spec = parse_connection(url)
        except ValueError:
            continue
        if spec.kind == "pty":
            continue
        if spec.is_socket and spec.host is not None and _loopback(spec.host):
            continue
        out.append(url)
    return out
