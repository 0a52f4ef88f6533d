"""The MAVLink mission protocol, vehicle side, sans-IO (https://mavlink.io/en/services/mission.html).

Fed decoded messages with the sender and ``now_s``; answers with :class:`Send` items, exposes
``next_deadline()`` / ``poll(now_s)`` for its timers and queues events for the composition root.

Transitions (one upload at a time; downloads are answered at any time, per peer):

=========================  =====================  ==================================================
state                      message (from peer P)  action
=========================  =====================  ==================================================
idle                       MISSION_COUNT(n>0)     upload from P; MISSION_REQUEST_INT(0) → P
idle / upload from P       MISSION_COUNT(0)       items cleared, MissionCleared; ACK ACCEPTED
idle / upload from P       MISSION_COUNT(n>max)   ACK NO_SPACE (an upload from P is abandoned)
upload from P              MISSION_COUNT(n)       the upload restarts: MISSION_REQUEST_INT(0)
upload from P              MISSION_COUNT from Q   ACK DENIED → Q; P's upload goes on
upload from P              ITEM[_INT](expected)   checked; next REQUEST_INT, or after the last the
                                                  whole list is validated: ACK ACCEPTED and
                                                  MissionAccepted, or ACK error + STATUSTEXT
upload from P              ITEM(other seq)        duplicate / out of order: REQUEST_INT(expected)
                                                  again, at most once per expected seq
upload from P              ITEM failing checks    ACK error + STATUSTEXT; upload ends, old kept
upload from P              MISSION_ACK(any)       P cancelled: upload ends, old mission kept
upload from P              (timeout)              REQUEST_INT(expected) again, max_retries times,
                                                  then ACK OPERATION_CANCELLED; old mission kept
just ended for P           ITEM(the seq that      the final ACK again (it was lost: P re-sent its
                           ended it)              item), for download_timeout_s after the end
any                        MISSION_REQUEST_LIST   snapshot for P; MISSION_COUNT(len) → P
any                        REQUEST_INT(s)/REQ(s)  MISSION_ITEM_INT / MISSION_ITEM(s) from P's
                                                  snapshot, or ACK INVALID_SEQUENCE
download by P              MISSION_ACK(any)       P's download ends (snapshot dropped)
any                        MISSION_CLEAR_ALL      items cleared, MissionCleared; ACK ACCEPTED
any                        MISSION_SET_CURRENT(s) valid: SetCurrent(s), MISSION_CURRENT → all;
                                                  invalid: STATUSTEXT → P, nothing changes
=========================  =====================  ==================================================

Numbering (ArduPilot's, ``autopilot.gcs.home``): every seq above is a wire seq. Seq 0 is home:
an upload's item 0 is kept as the home item (never flown, only checked to decode) and items
1..n−1 are the mission, checked and handed on as flown items 0..n−2; an upload of home alone
clears the mission. A download is home (the vehicle's, or the home item last uploaded while home
is unknown) at 0, then the mission. MISSION_SET_CURRENT(0) means the first item, as in ArduPilot.

Fence and rally (mission_type 1, 2): this vehicle has none. Reading them gives an empty list
(MISSION_COUNT 0), writing them is answered MAV_MISSION_UNSUPPORTED, clearing them is ACCEPTED.
Items from a peer that is not uploading, or with another mission_type, are ignored.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.base import MAVLinkMessage, Peer, Send, statustext
from autopilot.gcs.home import HOME_SEQ, WIRE_OFFSET, flown_seq, from_wire, wire_mission, wire_seq
from autopilot.gcs.mission import (
    MAX_MISSION_ITEMS,
    ItemConversionError,
    MissionItem,
    VehicleLimits,
    check_item,
    item_from_msg,
    item_to_float_msg,
    item_to_int_msg,
    result_name,
    validate_mission,
)

log = logging.getLogger(__name__)

_MISSION = mavlink.MAV_MISSION_TYPE_MISSION
_NO_ITEMS_TYPES = frozenset({mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY})


@dataclass(frozen=True)
class MissionAccepted:
    """A complete, valid upload: persist it and hand it to the mission runner."""

    items: tuple[MissionItem, ...]


@dataclass(frozen=True)
class MissionCleared:
    """The mission was cleared (MISSION_CLEAR_ALL or an upload of 0 items)."""


@dataclass(frozen=True)
class SetCurrent:
    """A ground station asked for item ``seq`` to be the current one."""

    seq: int


MissionEvent = MissionAccepted | MissionCleared | SetCurrent


@dataclass
class _Upload:
    peer: Peer
    count: int
    mission_type: int
    deadline_s: float
    items: list[MissionItem] = field(default_factory=list)
    retries: int = 0
    rerequested_seq: int | None = None  # expected seq already re-requested after a stray item

    home: MissionItem | None = None  # wire item 0

    @property
    def expected(self) -> int:
        """The wire seq wanted next (home first, then the flown items)."""
        return len(self.items) + (0 if self.home is None else 1)


@dataclass(frozen=True)
class _Ended:
    """How the last upload ended, to repeat its ACK if the uploader re-sends its last item."""

    peer: Peer
    mission_type: int
    seq: int
    result: int
    expires_s: float


@dataclass
class _Download:
    items: tuple[MissionItem, ...]
    expires_s: float


class MissionServer:
    """Vehicle side of the mission protocol for one vehicle component."""

    def __init__(
        self,
        *,
        system_id: int,
        component_id: int,
        limits: VehicleLimits,
        items: Sequence[MissionItem] = (),
        item_timeout_s: float = 1.5,
        max_retries: int = 5,
        persist: Callable[[tuple[MissionItem, ...]], str | None] | None = None,
        home: Callable[[], MissionItem | None] | None = None,
    ) -> None:
        """``persist``: saves a mission before it is accepted; a returned reason means it could
        not be saved, and the upload (or clear) is refused with MAV_MISSION_ERROR.
        ``home``: the vehicle's home item for seq 0 of a download, None while home is unknown."""
        self.home = home
        self.uploaded_home: MissionItem | None = None
        """item 0 of the last accepted upload (downloaded back while home is unknown)."""
        self.persist = persist
        self.system_id = system_id
        self.component_id = component_id
        self.limits = limits
        self.item_timeout_s = item_timeout_s
        self.max_retries = max_retries
        # A download snapshot outlives the client's own retries, then is dropped.
        self.download_timeout_s = item_timeout_s * (max_retries + 1)
        result, seq, reason = validate_mission(items, limits)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            log.warning(
                "initial mission refused (%s, item %s: %s); starting empty", result_name(result), seq, reason
            )
            items = ()
        self._items: tuple[MissionItem, ...] = tuple(items)
        self._upload: _Upload | None = None
        self._ended: _Ended | None = None
        self._downloads: dict[Peer, _Download] = {}
        self._events: list[MissionEvent] = []
        self._handlers: dict[str, Callable[[MAVLinkMessage, Peer, float], list[Send]]] = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_ACK": self._on_ack,
            "MISSION_CLEAR_ALL": self._on_clear_all,
            "MISSION_SET_CURRENT": self._on_set_current,
        }

    # --- public API ------------------------------------------------------------------------------

    @property
    def items(self) -> tuple[MissionItem, ...]:
        """The accepted mission (the last good one)."""
        return self._items

    @property
    def uploading_peer(self) -> Peer | None:
        """The peer whose upload is in progress, if any."""
        return self._upload.peer if self._upload is not None else None

    def handle(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        """Answer one decoded message from ``peer``; other message types give []."""
        handler = self._handlers.get(msg.get_type())
        if handler is None or not self._addressed_to_us(msg):
            return []
        return handler(msg, peer, now_s)

    def poll(self, now_s: float) -> list[Send]:
        """Timeouts: re-send a lost request, give up after max_retries, drop stale downloads."""
        out: list[Send] = []
        for peer in [p for p, d in self._downloads.items() if now_s >= d.expires_s]:
            del self._downloads[peer]
        if self._ended is not None and now_s >= self._ended.expires_s:
            self._ended = None
        up = self._upload
        if up is not None and now_s >= up.deadline_s:
            if up.retries < self.max_retries:
                up.retries += 1
                out.append(self._request(up, now_s))
            else:
                reason = f"timeout waiting for item {up.expected}"
                out += self._fail(up, mavlink.MAV_MISSION_OPERATION_CANCELLED, reason, now_s, seq=None)
        return out

    def next_deadline(self) -> float | None:
        """The earliest time at which :meth:`poll` has something to do."""
        deadlines = [d.expires_s for d in self._downloads.values()]
        if self._ended is not None:
            deadlines.append(self._ended.expires_s)
        if self._upload is not None:
            deadlines.append(self._upload.deadline_s)
        return min(deadlines, default=None)

    def wire_items(self) -> tuple[MissionItem, ...]:
        """The mission as a download gives it: home at seq 0, then the flown items from seq 1."""
        home = self.home() if self.home is not None else None
        return wire_mission(home if home is not None else self.uploaded_home, self._items)

    def take_events(self) -> list[MissionEvent]:
        """Events since the last call, oldest first."""
        events, self._events = self._events, []
        return events

    # --- helpers ---------------------------------------------------------------------------------

    def _addressed_to_us(self, msg: MAVLinkMessage) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.system_id) and component in (0, self.component_id)

    @staticmethod
    def _ack(peer: Peer, result: int, mission_type: int) -> Send:
        return Send(mavlink.MAVLink_mission_ack_message(peer[0], peer[1], result, mission_type), to=peer)

    def _request(self, up: _Upload, now_s: float) -> Send:
        up.deadline_s = now_s + self.item_timeout_s
        msg = mavlink.MAVLink_mission_request_int_message(
            up.peer[0], up.peer[1], up.expected, up.mission_type
        )
        return Send(msg, to=up.peer)

    def _end(self, up: _Upload, result: int, now_s: float, seq: int | None) -> Send:
        """The upload is over: its final ACK, remembered for a repeat if ``seq`` comes again."""
        self._upload = None
        self._ended = None
        if seq is not None:
            self._ended = _Ended(up.peer, up.mission_type, seq, result, now_s + self.download_timeout_s)
        return self._ack(up.peer, result, up.mission_type)

    def _fail(self, up: _Upload, result: int, reason: str, now_s: float, seq: int | None) -> list[Send]:
        text = f"Mission: {reason}"  # STATUSTEXT holds 50 characters: keep the prefix short
        log.warning("mission upload from %s ended: %s (%s)", up.peer, reason, result_name(result))
        # the reason first: a client that stops reading at the ACK still sees why
        reason_msg = Send(statustext(text, mavlink.MAV_SEVERITY_WARNING), to=up.peer)
        return [reason_msg, self._end(up, result, now_s, seq)]

    def _save(self, items: tuple[MissionItem, ...]) -> str | None:
        return None if self.persist is None else self.persist(items)

    def _clear(self, peer: Peer, mission_type: int) -> list[Send]:
        """Clear (saved first); the ACK, ACCEPTED or MAV_MISSION_ERROR with the reason."""
        problem = self._save(())
        if problem is not None:
            return [
                Send(statustext(f"Mission: {problem}", mavlink.MAV_SEVERITY_WARNING), to=peer),
                self._ack(peer, mavlink.MAV_MISSION_ERROR, mission_type),
            ]
        self._items = ()
        self._events.append(MissionCleared())
        return [self._ack(peer, mavlink.MAV_MISSION_ACCEPTED, mission_type)]

    # --- handlers --------------------------------------------------------------------------------

    def _on_count(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        mission_type = int(msg.mission_type)
        if mission_type != _MISSION:
            return [self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if self._upload is not None and self._upload.peer != peer:
            return [self._ack(peer, mavlink.MAV_MISSION_DENIED, mission_type)]
        self._upload = None  # a second MISSION_COUNT from the same peer restarts its upload
        self._ended = None
        count = int(msg.count)
        if count > MAX_MISSION_ITEMS:
            text = f"Mission: {count} items, at most {MAX_MISSION_ITEMS}"
            return [
                Send(statustext(text, mavlink.MAV_SEVERITY_WARNING), to=peer),
                self._ack(peer, mavlink.MAV_MISSION_NO_SPACE, mission_type),
            ]
        if count == 0:
            return self._clear(peer, mission_type)
        self._upload = _Upload(peer=peer, count=count, mission_type=mission_type, deadline_s=now_s)
        return [self._request(self._upload, now_s)]

    def _on_item(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        up = self._upload
        if up is None or up.peer != peer or int(msg.mission_type) != up.mission_type:
            ended = self._ended
            if ended is not None and (ended.peer, ended.mission_type, ended.seq) == (
                peer,
                int(msg.mission_type),
                int(msg.seq),
            ):
                return [self._ack(peer, ended.result, ended.mission_type)]  # our final ACK was lost
            return []
        if int(msg.seq) != up.expected:
            # Duplicate or out of order (ArduPilot): ask again for the one we need, once per
            # expected seq so that a duplicated stream cannot double itself on every item.
            if up.rerequested_seq == up.expected:
                return []
            up.rerequested_seq = up.expected
            return [self._request(up, now_s)]
        try:
            item = item_from_msg(msg)
        except ItemConversionError as exc:
            return self._fail(up, exc.result, f"item {msg.seq}: {exc}", now_s, seq=up.expected)
        if item.seq == HOME_SEQ:
            # ArduPilot stores item 0 as home and never flies it: it only has to decode.
            up.home = item
        else:
            item = from_wire(item)
            result, reason = check_item(item, up.count - WIRE_OFFSET, self.limits, WIRE_OFFSET)
            if result != mavlink.MAV_MISSION_ACCEPTED:
                return self._fail(up, result, reason, now_s, seq=up.expected)
            up.items.append(item)
        up.retries = 0
        up.rerequested_seq = None
        if up.expected < up.count:
            return [self._request(up, now_s)]
        last_seq = up.count - 1
        result, _seq, reason = validate_mission(up.items, self.limits, WIRE_OFFSET)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            return self._fail(up, result, reason, now_s, seq=last_seq)
        problem = self._save(tuple(up.items))
        if problem is not None:  # the last saved mission stays the mission
            return self._fail(up, mavlink.MAV_MISSION_ERROR, problem, now_s, seq=last_seq)
        self._items = tuple(up.items)
        self.uploaded_home = up.home
        self._events.append(MissionAccepted(self._items) if self._items else MissionCleared())
        return [self._end(up, mavlink.MAV_MISSION_ACCEPTED, now_s, last_seq)]

    def _on_ack(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        mission_type = int(msg.mission_type)
        up = self._upload
        if up is not None and up.peer == peer and up.mission_type == mission_type:
            # The uploader cancels (any ACK mid-upload ends it, as the spec's cancel does).
            self._upload = None
            self._ended = None
            log.info("mission upload from %s cancelled (%s)", peer, result_name(int(msg.type)))
            return []
        if mission_type == _MISSION:
            self._downloads.pop(peer, None)
        return []

    def _on_request_list(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        mission_type = int(msg.mission_type)
        if mission_type in _NO_ITEMS_TYPES:
            return [Send(mavlink.MAVLink_mission_count_message(peer[0], peer[1], 0, mission_type), to=peer)]
        if mission_type != _MISSION:
            return [self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        snapshot = self.wire_items()
        self._downloads[peer] = _Download(snapshot, now_s + self.download_timeout_s)
        count = mavlink.MAVLink_mission_count_message(peer[0], peer[1], len(snapshot), mission_type)
        return [Send(count, to=peer)]

    def _on_request(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        mission_type = int(msg.mission_type)
        seq = int(msg.seq)
        items: tuple[MissionItem, ...] = ()
        if mission_type == _MISSION:
            download = self._downloads.get(peer)
            if download is not None:
                download.expires_s = now_s + self.download_timeout_s
                items = download.items
            else:
                items = self.wire_items()  # a request outside a listed download: the mission
        if not 0 <= seq < len(items):
            return [self._ack(peer, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        if msg.get_type() == "MISSION_REQUEST_INT":
            return [Send(item_to_int_msg(items[seq], peer[0], peer[1]), to=peer)]
        return [Send(item_to_float_msg(items[seq], peer[0], peer[1]), to=peer)]

    def _on_clear_all(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        mission_type = int(msg.mission_type)
        if mission_type in (_MISSION, mavlink.MAV_MISSION_TYPE_ALL):
            return self._clear(peer, mission_type)
        if mission_type not in _NO_ITEMS_TYPES:
            return [self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        return [self._ack(peer, mavlink.MAV_MISSION_ACCEPTED, mission_type)]

    def _on_set_current(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        seq = int(msg.seq)
        total = len(self._items) + WIRE_OFFSET  # wire items: home and the mission
        if not self._items or not 0 <= seq < total:
            text = f"MISSION_SET_CURRENT {seq}: no such item (mission has {total - 1} after home)"
            return [Send(statustext(text, mavlink.MAV_SEVERITY_WARNING), to=peer)]
        flown = flown_seq(seq)
        self._events.append(SetCurrent(flown))
        return [Send(mavlink.MAVLink_mission_current_message(wire_seq(flown), total), to=None)]
