"""The MAVLink parameter protocol, in memory: real MAVLink 2 framing, no sockets."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common

from autopilot.config import load_vehicle
from autopilot.gcs.base import Send
from autopilot.gcs.param_protocol import MAX_BURST, ParamServer
from autopilot.gcs.params import ParamStore, atomic_write_bytes, build_param_table

VEHICLE = load_vehicle(Path(__file__).parent / "data" / "leonard_fixed_gains.yaml")
"""Round gains, frozen: the shipped vehicle file is retuned by `autopilot tune`."""
SPECS = build_param_table(VEHICLE.autopilot, VEHICLE.thrusters)
SYS, COMP = 1, 1
GCS: tuple[int, int] = (255, 190)
QGC: tuple[int, int] = (255, 0)
RATE_HZ = 200.0
PERIOD_S = 1.0 / RATE_HZ


class Wire:
    """Packs a message with one side's codec and parses it with the other's, as on a link."""

    def __init__(self) -> None:
        self.vehicle = common.MAVLink(None, srcSystem=SYS, srcComponent=COMP)
        self.vehicle.robust_parsing = True
        self.gcs = {p: common.MAVLink(None, srcSystem=p[0], srcComponent=p[1]) for p in (GCS, QGC)}
        for m in self.gcs.values():
            m.robust_parsing = True

    def to_vehicle(self, msg: object, peer: tuple[int, int] = GCS) -> object:
        (decoded,) = self.vehicle.parse_buffer(msg.pack(self.gcs[peer]))  # type: ignore[attr-defined]
        return decoded

    def to_gcs(self, send: Send, peer: tuple[int, int] = GCS) -> object:
        (decoded,) = self.gcs[peer].parse_buffer(send.msg.pack(self.vehicle))
        return decoded


@pytest.fixture
def wire() -> Wire:
    return Wire()


@pytest.fixture
def store(tmp_path: Path) -> ParamStore:
    return ParamStore(SPECS, tmp_path / "params.json")


@pytest.fixture
def server(store: ParamStore) -> ParamServer:
    return ParamServer(store, system_id=SYS, component_id=COMP, stream_rate_hz=RATE_HZ)


def kinds(sends: list[Send]) -> list[str]:
    return [s.msg.get_type() for s in sends]


def request_list(tc: int = COMP) -> object:
    return common.MAVLink_param_request_list_message(SYS, tc)


def param_set(name: str, value: float, ptype: int = common.MAV_PARAM_TYPE_REAL32, tc: int = COMP) -> object:
    return common.MAVLink_param_set_message(SYS, tc, name.encode(), value, ptype)


def read_name(name: str) -> object:
    return common.MAVLink_param_request_read_message(SYS, COMP, name.encode(), -1)


def read_index(index: int) -> object:
    return common.MAVLink_param_request_read_message(SYS, COMP, b"", index)


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def drain(server: ParamServer, now_s: float, first: list[Send]) -> tuple[list[Send], float]:
    """Poll at each deadline until the lists finish; (all sends, time of the last)."""
    out = list(first)
    for _ in range(10_000):
        deadline = server.next_deadline()
        if deadline is None:
            return out, now_s
        assert deadline >= now_s
        now_s = deadline
        out += server.poll(now_s)
    raise AssertionError("list never finished")


# --------------------------------------------------------------------------- list


def test_full_list_is_complete_and_paced(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    t0 = 100.0
    first = server.handle(wire.to_vehicle(request_list()), GCS, t0)
    assert len(first) == 1  # the first value goes at once, the rest are paced
    assert server.poll(t0) == []
    assert server.next_deadline() == pytest.approx(t0 + PERIOD_S)
    sends, t_end = drain(server, t0, first)

    n = len(store)
    assert len(sends) == n
    assert all(s.to == GCS for s in sends)
    msgs = [wire.to_gcs(s) for s in sends]
    assert [m.param_index for m in msgs] == list(range(n))
    assert {m.param_count for m in msgs} == {n}
    assert {m.param_type for m in msgs} == {common.MAV_PARAM_TYPE_REAL32}
    names = [m.param_id for m in msgs]
    assert names == store.names()
    assert len(set(names)) == n and max(map(len, names)) <= 16
    for m in msgs:
        assert m.param_value == f32(store.get(m.param_id))
    # Paced: n messages take (n − 1) periods, never a burst.
    assert t_end - t0 == pytest.approx((n - 1) * PERIOD_S)
    assert server.next_deadline() is None


def test_a_late_poll_never_bursts_more_than_max_burst(server: ParamServer, wire: Wire) -> None:
    server.handle(wire.to_vehicle(request_list()), GCS, 0.0)
    late = server.poll(10.0)  # the loop stalled for 10 s
    assert 1 <= len(late) <= MAX_BURST
    assert server.poll(10.0) == []
    # The backlog is dropped: from here on one value per period again.
    deadline = server.next_deadline()
    assert deadline is not None and deadline <= 10.0 + PERIOD_S + 1e-9
    assert len(server.poll(deadline)) == 1
    assert server.next_deadline() == pytest.approx(deadline + PERIOD_S)


def test_two_ground_stations_list_at_once(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    first = server.handle(wire.to_vehicle(request_list(), GCS), GCS, 0.0)
    first += server.handle(wire.to_vehicle(request_list(tc=0), QGC), QGC, 0.0)
    sends, _ = drain(server, 0.0, first)
    n = len(store)
    for peer in (GCS, QGC):
        mine = [wire.to_gcs(s, peer) for s in sends if s.to == peer]
        assert [m.param_index for m in mine] == list(range(n))
    assert len(sends) == 2 * n
    # Served in turn rather than one after the other.
    assert {s.to for s in sends[: 2 * MAX_BURST]} == {GCS, QGC}


def test_a_repeated_list_request_restarts(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    first = server.handle(wire.to_vehicle(request_list()), GCS, 0.0)
    first += server.poll(PERIOD_S) + server.poll(2 * PERIOD_S)
    restart = server.handle(wire.to_vehicle(request_list()), GCS, 3 * PERIOD_S)
    sends, _ = drain(server, 3 * PERIOD_S, restart)
    assert [wire.to_gcs(s).param_index for s in sends] == list(range(len(store)))


def test_idle_server_has_no_deadline(server: ParamServer) -> None:
    assert server.next_deadline() is None
    assert server.poll(5.0) == []


# --------------------------------------------------------------------------- read


def test_read_by_name(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    out = server.handle(wire.to_vehicle(read_name("RAC_YAW_LMIN")), GCS, 0.0)
    assert kinds(out) == ["PARAM_VALUE"] and out[0].to == GCS
    m = wire.to_gcs(out[0])
    assert m.param_id == "RAC_YAW_LMIN"
    assert m.param_value == 8.0
    assert m.param_index == store.index_of("RAC_YAW_LMIN")
    assert m.param_count == len(store)


def test_read_a_sixteen_character_name(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    long_names = [n for n in store.names() if len(n) == 15]
    assert long_names  # RAC_PITCH_G_FLR and friends
    m = wire.to_gcs(server.handle(wire.to_vehicle(read_name(long_names[0])), GCS, 0.0)[0])
    assert m.param_id == long_names[0]


def test_read_by_index(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    i = store.index_of("SYSID_THISMAV")
    out = server.handle(wire.to_vehicle(read_index(i)), GCS, 0.0)
    m = wire.to_gcs(out[0])
    assert (m.param_id, m.param_index, m.param_value) == ("SYSID_THISMAV", i, 1.0)


@pytest.mark.parametrize(
    ("msg", "text"),
    [
        (read_name("NOT_A_PARAM"), "unknown parameter NOT_A_PARAM"),
        (common.MAVLink_param_request_read_message(SYS, COMP, b"", 9999), "unknown parameter index 9999"),
    ],
)
def test_unknown_read_gives_a_warning_only(server: ParamServer, wire: Wire, msg: object, text: str) -> None:
    out = server.handle(wire.to_vehicle(msg), GCS, 0.0)
    assert kinds(out) == ["STATUSTEXT"] and out[0].to == GCS
    st = wire.to_gcs(out[0])
    assert st.severity == common.MAV_SEVERITY_WARNING and st.text == text


def test_messages_for_others_are_ignored(server: ParamServer, wire: Wire) -> None:
    assert server.handle(common.MAVLink_param_request_list_message(2, COMP), GCS, 0.0) == []
    assert server.handle(common.MAVLink_param_request_list_message(SYS, 42), GCS, 0.0) == []
    assert server.handle(common.MAVLink_param_set_message(2, 0, b"RAC_Z_GAMMA", 1.0, 9), GCS, 0.0) == []
    assert server.handle(common.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), GCS, 0.0) == []
    assert server.next_deadline() is None


# --------------------------------------------------------------------------- set


def test_set_accepted_is_echoed_to_everyone(
    tmp_path: Path, server: ParamServer, store: ParamStore, wire: Wire
) -> None:
    msg = wire.to_vehicle(
        common.MAVLink_param_set_message(1, 1, b"RAC_Z_GAMMA", 300.0, common.MAV_PARAM_TYPE_REAL32)
    )
    out = server.handle(msg, GCS, 0.0)
    assert kinds(out) == ["PARAM_VALUE"]
    assert out[0].to is None
    m = wire.to_gcs(out[0])
    assert (m.param_id, m.param_value, m.param_index) == ("RAC_Z_GAMMA", 300.0, store.index_of("RAC_Z_GAMMA"))
    assert store.get("RAC_Z_GAMMA") == 300.0
    assert store.take_changes() == [("RAC_Z_GAMMA", 300.0)]
    assert ParamStore(SPECS, tmp_path / "params.json").get("RAC_Z_GAMMA") == 300.0


def test_set_a_baseline_gain(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    m = wire.to_gcs(server.handle(wire.to_vehicle(read_name("SMC_Z_K")), GCS, 0.0)[0])
    assert (m.param_id, m.param_value) == ("SMC_Z_K", VEHICLE.autopilot.smc["z"].K)
    out = server.handle(wire.to_vehicle(param_set("ADS_Z_VEL_P", 4.0)), GCS, 0.0)
    assert kinds(out) == ["PARAM_VALUE"]
    assert (wire.to_gcs(out[0]).param_id, wire.to_gcs(out[0]).param_value) == ("ADS_Z_VEL_P", 4.0)
    assert store.gains("ardusub", "z").vel_p == 4.0
    assert store.take_changes() == [("ADS_Z_VEL_P", 4.0)]


def test_set_broadcast_component_is_accepted(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    out = server.handle(wire.to_vehicle(param_set("PID_Z_KP", 250.0, tc=0), QGC), QGC, 0.0)
    assert kinds(out) == ["PARAM_VALUE"] and store.get("PID_Z_KP") == 250.0


def test_float_values_go_through_float32(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    out = server.handle(wire.to_vehicle(param_set("RAC_Z_MU", 0.02)), GCS, 0.0)
    assert store.get("RAC_Z_MU") == f32(0.02)
    assert wire.to_gcs(out[0]).param_value == f32(0.02)


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("RAC_Z_GAMMA", math.nan, "RAC_Z_GAMMA: nan is not a finite number"),
        ("RAC_Z_GAMMA", math.inf, "RAC_Z_GAMMA: inf is not a finite number"),
        ("RAC_Z_GAMMA", 1e9, "RAC_Z_GAMMA: 1e+09 above max 1e+06"),
        ("RAC_Z_SIG0", -1.0, "RAC_Z_SIG0: -1 below min 0.01"),
        ("SYSID_THISMAV", 3.5, "SYSID_THISMAV: 3.5 is not a whole number"),
        ("RAC_Z_LMIN", 301.0, "RAC_Z_LMIN: 301 above RAC_Z_LMAX 300"),
        ("MOT_PWM_MAX", 1500.0, "MOT_PWM_MAX: 1500 below min 1550"),
        ("MOT_4_DIRECTION", 0.0, "MOT_4_DIRECTION: 0 not one of 1, -1"),
    ],
)
def test_set_refused_echoes_the_old_value_and_the_reason(
    tmp_path: Path, server: ParamServer, store: ParamStore, wire: Wire, name: str, value: float, reason: str
) -> None:
    before = store.values()
    out = server.handle(wire.to_vehicle(param_set(name, value)), GCS, 0.0)
    assert kinds(out) == ["PARAM_VALUE", "STATUSTEXT"]
    assert all(s.to == GCS for s in out)
    pv, st = (wire.to_gcs(s) for s in out)
    assert pv.param_id == name and pv.param_value == f32(before[name])
    assert st.severity == common.MAV_SEVERITY_WARNING and st.text == reason
    assert store.values() == before
    assert store.take_changes() == []
    assert not (tmp_path / "params.json").exists()


def test_set_unknown_gives_a_warning_only(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    before = store.values()
    out = server.handle(wire.to_vehicle(param_set("RAC_Q_GAMMA", 1.0)), GCS, 0.0)
    assert kinds(out) == ["STATUSTEXT"] and out[0].to == GCS
    assert wire.to_gcs(out[0]).text == "unknown parameter RAC_Q_GAMMA"
    assert store.values() == before


def test_int32_tagged_plain_float_is_accepted(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    # MAVProxy (and QGC with C-cast encoding) send the integer as a float, whatever the tag.
    out = server.handle(
        wire.to_vehicle(param_set("MOT_2_DIRECTION", -1.0, common.MAV_PARAM_TYPE_INT32)), GCS, 0.0
    )
    assert kinds(out) == ["PARAM_VALUE"]
    m = wire.to_gcs(out[0])
    assert m.param_value == -1.0 and m.param_type == common.MAV_PARAM_TYPE_REAL32
    assert store.motor_directions()[1] == -1


@pytest.mark.parametrize(("name", "integer"), [("SYSID_THISMAV", 7), ("CTRL_TYPE", 2), ("MOT_PWM_MIN", 1200)])
def test_int32_bytewise_encoding_is_refused(
    server: ParamServer, store: ParamStore, wire: Wire, name: str, integer: int
) -> None:
    # PX4-style byte-wise cast: the int32's bytes in the float field read as a tiny fraction.
    bytewise = struct.unpack("<f", struct.pack("<i", integer))[0]
    assert 0 < bytewise < 1e-30
    before = store.get(name)
    out = server.handle(wire.to_vehicle(param_set(name, bytewise, common.MAV_PARAM_TYPE_INT32)), GCS, 0.0)
    assert kinds(out) == ["PARAM_VALUE", "STATUSTEXT"]
    assert wire.to_gcs(out[0]).param_value == before
    assert store.get(name) == before


def test_reboot_required_parameter_says_so(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    out = server.handle(wire.to_vehicle(param_set("SYSID_THISMAV", 7.0)), GCS, 0.0)
    assert kinds(out) == ["PARAM_VALUE", "STATUSTEXT"]
    assert out[0].to is None and wire.to_gcs(out[0]).param_value == 7.0
    st = wire.to_gcs(out[1])
    assert st.severity == common.MAV_SEVERITY_INFO and "restart" in st.text
    assert store.get("SYSID_THISMAV") == 7.0


def test_save_failure_is_reported_but_the_value_applies(tmp_path: Path, wire: Wire) -> None:
    def failing(fd: int, data: bytes) -> int:
        raise OSError(5, "Input/output error")

    store = ParamStore(
        SPECS, tmp_path / "params.json", writer=lambda p, d: atomic_write_bytes(p, d, write=failing)
    )
    server = ParamServer(store, system_id=SYS, component_id=COMP)
    out = server.handle(wire.to_vehicle(param_set("RAC_Z_GAMMA", 30.0)), GCS, 0.0)
    assert kinds(out) == ["PARAM_VALUE", "STATUSTEXT"]
    assert out[0].to is None and wire.to_gcs(out[0]).param_value == 30.0
    assert "not saved" in wire.to_gcs(out[1]).text
    assert store.get("RAC_Z_GAMMA") == 30.0
    assert not (tmp_path / "params.json").exists()


def test_set_during_a_list_is_answered_at_once(server: ParamServer, store: ParamStore, wire: Wire) -> None:
    first = server.handle(wire.to_vehicle(request_list()), GCS, 0.0)
    out = server.handle(wire.to_vehicle(param_set("RAC_Z_GAMMA", 30.0)), GCS, 0.0)
    assert kinds(out) == ["PARAM_VALUE"]
    sends, _ = drain(server, 0.0, first)
    listed = {m.param_id: m.param_value for m in (wire.to_gcs(s) for s in sends)}
    assert len(listed) == len(store) and listed["RAC_Z_GAMMA"] == 30.0


def test_bad_rate_is_refused(store: ParamStore) -> None:
    with pytest.raises(ValueError):
        ParamServer(store, system_id=SYS, component_id=COMP, stream_rate_hz=0.0)
