"""MAVLink 2 signing on the ground-station links: the accept/drop policy, sans-IO.

pymavlink does the cryptography: one ``MAVLink`` object whose ``signing`` state holds the key
(set as mavutil's ``setup_signing`` sets it),
checks every signed frame with its own ``check_signature`` (SHA-256 over key, header, payload,
CRC, link id and 48-bit timestamp; the per-stream timestamps are its ``signing`` state), and
the hub's encoder shares that same ``signing`` state, so outgoing frames are signed with a
timestamp never below any accepted one (the spec's rule).

Why not ``allow_unsigned_callback``? It is called for unsigned frames *and* for frames whose
signature failed, with only the message id, so returning True for a heartbeat lets a wrongly
signed heartbeat through (``../shared/docs/tooling-notes.md``). The channel parsers therefore
carry no key; this policy is fed every decoded frame, reads the signature block itself (the
incompatibility flag, the link id and the timestamp: framing, not a MAC) and asks pymavlink's
``check_signature`` for the verdict.

Two repairs of pymavlink's stream bookkeeping, both because a stranger must not be able to move
our state: ``check_signature`` records a stream's timestamp *before* it compares the signature,
so a forged frame with timestamp 2⁴⁸−1 would make every later genuine frame of that stream look
replayed; a failed check is undone here. And new streams from forged frames would grow the table
without bound; only verified frames leave an entry.

Decisions, as a table (signing on):

=================================  =====================  ===============================
frame                              verdict                counted as
=================================  =====================  ===============================
MAVLink 2, signed, verifies        accept, authenticated  —
MAVLink 2, signed, timestamp old   drop                   ``REPLAYED``
MAVLink 2, signed, wrong MAC       drop                   ``BAD_SIGNATURE``
MAVLink 2, unsigned, read-only     accept (if the link    ``UNSIGNED`` otherwise
message (:data:`READ_ONLY`)        allows it), not auth.
MAVLink 2, unsigned, anything else drop                   ``UNSIGNED``
MAVLink 1 (cannot be signed)       drop                   ``MAVLINK1``
=================================  =====================  ===============================

Signing off: everything is accepted, nothing is authenticated.
"""

from __future__ import annotations

import hashlib
import math
import secrets
import struct
from collections import Counter
from dataclasses import dataclass
from enum import Enum
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.base import MAVLinkMessage

__all__ = [
    "READ_ONLY",
    "DropReason",
    "SigningPolicy",
    "SigningState",
    "Verdict",
    "passphrase_to_key",
    "timestamp_from_unix",
]

KEY_BYTES = 32
SIGNING_EPOCH_UNIX_S = 1420070400
"""1 January 2015 00:00 UTC: the signing timestamp counts 10 µs units from here (the spec)."""
TIMESTAMP_UNITS_PER_S = 100_000
MAX_TIMESTAMP = 2**48 - 1
MAX_STREAMS = 256
"""Verified streams remembered (and persisted); the least recently advanced go first."""
_SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN  # 13: link id, 6-byte timestamp, 6-byte MAC
_NEW_STREAM_SLACK = 6000 * 1000
"""A new stream may start at most 60 s behind our timestamp (pymavlink's own rule)."""

READ_ONLY: frozenset[int] = frozenset(
    {
        mavlink.MAVLINK_MSG_ID_HEARTBEAT,
        mavlink.MAVLINK_MSG_ID_REQUEST_DATA_STREAM,
        mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
        mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST,
        mavlink.MAVLINK_MSG_ID_MISSION_ACK,
        mavlink.MAVLINK_MSG_ID_TIMESYNC,
        mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
    }
)
"""What an unsigned peer may send on a link with ``allow_unsigned_readonly``: heartbeats, data
streams, parameter and mission reads. Never COMMAND_*, PARAM_SET, MISSION_COUNT/ITEM/CLEAR/
SET_CURRENT, MANUAL_CONTROL, RC_CHANNELS_OVERRIDE, SET_POSITION_TARGET_*, SET_ATTITUDE_TARGET,
SET_MODE or SETUP_SIGNING. (Message
intervals are set by COMMAND_LONG, which is a command: a read-only peer uses
REQUEST_DATA_STREAM.) MISSION_ACK is here because it ends a download, and the server ignores an
ACK from a peer that is not uploading. An unsigned HEARTBEAT is accepted but never keeps the GCS
failsafe at bay (``autopilot.gcs.identity``)."""


class DropReason(Enum):
    UNSIGNED = "unsigned"
    BAD_SIGNATURE = "bad_signature"
    REPLAYED = "replayed"
    MAVLINK1 = "mavlink1"


@dataclass(frozen=True, slots=True)
class Verdict:
    accept: bool
    authenticated: bool = False
    reason: DropReason | None = None


_ACCEPT_OPEN = Verdict(accept=True)
_ACCEPT_AUTH = Verdict(accept=True, authenticated=True)
_ACCEPT_READ_ONLY = Verdict(accept=True)


@dataclass(frozen=True)
class SigningState:
    """What survives a restart: our timestamp and each verified stream's last timestamp."""

    timestamp: int = 0
    streams: tuple[tuple[int, int, int, int], ...] = ()
    """(link id, system id, component id, timestamp) per stream."""


def passphrase_to_key(passphrase: str) -> bytes:
    """The 32-byte key of a passphrase: SHA-256 of its ASCII bytes, as MAVProxy's
    ``signing setup PASSPHRASE`` and QGroundControl derive it."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def new_passphrase() -> str:
    """A random passphrase (256 bits, URL-safe base64 without spaces, so MAVProxy takes it as one
    argument)."""
    while True:
        passphrase = secrets.token_urlsafe(KEY_BYTES)
        if passphrase[0].isalnum():  # a leading "-" would read as an option to a command line
            return passphrase


def timestamp_from_unix(unix_s: float) -> int:
    """The signing timestamp of a wall-clock time (10 µs since 2015-01-01, clamped to 48 bits)."""
    if not math.isfinite(unix_s):
        return 0
    return max(0, min(MAX_TIMESTAMP, int((unix_s - SIGNING_EPOCH_UNIX_S) * TIMESTAMP_UNITS_PER_S)))


def _signature_fields(buf: bytes) -> tuple[int, int]:
    """(link id, timestamp) of a signed MAVLink 2 frame."""
    link_id = buf[-_SIGNATURE_LEN]
    low, high = struct.unpack("<IH", buf[-12:-6])
    return link_id, low + (high << 32)


class SigningPolicy:
    """Accept or drop each decoded ground-station frame; counts drops by :class:`DropReason`.

    ``key`` None: signing off (everything accepted, nothing authenticated).
    """

    def __init__(self, key: bytes | None, state: SigningState = SigningState(), *, now_unix_s: float) -> None:
        self._mav = mavlink.MAVLink(None)
        self.drops: Counter[DropReason] = Counter()
        self.accepted_signed = 0
        self.accepted_unsigned_read_only = 0
        self.dirty = False
        """the state changed since :meth:`take_state` last saw it."""
        self.key_changed = False
        """the key was rotated (SETUP_SIGNING) and not yet written out."""
        if key is not None:
            self._enable(key, max(state.timestamp, timestamp_from_unix(now_unix_s)))
            streams = sorted(state.streams, key=lambda s: s[3])[-MAX_STREAMS:]
            for link_id, sysid, compid, ts in streams:
                self._mav.signing.stream_timestamps[(link_id, sysid, compid)] = ts

    def _enable(self, key: bytes, timestamp: int) -> None:
        if len(key) != KEY_BYTES:
            raise ValueError(f"a signing key is {KEY_BYTES} bytes, got {len(key)}")
        # what mavutil's ``mavfile.setup_signing`` does to the codec it wraps
        sig = self._mav.signing
        sig.secret_key = bytes(key)
        sig.sign_outgoing = True
        sig.allow_unsigned_callback = None
        sig.link_id = 0
        sig.timestamp = timestamp
        self.dirty = True

    @property
    def enabled(self) -> bool:
        return self._mav.signing.secret_key is not None

    @property
    def key(self) -> bytes | None:
        k = self._mav.signing.secret_key
        return None if k is None else bytes(k)

    @property
    def signing(self) -> Any:
        """pymavlink's ``MAVLinkSigning`` state, for the hub's encoder to share (signs outgoing)."""
        return self._mav.signing

    # ----------------------------------------------------------------- the decision

    def check(self, msg: MAVLinkMessage, *, allow_unsigned_read_only: bool = False) -> Verdict:
        """The verdict on one decoded frame (``msg.get_msgbuf()`` is the frame as received)."""
        if not self.enabled:
            return _ACCEPT_OPEN
        buf = bytes(msg.get_msgbuf())
        if not buf or buf[0] != mavlink.PROTOCOL_MARKER_V2:
            return self._drop(DropReason.MAVLINK1)
        signed = len(buf) > 10 and bool(buf[2] & mavlink.MAVLINK_IFLAG_SIGNED)
        if not signed:
            if allow_unsigned_read_only and msg.get_msgId() in READ_ONLY:
                self.accepted_unsigned_read_only += 1
                return _ACCEPT_READ_ONLY
            return self._drop(DropReason.UNSIGNED)
        return self._verify(buf, msg.get_srcSystem(), msg.get_srcComponent())

    def _verify(self, buf: bytes, sysid: int, compid: int) -> Verdict:
        sig = self._mav.signing
        link_id, ts = _signature_fields(buf)
        stream = (link_id, sysid, compid)
        before = sig.stream_timestamps.get(stream)
        own_before = sig.timestamp
        ok = bool(self._mav.check_signature(bytearray(buf), sysid, compid))
        if not ok:
            # undo what pymavlink recorded before comparing the MAC (see the module docstring)
            if before is None:
                sig.stream_timestamps.pop(stream, None)
            else:
                sig.stream_timestamps[stream] = before
            sig.timestamp = own_before
            old = (before is not None and ts <= before) or (
                before is None and ts + _NEW_STREAM_SLACK < own_before
            )
            return self._drop(DropReason.REPLAYED if old else DropReason.BAD_SIGNATURE)
        self.accepted_signed += 1
        self.dirty = True
        if len(sig.stream_timestamps) > MAX_STREAMS:
            oldest = min(sig.stream_timestamps, key=sig.stream_timestamps.__getitem__)
            del sig.stream_timestamps[oldest]
        return _ACCEPT_AUTH

    def _drop(self, reason: DropReason) -> Verdict:
        self.drops[reason] += 1
        return Verdict(accept=False, reason=reason)

    # ----------------------------------------------------------------- key and state

    def rotate(self, key: bytes, initial_timestamp: int) -> str | None:
        """SETUP_SIGNING from an authenticated peer: the new key from now on. None if done,
        else why not (an all-zero key would turn signing off, which only the key file may do)."""
        if len(key) != KEY_BYTES:
            return f"key of {len(key)} bytes, expected {KEY_BYTES}"
        if not any(key):
            return "an all-zero key would disable signing; remove the key file instead"
        if not 0 <= initial_timestamp <= MAX_TIMESTAMP:
            return f"initial timestamp {initial_timestamp} outside 0..2^48-1"
        timestamp = max(self._mav.signing.timestamp, initial_timestamp)
        self._mav.signing.stream_timestamps.clear()  # streams of the old key mean nothing now
        self._enable(key, timestamp)
        self.key_changed = True
        return None

    def advance_clock(self, now_unix_s: float) -> None:
        """Keep our timestamp at least the wall clock's (the spec: a clock that is known good)."""
        if self.enabled:
            self._mav.signing.timestamp = max(self._mav.signing.timestamp, timestamp_from_unix(now_unix_s))

    def state(self) -> SigningState:
        sig = self._mav.signing
        streams = tuple((k[0], k[1], k[2], v) for k, v in sorted(sig.stream_timestamps.items()))
        return SigningState(timestamp=int(sig.timestamp), streams=streams)

    def take_state(self) -> SigningState | None:
        """The state to persist if it changed since the last call, else None."""
        if not self.dirty or not self.enabled:
            return None
        self.dirty = False
        return self.state()

    def counters(self) -> dict[str, int]:
        out = {r.value: self.drops[r] for r in DropReason}
        out["accepted_signed"] = self.accepted_signed
        out["accepted_unsigned_read_only"] = self.accepted_unsigned_read_only
        return out
