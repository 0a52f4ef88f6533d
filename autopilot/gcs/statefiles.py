"""State files that never crash the service: strict reading, quarantine, stale temp files.

The state directory holds ``params.json``, ``mission.json`` and ``signing.json``. Reading one
must never end in a traceback (a restart loop under systemd). The rules:

- JSON is read with every number checked as it is parsed: ``NaN``/``Infinity`` literals become
  NaN (refused per entry by the caller), and an integer beyond ±2⁶³ (a 400-digit integer) is
  refused per entry too, before anything converts it to a float (``OverflowError``).
- A file that cannot be used as a whole (truncated, garbage, wrong shape, a directory in its
  place, unreadable), or that had an entry refused, is moved aside to
  ``NAME.corrupt-YYYYmmddTHHMMSS`` (UTC) so the next save does not destroy the evidence, and a
  :class:`StateProblem` is recorded; the service starts with defaults for what was refused.
- Temp files left by a crash in the middle of an atomic write (``.NAME.*.tmp``) are removed at
  start.

Problems are told to the first ground station that connects (STATUSTEXT) and by SYS_STATUS
health (``autopilot.groundstation``), and logged.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "BAD_NUMBER",
    "StateProblem",
    "StateReport",
    "clean_stale_tmp",
    "finite_int",
    "finite_number",
    "quarantine",
    "read_json",
]

log = logging.getLogger("autopilot.statefiles")

STATE_FILES = ("params.json", "mission.json", "signing.json")
INT_LIMIT = 2**63
"""Integers at or beyond this magnitude are refused before any conversion."""


class _BadNumber(float):
    """A parsed integer too large to be a value: refused by :func:`finite_number` per entry."""


BAD_NUMBER = _BadNumber(math.nan)


def _parse_int(text: str) -> int | float:
    if len(text.lstrip("-")) > 19:
        return BAD_NUMBER
    value = int(text)
    return value if abs(value) < INT_LIMIT else BAD_NUMBER


def _parse_constant(text: str) -> float:
    return math.nan  # NaN, Infinity, -Infinity: never written by us; refused per entry


def _parse_float(text: str) -> float:
    value = float(text)  # "1e999" is inf: refused per entry like the literals
    return value if math.isfinite(value) else math.nan


def finite_number(value: object) -> float | None:
    """``value`` as a finite float, or None (bool, string, NaN, inf, a huge integer)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or value is BAD_NUMBER:
        return None
    if isinstance(value, int):
        return float(value) if abs(value) < INT_LIMIT else None
    return float(value) if math.isfinite(value) else None


def finite_int(value: object, lo: int, hi: int) -> int | None:
    """``value`` as an integer in [lo, hi], or None."""
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        return None
    return value


class StateFileError(ValueError):
    """The file as a whole cannot be used (the message says why, short)."""


def read_json(path: Path) -> Any | None:
    """The parsed document, None if there is no file; :class:`StateFileError` otherwise."""
    try:
        if path.is_dir():
            raise StateFileError("a directory, not a file")
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise StateFileError(f"unreadable ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8")
        return json.loads(
            text, parse_int=_parse_int, parse_constant=_parse_constant, parse_float=_parse_float
        )
    except UnicodeDecodeError:
        raise StateFileError("not UTF-8 text") from None
    except ValueError as exc:  # json.JSONDecodeError
        raise StateFileError(f"not JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise StateFileError("nested too deeply") from None


@dataclass(frozen=True)
class StateProblem:
    file: str
    """the file's name (``params.json``)."""
    reason: str
    moved_to: str | None
    """where the bad file went (a name in the same directory), or None if it could not move."""

    def statustext(self) -> str:
        """At most 50 characters, for a STATUSTEXT."""
        where = "kept aside" if self.moved_to else "not moved"
        return f"{self.file} bad ({where}): {self.reason}"[:50]


class StateReport:
    """Every state-file problem found at start, for the ground station and SYS_STATUS."""

    def __init__(self) -> None:
        self.problems: list[StateProblem] = []

    def add(self, problem: StateProblem) -> None:
        self.problems.append(problem)

    def __bool__(self) -> bool:
        return bool(self.problems)


def quarantine(
    path: Path, reason: str, report: StateReport | None, *, now_unix_s: float | None = None
) -> StateProblem:
    """Move ``path`` aside to ``NAME.corrupt-YYYYmmddTHHMMSS`` (UTC) and record why."""
    stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime(time.time() if now_unix_s is None else now_unix_s))
    target = path.with_name(f"{path.name}.corrupt-{stamp}")
    n = 1
    while target.exists():  # two problems within a second: keep both
        target = path.with_name(f"{path.name}.corrupt-{stamp}-{n}")
        n += 1
    moved: str | None = target.name
    try:
        os.replace(path, target)
    except OSError as exc:
        log.warning("cannot move %s aside: %s", path, exc)
        moved = None
    problem = StateProblem(path.name, reason, moved)
    log.warning(
        "state file %s: %s; %s; starting with defaults for it",
        path,
        reason,
        f"moved aside to {moved}" if moved else "could not be moved aside",
    )
    if report is not None:
        report.add(problem)
    return problem


def clean_stale_tmp(state_dir: Path) -> list[Path]:
    """Remove the ``.NAME.*.tmp`` files of interrupted atomic writes; the ones removed."""
    removed: list[Path] = []
    for name in STATE_FILES:
        for tmp in state_dir.glob(f".{name}.*.tmp"):
            with contextlib.suppress(OSError):
                if tmp.is_file() or tmp.is_symlink():
                    tmp.unlink()
                    removed.append(tmp)
    if removed:
        log.info("removed %d stale temp file(s) in %s", len(removed), state_dir)
    return removed
