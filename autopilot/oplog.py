"""Logs an operator can read: one start-up line, then one line per event, journald-friendly.

Under systemd (``$JOURNAL_STREAM`` or ``$INVOCATION_ID`` set) lines carry no timestamp — the
journal stamps each line itself — and, when stderr is the journal (``$JOURNAL_STREAM``), a
``<N>`` syslog priority prefix (sd-daemon(3)), so ``journalctl -p warning`` filters them.
Elsewhere a line starts with the local time.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

LOG_LEVELS = ("debug", "info", "warning", "error")

log = logging.getLogger("autopilot.run")

_SYSLOG_PRIORITY = {
    logging.DEBUG: 7,
    logging.INFO: 6,
    logging.WARNING: 4,
    logging.ERROR: 3,
    logging.CRITICAL: 2,
}


class _JournalFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        prio = _SYSLOG_PRIORITY.get(record.levelno, 6)
        return f"<{prio}>{super().format(record)}"


def under_systemd(environ: Mapping[str, str]) -> bool:
    return bool(environ.get("JOURNAL_STREAM") or environ.get("INVOCATION_ID"))


def formatter(environ: Mapping[str, str]) -> logging.Formatter:
    if environ.get("JOURNAL_STREAM"):
        return _JournalFormatter("%(name)s: %(message)s")
    if under_systemd(environ):
        return logging.Formatter("%(levelname)s %(name)s: %(message)s")
    return logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")


def configure_logging(
    level: str | None,
    *,
    verbose: bool = False,
    service: bool = False,
    environ: Mapping[str, str] | None = None,
) -> None:
    """Root logging to stderr; ``level`` (``--log-level``) over ``verbose`` over the default
    (info for the service, warning for the interactive commands)."""
    env = os.environ if environ is None else environ
    name = level or ("debug" if verbose else "info" if service else "warning")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(formatter(env))
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    root.addHandler(handler)
    root.setLevel(getattr(logging, name.upper()))


def startup_line(
    *,
    version: str,
    vehicle_path: str,
    vehicle_name: str,
    controller: str,
    firmware_link: str,
    gcs_links: Sequence[str],
    state_dir: Path,
    log_dir: Path | None,
    signing: bool,
    passive_axes: Sequence[str] = (),
) -> str:
    """``passive_axes``: what a reduced frame does not drive (said, so nobody expects it held)."""
    logs = str(log_dir) if log_dir is not None else "off"
    frame = f", frame without {' '.join(passive_axes)} (passive)" if passive_axes else ""
    return (
        f"autopilot {version} starting: vehicle {vehicle_path} ({vehicle_name}, {controller}){frame}, "
        f"firmware {firmware_link}, GCS {' '.join(gcs_links)}, state {state_dir}, logs {logs}, "
        f"signing {'on' if signing else 'off'}"
    )


def log_startup(
    config: Any,
    controller: str,
    firmware_link: str,
    gcs_links: Sequence[str],
    state_dir: Path,
    log_dir: Path | None,
    signing: bool,
) -> None:
    """The start-up line of ``autopilot run`` (INFO); ``log_dir`` None: no .tlog."""
    from autopilot.allocation import frame_axis_names
    from autopilot.gcs.commands import package_version

    _, passive = frame_axis_names(config.thrusters, config.autopilot.low_priority_axes)

    log.info(
        "%s",
        startup_line(
            version=package_version(),
            vehicle_path=config.path,
            vehicle_name=config.name,
            controller=controller,
            firmware_link=firmware_link,
            gcs_links=gcs_links,
            state_dir=state_dir,
            log_dir=log_dir,
            signing=signing,
            passive_axes=passive,
        ),
    )
