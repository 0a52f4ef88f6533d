"""Ground-station side of the mission protocol: sans-IO uploader/downloader plus blocking helpers.

:class:`MissionUploader` and :class:`MissionDownloader` are fed the vehicle's messages and
``now_s`` and return the messages to send to the vehicle; ``done`` and ``result`` (a
MAV_MISSION_RESULT) tell how it ended. :func:`run_upload` / :func:`run_download` drive them over a
pymavlink ``mavutil`` connection for ``autopilot mission upload|download``.

Numbering is ArduPilot's, as the vehicle announces ArduPilot (``autopilot.gcs.home``): the
uploader sends home at seq 0 (``home``, or a blank home item) and the flown items from seq 1;
the downloader takes seq 0 as home (:attr:`MissionDownloader.home`) and gives the rest back as
flown items numbered from 0.

GCS timeouts follow the spec: after every message the client waits ``timeout_s`` for the
vehicle's answer and re-sends its last message (MISSION_COUNT, the last item, MISSION_REQUEST_LIST
or the pending MISSION_REQUEST_INT); after ``max_retries`` it sends MISSION_ACK
OPERATION_CANCELLED and ends with that result.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.base import MAVLinkMessage
from autopilot.gcs.home import HOME_SEQ, from_wire, wire_mission
from autopilot.gcs.mission import (
    ItemConversionError,
    MissionItem,
    item_from_msg,
    item_to_float_msg,
    item_to_int_msg,
)

_CANCELLED = mavlink.MAV_MISSION_OPERATION_CANCELLED


class _Client:
    """What uploader and downloader share: addressing, the resend timer, the end."""

    def __init__(
        self,
        *,
        target_system: int,
        target_component: int,
        own_system: int | None,
        own_component: int | None,
        mission_type: int,
        timeout_s: float,
        max_retries: int,
    ) -> None:
        self.target_system = target_system
        self.target_component = target_component
        self.own_system = own_system
        self.own_component = own_component
        self.mission_type = mission_type
        self.timeout_s = timeout_s
        self.max_retries = max_retries
        self.done = False
        self.result: int | None = None
        self._last: MAVLinkMessage | None = None
        self._deadline_s: float | None = None
        self._retries = 0

    def next_deadline(self) -> float | None:
        return None if self.done else self._deadline_s

    def poll(self, now_s: float) -> list[MAVLinkMessage]:
        """Re-send the last message on timeout; give up (and tell the vehicle) after max_retries."""
        if self.done or self._deadline_s is None or now_s < self._deadline_s or self._last is None:
            return []
        if self._retries >= self.max_retries:
            return [self._finish_and_ack(_CANCELLED)]
        self._retries += 1
        self._deadline_s = now_s + self.timeout_s
        return [self._last]

    def _for_us(self, msg: MAVLinkMessage) -> bool:
        """From our vehicle, addressed to us (or broadcast), of our mission type."""
        src = msg.get_srcSystem()  # 0 on a message that never crossed a wire
        if src and src != self.target_system:
            return False
        for name, own in (("target_system", self.own_system), ("target_component", self.own_component)):
            value = getattr(msg, name, 0)
            if own is not None and value not in (0, own):
                return False
        return int(getattr(msg, "mission_type", self.mission_type)) == self.mission_type

    def _send(self, msg: MAVLinkMessage, now_s: float, *, progress: bool = True) -> MAVLinkMessage:
        self._last = msg
        self._deadline_s = now_s + self.timeout_s
        if progress:
            self._retries = 0
        return msg

    def _ack(self, result: int) -> MAVLinkMessage:
        return mavlink.MAVLink_mission_ack_message(
            self.target_system, self.target_component, result, self.mission_type
        )

    def _finish(self, result: int) -> None:
        self.done = True
        self.result = result
        self._deadline_s = None

    def _finish_and_ack(self, result: int) -> MAVLinkMessage:
        self._finish(result)
        return self._ack(result)

    def cancel(self) -> list[MAVLinkMessage]:
        """Give up now: MISSION_ACK OPERATION_CANCELLED to the vehicle (nothing if already done)."""
        if self.done:
            return []
        return [self._finish_and_ack(_CANCELLED)]


class MissionUploader(_Client):
    """Upload ``items`` (flown, seq 0..n−1) after ``home``: MISSION_COUNT n+1, then one wire item
    per vehicle request, then ACK. No items: MISSION_COUNT 0 (clear)."""

    def __init__(
        self,
        items: Sequence[MissionItem],
        *,
        home: MissionItem | None = None,
        target_system: int = 1,
        target_component: int = 1,
        own_system: int | None = None,
        own_component: int | None = None,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        timeout_s: float = 2.0,
        max_retries: int = 5,
    ) -> None:
        super().__init__(
            target_system=target_system,
            target_component=target_component,
            own_system=own_system,
            own_component=own_component,
            mission_type=mission_type,
            timeout_s=timeout_s,
            max_retries=max_retries,
        )
        for i, item in enumerate(items):
            if item.seq != i:
                raise ValueError(f"items[{i}] has seq {item.seq}; a mission is numbered 0..n-1")
        self.flown = tuple(items)
        self.items = wire_mission(home, items) if items else ()
        """what crosses the wire: home at 0, then the flown items."""

    def start(self, now_s: float) -> list[MAVLinkMessage]:
        """The first message: MISSION_COUNT."""
        count = mavlink.MAVLink_mission_count_message(
            self.target_system, self.target_component, len(self.items), self.mission_type
        )
        return [self._send(count, now_s)]

    def handle(self, msg: MAVLinkMessage, now_s: float) -> list[MAVLinkMessage]:
        """Answer a vehicle message: an item per request; the vehicle's ACK ends the upload."""
        if self.done or not self._for_us(msg):
            return []
        kind = msg.get_type()
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            seq = int(msg.seq)
            if not 0 <= seq < len(self.items):
                return []  # not ours to answer; the vehicle's timeout or ACK will follow
            to_msg = item_to_int_msg if kind == "MISSION_REQUEST_INT" else item_to_float_msg
            return [self._send(to_msg(self.items[seq], self.target_system, self.target_component), now_s)]
        if kind == "MISSION_ACK":
            self._finish(int(msg.type))
        return []


class MissionDownloader(_Client):
    """Download the vehicle's mission: MISSION_REQUEST_LIST, one MISSION_REQUEST_INT per item, ACK."""

    def __init__(
        self,
        *,
        target_system: int = 1,
        target_component: int = 1,
        own_system: int | None = None,
        own_component: int | None = None,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        timeout_s: float = 2.0,
        max_retries: int = 5,
    ) -> None:
        super().__init__(
            target_system=target_system,
            target_component=target_component,
            own_system=own_system,
            own_component=own_component,
            mission_type=mission_type,
            timeout_s=timeout_s,
            max_retries=max_retries,
        )
        self.count: int | None = None
        self._items: list[MissionItem] = []

    @property
    def items(self) -> list[MissionItem]:
        """The flown items received so far (all once ``result`` is ACCEPTED), home left out."""
        return [from_wire(item) for item in self._items if item.seq != HOME_SEQ]

    @property
    def home(self) -> MissionItem | None:
        """The vehicle's seq 0 (its home), once received."""
        return self._items[0] if self._items else None

    def start(self, now_s: float) -> list[MAVLinkMessage]:
        """The first message: MISSION_REQUEST_LIST."""
        request = mavlink.MAVLink_mission_request_list_message(
            self.target_system, self.target_component, self.mission_type
        )
        return [self._send(request, now_s)]

    def _request_next(self, now_s: float) -> MAVLinkMessage:
        request = mavlink.MAVLink_mission_request_int_message(
            self.target_system, self.target_component, len(self._items), self.mission_type
        )
        return self._send(request, now_s)

    def handle(self, msg: MAVLinkMessage, now_s: float) -> list[MAVLinkMessage]:
        """Take MISSION_COUNT and the items in order; duplicates are ignored."""
        if self.done or not self._for_us(msg):
            return []
        kind = msg.get_type()
        if kind == "MISSION_COUNT":
            if self.count is not None:
                return []  # a duplicate answer to a re-sent REQUEST_LIST
            self.count = int(msg.count)
            if self.count == 0:
                return [self._finish_and_ack(mavlink.MAV_MISSION_ACCEPTED)]
            return [self._request_next(now_s)]
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            if self.count is None or int(msg.seq) != len(self._items):
                return []
            try:
                item = item_from_msg(msg)
            except ItemConversionError:
                return [self._finish_and_ack(mavlink.MAV_MISSION_ERROR)]
            self._items.append(item)
            if len(self._items) == self.count:
                return [self._finish_and_ack(mavlink.MAV_MISSION_ACCEPTED)]
            return [self._request_next(now_s)]
        if kind == "MISSION_ACK" and int(msg.type) != mavlink.MAV_MISSION_ACCEPTED:
            self._finish(int(msg.type))  # the vehicle refused (e.g. INVALID_SEQUENCE)
        return []


# --- blocking helpers over a mavutil connection --------------------------------------------------

_VEHICLE_TYPES = [
    "MISSION_REQUEST_INT",
    "MISSION_REQUEST",
    "MISSION_ACK",
    "MISSION_COUNT",
    "MISSION_ITEM_INT",
    "MISSION_ITEM",
]


def mavutil_connection(url: str, **kwargs: Any) -> Any:
    """``mavutil.mavlink_connection(url)`` in MAVLink 2 (MAVLINK20 set before mavutil's import)."""
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    return mavutil.mavlink_connection(url, **kwargs)


def _drive(conn: Any, client: MissionUploader | MissionDownloader, timeout_s: float) -> None:
    """Pump ``client`` over ``conn`` until it is done or ``timeout_s`` of wall time has passed."""
    start_s = time.monotonic()
    for msg in client.start(start_s):
        conn.mav.send(msg)
    while not client.done:
        now_s = time.monotonic()
        if now_s - start_s > timeout_s:
            for msg in client.cancel():
                conn.mav.send(msg)
            return
        deadline = client.next_deadline()
        wait_s = 0.1 if deadline is None else max(0.0, min(deadline - now_s, 0.1))
        msg = conn.recv_match(type=_VEHICLE_TYPES, blocking=True, timeout=wait_s)
        now_s = time.monotonic()
        out = client.handle(msg, now_s) if msg is not None else []
        out += client.poll(now_s)
        for reply in out:
            conn.mav.send(reply)


def _client_ids(conn: Any) -> dict[str, int | None]:
    return {
        "target_system": int(conn.target_system) or 1,
        "target_component": int(conn.target_component) or 1,
        "own_system": getattr(conn, "source_system", None),
        "own_component": getattr(conn, "source_component", None),
    }


def run_upload(conn: Any, items: Sequence[MissionItem], timeout_s: float) -> int:
    """Upload ``items`` over a mavutil connection (heartbeat already seen); the MAV_MISSION_RESULT."""
    uploader = MissionUploader(items, **_client_ids(conn))
    _drive(conn, uploader, timeout_s)
    assert uploader.result is not None
    return uploader.result


def run_download(conn: Any, timeout_s: float) -> list[MissionItem]:
    """Download the mission over a mavutil connection; raise RuntimeError if it does not complete."""
    return run_download_with_home(conn, timeout_s)[1]


def run_download_with_home(conn: Any, timeout_s: float) -> tuple[MissionItem | None, list[MissionItem]]:
    """(the vehicle's home item, seq 0, or None; the flown items), as :func:`run_download`."""
    downloader = MissionDownloader(**_client_ids(conn))
    _drive(conn, downloader, timeout_s)
    if downloader.result != mavlink.MAV_MISSION_ACCEPTED:
        from autopilot.gcs.mission import result_name

        raise RuntimeError(f"mission download failed: {result_name(downloader.result or _CANCELLED)}")
    return downloader.home, downloader.items
