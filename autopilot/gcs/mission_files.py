"""Mission files: QGC WPL 110 text (``.txt``, ``.waypoints``) and QGroundControl ``.plan`` JSON.

Both load into and save from :class:`~autopilot.gcs.mission.MissionItem` (seq 0..n−1) with exact
round trips. Errors raise :class:`MissionFileError` naming the file, the line (WPL) or JSON path
(.plan), and what was expected.

Home item. The vehicle announces ArduPilot, so its numbering is ArduPilot's: seq 0 is home
(``autopilot.gcs.home``). WPL files written by QGroundControl and MAVProxy start with that home
line. On load, a first line with seq 0, current 1, frame MAV_FRAME_GLOBAL (0) and command
NAV_WAYPOINT (16) is taken for home and dropped (the rest are renumbered from 0 as they are flown
and DO_JUMP targets shifted down by one). On save, a home line (``home``, or
``0 1 0 16 0 0 0 0 0 0 0 1``) is written first unless ``wpl_home=False``. MAVProxy's ``wp load``
uploads every line as it is, so a file for it needs the home line (``configs/missions/`` have it);
a file without one would have its first item taken for home and never flown. A ``.plan`` keeps
home in ``plannedHomePosition``.

x and y are written as float degrees (global frames, 7 decimals) or metres (local frames, 4
decimals), the MISSION_ITEM_INT integers divided by 1e7 or 1e4, so they parse back exactly.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.mission import (
    GLOBAL_FRAMES,
    LOCAL_FRAMES,
    ItemConversionError,
    MissionItem,
    atomic_write_text,
    xy_to_float,
    xy_to_int,
)

WPL_HEADER = "QGC WPL 110"
WPL_COLUMNS = "seq current frame command p1 p2 p3 p4 x y z autocontinue"
PLAN_VEHICLE_TYPE = mavlink.MAV_TYPE_SUBMARINE  # 12
PLAN_FIRMWARE_TYPE = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA  # 3: what the vehicle announces
_HOME = MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL, command=mavlink.MAV_CMD_NAV_WAYPOINT, current=1)


class MissionFileError(ValueError):
    """A mission file that cannot be read: the message names file, line or JSON path, and why."""


def _is_home(item: MissionItem) -> bool:
    return (
        item.seq == 0
        and item.current == 1
        and item.frame == mavlink.MAV_FRAME_GLOBAL
        and item.command == mavlink.MAV_CMD_NAV_WAYPOINT
    )


_FLOAT32_MAX = 3.4028234663852886e38


def _shortest(value: float) -> float:
    """A float32 value (as every MAVLink float is) as the double of its shortest decimal.

    ``0.05`` crosses MAVLink as 0.05000000074505806; written back it should read ``0.05``, which
    parses to the same float32. A double that no float32 equals is kept as it is.
    """
    v = float(value)
    if math.isfinite(v) and abs(v) <= _FLOAT32_MAX and float(np.float32(v)) == v:
        return float(str(np.float32(v)))  # numpy prints a float32's shortest round-trip decimal
    return v


def _fmt_float(value: float) -> str:
    # repr is the shortest text that parses back to the same double ('nan' included).
    return repr(_shortest(value))


def _fmt_xy(frame: int, value: int) -> str:
    if frame in GLOBAL_FRAMES:
        return f"{value / 1e7:.7f}"
    if frame in LOCAL_FRAMES:
        return f"{value / 1e4:.4f}"
    return str(value)


def _jump_shift(item: MissionItem, shift: int) -> MissionItem:
    """Move a DO_JUMP target by ``shift`` (its param1 is a seq, which a home line offsets)."""
    if item.command != mavlink.MAV_CMD_DO_JUMP or not math.isfinite(item.param1):
        return item
    return _replace(item, param1=item.param1 + shift)


def _replace(item: MissionItem, **changes: Any) -> MissionItem:
    return replace(item, **changes)


def _check_numbering(items: Sequence[MissionItem]) -> None:
    for i, item in enumerate(items):
        if item.seq != i:
            raise ValueError(f"items[{i}] has seq {item.seq}; a mission is numbered 0..n-1")


# --- QGC WPL 110 ---------------------------------------------------------------------------------


def format_wpl(
    items: Sequence[MissionItem], *, wpl_home: bool = True, home_item: MissionItem | None = None
) -> str:
    """The QGC WPL 110 text of ``items`` (see the module docstring for the home line);
    ``home_item``: the home line's item (a vehicle's seq 0), else a blank home."""
    _check_numbering(items)
    home = wpl_home or (len(items) > 0 and _is_home(items[0]))
    lines = [WPL_HEADER]
    first = _HOME if home_item is None else _replace(home_item, seq=0, current=1)
    rows = [first] if home else []
    offset = 1 if home else 0
    rows += [_replace(_jump_shift(item, offset), seq=item.seq + offset) for item in items]
    for w in rows:
        fields = [
            str(w.seq),
            str(w.current),
            str(w.frame),
            str(w.command),
            *(_fmt_float(p) for p in (w.param1, w.param2, w.param3, w.param4)),
            _fmt_xy(w.frame, w.x),
            _fmt_xy(w.frame, w.y),
            _fmt_float(w.z),
            str(w.autocontinue),
        ]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def parse_wpl(text: str, source: str = "<string>") -> list[MissionItem]:
    """Items from QGC WPL 110 text; ``source`` names the file in errors."""
    lines = text.splitlines()
    if not lines or lines[0].strip().lstrip("\ufeff") != WPL_HEADER:
        got = lines[0].strip() if lines else "an empty file"
        raise MissionFileError(f"{source}:1: expected the header {WPL_HEADER!r}, got {got!r}")
    rows: list[tuple[int, MissionItem]] = []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        rows.append((number, _parse_wpl_line(line, f"{source}:{number}", len(rows))))
    if rows and _is_home(rows[0][1]):
        items = []
        for number, item in rows[1:]:
            shifted = _replace(_jump_shift(item, -1), seq=item.seq - 1)
            if shifted.command == mavlink.MAV_CMD_DO_JUMP and shifted.param1 < 0:
                raise MissionFileError(
                    f"{source}:{number}: DO_JUMP to the home item (seq 0) is not supported"
                )
            items.append(shifted)
        return items
    return [item for _, item in rows]


def _parse_wpl_line(line: str, where: str, expected_seq: int) -> MissionItem:
    parts = line.split()
    if len(parts) != 12:
        raise MissionFileError(
            f"{where}: expected 12 tab-separated fields ({WPL_COLUMNS}), got {len(parts)}"
            + (" (truncated line?)" if len(parts) < 12 else "")
        )
    names = WPL_COLUMNS.split()
    ints: dict[str, int] = {}
    for index in (0, 1, 2, 3, 11):
        try:
            ints[names[index]] = int(parts[index])
        except ValueError:
            raise MissionFileError(
                f"{where}: {names[index]} must be an integer, got {parts[index]!r}"
            ) from None
    floats: dict[str, float] = {}
    for index in range(4, 11):
        try:
            floats[names[index]] = float(parts[index])
        except ValueError:
            raise MissionFileError(
                f"{where}: {names[index]} must be a number, got {parts[index]!r}"
            ) from None
    if ints["seq"] != expected_seq:
        raise MissionFileError(f"{where}: seq {ints['seq']} out of order, expected {expected_seq}")
    frame, command = ints["frame"], ints["command"]
    try:
        x = xy_to_int(frame, floats["x"], command, "x")
        y = xy_to_int(frame, floats["y"], command, "y")
    except ItemConversionError as exc:
        raise MissionFileError(f"{where}: {exc}") from None
    return MissionItem(
        seq=ints["seq"],
        frame=frame,
        command=command,
        current=ints["current"],
        autocontinue=ints["autocontinue"],
        param1=floats["p1"],
        param2=floats["p2"],
        param3=floats["p3"],
        param4=floats["p4"],
        x=x,
        y=y,
        z=floats["z"],
    )


# --- QGroundControl .plan ------------------------------------------------------------------------


def _json_number(value: float) -> float | None:
    if math.isinf(value):
        raise ValueError(f"{value} cannot be written to a .plan file")
    return None if math.isnan(value) else _shortest(value)


def _planned_home(item: MissionItem | None) -> list[float]:
    if item is None or item.frame not in GLOBAL_FRAMES:
        return [0.0, 0.0, 0.0]
    z = _json_number(item.z)
    return [xy_to_float(item.frame, item.x), xy_to_float(item.frame, item.y), z if z is not None else 0.0]


def format_plan(items: Sequence[MissionItem], home_item: MissionItem | None = None) -> str:
    """The QGroundControl ``.plan`` JSON of ``items``; ``home_item`` (global frame, degE7, m)
    gives ``plannedHomePosition`` [lat°, lon°, alt m], else [0, 0, 0].

    doJumpId is seq + 1 (QGC numbers from 1) and a DO_JUMP's param1 names the target's
    doJumpId, as QGC writes it; NaN params are ``null``, as QGC writes them.
    """
    _check_numbering(items)
    plan_items = []
    for item in items:
        item = _jump_shift(item, 1)
        params = [
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            xy_to_float(item.frame, item.x),
            xy_to_float(item.frame, item.y),
            item.z,
        ]
        plan_items.append(
            {
                "autoContinue": bool(item.autocontinue),
                "command": item.command,
                "doJumpId": item.seq + 1,
                "frame": item.frame,
                "params": [_json_number(p) for p in params],
                "type": "SimpleItem",
            }
        )
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "rac-autopilot",
        "mission": {
            "cruiseSpeed": 1.0,
            "firmwareType": PLAN_FIRMWARE_TYPE,
            "hoverSpeed": 0.5,
            "items": plan_items,
            "plannedHomePosition": _planned_home(home_item),
            "vehicleType": PLAN_VEHICLE_TYPE,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, allow_nan=False) + "\n"


def _expect(cond: bool, where: str, what: str) -> None:
    if not cond:
        raise MissionFileError(f"{where}: expected {what}")


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def parse_plan(text: str, source: str = "<string>") -> list[MissionItem]:
    """Items from QGroundControl ``.plan`` JSON (SimpleItem only); ``source`` names the file."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{source}:{exc.lineno}:{exc.colno}: invalid JSON ({exc.msg})") from None
    _expect(isinstance(doc, dict), f"{source}: $", "a JSON object")
    _expect(doc.get("fileType") == "Plan", f"{source}: $.fileType", '"Plan"')
    mission = doc.get("mission")
    _expect(isinstance(mission, dict), f"{source}: $.mission", "an object")
    raw_items = mission.get("items")
    _expect(isinstance(raw_items, list), f"{source}: $.mission.items", "a list")
    parsed: list[tuple[int, MissionItem]] = []
    for index, obj in enumerate(raw_items):
        where = f"{source}: $.mission.items[{index}]"
        _expect(isinstance(obj, dict), where, "an object")
        kind = obj.get("type")
        _expect(
            kind == "SimpleItem",
            f"{where}.type",
            f'"SimpleItem" (got {kind!r}; complex items are not supported)',
        )
        for key in ("command", "frame"):
            _expect(_is_int(obj.get(key)), f"{where}.{key}", "an integer")
        auto = obj.get("autoContinue", True)
        _expect(isinstance(auto, bool), f"{where}.autoContinue", "true or false")
        jump_id = obj.get("doJumpId", index + 1)
        _expect(_is_int(jump_id), f"{where}.doJumpId", "an integer")
        params = obj.get("params")
        _expect(
            isinstance(params, list) and len(params) == 7, f"{where}.params", "a list of 7 numbers or nulls"
        )
        values: list[float] = []
        for n, p in enumerate(params):
            ok = p is None or (isinstance(p, int | float) and not isinstance(p, bool))
            _expect(ok, f"{where}.params[{n}]", "a number or null")
            values.append(math.nan if p is None else float(p))
        frame, command = obj["frame"], obj["command"]
        try:
            x = xy_to_int(frame, values[4], command, "x")
            y = xy_to_int(frame, values[5], command, "y")
        except ItemConversionError as exc:
            raise MissionFileError(f"{where}.params: {exc}") from None
        item = MissionItem(
            seq=index,
            frame=frame,
            command=command,
            autocontinue=int(auto),
            param1=values[0],
            param2=values[1],
            param3=values[2],
            param4=values[3],
            x=x,
            y=y,
            z=values[6],
        )
        parsed.append((jump_id, item))
    seq_of_jump_id = {jump_id: item.seq for jump_id, item in parsed}
    items: list[MissionItem] = []
    for index, (_, item) in enumerate(parsed):
        if item.command == mavlink.MAV_CMD_DO_JUMP and math.isfinite(item.param1):
            target = seq_of_jump_id.get(int(item.param1)) if item.param1.is_integer() else None
            _expect(
                target is not None,
                f"{source}: $.mission.items[{index}].params[0]",
                f"the doJumpId of an item (got {item.param1:g})",
            )
            item = _replace(item, param1=float(target))
        items.append(item)
    return items


# --- by extension --------------------------------------------------------------------------------

_WPL_SUFFIXES = (".txt", ".waypoints")


def load_mission_file(path: Path) -> list[MissionItem]:
    """Items from a ``.txt`` / ``.waypoints`` (QGC WPL 110) or ``.plan`` (QGC JSON) file."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (*_WPL_SUFFIXES, ".plan"):
        raise MissionFileError(
            f"{path}: unknown mission file type {suffix!r} (expected .txt, .waypoints or .plan)"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionFileError(f"{path}: cannot read ({exc})") from None
    return parse_plan(text, str(path)) if suffix == ".plan" else parse_wpl(text, str(path))


def save_mission_file(
    path: Path, items: Sequence[MissionItem], *, wpl_home: bool = True, home_item: MissionItem | None = None
) -> None:
    """Write ``items`` as WPL (``.txt``, ``.waypoints``) or ``.plan`` by extension, atomically;
    ``home_item``: the vehicle's home (seq 0), for the home line or ``plannedHomePosition``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".plan":
        text = format_plan(items, home_item)
    elif suffix in _WPL_SUFFIXES:
        text = format_wpl(items, wpl_home=wpl_home, home_item=home_item)
    else:
        raise MissionFileError(
            f"{path}: unknown mission file type {suffix!r} (expected .txt, .waypoints or .plan)"
        )
    atomic_write_text(path, text)
