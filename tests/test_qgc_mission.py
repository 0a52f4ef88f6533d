"""Home at seq 0, as QGroundControl's ArduPilot plugin and MAVProxy expect (issue 8, part 1).

`QgcPlanManager` replays what QGroundControl sends for a vehicle that announces ArduPilot
(../shared/docs/qgc-ardusub.md §1, from PlanManager / MissionSettingsItem / MissionController):

- upload: MISSION_COUNT n+1; each MISSION_REQUEST_INT answered with MISSION_ITEM_INT; item 0 is
  the planned home (NAV_WAYPOINT, MAV_FRAME_GLOBAL, a map click with an AMSL altitude), the
  user's items follow from seq 1 in MAV_FRAME_GLOBAL_RELATIVE_ALT (depth typed as a negative
  altitude), DO_JUMP param1 as the raw seq; the vehicle ends with MISSION_ACK;
- download: MISSION_REQUEST_LIST, MISSION_COUNT, one MISSION_REQUEST_INT per seq (only
  MISSION_ITEM_INT accepted back), the final MISSION_ACK from QGC; item 0 is taken for the
  planned home and dropped.

Over real UDP against `autopilot sim --serve`, plus sans-IO checks of `autopilot.gcs.home`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.gcs.base import Send
from autopilot.gcs.home import Home, HomeTracker, flown_seq, from_wire, to_wire, wire_mission
from autopilot.gcs.mission import MissionItem, VehicleLimits
from autopilot.gcs.mission_protocol import MissionAccepted, MissionCleared, MissionServer
from tests.gcs_helpers import VEHICLE_COMPONENT, VEHICLE_SYSTEM, SimService, Station, ready_vehicle

PLANNED_HOME = (43.6118, 3.8771, 35.0)  # a map click: lat, lon, terrain altitude AMSL (m)


@dataclass(frozen=True)
class QgcItem:
    """A SimpleItem as QGroundControl sends it (MISSION_ITEM_INT fields)."""

    command: int
    frame: int
    params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0


def waypoint_at_depth(depth_m: float, hold_s: float) -> QgcItem:
    # QGC has no depth: the pilot types a negative altitude in the default relative frame
    return QgcItem(
        mav.MAV_CMD_NAV_WAYPOINT,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        (hold_s, 0.05, 0.0, math.nan),
        PLANNED_HOME[0],
        PLANNED_HOME[1],
        -depth_m,
    )


PLAN = [
    waypoint_at_depth(0.3, 1.0),  # seq 1
    waypoint_at_depth(0.5, 1.0),  # seq 2
    QgcItem(mav.MAV_CMD_DO_JUMP, mav.MAV_FRAME_MISSION, (2.0, 1.0, 0.0, 0.0)),  # seq 3: to seq 2, once
    waypoint_at_depth(0.4, 1.0),  # seq 4
]


class QgcPlanManager:
    """PlanManager's mission transfer, message for message, on one pymavlink station."""

    def __init__(self, station: Station) -> None:
        self.st = station
        self.sent: list[str] = []
        self.received: list[str] = []

    def _item_int(self, seq: int, item: QgcItem) -> object:
        return mav.MAVLink_mission_item_int_message(
            VEHICLE_SYSTEM,
            VEHICLE_COMPONENT,
            seq,
            item.frame,
            item.command,
            0,
            1,
            *item.params,
            round(item.lat_deg * 1e7),
            round(item.lon_deg * 1e7),
            item.alt_m,
            mav.MAV_MISSION_TYPE_MISSION,
        )

    def upload(self, home: tuple[float, float, float], items: list[QgcItem]) -> int:
        """writeMissionItems: home at 0 (MissionSettingsItem), then the items; the ACK's type."""
        home_item = QgcItem(mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_FRAME_GLOBAL, (0, 0, 0, 0), *home)
        wire = [home_item, *items]
        self.st.mav.mission_count_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, len(wire), 0)
        self.sent.append(f"MISSION_COUNT {len(wire)}")
        while True:
            msg = self.st.wait_for(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"))
            if msg.get_type() == "MISSION_ACK":
                self.received.append(f"MISSION_ACK {msg.type}")
                return int(msg.type)
            self.received.append(f"{msg.get_type()} {msg.seq}")
            self.st.mav.send(self._item_int(msg.seq, wire[msg.seq]))
            self.sent.append(f"MISSION_ITEM_INT {msg.seq}")

    def download(self) -> tuple[object, list[object]]:
        """requestMissionItems; (item 0, taken for the planned home, the rest) as
        MissionController::_newMissionItemsAvailableFromVehicle splits them."""
        self.st.mav.mission_request_list_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, 0)
        count = self.st.wait_for("MISSION_COUNT").count
        got = []
        for seq in range(count):
            self.st.mav.mission_request_int_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, seq, 0)
            got.append(self.st.wait_for(("MISSION_ITEM_INT", "MISSION_ITEM"), lambda m, s=seq: m.seq == s))
            assert got[-1].get_type() == "MISSION_ITEM_INT"  # the only kind QGC accepts
        self.st.mav.mission_ack_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, mav.MAV_MISSION_ACCEPTED, 0)
        return got[0], got[1:]


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SimService, Station]]:
    with ready_vehicle(tmp_path_factory.mktemp("qgc_mission")) as (sim, st):
        yield sim, st


def test_qgc_upload_keeps_home_and_download_gives_it_back_at_0(vehicle: tuple[SimService, Station]) -> None:
    _, st = vehicle
    qgc = QgcPlanManager(st)
    assert qgc.upload(PLANNED_HOME, PLAN) == mav.MAV_MISSION_ACCEPTED  # a 35 m AMSL home is not flown
    assert qgc.received == [f"MISSION_REQUEST_INT {s}" for s in range(len(PLAN) + 1)] + ["MISSION_ACK 0"]
    home, items = qgc.download()
    # no position source in this SITL: home is unknown, so seq 0 is the home QGC planned
    assert (home.seq, home.frame, home.command) == (0, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT)
    assert (home.x, home.y, home.z) == (436118000, 38771000, pytest.approx(35.0))
    assert [m.seq for m in items] == [1, 2, 3, 4]  # QGC drops item 0: nothing of the plan is lost
    assert [m.command for m in items] == [i.command for i in PLAN]
    assert [round(m.z, 3) for m in items] == [-0.3, -0.5, 0.0, -0.4]
    assert items[2].param1 == 2.0  # DO_JUMP to seq 2, numbered as QGC sent it


def test_auto_starts_at_seq_1_and_reports_as_ardusub(vehicle: tuple[SimService, Station]) -> None:
    _, st = vehicle
    assert QgcPlanManager(st).upload(PLANNED_HOME, PLAN) == mav.MAV_MISSION_ACCEPTED
    assert st.arm()[0].result == mav.MAV_RESULT_ACCEPTED
    try:
        ack, texts = st.command(mav.MAV_CMD_MISSION_START, 0.0, 0.0)
        assert ack.result == mav.MAV_RESULT_ACCEPTED, texts
        current = st.wait_for("MISSION_CURRENT", lambda m: m.mission_state == mav.MISSION_STATE_ACTIVE, 20)
        assert current.seq == 1 and current.total == len(PLAN) + 1  # home counts, as in ArduSub
        reached = [st.wait_for("MISSION_ITEM_REACHED", timeout_s=60).seq for _ in range(4)]
        assert reached == [1, 2, 2, 4]  # the DO_JUMP at 3 goes back to 2 once; home is never flown
    finally:
        st.set_mode(19)  # MANUAL
        st.arm(False)


def test_home_position_is_failed_while_unknown_then_set_sent_and_downloaded(
    vehicle: tuple[SimService, Station],
) -> None:
    _, st = vehicle
    ack, _ = st.command(mav.MAV_CMD_REQUEST_MESSAGE, float(mav.MAVLINK_MSG_ID_HOME_POSITION))
    assert ack.result == mav.MAV_RESULT_FAILED  # no origin, no position source: no home yet
    ack, texts = st.command(mav.MAV_CMD_DO_SET_HOME, 1.0)
    assert ack.result == mav.MAV_RESULT_FAILED and texts == ["Set home: no position source (no origin)"]
    ack, texts = st.command(mav.MAV_CMD_DO_SET_HOME, 0.0, 0, 0, 0, 43.5, 3.5, 2.0)
    assert ack.result == mav.MAV_RESULT_ACCEPTED, texts
    home = st.wait_for("HOME_POSITION")  # sent on change, to every station
    assert (home.latitude, home.longitude, home.altitude) == (435000000, 35000000, 2000)
    ack, _ = st.command(mav.MAV_CMD_GET_HOME_POSITION)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    assert st.request(mav.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION").latitude == 435000000
    st.mav.set_home_position_send(VEHICLE_SYSTEM, 436000000, 38000000, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
    assert st.wait_for("HOME_POSITION", lambda m: m.latitude == 436000000).longitude == 38000000
    # streamed while known (QGC never asks a Sub for it): two more within 5 s at 0.5 Hz
    got = st.collect("HOME_POSITION", timeout_s=3.0) + st.collect("HOME_POSITION", timeout_s=3.0)
    assert sum(m.get_type() == "HOME_POSITION" for m in got) == 2
    home_item, _items = QgcPlanManager(st).download()
    assert (home_item.x, home_item.y, home_item.z) == (436000000, 38000000, 0.0)  # the vehicle's home


# --- sans-IO -----------------------------------------------------------------------------------


def _wp(seq: int, depth_m: float) -> MissionItem:
    return MissionItem(seq, mav.MAV_FRAME_LOCAL_NED, mav.MAV_CMD_NAV_WAYPOINT, param1=1.0, z=depth_m)


def test_numbering_round_trip_and_jump_targets() -> None:
    jump = MissionItem(1, mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_JUMP, param1=0.0, param2=1.0)
    wire = wire_mission(None, [_wp(0, 0.3), jump])
    assert [i.seq for i in wire] == [0, 1, 2] and wire[2].param1 == 1.0
    assert from_wire(wire[2]) == jump and to_wire(_wp(0, 0.3)).seq == 1
    assert (flown_seq(0), flown_seq(1), flown_seq(4)) == (0, 0, 3)


def test_home_tracker_from_origin_and_refusals() -> None:
    assert not HomeTracker(None).known
    tracker = HomeTracker((43.0, 3.0))
    assert tracker.known and tracker.changed and tracker.home == Home(43.0, 3.0, 0.0)
    assert not tracker.set(Home(95.0, 0.0)) and not tracker.set(Home(math.nan, 0.0))
    msg = tracker.message(1_000_000)
    assert msg is not None and (msg.latitude, msg.longitude, msg.altitude) == (430000000, 30000000, 0)
    here = tracker.current_location(111.0, 0.0, 2.0)
    assert here is not None and here.lat_deg == pytest.approx(43.001, abs=1e-4) and here.alt_amsl_m == -2.0
    assert HomeTracker(None).message(0) is None


def _server(home: MissionItem | None = None) -> MissionServer:
    return MissionServer(
        system_id=1,
        component_id=1,
        limits=VehicleLimits(max_depth_m=1.2, has_position=False),
        home=lambda: home,
    )


def _feed(server: MissionServer, items: list[MissionItem]) -> list[Send]:
    from autopilot.gcs.mission import item_to_int_msg

    out = server.handle(mav.MAVLink_mission_count_message(1, 1, len(items), 0), (255, 190), 0.0)
    for item in items:
        out = server.handle(item_to_int_msg(item, 1, 1), (255, 190), 0.0)
    return out


def test_home_only_upload_clears_and_a_jump_to_home_is_refused() -> None:
    server = _server()
    _feed(server, list(wire_mission(None, [_wp(0, 0.3)])))
    assert isinstance(server.take_events()[0], MissionAccepted)
    out = _feed(server, list(wire_mission(None, [])))
    assert out[-1].msg.type == mav.MAV_MISSION_ACCEPTED and server.items == ()
    assert server.take_events() == [MissionCleared()]
    jump_home = MissionItem(2, mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_JUMP, param1=0.0, param2=1.0)
    out = _feed(server, [*wire_mission(None, [_wp(0, 0.3)]), jump_home])
    assert out[-1].msg.type == mav.MAV_MISSION_INVALID_PARAM1
    assert out[0].msg.text == "Mission: item 2: param1=0, expected a seq in [1, 3"  # 50 chars


def test_download_gives_the_vehicle_home_when_known(tmp_path: Path) -> None:
    home = Home(43.5, 3.5, 0.0).item()
    server = _server(home)
    _feed(server, list(wire_mission(None, [_wp(0, 0.3)])))
    assert server.wire_items()[0] == home and server.wire_items()[1].seq == 1
