"""Mission files: QGC WPL 110 and QGroundControl .plan round trips, errors, the shipped missions."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink import mavwp
from pymavlink.dialects.v20 import common as M

from autopilot.gcs.mission import MissionItem, VehicleLimits, depth_of, validate_mission
from autopilot.gcs.mission_files import (
    MissionFileError,
    format_wpl,
    load_mission_file,
    parse_plan,
    parse_wpl,
    save_mission_file,
)

CONFIGS = Path(__file__).resolve().parent.parent / "configs" / "missions"
POOL = VehicleLimits(max_depth_m=1.2, has_position=False)
LOCAL = M.MAV_FRAME_LOCAL_NED
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT

ITEMS = [
    MissionItem(
        seq=0, frame=LOCAL, command=M.MAV_CMD_NAV_WAYPOINT, param1=5.0, param2=0.05, param4=math.nan, z=0.4
    ),
    MissionItem(
        seq=1, frame=LOCAL, command=M.MAV_CMD_NAV_WAYPOINT, param1=3.0, param4=-90.0, x=12345, y=-6789, z=0.8
    ),
    MissionItem(seq=2, frame=M.MAV_FRAME_MISSION, command=M.MAV_CMD_CONDITION_YAW, param1=270.0, param2=20.0),
    MissionItem(
        seq=3, frame=REL, command=M.MAV_CMD_NAV_LOITER_TIME, param1=4.0, x=-336118001, y=1512345678, z=-1.0
    ),
    MissionItem(seq=4, frame=M.MAV_FRAME_MISSION, command=M.MAV_CMD_DO_JUMP, param1=1.0, param2=2.0),
    MissionItem(
        seq=5,
        frame=M.MAV_FRAME_MISSION,
        command=M.MAV_CMD_DO_CHANGE_SPEED,
        param1=1.0,
        param2=0.3,
        param3=-1.0,
    ),
    MissionItem(seq=6, frame=LOCAL, command=M.MAV_CMD_NAV_WAYPOINT, current=0, autocontinue=0, z=0.3),
]


def same(a: list[MissionItem], b: list[MissionItem]) -> bool:
    def key(item: MissionItem) -> tuple[object, ...]:
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in vars(item).values())

    return [key(i) for i in a] == [key(i) for i in b]


# --- round trips ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["m.txt", "m.waypoints", "m.plan"])
@pytest.mark.parametrize("home", [True, False])
def test_round_trip_is_exact(tmp_path: Path, name: str, home: bool) -> None:
    path = tmp_path / name
    save_mission_file(path, ITEMS, wpl_home=home)
    assert same(load_mission_file(path), ITEMS)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # written atomically, no temp left


def test_wpl_home_line_written_and_dropped() -> None:
    text = format_wpl(ITEMS, wpl_home=True)
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110"
    assert lines[1].split("\t") == [
        "0",
        "1",
        "0",
        "16",
        "0.0",
        "0.0",
        "0.0",
        "0.0",
        "0.0000000",
        "0.0000000",
        "0.0",
        "1",
    ]
    assert len(lines) == len(ITEMS) + 2
    jump = lines[2 + 4].split("\t")
    assert (jump[0], jump[3], jump[4]) == ("5", "177", "2.0")  # seq and DO_JUMP target shifted by home
    assert same(parse_wpl(text), ITEMS)
    no_home = format_wpl(ITEMS, wpl_home=False).splitlines()
    assert len(no_home) == len(ITEMS) + 1 and no_home[1].startswith("0\t0\t1\t16\t")


def test_first_item_that_looks_like_home_forces_a_home_line() -> None:
    looks_like_home = [
        MissionItem(seq=0, frame=M.MAV_FRAME_GLOBAL, command=M.MAV_CMD_NAV_WAYPOINT, current=1, z=-0.5)
    ]
    assert same(parse_wpl(format_wpl(looks_like_home, wpl_home=False)), looks_like_home)


def test_qgc_written_wpl_with_real_home_coordinates() -> None:
    text = (
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t43.611800\t3.877100\t10.000000\t1\n"
        "1\t0\t3\t16\t2\t0\t0\t0\t43.6118\t3.8771\t-0.5\t1\n"
        "2\t0\t3\t177\t1\t3\t0\t0\t0\t0\t0\t1\n"
    )
    items = parse_wpl(text, "qgc.txt")
    assert [i.seq for i in items] == [0, 1]
    assert items[0].x == 436118000 and items[0].y == 38771000 and items[0].z == -0.5
    assert items[1].param1 == 0.0  # DO_JUMP to file seq 1 = mission seq 0
    assert validate_mission(items, POOL)[0] == M.MAV_MISSION_ACCEPTED


def test_plan_file_structure() -> None:
    from autopilot.gcs.mission_files import format_plan

    doc = json.loads(format_plan(ITEMS))
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    mission = doc["mission"]
    assert mission["vehicleType"] == 12 and mission["firmwareType"] == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert mission["plannedHomePosition"] == [0.0, 0.0, 0.0]
    first, jump = mission["items"][0], mission["items"][4]
    assert first["type"] == "SimpleItem" and first["doJumpId"] == 1 and first["autoContinue"] is True
    assert first["params"] == [5.0, 0.05, 0.0, None, 0.0, 0.0, 0.4]  # NaN yaw written as null, like QGC
    assert jump["params"][0] == 2  # a DO_JUMP names the target's doJumpId (seq 1 + 1)
    assert mission["items"][3]["params"][4:6] == pytest.approx([-33.6118001, 151.2345678])


def test_plan_jump_ids_need_not_be_consecutive() -> None:
    doc = {
        "fileType": "Plan",
        "mission": {
            "items": [
                {
                    "type": "SimpleItem",
                    "command": 16,
                    "frame": 1,
                    "doJumpId": 7,
                    "autoContinue": True,
                    "params": [0, 0, 0, None, 0, 0, 0.5],
                },
                {
                    "type": "SimpleItem",
                    "command": 177,
                    "frame": 2,
                    "doJumpId": 9,
                    "autoContinue": True,
                    "params": [7, 1, 0, 0, 0, 0, 0],
                },
            ]
        },
    }
    items = parse_plan(json.dumps(doc))
    assert items[1].param1 == 0.0 and items[1].seq == 1


# --- interoperability with pymavlink's MAVWPLoader (MAVProxy's wp load/save) -------------------


def test_our_wpl_loads_in_mavwploader(tmp_path: Path) -> None:
    path = tmp_path / "m.txt"
    save_mission_file(path, ITEMS, wpl_home=False)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(ITEMS)
    for ours, theirs in zip(ITEMS, loader.wpoints, strict=True):
        assert (theirs.seq, theirs.frame, theirs.command, theirs.z) == (
            ours.seq,
            ours.frame,
            ours.command,
            ours.z,
        )


def test_mavwploader_file_loads_here(tmp_path: Path) -> None:
    path = tmp_path / "mavproxy.txt"
    loader = mavwp.MAVWPLoader()
    loader.add(
        M.MAVLink_mission_item_message(1, 1, 0, M.MAV_FRAME_GLOBAL, 16, 1, 1, 0, 0, 0, 0, 43.6, 3.8, 5.0)
    )
    loader.add(M.MAVLink_mission_item_message(1, 1, 1, LOCAL, 16, 0, 1, 3, 0, 0, 45, 0, 0, 0.6))
    loader.add(M.MAVLink_mission_item_message(1, 1, 2, M.MAV_FRAME_MISSION, 112, 0, 1, 2, 0, 0, 0, 0, 0, 0))
    loader.save(str(path))
    items = load_mission_file(path)
    assert [(i.seq, i.command, i.z) for i in items] == [(0, 16, 0.6), (1, 112, 0.0)]


@pytest.mark.parametrize("name", ["paper_reference.txt", "five_items.txt"])
def test_shipped_missions(name: str) -> None:
    path = CONFIGS / name
    loader = mavwp.MAVWPLoader()
    count = loader.load(str(path))
    items = load_mission_file(path)
    # a home line at 0 (ArduPilot's convention): MAVProxy's wp load uploads it as home, then these
    assert count == len(items) + 1 and loader.wpoints[0].seq == 0 and loader.wpoints[0].current == 1
    for ours, theirs in zip(items, loader.wpoints[1:], strict=True):
        assert (theirs.command, theirs.frame, theirs.z, theirs.param4) == (
            ours.command,
            ours.frame,
            ours.z,
            ours.param4,
        )
    assert validate_mission(items, POOL)[0] == M.MAV_MISSION_ACCEPTED
    depths = [d for d in map(depth_of, items) if d is not None]
    assert all(0.2 <= d <= 1.0 for d in depths)
    assert items[-1].command == M.MAV_CMD_NAV_WAYPOINT  # ends holding a stated depth, not LAND
    if name == "five_items.txt":
        assert len(depths) >= 5
        yaws = {i.param4 for i in items if i.command == M.MAV_CMD_NAV_WAYPOINT}
        assert len(yaws) >= 3 and all(i.param1 > 0 for i in items if i.command == M.MAV_CMD_NAV_WAYPOINT)
    else:
        assert depths == [0.3, 0.2]  # the paper: descend to 0.3 m, hold, move to 0.2 m, hold


# --- malformed files -----------------------------------------------------------------------------

GOOD = "QGC WPL 110\n0\t0\t1\t16\t5\t0\t0\t0\t0\t0\t0.4\t1\n1\t0\t1\t16\t5\t0\t0\t90\t0\t0\t0.8\t1\n"


@pytest.mark.parametrize(
    ("text", "where", "what"),
    [
        ("", ":1:", "QGC WPL 110"),
        ("QGC WPL 100\n", ":1:", "QGC WPL 110"),
        (GOOD[:-12], ":3:", "expected 12"),  # truncated in the middle of the last line
        (GOOD + "2\t0\t1\t16\tfive\t0\t0\t0\t0\t0\t0.4\t1\n", ":4:", "p1 must be a number"),
        (GOOD + "2\t0\t1\tx16\t5\t0\t0\t0\t0\t0\t0.4\t1\n", ":4:", "command must be an integer"),
        (GOOD + "\n# comment\n7\t0\t1\t16\t5\t0\t0\t0\t0\t0\t0.4\t1\n", ":6:", "expected 2"),
        (GOOD + "2\t0\t1\t16\t5\t0\t0\t0\tnan\t0\t0.4\t1\n", ":4:", "x=nan"),
        (
            "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n1\t0\t2\t177\t0\t1\t0\t0\t0\t0\t0\t1\n",
            ":3:",
            "home",
        ),
    ],
)
def test_malformed_wpl_names_file_line_and_expectation(
    tmp_path: Path, text: str, where: str, what: str
) -> None:
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(MissionFileError) as info:
        load_mission_file(path)
    message = str(info.value)
    assert str(path) + where in message and what in message


def simple(**changes: object) -> dict[str, object]:
    item: dict[str, object] = {
        "type": "SimpleItem",
        "command": 16,
        "frame": 1,
        "doJumpId": 1,
        "autoContinue": True,
        "params": [0, 0, 0, 0, 0, 0, 0.5],
    }
    item.update(changes)
    return item


def plan(*items: dict[str, object]) -> str:
    return json.dumps({"fileType": "Plan", "version": 1, "mission": {"items": list(items)}})


@pytest.mark.parametrize(
    ("text", "where", "what"),
    [
        ('{"fileType": "Plan",\n "mission": {"items": [}\n}', ":2:", "invalid JSON"),
        (json.dumps({"fileType": "KML"}), "$.fileType", '"Plan"'),
        (json.dumps({"fileType": "Plan", "mission": {}}), "$.mission.items", "a list"),
        (plan(simple(), simple(type="ComplexItem")), "$.mission.items[1].type", "SimpleItem"),
        (plan(simple(params=[0, 0, 0])), "$.mission.items[0].params", "7"),
        (plan(simple(params=[0, 0, 0, "x", 0, 0, 0])), "$.mission.items[0].params[3]", "a number or null"),
        (plan(simple(command="16")), "$.mission.items[0].command", "an integer"),
        (plan(simple(autoContinue=1)), "$.mission.items[0].autoContinue", "true or false"),
        (
            plan(simple(command=177, frame=2, params=[5, 1, 0, 0, 0, 0, 0])),
            "$.mission.items[0].params[0]",
            "doJumpId",
        ),
    ],
)
def test_malformed_plan_names_file_path_and_expectation(
    tmp_path: Path, text: str, where: str, what: str
) -> None:
    path = tmp_path / "bad.plan"
    path.write_text(text)
    with pytest.raises(MissionFileError) as info:
        load_mission_file(path)
    message = str(info.value)
    assert str(path) in message and where in message and what in message


def test_unknown_extension_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match="unknown mission file type"):
        load_mission_file(tmp_path / "m.kml")
    with pytest.raises(MissionFileError, match="cannot read"):
        load_mission_file(tmp_path / "missing.txt")
    with pytest.raises(MissionFileError, match="unknown mission file type"):
        save_mission_file(tmp_path / "m.kml", ITEMS)


def test_save_refuses_misnumbered_items(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="seq"):
        save_mission_file(tmp_path / "m.txt", [replace(ITEMS[0], seq=3)])
