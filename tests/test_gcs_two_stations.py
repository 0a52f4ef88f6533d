"""Two pymavlink ground stations on one running SITL service, over real UDP sockets.

One `autopilot sim --serve` on `udpin:127.0.0.1:P`; stations A (system 255) and B (254) both
talk to it. Broadcasts (HEARTBEAT, telemetry, accepted PARAM_VALUE) reach both; answers
(COMMAND_ACK, mission handshakes) reach only the station that asked. "Did not arrive" is
bounded by a fence: a PARAM_REQUEST_READ the other station sends after the answer arrived;
the vehicle handles messages in order, so anything misrouted would be in that station's
socket before the fence's reply.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.gcs.home import wire_mission
from autopilot.gcs.mission import item_to_int_msg
from autopilot.mission_runner import MissionItem
from tests.gcs_helpers import (
    VEHICLE_COMPONENT,
    VEHICLE_SYSTEM,
    SimService,
    Station,
    same_items,
    start_sim,
    texts_of,
    waypoint,
)

DEPTH_HOLD = 2
MANUAL = 19


@dataclass
class Two:
    sim: SimService
    a: Station
    b: Station


@pytest.fixture(scope="module")
def two(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Two]:
    sim = start_sim(tmp_path_factory.mktemp("two_stations"))
    a, b = Station(sim.port, 255), Station(sim.port, 254)
    try:
        a.connect()
        b.connect()
        a.wait_ready()
        yield Two(sim, a, b)
        assert sim.alive(), sim.output()
    finally:
        a.close()
        b.close()
        code = sim.stop()
    assert code == 0, sim.output()


def mission() -> list[MissionItem]:
    return [
        waypoint(0, 0.5, hold_s=2.0, yaw_deg=90.0),
        MissionItem(
            seq=1, frame=mav.MAV_FRAME_MISSION, command=mav.MAV_CMD_CONDITION_YAW, param1=180.0, param2=10.0
        ),
        waypoint(2, 1.25, hold_s=3.0),
    ]


def test_both_stations_get_heartbeat_and_telemetry(two: Two) -> None:
    for station in (two.a, two.b):
        # past what is queued: wait_ready's arm and disarm each sent a HEARTBEAT at once
        station.fence()
        hb = station.wait_for("HEARTBEAT")
        assert hb.type == mav.MAV_TYPE_SUBMARINE
        assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert hb.custom_mode == MANUAL
        assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        for kind in ("ATTITUDE", "VFR_HUD", "SYS_STATUS"):
            station.wait_for(kind)


def test_mission_uploaded_by_a_is_downloaded_by_b(two: Two) -> None:
    ack, _ = two.a.upload(mission())
    assert ack.type == mav.MAV_MISSION_ACCEPTED
    assert ack.target_system == two.a.system_id
    assert same_items(two.b.download(), mission())


def test_param_set_by_a_reaches_b(two: Two) -> None:
    old = two.b.param_read("PILOT_GAIN").param_value
    new = 0.75 if abs(old - 0.75) > 1e-3 else 0.625
    try:
        assert two.a.param_set("PILOT_GAIN", new).param_value == pytest.approx(new)
        seen = two.b.wait_for("PARAM_VALUE", lambda m: m.param_id == "PILOT_GAIN")
        assert seen.param_value == pytest.approx(new)
    finally:
        two.a.param_set("PILOT_GAIN", old)


def test_a_refused_param_set_is_answered_to_the_setter_only(two: Two) -> None:
    old = two.a.param_read("RAC_Z_GAMMA").param_value
    two.a.param_set_send("RAC_Z_GAMMA", math.nan)
    got = two.a.fence()
    assert [m.param_value for m in got if m.get_type() == "PARAM_VALUE" and m.param_id == "RAC_Z_GAMMA"] == [
        old
    ]
    assert not_link_health(texts_of(got)) == ["RAC_Z_GAMMA: nan is not a finite number"]
    seen = two.b.fence()
    assert [m for m in seen if m.get_type() == "PARAM_VALUE" and m.param_id == "RAC_Z_GAMMA"] == []
    assert not_link_health(texts_of(seen)) == []


def not_link_health(texts: list[str]) -> list[str]:
    """Without the firmware link's quality warnings ("Link: N % loss"), which go to every
    station: on a loaded machine the speed-5 SITL can drop samples in the middle of a test."""
    return [t for t in texts if not t.startswith("Link: ")]


def test_b_arms_and_a_sees_it_with_sigma_and_lambda(two: Two) -> None:
    ack, _ = two.b.set_mode(DEPTH_HOLD)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    ack, texts = two.b.arm()
    assert ack.result == mav.MAV_RESULT_ACCEPTED, texts
    try:
        hb = two.a.wait_for("HEARTBEAT", lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb.custom_mode == DEPTH_HOLD
        for station in (two.a, two.b):
            # RAC σ and Λ of the held axes, finite and Λ within its bounds
            for name in ("SIG_Z", "LAM_Z", "SIG_YAW", "LAM_YAW"):
                value = station.wait_for("NAMED_VALUE_FLOAT", lambda m, n=name: m.name == n).value
                assert math.isfinite(value)
                if name.startswith("LAM"):
                    assert value > 0.0
    finally:
        ack, _ = two.b.arm(False)
        assert ack.result == mav.MAV_RESULT_ACCEPTED
        two.a.wait_for("HEARTBEAT", lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        two.b.set_mode(MANUAL)


@pytest.mark.parametrize(
    ("sender", "other", "command", "result"),
    [
        pytest.param("a", "b", 31999, mav.MAV_RESULT_UNSUPPORTED, id="a-unknown-command"),
        pytest.param("b", "a", mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_RESULT_ACCEPTED, id="b-disarm"),
        pytest.param(
            "a", "b", mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mav.MAV_RESULT_ACCEPTED, id="a-capabilities"
        ),
    ],
)
def test_command_ack_goes_only_to_the_sender(
    two: Two, sender: str, other: str, command: int, result: int
) -> None:
    s: Station = getattr(two, sender)
    o: Station = getattr(two, other)
    params = (1.0,) if command == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES else ()
    ack, _ = s.command(command, *params)
    assert ack.result == result
    assert (ack.target_system, ack.target_component) == (s.system_id, s.component_id)
    leaked = [m for m in o.fence() if m.get_type() in ("COMMAND_ACK", "AUTOPILOT_VERSION")]
    assert leaked == []


def test_concurrent_upload_is_denied_and_the_first_completes(two: Two) -> None:
    first = mission()
    assert two.a.upload([waypoint(0, 2.0)])[0].type == mav.MAV_MISSION_ACCEPTED
    two.a.mission_count_send(len(first) + 1)  # home at seq 0, then the mission
    request = two.a.wait_for("MISSION_REQUEST_INT", lambda m: m.target_system == two.a.system_id)
    assert request.seq == 0
    # B starts its own upload while A's is running
    two.b.mission_count_send(1)
    denied = two.b.wait_for("MISSION_ACK", lambda m: m.target_system == two.b.system_id)
    assert denied.type == mav.MAV_MISSION_DENIED
    # A answers the request it already has (home), then the rest
    two.a.mav.send(item_to_int_msg(wire_mission(None, first)[0], VEHICLE_SYSTEM, VEHICLE_COMPONENT))
    ack, texts = two.a.upload(first, send_count=False)
    assert ack.type == mav.MAV_MISSION_ACCEPTED, texts
    assert same_items(two.b.download(), first)


def test_the_vehicle_keeps_running(two: Two) -> None:
    assert two.sim.alive()
    assert two.a.fence()[-1].param_value == 1.0  # SYSID_THISMAV
