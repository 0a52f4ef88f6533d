"""Ground-station identity and rate limits, sans-IO: GcsGate alone, then inside GroundStation
(the allow-list, the GCS failsafe's heartbeat, mission saves that fail)."""

from __future__ import annotations

import errno
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.config import load_vehicle
from autopilot.gcs.base import Peer
from autopilot.gcs.guard import UNSIGNED_WARNING, GcsGuard
from autopilot.gcs.identity import WRITES, GcsGate, RateLimit
from autopilot.gcs.params import ParamStore, build_param_table
from autopilot.gcs.security import GcsSecurity, exposed_links
from autopilot.gcs.statefiles import StateReport
from autopilot.groundstation import GroundStation
from autopilot.mission_runner import MissionItem
from autopilot.vehicle import Vehicle

OWNER: Peer = (255, 190)
STRANGER: Peer = (200, 190)
VEHICLE = load_vehicle("leonard")


def hb() -> Any:
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def arm() -> Any:
    return mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)


def kinds(sends: list[Any]) -> list[str]:
    return [s.msg.get_type() for s in sends]


@pytest.mark.parametrize(
    ("msg", "answer"),
    [
        (arm(), mav.MAV_RESULT_DENIED),
        (mav.MAVLink_set_mode_message(1, 1, 2), mav.MAV_RESULT_DENIED),
        (mav.MAVLink_mission_clear_all_message(1, 1, 0), mav.MAV_MISSION_DENIED),
        (mav.MAVLink_mission_count_message(1, 1, 3, 0), mav.MAV_MISSION_DENIED),
        (mav.MAVLink_param_set_message(1, 1, b"FS_GCS_ENABLE", 0, 9), None),
    ],
    ids=["command", "set-mode", "mission-clear", "mission-upload", "param-set"],
)
def test_a_write_from_a_sysid_off_the_list_is_refused_with_its_protocols_answer(
    msg: Any, answer: int | None
) -> None:
    gate = GcsGate(allowed_sysids=frozenset({255}))
    assert gate.admit(msg, OWNER, False, 0.0) == (True, [])
    ok, out = gate.admit(msg, STRANGER, False, 0.0)
    assert not ok and out and all(s.to == STRANGER for s in out)
    assert out[0].msg.get_type() == "STATUSTEXT" and b"sysid 200 not allowed" in out[0].msg.text.encode()
    if answer is not None:
        ack = out[-1].msg
        assert (ack.result if ack.get_type() == "COMMAND_ACK" else ack.type) == answer
        assert (ack.target_system, ack.target_component) == STRANGER
    assert gate.refused[msg.get_type()] == 1


def test_reads_are_open_and_streams_are_told_once_per_period() -> None:
    gate = GcsGate(allowed_sysids=frozenset({255}))
    for read in (
        mav.MAVLink_param_request_read_message(1, 1, b"X", -1),
        mav.MAVLink_mission_request_int_message(1, 1, 0, 0),
        hb(),
    ):
        assert gate.admit(read, STRANGER, False, 0.0) == (True, [])
    sticks = mav.MAVLink_manual_control_message(1, 0, 0, 500, 0, 0)
    told = [gate.admit(sticks, STRANGER, False, t / 10)[1] for t in range(100)]  # 10 Hz for 10 s
    assert sum(len(t) for t in told) == 2  # one STATUSTEXT every 5 s, not 100
    assert gate.refused["MANUAL_CONTROL"] == 100
    rc = mav.MAVLink_rc_channels_override_message(1, 1, 1500, 1500, 1900, 1500, 1900, 1500, 0, 0)
    told = [gate.admit(rc, STRANGER, False, 20.0 + t / 10)[1] for t in range(100)]
    assert sum(len(t) for t in told) == 2 and gate.refused["RC_CHANNELS_OVERRIDE"] == 100


def test_with_signing_only_authenticated_writes_and_heartbeats_count() -> None:
    gate = GcsGate(signing=True)
    assert not gate.admit(arm(), OWNER, False, 0.0)[0]
    assert gate.admit(arm(), OWNER, True, 0.0)[0]
    assert not gate.keeps_gcs_alive(hb(), OWNER, False)
    assert gate.keeps_gcs_alive(hb(), OWNER, True)
    onboard = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_ONBOARD_CONTROLLER, 0, 0, 0, 0, 3)
    assert not gate.keeps_gcs_alive(onboard, OWNER, True)
    listed = GcsGate(signing=True, allowed_sysids=frozenset({255}))
    assert not listed.keeps_gcs_alive(hb(), STRANGER, True)


def test_rate_limits_answer_within_the_limit_and_count_beyond() -> None:
    gate = GcsGate(rate_limits={"PARAM_REQUEST_LIST": RateLimit(burst=3, per_s=0.5)})
    req = mav.MAVLink_param_request_list_message(1, 1)
    results = [gate.admit(req, OWNER, False, 0.0)[0] for _ in range(10)]
    assert results == [True] * 3 + [False] * 7 and gate.rate_limited["PARAM_REQUEST_LIST"] == 7
    assert gate.admit(req, STRANGER, False, 0.0)[0]  # per peer: another station is not starved
    assert gate.admit(req, OWNER, False, 2.0)[0]  # refilled at 0.5/s
    assert not gate.admit(req, OWNER, False, 2.0)[0]


def test_a_param_set_flood_is_cut_to_the_burst_and_rate() -> None:
    gate = GcsGate()
    msg = mav.MAVLink_param_set_message(1, 1, b"RAC_Z_GAMMA", 400, 9)
    taken = sum(gate.admit(msg, OWNER, False, i / 5000)[0] for i in range(5000))  # 5,000/s for 1 s
    assert 100 <= taken <= 100 + 50 + 1


def test_every_write_kind_is_a_known_message() -> None:
    names = {m.msgname for m in mav.mavlink_map.values()}
    assert WRITES <= names


def test_the_unsigned_warning_goes_once_to_each_gcs_on_exposed_links(tmp_path: Path) -> None:
    assert exposed_links(["udpin:0.0.0.0:14550", "udpout:127.0.0.1:14550", "tcpin:localhost:5760"]) == [
        "udpin:0.0.0.0:14550"
    ]
    assert exposed_links(["serial:/dev/ttyUSB0:57600"]) == ["serial:/dev/ttyUSB0:57600"]
    guard = GcsGuard(
        GcsSecurity(),
        tmp_path,
        StateReport(),
        links=["udpin:0.0.0.0:14550"],
        system_id=1,
        component_id=1,
        warn_unsigned=True,
    )
    gate = guard.gate
    assert gate.warning == UNSIGNED_WARNING
    first = gate.greet(hb(), OWNER)
    assert kinds(first) == ["STATUSTEXT"] and first[0].to == OWNER
    assert gate.greet(hb(), OWNER) == [] and len(gate.greet(hb(), STRANGER)) == 1
    loopback = GcsGuard(
        GcsSecurity(),
        tmp_path,
        StateReport(),
        links=["udpin:127.0.0.1:14550"],
        system_id=1,
        component_id=1,
        warn_unsigned=True,
    )
    assert loopback.gate.warning is None


# --------------------------------------------------------------------------- in GroundStation


def ground(tmp_path: Path | None, gate: GcsGate | None = None) -> GroundStation:
    v = Vehicle(VEHICLE)
    store = ParamStore(build_param_table(VEHICLE.autopilot, VEHICLE.thrusters), None)
    path = None if tmp_path is None else tmp_path / "mission.json"
    return GroundStation(v, store, mission_path=path, gate=gate)


def test_stranger_heartbeats_do_not_arm_the_gcs_failsafe_clock() -> None:
    gs = ground(None, GcsGate(allowed_sysids=frozenset({255})))
    gs.handle(hb(), STRANGER, 1.0)
    assert gs.gcs_last_s is None
    gs.handle(hb(), OWNER, 2.0)
    gs.handle(hb(), STRANGER, 9.0)
    assert gs.gcs_last_s == 2.0


def test_a_stranger_cannot_change_a_parameter() -> None:
    gs = ground(None, GcsGate(allowed_sysids=frozenset({255})))
    before = gs.store.get("FS_GCS_ENABLE")
    out = gs.handle(mav.MAVLink_param_set_message(1, 1, b"FS_GCS_ENABLE", 0, 9), STRANGER, 0.0)
    assert kinds(out) == ["STATUSTEXT"] and gs.store.get("FS_GCS_ENABLE") == before


def _upload(gs: GroundStation, items: list[MissionItem], peer: Peer = OWNER) -> Any:
    from autopilot.gcs.mission import item_to_int_msg

    out = gs.handle(mav.MAVLink_mission_count_message(1, 1, len(items), 0), peer, 0.0)
    for item in items:
        out = gs.handle(item_to_int_msg(item, 1, 1), peer, 0.0)
    return next(s.msg for s in out if s.msg.get_type() == "MISSION_ACK"), [
        s.msg.text for s in out if s.msg.get_type() == "STATUSTEXT"
    ]


def _wp(seq: int, z: float) -> MissionItem:
    return MissionItem(
        seq=seq, frame=mav.MAV_FRAME_LOCAL_NED, command=mav.MAV_CMD_NAV_WAYPOINT, param1=1.0, z=z
    )


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EROFS], ids=["full-disk", "read-only"])
def test_a_mission_that_cannot_be_saved_is_an_error_and_the_saved_one_stays(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, err: int
) -> None:
    gs = ground(tmp_path)
    saved = [_wp(0, 0.1), _wp(1, 0.2)]
    ack, _ = _upload(gs, saved)
    assert ack.type == mav.MAV_MISSION_ACCEPTED
    flown = [i.z for i in gs.vehicle.mission]
    assert flown[-1] == pytest.approx(0.2)
    import autopilot.gcs.mission as mission_mod

    def failing_write(path: Path, text: str) -> None:
        raise OSError(err, __import__("os").strerror(err))

    monkeypatch.setattr(mission_mod, "atomic_write_text", failing_write)
    ack, texts = _upload(gs, [_wp(0, 0.3), _wp(1, 0.4), _wp(2, 0.5)])
    assert ack.type == mav.MAV_MISSION_ERROR
    assert any("not saved" in t for t in texts), texts
    assert [i.z for i in gs.vehicle.mission] == flown  # the last saved mission stays
    out = gs.handle(mav.MAVLink_mission_clear_all_message(1, 1, 0), OWNER, 0.0)
    assert [s.msg.type for s in out if s.msg.get_type() == "MISSION_ACK"] == [mav.MAV_MISSION_ERROR]
    assert [i.z for i in gs.vehicle.mission] == flown
    monkeypatch.undo()
    assert mission_mod.load_mission(tmp_path / "mission.json")[-1].z == pytest.approx(0.2)
