"""Shared helpers for end-to-end ground-station tests: the SITL service as a subprocess and a
small pymavlink ground station that waits on messages (never on the clock).

``SimService`` runs ``autopilot sim --serve --speed 5 --gcs udpin:127.0.0.1:PORT`` (disarmed,
MANUAL, until SIGTERM); ``Station`` is one mavutil ground station on that port that sends its
GCS HEARTBEAT at 2 Hz whenever it waits, so the vehicle keeps it as a peer.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

os.environ["MAVLINK20"] = "1"  # before mavutil is imported: the vehicle speaks MAVLink 2

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from autopilot.gcs.home import from_wire, wire_mission
from autopilot.gcs.mission import item_from_msg, item_to_int_msg
from autopilot.mission_runner import MissionItem
from tests.helpers import Proc, free_udp_port

VEHICLE_SYSTEM = 1
VEHICLE_COMPONENT = mav.MAV_COMP_ID_AUTOPILOT1
TIMEOUT_S = 10.0
"""Upper bound on any single wait; a healthy run answers in well under a second."""
HEARTBEAT_PERIOD_S = 0.5
"""Twice per FS_GCS_TOUT's smallest value (1 s), so only a deliberate silence trips it."""

Msg = Any
Condition = Callable[[Msg], bool]


class SimService(Proc):
    """``autopilot sim --serve`` on ``udpin:127.0.0.1:port``; its output lines go to a queue."""

    def __init__(self, state_dir: Path, port: int, *extra: str) -> None:
        self.port = port
        super().__init__(
            [
                sys.executable,
                "-m",
                "autopilot.cli",
                "sim",
                "--serve",
                "--speed",
                "5",
                "--gcs",
                f"udpin:127.0.0.1:{port}",
                "--state-dir",
                str(state_dir),
                "--no-tlog",
                *extra,
            ]
        )
        self.proc = self.p

    def wait_for_line(self, text: str, timeout_s: float = 30.0) -> str:
        return self.wait_for(text, timeout_s)


def start_sim(state_dir: Path, port: int | None = None) -> SimService:
    sim = SimService(state_dir, port if port is not None else free_udp_port())
    sim.wait_for_line("serving leonard", 30.0)
    return sim


def _types(types: str | Iterable[str] | None) -> set[str] | None:
    if types is None:
        return None
    return {types} if isinstance(types, str) else set(types)


class Station:
    """One pymavlink ground station (``udpout`` to the vehicle's ``udpin`` port)."""

    def __init__(self, port: int, system_id: int, component_id: int = mav.MAV_COMP_ID_MISSIONPLANNER) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=system_id, source_component=component_id
        )
        self.mav = self.conn.mav
        self.heartbeats = True
        """False: stop sending GCS HEARTBEATs (to trigger the GCS failsafe)."""
        self._next_heartbeat_s = 0.0

    def close(self) -> None:
        self.conn.close()

    # -- receiving -------------------------------------------------------------------------

    def _heartbeat_if_due(self) -> None:
        now = time.monotonic()
        if self.heartbeats and now >= self._next_heartbeat_s:
            self.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._next_heartbeat_s = now + HEARTBEAT_PERIOD_S

    def recv(self, timeout_s: float) -> Msg | None:
        """The next message from the vehicle (heartbeats sent meanwhile), or None."""
        end = time.monotonic() + timeout_s
        while True:
            self._heartbeat_if_due()
            left = end - time.monotonic()
            if left <= 0:
                return None
            wait = min(left, 0.2)
            if self.heartbeats:
                wait = min(wait, max(self._next_heartbeat_s - time.monotonic(), 0.01))
            msg = self.conn.recv_match(blocking=True, timeout=wait)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if msg.get_srcSystem() != VEHICLE_SYSTEM:
                continue
            return msg

    def collect(
        self, types: str | Iterable[str] | None, cond: Condition | None = None, timeout_s: float = TIMEOUT_S
    ) -> list[Msg]:
        """Every message received until one of ``types`` satisfying ``cond`` (the last one)."""
        wanted = _types(types)
        got: list[Msg] = []
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = self.recv(end - time.monotonic())
            if msg is None:
                break
            got.append(msg)
            if (wanted is None or msg.get_type() in wanted) and (cond is None or cond(msg)):
                return got
        kinds = sorted({m.get_type() for m in got})
        texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
        raise AssertionError(
            f"station {self.system_id}: no {sorted(wanted or [])} matching within {timeout_s} s;"
            f" got {kinds}, STATUSTEXTs {texts}"
        )

    def wait_for(
        self, types: str | Iterable[str] | None, cond: Condition | None = None, timeout_s: float = TIMEOUT_S
    ) -> Msg:
        return self.collect(types, cond, timeout_s)[-1]

    def connect(self, timeout_s: float = 30.0) -> Msg:
        """Heartbeats until the vehicle's HEARTBEAT arrives (the vehicle learns us from ours)."""
        hb = self.wait_for("HEARTBEAT", timeout_s=timeout_s)
        self.conn.target_system, self.conn.target_component = VEHICLE_SYSTEM, VEHICLE_COMPONENT
        return hb

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        """Until the vehicle accepts an arm (then disarm): the SITL behind it may take seconds
        to start on a loaded machine, and the depth zero needs its first pressure samples."""
        end = time.monotonic() + timeout_s
        while True:
            ack, texts = self.arm()
            if ack.result == mav.MAV_RESULT_ACCEPTED:
                assert self.arm(False)[0].result == mav.MAV_RESULT_ACCEPTED
                return
            if time.monotonic() > end:
                raise AssertionError(f"vehicle not ready within {timeout_s} s: {texts}")
            self.wait_for("HEARTBEAT")  # try again a heartbeat later

    # -- commands --------------------------------------------------------------------------

    def command_long_send(self, command: int, *params: float, confirmation: int = 0) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.mav.command_long_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, command, confirmation, *p)

    def command(self, command: int, *params: float, timeout_s: float = TIMEOUT_S) -> tuple[Msg, list[str]]:
        """COMMAND_LONG, then its COMMAND_ACK and the STATUSTEXTs received before it."""
        self.command_long_send(command, *params)
        got = self.collect("COMMAND_ACK", lambda m: m.command == command, timeout_s)
        return got[-1], texts_of(got)

    def request(self, msg_id: int, kind: str) -> Msg:
        """MAV_CMD_REQUEST_MESSAGE: the message as the vehicle is now (it follows the ACK)."""
        ack, texts = self.command(mav.MAV_CMD_REQUEST_MESSAGE, float(msg_id))
        assert ack.result == mav.MAV_RESULT_ACCEPTED, texts
        return self.wait_for(kind)

    def set_interval(self, msg_id: int, interval_us: float) -> None:
        ack, texts = self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), interval_us)
        assert ack.result == mav.MAV_RESULT_ACCEPTED, texts

    def set_mode(self, custom_mode: int) -> tuple[Msg, list[str]]:
        return self.command(
            mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, float(custom_mode)
        )

    def arm(self, arm: bool = True) -> tuple[Msg, list[str]]:
        return self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)

    # -- parameters ------------------------------------------------------------------------

    def param_set_send(self, name: str, value: float) -> None:
        self.mav.param_set_send(
            VEHICLE_SYSTEM, VEHICLE_COMPONENT, name.encode("ascii"), value, mav.MAV_PARAM_TYPE_REAL32
        )

    def param_set(self, name: str, value: float) -> Msg:
        """PARAM_SET and the PARAM_VALUE for ``name`` that answers it."""
        self.param_set_send(name, value)
        return self.wait_for("PARAM_VALUE", lambda m: m.param_id == name)

    def param_read(self, name: str) -> Msg:
        self.mav.param_request_read_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, name.encode("ascii"), -1)
        return self.wait_for("PARAM_VALUE", lambda m: m.param_id == name)

    def fence(self, name: str = "SYSID_THISMAV") -> list[Msg]:
        """Everything up to the answer to a fresh PARAM_REQUEST_READ: the vehicle handles a
        station's messages in order, so anything it sent us before that answer is in here."""
        self.mav.param_request_read_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, name.encode("ascii"), -1)
        return self.collect("PARAM_VALUE", lambda m: m.param_id == name)

    # -- missions --------------------------------------------------------------------------

    def mission_count_send(self, count: int) -> None:
        self.mav.mission_count_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, count, mav.MAV_MISSION_TYPE_MISSION)

    def upload_msgs(
        self, msgs: Sequence[Msg], timeout_s: float = TIMEOUT_S, *, send_count: bool = True
    ) -> tuple[Msg, list[str]]:
        """MISSION_COUNT (unless already sent), the given MISSION_ITEM_INTs on request, until the
        MISSION_ACK; returns the ACK and the STATUSTEXTs seen meanwhile and right after it."""
        if send_count:
            self.mission_count_send(len(msgs))
        seen: list[Msg] = []
        end = time.monotonic() + timeout_s
        while True:
            got = self.collect(
                ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
                lambda m: getattr(m, "target_system", 0) in (0, self.system_id),
                max(end - time.monotonic(), 0.01),
            )
            seen += got
            last = got[-1]
            if last.get_type() == "MISSION_ACK":
                # the reason (a STATUSTEXT) follows the ACK: read up to a fence to have it
                return last, texts_of(seen + self.fence())
            if 0 <= last.seq < len(msgs):
                self.mav.send(msgs[last.seq])

    def upload(
        self, items: Sequence[MissionItem], timeout_s: float = TIMEOUT_S, *, send_count: bool = True
    ) -> tuple[Msg, list[str]]:
        """Flown items (seq 0..n-1), sent as a GCS for ArduPilot sends them: a blank home at
        seq 0, then the items at 1..n (``upload_msgs`` sends its messages as they are)."""
        wire = wire_mission(None, items) if items else ()
        msgs = [item_to_int_msg(i, VEHICLE_SYSTEM, VEHICLE_COMPONENT) for i in wire]
        return self.upload_msgs(msgs, timeout_s, send_count=send_count)

    def clear_mission(self) -> Msg:
        self.mav.mission_clear_all_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, mav.MAV_MISSION_TYPE_MISSION)
        return self.wait_for("MISSION_ACK", lambda m: m.target_system == self.system_id)

    def download(self, timeout_s: float = TIMEOUT_S) -> list[MissionItem]:
        """The flown items (home, seq 0, left out; see ``download_wire``)."""
        return [from_wire(i) for i in self.download_wire(timeout_s)[1:]]

    def download_wire(self, timeout_s: float = TIMEOUT_S) -> list[MissionItem]:
        """Every item as the vehicle numbers it: home at seq 0, then the mission."""
        self.mav.mission_request_list_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, mav.MAV_MISSION_TYPE_MISSION)
        count = self.wait_for("MISSION_COUNT", timeout_s=timeout_s).count
        items: list[MissionItem] = []
        for seq in range(count):
            self.mav.mission_request_int_send(
                VEHICLE_SYSTEM, VEHICLE_COMPONENT, seq, mav.MAV_MISSION_TYPE_MISSION
            )
            items.append(item_from_msg(self.wait_for("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s)))
        self.mav.mission_ack_send(
            VEHICLE_SYSTEM, VEHICLE_COMPONENT, mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_MISSION
        )
        return items


def texts_of(msgs: Iterable[Msg]) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def waypoint(seq: int, depth_m: float, *, hold_s: float = 1.0, yaw_deg: float = math.nan) -> MissionItem:
    """NAV_WAYPOINT at x = y = 0 in LOCAL_NED (z = depth)."""
    return MissionItem(
        seq=seq,
        frame=mav.MAV_FRAME_LOCAL_NED,
        command=mav.MAV_CMD_NAV_WAYPOINT,
        param1=hold_s,
        param4=yaw_deg,
        z=depth_m,
    )


def servo_pwm(msg: Msg, count: int = 6) -> list[int]:
    return [int(getattr(msg, f"servo{i}_raw")) for i in range(1, count + 1)]


_ITEM_FIELDS = (
    "seq",
    "frame",
    "command",
    "autocontinue",
    "x",
    "y",
    "z",
    "param1",
    "param2",
    "param3",
    "param4",
)


def same_items(a: Sequence[MissionItem], b: Sequence[MissionItem]) -> bool:
    """Field-for-field equality as MISSION_ITEM_INT carries them (float32), NaN equal to NaN."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        for f in _ITEM_FIELDS:
            u, v = np.float32(getattr(x, f)), np.float32(getattr(y, f))
            if not (u == v or (np.isnan(u) and np.isnan(v))):
                return False
    return True


@contextlib.contextmanager
def ready_vehicle(state_dir: Path) -> Iterator[tuple[SimService, Station]]:
    """`sim --serve` with one station connected and the vehicle ready; on exit the service must
    still be alive and then stop cleanly (exit 0)."""
    sim = start_sim(state_dir)
    st = Station(sim.port, 255)
    try:
        st.connect()
        st.wait_ready()
        yield sim, st
        assert sim.alive(), sim.output()
    finally:
        st.close()
        code = sim.stop()
    assert code == 0, sim.output()


def watch_mission(listener: Any, timeout_s: float = 120.0) -> tuple[list[int], float | None, float | None]:
    """Follow a flying mission on a pymavlink listener until 2 s after "Mission complete":
    the MISSION_ITEM_REACHED seqs in order, the last depth (LOCAL_POSITION_NED z) and when the
    mission completed (monotonic s; None if it did not within ``timeout_s``)."""
    reached: list[int] = []
    depth_m = done_at = None
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        m = listener.recv_match(
            type=["MISSION_ITEM_REACHED", "LOCAL_POSITION_NED", "STATUSTEXT"], blocking=True, timeout=1
        )
        if m is None:
            continue
        if m.get_type() == "MISSION_ITEM_REACHED" and (not reached or reached[-1] != m.seq):
            reached.append(m.seq)
        elif m.get_type() == "LOCAL_POSITION_NED":
            depth_m = m.z
        elif m.get_type() == "STATUSTEXT" and "Mission complete" in m.text:
            done_at = time.monotonic()
        if done_at is not None and time.monotonic() - done_at > 2.0:
            break
    return reached, depth_m, done_at
