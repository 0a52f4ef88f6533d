"""Command-line arguments checked before anything flies: output paths, plot dependencies, links.

Each check raises :class:`UsageError` with one line naming the option, the value and what was
expected; ``autopilot.cli.main`` prints it and exits 2. A run of several minutes must not end
in a traceback because its ``--json`` folder does not exist.
"""

from __future__ import annotations

import argparse
import importlib
import os
from collections.abc import Sequence
from pathlib import Path

from firmware_bridge.connection import parse_connection


class UsageError(Exception):
    """A bad command-line value, found before the run: exit 2 with this one-line message."""


def check_output_file(option: str, path: str | None) -> None:
    """``path`` can be written: its folder exists and is writable, and it is not a folder."""
    if path is None or path == "-":
        return
    p = Path(path).expanduser()
    folder = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise UsageError(f"{option} {path}: expected a file name, got a directory")
    if not folder.is_dir():
        raise UsageError(f"{option} {path}: the folder {folder} does not exist (create it first)")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {path}: the folder {folder} is not writable")


def ensure_dir(option: str, path: str | Path) -> Path:
    """The folder ``path`` (created with its parents) for ``option``, or a UsageError."""
    p = Path(path).expanduser()
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot create the folder ({exc.strerror or exc})") from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {path}: the folder is not writable")
    return p


def check_module(option: str, module: str, extra: str) -> None:
    """``module`` can be imported (an optional dependency of ``option``)."""
    try:
        importlib.import_module(module)  # imported, not only found: a broken install fails here too
    except ImportError as exc:
        raise UsageError(f"{option} needs {module} ({exc}): pip install 'rac-autopilot[{extra}]'") from None


def check_links(option: str, urls: Sequence[str]) -> None:
    """Every connection string parses (kind, host, port in range); the first bad one is named."""
    for url in urls:
        try:
            parse_connection(url)
        except ValueError as exc:
            raise UsageError(f"{option} {url!r}: {exc}") from None


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Appends "(default: X)" to an option's help unless it already says its default.

    Options whose default is None or False (a flag) have nothing to show: their help says
    what happens without them.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS):
            return text
        if action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
            return f"{text} (default: %(default)s)"
        return text
