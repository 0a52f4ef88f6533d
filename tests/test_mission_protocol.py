"""Mission protocol: MissionServer (vehicle) paired in memory with MissionUploader/Downloader (GCS).

Numbering is ArduPilot's: on the wire seq 0 is home and flown item k is seq k + 1; the clients
and ``server.items`` use the flown numbering (``autopilot.gcs.home``).

Every message crosses a real MAVLink 2 codec (pack, parse_buffer) so field types, float32
params and addressing are what a real link would carry. Time is simulated: when nothing is in
flight the pump jumps to the earliest deadline of either side and polls both.
"""

from __future__ import annotations

import math
import random
from collections import deque
from collections.abc import Callable, Sequence

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.base import Send
from autopilot.gcs.home import to_wire, wire_mission
from autopilot.gcs.mission import MAX_MISSION_ITEMS, MissionItem, VehicleLimits
from autopilot.gcs.mission_client import MissionDownloader, MissionUploader, run_download, run_upload
from autopilot.gcs.mission_protocol import MissionAccepted, MissionCleared, MissionServer, SetCurrent

VEHICLE = (1, 1)
GCS = (255, 190)
OTHER_GCS = (254, 190)
POOL = VehicleLimits(max_depth_m=1.2, has_position=False)
LOCAL = mavlink.MAV_FRAME_LOCAL_NED
WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT


def wp(seq: int, depth_m: float, yaw_deg: float = 0.0, hold_s: float = 2.0) -> MissionItem:
    # Float32-exact values, so that the wire gives back exactly what was sent.
    return MissionItem(
        seq=seq, frame=LOCAL, command=WAYPOINT, param1=hold_s, param2=0.125, param4=yaw_deg, z=depth_m
    )


OLD = (wp(0, 0.5), wp(1, 0.25, 90.0))
NEW = (
    wp(0, 0.25),
    wp(1, 0.75, 45.0),
    MissionItem(
        seq=2,
        frame=mavlink.MAV_FRAME_MISSION,
        command=mavlink.MAV_CMD_CONDITION_YAW,
        param1=180.0,
        param2=10.0,
    ),
    wp(3, 1.0, math.nan, 4.0),
    MissionItem(
        seq=4, frame=mavlink.MAV_FRAME_MISSION, command=mavlink.MAV_CMD_DO_JUMP, param1=1.0, param2=2.0
    ),
    wp(5, 0.5, -90.0),
)


def same_items(a: Sequence[MissionItem], b: Sequence[MissionItem]) -> bool:
    """Equal, with NaN == NaN (a NaN yaw means "unchanged" and must survive the trip)."""

    def key(item: MissionItem) -> tuple[object, ...]:
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in vars(item).values())

    return [key(i) for i in a] == [key(i) for i in b]


class Wire:
    """Real MAVLink 2 framing between one vehicle and ground stations."""

    def __init__(self) -> None:
        self._senders: dict[tuple[int, int], mavlink.MAVLink] = {}
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True

    def carry(self, msg: object, src: tuple[int, int]) -> object:
        sender = self._senders.setdefault(src, mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1]))
        parsed = self._parser.parse_buffer(msg.pack(sender))  # type: ignore[attr-defined]
        assert parsed is not None and len(parsed) == 1
        return parsed[0]


Fault = Callable[[object], int]
"""How many copies of a message the link delivers: 0 drops it, 2 duplicates it."""


def deliver_all(_msg: object) -> int:
    return 1


class Trace:
    """Messages seen on the link, by direction, for assertions."""

    def __init__(self) -> None:
        self.to_vehicle: list[object] = []
        self.to_gcs: list[object] = []

    def count(self, kind: str, seq: int | None = None, *, to_gcs: bool = True) -> int:
        msgs = self.to_gcs if to_gcs else self.to_vehicle
        return sum(1 for m in msgs if m.get_type() == kind and (seq is None or m.seq == seq))


def pump(
    server: MissionServer,
    client: MissionUploader | MissionDownloader,
    *,
    now_s: float = 0.0,
    to_vehicle: Fault = deliver_all,
    to_gcs: Fault = deliver_all,
    max_steps: int = 5000,
) -> Trace:
    """Run client and server against each other until both are finished."""
    wire, trace = Wire(), Trace()
    q_vehicle: deque[object] = deque(client.start(now_s))
    q_gcs: deque[Send] = deque()
    for _ in range(max_steps):
        if q_vehicle:
            msg = q_vehicle.popleft()
            for _copy in range(to_vehicle(msg)):
                rx = wire.carry(msg, GCS)
                trace.to_vehicle.append(rx)
                q_gcs.extend(server.handle(rx, GCS, now_s))
        elif q_gcs:
            send = q_gcs.popleft()
            assert send.to in (GCS, None)
            for _copy in range(to_gcs(send.msg)):
                rx = wire.carry(send.msg, VEHICLE)
                trace.to_gcs.append(rx)
                q_vehicle.extend(client.handle(rx, now_s))
        else:
            if client.done and server.uploading_peer is None:
                return trace
            deadlines = [d for d in (server.next_deadline(), client.next_deadline()) if d is not None]
            assert deadlines, "stalled with nothing in flight and no timer"
            now_s = max(now_s, min(deadlines))
            q_gcs.extend(server.poll(now_s))
            q_vehicle.extend(client.poll(now_s))
    raise AssertionError("the exchange did not finish")


def make_server(items: Sequence[MissionItem] = OLD, limits: VehicleLimits = POOL) -> MissionServer:
    return MissionServer(system_id=1, component_id=1, limits=limits, items=items)


def uploader(items: Sequence[MissionItem]) -> MissionUploader:
    return MissionUploader(items, target_system=1, target_component=1, own_system=255, own_component=190)


def downloader() -> MissionDownloader:
    return MissionDownloader(target_system=1, target_component=1, own_system=255, own_component=190)


def only(sends: list[Send], kind: str) -> object:
    assert [s.msg.get_type() for s in sends] == [kind], [s.msg for s in sends]
    return sends[0].msg


def count_msg(n: int, mission_type: int = 0, peer: tuple[int, int] = GCS) -> object:
    return Wire().carry(mavlink.MAVLink_mission_count_message(1, 1, n, mission_type), peer)


def item_msg(item: MissionItem, peer: tuple[int, int] = GCS) -> object:
    """A flown item as it crosses the wire (seq + 1)."""
    from autopilot.gcs.mission import item_to_int_msg

    return Wire().carry(item_to_int_msg(to_wire(item), 1, 1), peer)


def home_msg(peer: tuple[int, int] = GCS) -> object:
    """Seq 0: a blank home item, as a GCS for ArduPilot sends first."""
    from autopilot.gcs.mission import item_to_int_msg

    return Wire().carry(item_to_int_msg(wire_mission(None, ())[0], 1, 1), peer)


# --- happy paths ---------------------------------------------------------------------------------


def test_upload_happy_path_replaces_mission_and_emits_event() -> None:
    server = make_server()
    client = uploader(NEW)
    trace = pump(server, client)
    assert client.result == mavlink.MAV_MISSION_ACCEPTED
    assert same_items(server.items, NEW)
    events = server.take_events()
    assert len(events) == 1 and isinstance(events[0], MissionAccepted)
    assert same_items(events[0].items, NEW)
    # home at 0, then the items at 1..n, as ArduPilot numbers them
    assert [m.seq for m in trace.to_gcs if m.get_type() == "MISSION_REQUEST_INT"] == list(range(len(NEW) + 1))
    for m in trace.to_gcs:  # every vehicle message is addressed to the uploader, mission_type echoed
        assert (m.target_system, m.target_component, m.mission_type) == (*GCS, 0)
        assert m.get_srcSystem() == 1
    deadline = server.next_deadline()  # only the remembered final ACK is left, then nothing
    assert deadline is not None and server.poll(deadline) == [] and server.next_deadline() is None


def test_download_happy_path_int() -> None:
    server = make_server(NEW)
    client = downloader()
    trace = pump(server, client)
    assert client.result == mavlink.MAV_MISSION_ACCEPTED
    assert same_items(client.items, NEW)
    assert trace.count("MISSION_COUNT") == 1 and trace.count("MISSION_ITEM_INT") == len(NEW) + 1  # + home
    assert trace.to_vehicle[-1].get_type() == "MISSION_ACK"  # the client's ACK ends it
    assert server.next_deadline() is None  # and the vehicle drops its download snapshot
    assert server.take_events() == []


def test_download_empty_mission() -> None:
    server = make_server(())
    client = downloader()
    pump(server, client)
    assert client.result == mavlink.MAV_MISSION_ACCEPTED and client.items == []


def test_legacy_float_upload_is_converted_to_int() -> None:
    server = make_server(limits=VehicleLimits(max_depth_m=1.2, has_position=True))
    assert only(server.handle(count_msg(3), GCS, 0.0), "MISSION_REQUEST_INT").seq == 0
    wire = Wire()
    lat_deg, lon_deg = 43.6118, 3.8771
    legacy = [
        mavlink.MAVLink_mission_item_message(
            1, 1, 0, mavlink.MAV_FRAME_GLOBAL, WAYPOINT, 0, 1, 0, 0, 0, 0, lat_deg, lon_deg, 12.0
        ),  # home: a map click with an AMSL altitude, kept and never flown
        mavlink.MAVLink_mission_item_message(
            1, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, WAYPOINT, 0, 1, 2, 0, 0, 0, lat_deg, lon_deg, -0.5
        ),
        mavlink.MAVLink_mission_item_message(1, 1, 2, LOCAL, WAYPOINT, 0, 1, 2, 0, 0, 0, 1.5, -2.25, 0.5),
    ]
    assert only(server.handle(wire.carry(legacy[0], GCS), GCS, 0.05), "MISSION_REQUEST_INT").seq == 1
    assert only(server.handle(wire.carry(legacy[1], GCS), GCS, 0.1), "MISSION_REQUEST_INT").seq == 2
    ack = only(server.handle(wire.carry(legacy[2], GCS), GCS, 0.2), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    first, second = server.items
    # MISSION_ITEM carries float32 lat/lon: ~4e-6 deg of resolution at 43°.
    assert abs(first.x - lat_deg * 1e7) <= 40 and abs(first.y - lon_deg * 1e7) <= 40
    assert (second.x, second.y, second.z) == (15000, -22500, 0.5)  # local frame: metres·1e4


def test_legacy_float_upload_with_nan_position_is_refused() -> None:
    server = make_server()
    server.handle(count_msg(2), GCS, 0.0)
    server.handle(home_msg(), GCS, 0.05)
    bad = mavlink.MAVLink_mission_item_message(1, 1, 1, LOCAL, WAYPOINT, 0, 1, 0, 0, 0, 0, math.nan, 0, 0.5)
    sends = server.handle(Wire().carry(bad, GCS), GCS, 0.1)
    # the reason comes first, so a client that stops at the ACK has seen it
    assert [x.msg.get_type() for x in sends] == ["STATUSTEXT", "MISSION_ACK"]
    assert sends[1].msg.type == mavlink.MAV_MISSION_INVALID_PARAM5_X
    assert same_items(server.items, OLD)


def test_legacy_float_download() -> None:
    item = MissionItem(
        seq=0,
        frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        command=WAYPOINT,
        x=436118000,
        y=38771000,
        z=-0.5,
    )
    server = make_server((item,), VehicleLimits(max_depth_m=1.2, has_position=True))
    wire = Wire()
    request = wire.carry(mavlink.MAVLink_mission_request_message(1, 1, 1, 0), GCS)  # item 0 at seq 1
    msg = only(server.handle(request, GCS, 0.0), "MISSION_ITEM")
    rx = wire.carry(msg, VEHICLE)
    assert rx.x == pytest.approx(43.6118, abs=1e-5) and rx.y == pytest.approx(3.8771, abs=1e-5)
    assert (rx.target_system, rx.target_component, rx.z) == (*GCS, -0.5)


# --- lost, duplicated and out-of-order messages ------------------------------------------------


def test_lost_request_is_resent_and_upload_succeeds() -> None:
    dropped: list[int] = []

    def drop_first_request_for_2(msg: object) -> int:
        if msg.get_type() == "MISSION_REQUEST_INT" and msg.seq == 2 and not dropped:
            dropped.append(2)
            return 0
        return 1

    server = make_server()
    client = uploader(NEW)
    trace = pump(server, client, to_gcs=drop_first_request_for_2)
    assert dropped == [2]
    assert client.result == mavlink.MAV_MISSION_ACCEPTED and same_items(server.items, NEW)
    assert trace.count("MISSION_REQUEST_INT", 2) == 1  # one was dropped before reaching the GCS


def test_lost_item_is_requested_again() -> None:
    lost: list[int] = []

    def drop_item_3_once(msg: object) -> int:
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 3 and not lost:
            lost.append(3)
            return 0
        return 1

    server = make_server()
    client = uploader(NEW)
    trace = pump(server, client, to_vehicle=drop_item_3_once)
    assert client.result == mavlink.MAV_MISSION_ACCEPTED and same_items(server.items, NEW)
    assert trace.count("MISSION_REQUEST_INT", 3) == 2  # the original and the re-sent request


def test_retries_exhausted_cancels_and_keeps_old_mission() -> None:
    server = make_server()
    sends = server.handle(count_msg(3), GCS, 0.0)
    assert only(sends, "MISSION_REQUEST_INT").seq == 0
    resent = 0
    now_s = 0.0
    while server.uploading_peer is not None:
        deadline = server.next_deadline()
        assert deadline is not None and deadline > now_s
        now_s = deadline
        sends = server.poll(now_s)
        kinds = [s.msg.get_type() for s in sends]
        if kinds == ["MISSION_REQUEST_INT"]:
            assert sends[0].msg.seq == 0 and sends[0].to == GCS
            resent += 1
        else:
            assert kinds == ["STATUSTEXT", "MISSION_ACK"]
            assert sends[1].msg.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert resent == server.max_retries
    assert now_s == pytest.approx(server.item_timeout_s * (server.max_retries + 1))
    assert same_items(server.items, OLD) and server.take_events() == []
    assert server.next_deadline() is None
    assert server.handle(item_msg(NEW[0]), GCS, now_s) == []  # a late item is ignored


def test_lost_final_ack_is_repeated_when_the_last_item_comes_again() -> None:
    lost: list[int] = []

    def drop_first_ack(msg: object) -> int:
        if msg.get_type() == "MISSION_ACK" and not lost:
            lost.append(1)
            return 0
        return 1

    server = make_server()
    client = uploader(NEW)
    trace = pump(server, client, to_gcs=drop_first_ack)
    assert lost and client.result == mavlink.MAV_MISSION_ACCEPTED and same_items(server.items, NEW)
    assert trace.count("MISSION_ITEM_INT", len(NEW), to_gcs=False) == 2  # the GCS re-sent its last
    assert len(server.take_events()) == 1  # the repeat changes nothing on the vehicle


def test_duplicated_messages_do_not_double_count() -> None:
    server = make_server()
    client = uploader(NEW)
    trace = pump(server, client, to_vehicle=lambda m: 2, to_gcs=lambda m: 2)
    assert client.result == mavlink.MAV_MISSION_ACCEPTED
    assert same_items(server.items, NEW)
    assert len(server.take_events()) == 1
    # Re-requests on duplicates are bounded: at most twice the plain number of requests.
    assert trace.count("MISSION_REQUEST_INT") <= 4 * (len(NEW) + 1)


def test_duplicate_item_rerequests_the_next_one() -> None:
    server = make_server()
    server.handle(count_msg(4), GCS, 0.0)
    server.handle(home_msg(), GCS, 0.05)
    assert only(server.handle(item_msg(NEW[0]), GCS, 0.1), "MISSION_REQUEST_INT").seq == 2
    assert only(server.handle(item_msg(NEW[0]), GCS, 0.2), "MISSION_REQUEST_INT").seq == 2
    assert server.handle(item_msg(NEW[0]), GCS, 0.3) == []  # once per expected seq, then the timer
    assert only(server.handle(item_msg(NEW[1]), GCS, 0.4), "MISSION_REQUEST_INT").seq == 3
    ack = only(server.handle(item_msg(NEW[2]), GCS, 0.5), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert same_items(server.items, NEW[:3])


def test_out_of_sequence_item_rerequests_expected_seq() -> None:
    server = make_server()
    server.handle(count_msg(4), GCS, 0.0)
    server.handle(home_msg(), GCS, 0.05)
    server.handle(item_msg(NEW[0]), GCS, 0.1)
    assert only(server.handle(item_msg(NEW[2]), GCS, 0.2), "MISSION_REQUEST_INT").seq == 2
    server.handle(item_msg(NEW[1]), GCS, 0.3)
    ack = only(server.handle(item_msg(NEW[2]), GCS, 0.4), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and same_items(server.items, NEW[:3])


@pytest.mark.parametrize("seed", range(12))
def test_lossy_duplicating_link_never_leaves_a_partial_mission(seed: int) -> None:
    rng = random.Random(seed)

    def flaky(_msg: object) -> int:
        r = rng.random()
        return 0 if r < 0.2 else 2 if r < 0.35 else 1

    server = make_server()
    client = uploader(NEW)
    pump(server, client, to_vehicle=flaky, to_gcs=flaky)
    assert client.done
    assert same_items(server.items, NEW) or same_items(server.items, OLD)
    if client.result == mavlink.MAV_MISSION_ACCEPTED:
        assert same_items(server.items, NEW)


@pytest.mark.parametrize("seed", range(6))
def test_lossy_download_recovers(seed: int) -> None:
    rng = random.Random(100 + seed)
    server = make_server(NEW)
    client = downloader()
    pump(
        server,
        client,
        to_vehicle=lambda m: 0 if rng.random() < 0.2 else 1,
        to_gcs=lambda m: 0 if rng.random() < 0.2 else 1,
    )
    assert client.done
    if client.result == mavlink.MAV_MISSION_ACCEPTED:
        assert same_items(client.items, NEW)


# --- cancel, concurrency, restart ----------------------------------------------------------------


def test_cancel_mid_upload_keeps_old_mission() -> None:
    server = make_server()
    server.handle(count_msg(3), GCS, 0.0)
    server.handle(item_msg(NEW[0]), GCS, 0.1)
    cancel = Wire().carry(
        mavlink.MAVLink_mission_ack_message(1, 1, mavlink.MAV_MISSION_OPERATION_CANCELLED, 0), GCS
    )
    assert server.handle(cancel, GCS, 0.2) == []
    assert server.uploading_peer is None and server.next_deadline() is None
    assert server.handle(item_msg(NEW[1]), GCS, 0.3) == []
    assert same_items(server.items, OLD) and server.take_events() == []


def test_second_uploader_is_denied_while_first_completes() -> None:
    server = make_server()
    server.handle(count_msg(3), GCS, 0.0)
    denied = only(server.handle(count_msg(4, peer=OTHER_GCS), OTHER_GCS, 0.1), "MISSION_ACK")
    assert denied.type == mavlink.MAV_MISSION_DENIED
    assert (denied.target_system, denied.target_component) == OTHER_GCS
    assert server.handle(home_msg(OTHER_GCS), OTHER_GCS, 0.2) == []  # not its transfer
    server.handle(home_msg(), GCS, 0.25)
    server.handle(item_msg(NEW[0]), GCS, 0.3)
    ack = only(server.handle(item_msg(NEW[1]), GCS, 0.4), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and same_items(server.items, NEW[:2])


def test_second_count_from_same_peer_restarts_upload() -> None:
    server = make_server()
    server.handle(count_msg(4), GCS, 0.0)
    server.handle(home_msg(), GCS, 0.05)
    server.handle(item_msg(NEW[0]), GCS, 0.1)
    assert only(server.handle(count_msg(3), GCS, 0.2), "MISSION_REQUEST_INT").seq == 0
    other = (wp(0, 0.5, 10.0), wp(1, 0.25, 20.0))
    server.handle(home_msg(), GCS, 0.25)
    server.handle(item_msg(other[0]), GCS, 0.3)
    ack = only(server.handle(item_msg(other[1]), GCS, 0.4), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and same_items(server.items, other)


def test_invalid_item_ends_upload_with_its_error_and_statustext() -> None:
    server = make_server()
    client = uploader((wp(0, 0.5), wp(1, 5.0)))  # 5 m in a 1.2 m pool
    trace = pump(server, client)
    assert client.result == mavlink.MAV_MISSION_INVALID_PARAM7
    assert same_items(server.items, OLD) and server.take_events() == []
    texts = [m.text for m in trace.to_gcs if m.get_type() == "STATUSTEXT"]
    assert len(texts) == 1 and "item 2" in texts[0] and "depth" in texts[0]  # its wire seq


def test_count_zero_clears() -> None:
    server = make_server()
    client = uploader(())
    pump(server, client)
    assert client.result == mavlink.MAV_MISSION_ACCEPTED
    assert server.items == () and server.take_events() == [MissionCleared()]


def test_count_above_maximum_is_no_space() -> None:
    server = make_server()
    sends = server.handle(count_msg(MAX_MISSION_ITEMS + 1), GCS, 0.0)
    assert [x.msg.get_type() for x in sends] == ["STATUSTEXT", "MISSION_ACK"]
    ack = only(sends[1:], "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_NO_SPACE and server.uploading_peer is None


@pytest.mark.parametrize("mission_type", [mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY])
def test_fence_and_rally_answered_cleanly(mission_type: int) -> None:
    server = make_server()
    wire = Wire()
    ack = only(server.handle(count_msg(2, mission_type), GCS, 0.0), "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
    listing = wire.carry(mavlink.MAVLink_mission_request_list_message(1, 1, mission_type), GCS)
    count = only(server.handle(listing, GCS, 0.1), "MISSION_COUNT")
    assert (count.count, count.mission_type) == (0, mission_type)
    client = MissionDownloader(target_system=1, target_component=1, mission_type=mission_type)
    pump(server, client)
    assert client.result == mavlink.MAV_MISSION_ACCEPTED and client.items == []
    assert same_items(server.items, OLD)


# --- download details, clear, set current --------------------------------------------------------


def test_download_out_of_range_seq_is_invalid_sequence() -> None:
    server = make_server()
    request = Wire().carry(mavlink.MAVLink_mission_request_int_message(1, 1, len(OLD) + 1, 0), GCS)
    ack = only(server.handle(request, GCS, 0.0), "MISSION_ACK")
    assert (
        ack.type == mavlink.MAV_MISSION_INVALID_SEQUENCE and (ack.target_system, ack.target_component) == GCS
    )


def test_download_serves_a_consistent_snapshot_during_a_new_upload() -> None:
    server = make_server()
    wire = Wire()
    listing = wire.carry(mavlink.MAVLink_mission_request_list_message(1, 1, 0), OTHER_GCS)
    assert only(server.handle(listing, OTHER_GCS, 0.0), "MISSION_COUNT").count == len(OLD) + 1  # + home
    pump(server, uploader(NEW), now_s=0.1)  # another GCS replaces the mission meanwhile
    assert same_items(server.items, NEW)
    request = wire.carry(mavlink.MAVLink_mission_request_int_message(1, 1, 2, 0), OTHER_GCS)
    item = only(server.handle(request, OTHER_GCS, 0.2), "MISSION_ITEM_INT")
    assert item.z == OLD[1].z and item.param4 == OLD[1].param4


def test_clear_all() -> None:
    server = make_server()
    clear = Wire().carry(mavlink.MAVLink_mission_clear_all_message(1, 1, 0), GCS)
    ack = only(server.handle(clear, GCS, 0.0), "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and (ack.target_system, ack.target_component) == GCS
    assert server.items == () and server.take_events() == [MissionCleared()]


def test_set_current_valid_and_invalid() -> None:
    server = make_server(NEW)
    wire = Wire()
    sends = server.handle(wire.carry(mavlink.MAVLink_mission_set_current_message(1, 1, 3), GCS), GCS, 0.0)
    current = only(sends, "MISSION_CURRENT")
    # wire seq 3 is flown item 2; total counts home, as ArduSub's does
    assert (current.seq, current.total) == (3, len(NEW) + 1) and sends[0].to is None  # a status for all
    assert server.take_events() == [SetCurrent(2)]
    sends = server.handle(wire.carry(mavlink.MAVLink_mission_set_current_message(1, 1, 0), GCS), GCS, 0.05)
    assert only(sends, "MISSION_CURRENT").seq == 1  # home stands for the first item (ArduPilot)
    assert server.take_events() == [SetCurrent(0)]
    sends = server.handle(wire.carry(mavlink.MAVLink_mission_set_current_message(1, 1, 99), GCS), GCS, 0.1)
    text = wire.carry(only(sends, "STATUSTEXT"), VEHICLE)
    assert "99" in text.text and sends[0].to == GCS
    assert server.take_events() == [] and same_items(server.items, NEW)


def test_messages_for_another_vehicle_and_other_types_are_ignored() -> None:
    server = make_server()
    wire = Wire()
    elsewhere = wire.carry(mavlink.MAVLink_mission_count_message(7, 1, 3, 0), GCS)
    assert server.handle(elsewhere, GCS, 0.0) == [] and server.uploading_peer is None
    heartbeat = wire.carry(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), GCS)
    assert server.handle(heartbeat, GCS, 0.0) == []
    assert server.handle(item_msg(NEW[0]), GCS, 0.0) == []  # an item with no upload in progress


def test_invalid_initial_mission_is_dropped() -> None:
    server = make_server((wp(0, 3.0),))
    assert server.items == ()


# --- client side ---------------------------------------------------------------------------------


def test_uploader_gives_up_against_a_silent_vehicle() -> None:
    client = uploader(NEW)
    sent = client.start(0.0)
    assert [m.get_type() for m in sent] == ["MISSION_COUNT"]
    resends = 0
    while not client.done:
        deadline = client.next_deadline()
        assert deadline is not None
        out = client.poll(deadline)
        if client.done:
            assert [m.get_type() for m in out] == ["MISSION_ACK"]
            assert out[0].type == mavlink.MAV_MISSION_OPERATION_CANCELLED
        else:
            assert [m.get_type() for m in out] == ["MISSION_COUNT"]
            resends += 1
    assert resends == client.max_retries and client.result == mavlink.MAV_MISSION_OPERATION_CANCELLED


def test_uploader_reports_denied() -> None:
    server = make_server()
    server.handle(count_msg(2, peer=OTHER_GCS), OTHER_GCS, 0.0)
    client = uploader(NEW)
    for msg in client.start(0.0):
        for send in server.handle(Wire().carry(msg, GCS), GCS, 0.0):
            client.handle(Wire().carry(send.msg, VEHICLE), 0.0)
    assert client.done and client.result == mavlink.MAV_MISSION_DENIED


class MemoryConnection:
    """The part of a mavutil connection run_upload/run_download use, in memory, real framing."""

    def __init__(self, server: MissionServer) -> None:
        self.server = server
        self.target_system, self.target_component = VEHICLE
        self.source_system, self.source_component = GCS
        self.mav = mavlink.MAVLink(self, srcSystem=GCS[0], srcComponent=GCS[1])
        self._vehicle_rx = mavlink.MAVLink(None)
        self._vehicle_tx = mavlink.MAVLink(None, srcSystem=VEHICLE[0], srcComponent=VEHICLE[1])
        self._gcs_rx = mavlink.MAVLink(None)
        self._inbox: deque[object] = deque()

    def write(self, data: bytes) -> None:  # called by self.mav.send()
        for msg in self._vehicle_rx.parse_buffer(data) or []:
            for send in self.server.handle(msg, GCS, 0.0):
                self._inbox.extend(self._gcs_rx.parse_buffer(send.msg.pack(self._vehicle_tx)) or [])

    def recv_match(self, type: list[str], blocking: bool, timeout: float) -> object | None:
        while self._inbox:
            msg = self._inbox.popleft()
            if msg.get_type() in type:
                return msg
        return None


def test_run_upload_and_download_over_a_connection() -> None:
    server = make_server()
    conn = MemoryConnection(server)
    assert run_upload(conn, NEW, timeout_s=10.0) == mavlink.MAV_MISSION_ACCEPTED
    assert same_items(server.items, NEW)
    assert same_items(run_download(conn, timeout_s=10.0), NEW)
