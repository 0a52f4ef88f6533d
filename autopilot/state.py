"""Where the service keeps its state, and what of it differs from the vehicle file.

State (``params.json``, ``mission.json``) belongs to whoever runs the service:

- ``autopilot run``: ``--state-dir``, else ``$STATE_DIRECTORY`` (systemd's ``StateDirectory=``),
  else the config's ``autopilot.state_dir``; flight logs in ``--log-dir``, else
  ``$LOGS_DIRECTORY`` (``LogsDirectory=``), else ``STATE_DIR/logs``;
- ``autopilot sim`` and ``scenario``: a fresh temporary folder unless ``--state-dir`` is given,
  so a parameter set in one session never changes the next one's result.

``autopilot params show|diff|reset`` reads and resets ``params.json`` without the service. The
file holds only values that differ from their defaults (``autopilot.gcs.params.ParamStore``).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autopilot.config import ConfigError, VehicleConfig

log = logging.getLogger("autopilot.state")

PARAMS_FILE = "params.json"


def _first(env_value: str | None) -> str | None:
    # systemd joins several directories of one kind with ':'; ours is the first
    return env_value.split(":")[0] if env_value else None


def run_state_dir(config: VehicleConfig, override: str | None, environ: Mapping[str, str]) -> Path:
    """The state folder of ``autopilot run`` (created): option, then systemd, then the config."""
    if override is not None:
        path, key = override, "--state-dir"
    elif _first(environ.get("STATE_DIRECTORY")):
        path, key = _first(environ.get("STATE_DIRECTORY")), "$STATE_DIRECTORY"
    else:
        path, key = config.autopilot.state_dir, "autopilot.state_dir"
    return _make_dir(config, str(path), key)


def run_log_dir(override: str | None, environ: Mapping[str, str]) -> Path | None:
    """``--log-dir``, else ``$LOGS_DIRECTORY``; None: ``STATE_DIR/logs``."""
    chosen = override if override is not None else _first(environ.get("LOGS_DIRECTORY"))
    return None if chosen is None else Path(chosen).expanduser()


def _make_dir(config: VehicleConfig, text: str, key: str) -> Path:
    """Created; a failure blames the option or variable, or the vehicle file for its own key."""
    from autopilot.cli_checks import ensure_dir

    if key.startswith(("-", "$")):
        return ensure_dir(key, text)
    path = Path(text).expanduser()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(config.path, key, f"a writable directory ({exc.strerror})", str(path)) from None
    return path


def sim_state_dir(config: VehicleConfig, override: str | None) -> Path | None:
    """``--state-dir`` (created) or None: the run gets a fresh temporary folder."""
    return None if override is None else _make_dir(config, override, "--state-dir")


@dataclass(frozen=True)
class Difference:
    name: str
    saved: float
    default: float
    """the value the vehicle file gives (what the service would fly without the saved one)."""


def differences(values: Mapping[str, float], defaults: Mapping[str, float]) -> list[Difference]:
    """Saved values that differ from the vehicle file's, by name (unknown names included, default NaN)."""
    out = []
    for name in sorted(values):
        default = defaults.get(name, math.nan)
        if not values[name] == default:
            out.append(Difference(name, values[name], default))
    return out


def describe(diffs: list[Difference]) -> str:
    return ", ".join(f"{d.name}={d.saved:g} (file {d.default:g})" for d in diffs)


def log_saved_differences(store: Any, config_path: str, state_dir: Path) -> list[Difference]:
    """At start: say which saved parameters override the vehicle file (a WARNING: the vehicle
    flies with other gains or limits than its file says)."""
    defaults = {n: store.spec(n).default for n in store.names()}
    diffs = differences(store.values(), defaults)
    if diffs:
        log.warning(
            "%d saved parameter(s) in %s differ from %s: %s",
            len(diffs),
            state_dir / PARAMS_FILE,
            config_path,
            describe(diffs),
        )
    return diffs


# --------------------------------------------------------------------------- autopilot params


class ParamsFileError(Exception):
    """params.json cannot be used (named, with why): exit 2."""


def read_saved(path: Path) -> dict[str, float]:
    """The saved values of a params.json, read only (the service's loader may quarantine a bad
    file; an operator looking at it must not move it)."""
    from autopilot.gcs.params import PERSIST_VERSION

    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return {}
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamsFileError(f"{path}: cannot read ({exc})") from None
    try:
        doc = json.loads(text)
    except ValueError as exc:
        raise ParamsFileError(f"{path}: not JSON ({exc})") from None
    params = doc.get("params") if isinstance(doc, dict) else None
    if not isinstance(doc, dict) or doc.get("version") != PERSIST_VERSION or not isinstance(params, dict):
        raise ParamsFileError(f'{path}: expected {{"version": {PERSIST_VERSION}, "params": {{...}}}}')
    out = {}
    for name, value in params.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParamsFileError(f"{path}: params.{name}: expected a number, got {value!r}")
        out[str(name)] = float(value)
    return out


def write_saved(path: Path, values: Mapping[str, float]) -> None:
    """Atomically, in the service's own format."""
    from autopilot.gcs.params import PERSIST_VERSION, atomic_write_bytes

    doc = {"version": PERSIST_VERSION, "params": dict(values)}
    atomic_write_bytes(path, (json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n").encode())


def add_params_command(sub: Any) -> None:
    pa = sub.add_parser(
        "params",
        help="show, diff or reset the parameters a service saved in its state folder",
        description="Read STATE_DIR/params.json as the service left it. show: every saved value (with "
        "--config: every parameter, * where the saved value differs from the file). diff: the saved "
        "values that differ from the vehicle file (exit 1 if any, 0 if none). reset: forget saved "
        "values (all, or the NAMEs given) so the vehicle file's apply at the next start; stop the "
        "service first, it reads the file only at start.",
    )
    pa.add_argument("action", choices=("show", "diff", "reset"), help="what to do")
    pa.add_argument("names", nargs="*", metavar="NAME", help="reset only these parameters")
    pa.add_argument("--state-dir", required=True, metavar="DIR", help="the service's state folder")
    pa.add_argument(
        "--config",
        metavar="FILE",
        help="vehicle file the defaults come from (default: none, the saved values alone)",
    )


def params_command(args: argparse.Namespace) -> int:
    """``autopilot params``: 0 done (diff: nothing differs), 1 diff found differences, 2 bad input."""
    from autopilot.config import load_vehicle
    from autopilot.gcs.params import build_param_table

    state = Path(args.state_dir).expanduser()
    if not state.is_dir():
        return _fail(f"--state-dir {args.state_dir}: not a directory")
    path = state / PARAMS_FILE
    try:
        saved = read_saved(path)
    except ParamsFileError as exc:
        return _fail(str(exc))
    defaults: dict[str, float] | None = None
    if args.config is not None:
        config = load_vehicle(args.config)  # ConfigError: exit 2 in main
        defaults = {s.name: s.default for s in build_param_table(config.autopilot, config.thrusters)}
    if args.names and args.action != "reset":
        return _fail(f"NAME arguments are for reset only (got {' '.join(args.names)})")
    if args.action == "show":
        if defaults is None:
            for name in sorted(saved):
                print(f"{name:<16} {saved[name]:g}")
        else:
            for name, default in defaults.items():
                value = saved.get(name, default)
                mark = "*" if value != default else " "
                print(f"{mark} {name:<16} {value:<12g} (file {default:g})")
        return 0
    if args.action == "diff":
        diffs = differences(saved, defaults if defaults is not None else {})
        for d in diffs:
            print(f"{d.name:<16} {d.saved:<12g} file {d.default:g}")
        return 1 if diffs else 0
    unknown = [n for n in args.names if n not in saved and (defaults is None or n not in defaults)]
    if unknown:
        return _fail(f"{path}: no saved or known parameter {', '.join(unknown)}")
    names = args.names or sorted(saved)
    kept = {n: v for n, v in saved.items() if n not in names}
    if saved:
        try:
            write_saved(path, kept)
        except OSError as exc:
            return _fail(f"{path}: cannot write ({exc.strerror or exc})")
    reset = [n for n in names if n in saved]
    print(f"reset {len(reset)} parameter(s){': ' + ', '.join(reset) if reset else ''}")
    return 0


def _fail(message: str) -> int:
    print(f"autopilot: error: {message}", file=sys.stderr)
    return 2
