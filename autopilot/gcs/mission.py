"""Mission items: the stored form of MISSION_ITEM_INT, validation, conversion, persistence.

A mission is a tuple of :class:`MissionItem`, numbered 0..n−1 as it is flown, with no home item.
On the wire it is numbered as ArduPilot numbers it, home at seq 0 and item k at seq k + 1
(``autopilot.gcs.home``); ``seq_offset`` makes refusals name the wire seq.

Depth convention (MAVLink frames, earth frame NED, depth positive down):

- ``MAV_FRAME_LOCAL_NED``: z is the NED down coordinate, so z = depth (m).
- ``MAV_FRAME_GLOBAL_RELATIVE_ALT[_INT]``: z is altitude above the surface, so depth = −z.
- ``MAV_FRAME_GLOBAL[_INT]``: z is altitude above mean sea level; the water surface is taken as
  altitude 0, so depth = −z as well.

Validation answers with the MAV_MISSION_RESULT a vehicle must send in MISSION_ACK; see
``docs/missions.md`` for the full table of refusals.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from enum import Enum
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.base import MAVLinkMessage
from autopilot.gcs.statefiles import (
    StateFileError,
    StateReport,
    finite_int,
    finite_number,
    quarantine,
    read_json,
)

log = logging.getLogger(__name__)

MAX_MISSION_ITEMS = 500
"""Largest mission accepted; a larger MISSION_COUNT is answered with MAV_MISSION_NO_SPACE."""
MAX_SPEED_M_S = 5.0
"""Largest DO_CHANGE_SPEED speed accepted (m/s)."""
MAX_YAW_DEG = 360.0
"""Yaw parameters are accepted in [−360, 360] degrees."""
SURFACE_TOLERANCE_M = 0.0
"""How far above the surface (negative depth) a target may be; 0: not at all."""

MISSION_FILE_FORMAT = "rac-autopilot-mission"
MISSION_FILE_VERSION = 1

GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    }
)
LOCAL_FRAMES = frozenset({mavlink.MAV_FRAME_LOCAL_NED})
SUPPORTED_FRAMES = GLOBAL_FRAMES | LOCAL_FRAMES | {mavlink.MAV_FRAME_MISSION}

POSITION_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
        mavlink.MAV_CMD_NAV_LAND,
    }
)
"""Commands whose x, y, z are a target position (and so a depth)."""


class _P(Enum):
    """What a param1..4 of a command may hold."""

    UNUSED = "unused"  # ignored: any value but ±inf (MAVLink marks many empty params NaN)
    FINITE = "finite"
    NONNEG = "non-negative"  # times, radii, rates
    YAW_OR_NAN = "yaw or NaN"  # NaN means "keep the current heading mode" (MAVLink)
    YAW = "yaw"
    DIRECTION = "-1, 0 or 1"
    BOOL = "0 or 1"
    JUMP_TARGET = "a mission seq"
    REPEAT = "an integer >= -1"
    SPEED = "-1, -2 or 0..5 m/s"


_PARAM_RULES: dict[int, tuple[_P, _P, _P, _P]] = {
    mavlink.MAV_CMD_NAV_WAYPOINT: (_P.NONNEG, _P.NONNEG, _P.FINITE, _P.YAW_OR_NAN),
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: (_P.UNUSED, _P.UNUSED, _P.FINITE, _P.YAW_OR_NAN),
    mavlink.MAV_CMD_NAV_LOITER_TIME: (_P.NONNEG, _P.UNUSED, _P.FINITE, _P.YAW_OR_NAN),
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: (_P.UNUSED, _P.UNUSED, _P.UNUSED, _P.UNUSED),
    mavlink.MAV_CMD_NAV_LAND: (_P.FINITE, _P.FINITE, _P.UNUSED, _P.YAW_OR_NAN),
    # NAV_DELAY param1 = −1 selects the time-of-day fields; there is no UTC clock here, so refuse.
    mavlink.MAV_CMD_NAV_DELAY: (_P.NONNEG, _P.UNUSED, _P.UNUSED, _P.UNUSED),
    mavlink.MAV_CMD_CONDITION_DELAY: (_P.NONNEG, _P.UNUSED, _P.UNUSED, _P.UNUSED),
    mavlink.MAV_CMD_CONDITION_YAW: (_P.YAW, _P.NONNEG, _P.DIRECTION, _P.BOOL),
    mavlink.MAV_CMD_DO_JUMP: (_P.JUMP_TARGET, _P.REPEAT, _P.UNUSED, _P.UNUSED),
    mavlink.MAV_CMD_DO_CHANGE_SPEED: (_P.FINITE, _P.SPEED, _P.FINITE, _P.UNUSED),
}
SUPPORTED_COMMANDS = frozenset(_PARAM_RULES)

_INVALID_PARAM = (
    mavlink.MAV_MISSION_INVALID_PARAM1,
    mavlink.MAV_MISSION_INVALID_PARAM2,
    mavlink.MAV_MISSION_INVALID_PARAM3,
    mavlink.MAV_MISSION_INVALID_PARAM4,
)
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


@dataclass(frozen=True)
class MissionItem:
    """One mission item, field for field MISSION_ITEM_INT (without the target ids)."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0  # lat·1e7 (global frames) or x·1e4 m (local frames), as MISSION_ITEM_INT
    y: int = 0
    z: float = 0.0  # local NED frame: z = depth (m, positive down); global frames: z = altitude = −depth
    mission_type: int = 0


@dataclass(frozen=True)
class VehicleLimits:
    """What the vehicle can fly, for validation."""

    max_depth_m: float
    has_position: bool  # a position source exists (x/y and lat/lon usable)


def result_name(result: int) -> str:
    """``MAV_MISSION_INVALID_PARAM7`` for 12, and so on."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_MISSION_RESULT({result})"


def depth_of(item: MissionItem) -> float | None:
    """Target depth in metres (positive down) by frame, None for items without a position."""
    if item.command not in POSITION_COMMANDS:
        return None
    if item.frame in LOCAL_FRAMES:
        return float(item.z)
    if item.frame in GLOBAL_FRAMES:
        return -float(item.z)
    return None


def _check_param(rule: _P, value: float, item: MissionItem, count: int, seq_offset: int = 0) -> str | None:
    """None if ``value`` satisfies ``rule``, otherwise what was expected."""
    if math.isinf(value):
        return f"finite ({rule.value})"
    if math.isnan(value):
        return None if rule in (_P.UNUSED, _P.YAW_OR_NAN) else rule.value
    match rule:
        case _P.UNUSED | _P.FINITE:
            return None
        case _P.NONNEG:
            return None if value >= 0.0 else rule.value
        case _P.YAW | _P.YAW_OR_NAN:
            return None if -MAX_YAW_DEG <= value <= MAX_YAW_DEG else "yaw in [-360, 360] deg"
        case _P.DIRECTION:
            return None if value in (-1.0, 0.0, 1.0) else rule.value
        case _P.BOOL:
            return None if value in (0.0, 1.0) else rule.value
        case _P.JUMP_TARGET:
            ok = value.is_integer() and 0 <= value < count and int(value) != item.seq
            lo, hi, own = seq_offset, count + seq_offset, item.seq + seq_offset
            return None if ok else f"a seq in [{lo}, {hi}) other than its own ({own})"
        case _P.REPEAT:
            return None if value.is_integer() and value >= -1.0 else rule.value
        case _P.SPEED:
            ok = value in (-1.0, -2.0) or 0.0 <= value <= MAX_SPEED_M_S
            return None if ok else rule.value
    return rule.value  # pragma: no cover - every rule is matched above


def check_item(
    item: MissionItem, count: int, limits: VehicleLimits, seq_offset: int = 0
) -> tuple[int, str]:
    """(MAV_MISSION_RESULT, human reason) for one item of a mission of ``count`` items; the
    reason names the item as ``item.seq + seq_offset`` (its wire seq)."""
    where = f"item {item.seq + seq_offset}"
    if item.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"{where}: mission type {item.mission_type} (no fence/rally)"
    if not 0 <= item.seq < count:
        return mavlink.MAV_MISSION_INVALID_SEQUENCE, f"{where}: seq outside [0, {count})"
    rules = _PARAM_RULES.get(item.command)
    if rules is None:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"{where}: command {item.command} not supported"
    if item.frame not in SUPPORTED_FRAMES:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"{where}: frame {item.frame} not supported"
    positional = item.command in POSITION_COMMANDS
    if positional and item.frame == mavlink.MAV_FRAME_MISSION:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"{where}: a position needs a global or local frame"
    if item.autocontinue not in (0, 1):
        return mavlink.MAV_MISSION_INVALID, f"{where}: autocontinue must be 0 or 1"
    params = (item.param1, item.param2, item.param3, item.param4)
    for n, (rule, value) in enumerate(zip(rules, params, strict=True)):
        expected = _check_param(rule, float(value), item, count, seq_offset)
        if expected is not None:
            shown = value + seq_offset if rule is _P.JUMP_TARGET else value  # as the sender numbered it
            return _INVALID_PARAM[n], f"{where}: param{n + 1}={shown:g}, expected {expected}"
    if not positional:
        if math.isinf(item.z):
            return mavlink.MAV_MISSION_INVALID_PARAM7, f"{where}: z must not be infinite"
        return mavlink.MAV_MISSION_ACCEPTED, ""
    return _check_position(item, limits, where)


def _check_position(item: MissionItem, limits: VehicleLimits, where: str) -> tuple[int, str]:
    if not math.isfinite(item.z):
        return mavlink.MAV_MISSION_INVALID_PARAM7, f"{where}: z must be finite"
    depth_m = depth_of(item)
    assert depth_m is not None  # positional command in a global or local frame
    if depth_m < -SURFACE_TOLERANCE_M:
        return mavlink.MAV_MISSION_INVALID_PARAM7, f"{where}: depth {depth_m:.2f} m is above the surface"
    if depth_m > limits.max_depth_m:
        return (
            mavlink.MAV_MISSION_INVALID_PARAM7,
            f"{where}: depth {depth_m:.2f} m beyond max {limits.max_depth_m:g} m",
        )
    if item.frame in LOCAL_FRAMES:
        # A local x/y cannot be flown without a position source; refuse rather than ignore it.
        if not limits.has_position and item.x != 0:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X, f"{where}: x given but no position source"
        if not limits.has_position and item.y != 0:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y, f"{where}: y given but no position source"
    else:
        # Map-based GCSs always send lat/lon; without a position source they are not flown.
        if abs(item.x) > 900_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X, f"{where}: latitude outside [-90, 90]"
        if abs(item.y) > 1_800_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y, f"{where}: longitude outside [-180, 180]"
    return mavlink.MAV_MISSION_ACCEPTED, ""


def validate_item(item: MissionItem, count: int, limits: VehicleLimits) -> int:
    """MAV_MISSION_ACCEPTED or the matching MAV_MISSION_* error for one item."""
    return check_item(item, count, limits)[0]


def validate_mission(
    items: Sequence[MissionItem], limits: VehicleLimits, seq_offset: int = 0
) -> tuple[int, int | None, str]:
    """(result, seq of the first bad item or None, human reason for a STATUSTEXT)."""
    if len(items) > MAX_MISSION_ITEMS:
        return mavlink.MAV_MISSION_NO_SPACE, None, f"{len(items)} items, at most {MAX_MISSION_ITEMS}"
    for index, item in enumerate(items):
        if item.seq != index:
            return (
                mavlink.MAV_MISSION_INVALID_SEQUENCE,
                item.seq,
                f"item at position {index} has seq {item.seq}",
            )
        result, reason = check_item(item, len(items), limits, seq_offset)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            return result, item.seq, reason
    return mavlink.MAV_MISSION_ACCEPTED, None, ""


# --- MAVLink conversion --------------------------------------------------------------------------


class ItemConversionError(ValueError):
    """A legacy float item whose x/y cannot be represented; ``result`` is the MISSION_ACK answer."""

    def __init__(self, message: str, result: int) -> None:
        super().__init__(message)
        self.result = result


def xy_scale(frame: int) -> float:
    """Factor from the float x/y of MISSION_ITEM (deg or m) to the int x/y of MISSION_ITEM_INT."""
    if frame in GLOBAL_FRAMES:
        return 1e7
    if frame in LOCAL_FRAMES:
        return 1e4
    return 1.0  # MAV_FRAME_MISSION and others: x/y are plain param5/param6


def xy_to_int(frame: int, value: float, command: int, axis: str = "x") -> int:
    """Float x or y (deg or m) to its MISSION_ITEM_INT integer; raise ItemConversionError."""
    result = mavlink.MAV_MISSION_INVALID_PARAM5_X if axis == "x" else mavlink.MAV_MISSION_INVALID_PARAM6_Y
    if not math.isfinite(value):
        if command not in POSITION_COMMANDS:
            return 0  # an empty param5/6 may be NaN; its value is never used
        raise ItemConversionError(f"{axis}={value} is not finite", result)
    scaled = round(value * xy_scale(frame))
    if not _INT32_MIN <= scaled <= _INT32_MAX:
        raise ItemConversionError(f"{axis}={value} does not fit MISSION_ITEM_INT", result)
    return scaled


def xy_to_float(frame: int, value: int) -> float:
    """MISSION_ITEM_INT integer x or y to the float of MISSION_ITEM (deg or m)."""
    return value / xy_scale(frame)


def item_from_msg(msg: MAVLinkMessage) -> MissionItem:
    """MissionItem from a MISSION_ITEM_INT or a legacy MISSION_ITEM (float x/y converted)."""
    if msg.get_type() == "MISSION_ITEM_INT":
        x, y = int(msg.x), int(msg.y)
    else:
        x = xy_to_int(msg.frame, float(msg.x), msg.command, "x")
        y = xy_to_int(msg.frame, float(msg.y), msg.command, "y")
    return MissionItem(
        seq=int(msg.seq),
        frame=int(msg.frame),
        command=int(msg.command),
        current=int(msg.current),
        autocontinue=int(msg.autocontinue),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        x=x,
        y=y,
        z=float(msg.z),
        mission_type=int(getattr(msg, "mission_type", 0)),
    )


def item_to_int_msg(item: MissionItem, target_system: int, target_component: int) -> MAVLinkMessage:
    """MISSION_ITEM_INT for ``item``, addressed to the given peer."""
    return mavlink.MAVLink_mission_item_int_message(
        target_system,
        target_component,
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x,
        item.y,
        item.z,
        item.mission_type,
    )


def item_to_float_msg(item: MissionItem, target_system: int, target_component: int) -> MAVLinkMessage:
    """Legacy MISSION_ITEM (float x/y) for ``item``, addressed to the given peer."""
    return mavlink.MAVLink_mission_item_message(
        target_system,
        target_component,
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        xy_to_float(item.frame, item.x),
        xy_to_float(item.frame, item.y),
        item.z,
        item.mission_type,
    )


# --- persistence ---------------------------------------------------------------------------------


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` so that ``path`` holds either the old or the new content, never a mix.

    Temp file in the same directory, flush, fsync, os.replace, then fsync the directory so the
    rename itself survives a power cut.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp_name)
        raise
    with contextlib.suppress(OSError):  # some filesystems cannot open a directory
        dir_fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


_INT_FIELDS = ("seq", "frame", "command", "current", "autocontinue", "x", "y", "mission_type")
_INT_RANGES = {  # what MISSION_ITEM_INT carries
    "seq": (0, 65535),
    "frame": (0, 255),
    "command": (0, 65535),
    "current": (0, 255),
    "autocontinue": (0, 255),
    "x": (-(2**31), 2**31 - 1),
    "y": (-(2**31), 2**31 - 1),
    "mission_type": (0, 255),
}
_FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")


def _item_to_json(item: MissionItem) -> dict[str, Any]:
    # NaN params (yaw "unchanged") are written as null: strict JSON, and read back as NaN.
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(item).items()}


def _item_from_json(obj: object, index: int) -> MissionItem:
    if not isinstance(obj, dict):
        raise ValueError(f"items[{index}]: expected an object")
    names = {f.name for f in fields(MissionItem)}
    unknown = set(obj) - names
    if unknown:
        raise ValueError(f"items[{index}]: unknown keys {sorted(unknown)}")
    values: dict[str, Any] = {}
    for name in _INT_FIELDS:
        v = obj.get(name)
        lo, hi = _INT_RANGES[name]
        if finite_int(v, lo, hi) is None:
            raise ValueError(f"items[{index}].{name}: expected an integer in {lo}..{hi}, got {str(v)[:20]}")
        values[name] = v
    for name in _FLOAT_FIELDS:
        v = obj.get(name)
        number = finite_number(v)
        if v is None:
            values[name] = math.nan
        elif number is not None:
            values[name] = number
        else:
            raise ValueError(f"items[{index}].{name}: expected a finite number or null, got {str(v)[:20]}")
    return MissionItem(**values)


def save_mission(path: Path, items: Sequence[MissionItem]) -> None:
    """Persist the accepted mission atomically (JSON; see :func:`atomic_write_text`)."""
    for item in items:
        if any(math.isinf(getattr(item, name)) for name in _FLOAT_FIELDS):
            raise ValueError(f"item {item.seq}: infinite values cannot be persisted")
    doc = {
        "format": MISSION_FILE_FORMAT,
        "version": MISSION_FILE_VERSION,
        "items": [_item_to_json(item) for item in items],
    }
    atomic_write_text(Path(path), json.dumps(doc, indent=1, allow_nan=False) + "\n")


def load_mission(
    path: Path, limits: VehicleLimits | None = None, report: StateReport | None = None
) -> list[MissionItem]:
    """The persisted mission; a missing or corrupt file gives [] and a logged warning, never a crash.

    A corrupt file (or one with any refused item: a mission is flown whole or not at all) is
    moved aside to ``mission.json.corrupt-TIMESTAMP`` and recorded in ``report``
    (``autopilot.gcs.statefiles``). With ``limits``, a stored mission that no longer validates
    (e.g. a smaller max depth) is also moved aside.
    """
    path = Path(path)
    try:
        doc = read_json(path)
    except StateFileError as exc:
        quarantine(path, str(exc), report)
        return []
    if doc is None:
        log.info("no persisted mission at %s; starting with an empty mission", path)
        return []
    try:
        if not isinstance(doc, dict) or doc.get("format") != MISSION_FILE_FORMAT:
            raise ValueError(f"expected a JSON object with format {MISSION_FILE_FORMAT!r}")
        if doc.get("version") != MISSION_FILE_VERSION:
            raise ValueError(f"version {doc.get('version')!r}, expected {MISSION_FILE_VERSION}")
        raw_items = doc.get("items")
        if not isinstance(raw_items, list):
            raise ValueError("items: expected a list")
        items = [_item_from_json(obj, i) for i, obj in enumerate(raw_items)]
        for i, item in enumerate(items):
            if item.seq != i:
                raise ValueError(f"items[{i}].seq is {item.seq}, expected {i}")
    except ValueError as exc:
        quarantine(path, str(exc), report)
        return []
    if limits is not None:
        result, seq, reason = validate_mission(items, limits)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            quarantine(path, f"item {seq}: {reason}", report)
            return []
    return items
