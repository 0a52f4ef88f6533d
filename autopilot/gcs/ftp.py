"""MAVLink FTP, as much as QGroundControl and MAVProxy use of an ArduPilot vehicle, sans-IO.

https://mavlink.io/en/services/ftp.html. Both ground stations fetch the parameters of an
ArduPilot vehicle as the file ``@PARAM/param.pck`` before they fall back to PARAM_REQUEST_LIST
(QGC's ParameterManager drops PARAM_VALUE until FTP has failed; ../shared/docs/qgc-ardusub.md
§2). This server answers:

=====================  ===========================================================================
request                answer
=====================  ===========================================================================
OpenFileRO             ``@PARAM/param.pck`` (any ``?query``): a session over a snapshot of the
                       parameters in ArduPilot's packed format, ACK with the size (uint32).
                       Anything else: NAK FileNotFound, so the client falls back at once
ReadFile               ACK with up to ``size`` bytes (≤ 239) from ``offset``; NAK EndOfFile past it
BurstReadFile          ACKs of ``size`` bytes from ``offset`` to the end of the file, the last one
                       with ``burst_complete``; NAK EndOfFile past the end
TerminateSession       ACK (the session is gone); ResetSessions: ACK, every session gone
ListDirectory          NAK FileNotFound (no directories are served)
writes, renames, …     NAK FileProtected (the parameter file is read-only here: use PARAM_SET)
anything else          NAK UnknownCommand
bad session            NAK InvalidSession; one session per peer (a new open replaces it), at most
                       MAX_SESSIONS peers at once, else NAK NoSessionsAvailable
=====================  ===========================================================================

Replies carry ``seq`` = request seq + 1 (each burst packet one more), ``req_opcode`` = the
request's opcode, and go to the requesting peer only. The 12-byte header (``<HBBBBBBI``: seq,
session, opcode, size, req_opcode, burst_complete, padding, offset) and the op/error codes are
MAVProxy's (``MAVProxy/modules/mavproxy_ftp.py``), mirrored here so that the service does not
depend on MAVProxy; ``tests/test_ftp.py`` checks them against it.

The packed parameter file (ArduPilot's ``AP_Filesystem_Param``, decoded by MAVProxy's
``lib/param_ftp.py``): a header ``<HHH`` magic (0x671b, or 0x671c "with defaults" when the
query asks ``withdefaults=1``), the number of parameters in the file and the total; then per
parameter one byte ``type | flags << 4`` (type 4 = float, every value is REAL32 as PARAM_VALUE
sends it; flag 1 = a default follows), one byte ``common | (len(suffix) − 1) << 4`` (the name
shares ``common`` ≤ 15 leading characters with the previous one), the suffix, the value and
the default if flagged (the default is given where it differs from the value, as ArduPilot).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.base import MAVLinkMessage, Peer, Send

# --- op and error codes, header layout: MAVProxy's mavproxy_ftp.py -------------------------------
OP_None = 0
OP_TerminateSession = 1
OP_ResetSessions = 2
OP_ListDirectory = 3
OP_OpenFileRO = 4
OP_ReadFile = 5
OP_CreateFile = 6
OP_WriteFile = 7
OP_RemoveFile = 8
OP_CreateDirectory = 9
OP_RemoveDirectory = 10
OP_OpenFileWO = 11
OP_TruncateFile = 12
OP_Rename = 13
OP_CalcFileCRC32 = 14
OP_BurstReadFile = 15
OP_Ack = 128
OP_Nack = 129

ERR_None = 0
ERR_Fail = 1
ERR_FailErrno = 2
ERR_InvalidDataSize = 3
ERR_InvalidSession = 4
ERR_NoSessionsAvailable = 5
ERR_EndOfFile = 6
ERR_UnknownCommand = 7
ERR_FileExists = 8
ERR_FileProtected = 9
ERR_FileNotFound = 10

HDR_FORMAT = "<HBBBBBBI"
HDR_Len = 12
MAX_Payload = 239
PAYLOAD_LEN = 251
"""FILE_TRANSFER_PROTOCOL.payload is uint8_t[251]: the header and up to 239 data bytes."""

_WRITE_OPS = frozenset(
    {
        OP_CreateFile,
        OP_WriteFile,
        OP_RemoveFile,
        OP_CreateDirectory,
        OP_RemoveDirectory,
        OP_OpenFileWO,
        OP_TruncateFile,
        OP_Rename,
    }
)

PARAM_FILE = "@PARAM/param.pck"
PARAM_MAGIC = 0x671B
PARAM_MAGIC_DEFAULTS = 0x671C
PCK_TYPE_FLOAT = 4
MAX_SESSIONS = 4
SESSION_IDLE_S = 10.0
"""A session unused this long is dropped (a client that vanished mid-download)."""


@dataclass(frozen=True)
class FtpOp:
    """One FTP payload, field for field (MAVProxy's FTP_OP)."""

    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes = b""

    def pack(self) -> bytes:
        """The 251-byte FILE_TRANSFER_PROTOCOL payload (zero padded)."""
        head = struct.pack(
            HDR_FORMAT,
            self.seq & 0xFFFF,
            self.session,
            self.opcode,
            self.size,
            self.req_opcode,
            self.burst_complete,
            0,
            self.offset,
        )
        return (head + self.data).ljust(PAYLOAD_LEN, b"\x00")

    @classmethod
    def unpack(cls, payload: Sequence[int] | bytes) -> FtpOp:
        raw = bytes(payload)
        if len(raw) < HDR_Len:
            raw = raw.ljust(HDR_Len, b"\x00")
        seq, session, opcode, size, req_opcode, burst, _pad, offset = struct.unpack(HDR_FORMAT, raw[:HDR_Len])
        return cls(
            seq, session, opcode, size, req_opcode, burst, offset, raw[HDR_Len : HDR_Len + MAX_Payload]
        )


# --- the packed parameter file -------------------------------------------------------------------


def _common_len(previous: str, name: str) -> int:
    n = 0
    for a, b in zip(previous, name, strict=False):
        if a != b:
            break
        n += 1
    return min(n, 15, len(name) - 1)  # 4 bits, and at least one new character


def pack_params(params: Sequence[tuple[str, float]], defaults: dict[str, float] | None = None) -> bytes:
    """ArduPilot's param.pck for ``(name, value)`` in order; with ``defaults``, magic 0x671c and
    each value that differs from its default followed by it."""
    magic = PARAM_MAGIC if defaults is None else PARAM_MAGIC_DEFAULTS
    out = bytearray(struct.pack("<HHH", magic, len(params), len(params)))
    previous = ""
    for name, value in params:
        encoded = name.encode("ascii")
        if not 0 < len(encoded) <= 16:
            raise ValueError(f"parameter name {name!r}: 1..16 ASCII characters")
        common = _common_len(previous, name)
        suffix = encoded[common:]
        default = None if defaults is None else defaults.get(name)
        flagged = default is not None and struct.pack("<f", default) != struct.pack("<f", value)
        out += struct.pack(
            "<BB", PCK_TYPE_FLOAT | ((1 if flagged else 0) << 4), common | ((len(suffix) - 1) << 4)
        )
        out += suffix
        out += struct.pack("<f", value)
        if flagged:
            assert default is not None
            out += struct.pack("<f", default)
        previous = name
    return bytes(out)


# --- the server ----------------------------------------------------------------------------------


@dataclass
class _Session:
    session_id: int  # the client's (MAVProxy chooses it; QGC sends 0), echoed in every reply
    data: bytes
    last_s: float


class FtpServer:
    """Vehicle side of MAVLink FTP for one component: ``handle(msg, peer, now_s)`` → sends."""

    def __init__(
        self,
        *,
        system_id: int,
        component_id: int,
        params: Callable[[], Sequence[tuple[str, float]]],
        defaults: Callable[[], dict[str, float]],
    ) -> None:
        """``params``: the current (name, value) list, in PARAM_REQUEST_LIST order;
        ``defaults``: each parameter's default (the vehicle file's value)."""
        self.system_id = system_id
        self.component_id = component_id
        self._params = params
        self._defaults = defaults
        self._sessions: dict[Peer, _Session] = {}

    def handle(self, msg: MAVLinkMessage, peer: Peer, now_s: float) -> list[Send]:
        if msg.get_type() != "FILE_TRANSFER_PROTOCOL":
            return []
        if int(msg.target_network) != 0 or int(msg.target_system) not in (0, self.system_id):
            return []
        if int(msg.target_component) not in (0, self.component_id):
            return []
        self._expire(now_s)
        op = FtpOp.unpack(msg.payload)
        return [self._send(reply, peer) for reply in self._answer(op, peer, now_s)]

    # --- helpers ---------------------------------------------------------------------------------

    def _send(self, op: FtpOp, peer: Peer) -> Send:
        msg = mavlink.MAVLink_file_transfer_protocol_message(0, peer[0], peer[1], list(op.pack()))
        return Send(msg, to=peer)

    def _expire(self, now_s: float) -> None:
        for peer in [p for p, sess in self._sessions.items() if now_s - sess.last_s > SESSION_IDLE_S]:
            del self._sessions[peer]

    @staticmethod
    def _nak(op: FtpOp, error: int, seq_step: int = 1) -> FtpOp:
        return FtpOp(op.seq + seq_step, op.session, OP_Nack, 1, op.opcode, 0, op.offset, bytes([error]))

    @staticmethod
    def _ack(
        op: FtpOp, data: bytes = b"", *, offset: int | None = None, seq_step: int = 1, burst: int = 0
    ) -> FtpOp:
        return FtpOp(
            op.seq + seq_step,
            op.session,
            OP_Ack,
            len(data),
            op.opcode,
            burst,
            op.offset if offset is None else offset,
            data,
        )

    def _path(self, op: FtpOp) -> tuple[str, str]:
        """(file name, query) of a request's NUL-terminated path."""
        raw = op.data[: min(op.size, MAX_Payload)].split(b"\x00", 1)[0]
        text = raw.decode("ascii", errors="replace")
        name, _, query = text.partition("?")
        return name, query

    def _file(self, query: str) -> bytes:
        params = list(self._params())
        with_defaults = "withdefaults=1" in query.split("&")
        return pack_params(params, self._defaults() if with_defaults else None)

    def _session(self, op: FtpOp, peer: Peer) -> _Session | None:
        sess = self._sessions.get(peer)
        return sess if sess is not None and sess.session_id == op.session else None

    def _answer(self, op: FtpOp, peer: Peer, now_s: float) -> list[FtpOp]:
        code = op.opcode
        if code == OP_OpenFileRO:
            name, query = self._path(op)
            if name != PARAM_FILE:
                return [self._nak(op, ERR_FileNotFound)]
            self._sessions.pop(peer, None)  # one session per peer: a re-sent open replaces it
            if len(self._sessions) >= MAX_SESSIONS:
                return [self._nak(op, ERR_NoSessionsAvailable)]
            sess = _Session(op.session, self._file(query), now_s)
            self._sessions[peer] = sess
            return [self._ack(op, struct.pack("<I", len(sess.data)), offset=0)]
        if code in (OP_ReadFile, OP_BurstReadFile):
            sess = self._session(op, peer)
            if sess is None:
                return [self._nak(op, ERR_InvalidSession)]
            sess.last_s = now_s
            if op.offset >= len(sess.data):
                return [self._nak(op, ERR_EndOfFile)]
            chunk = max(1, min(op.size or MAX_Payload, MAX_Payload))
            if code == OP_ReadFile:
                return [self._ack(op, sess.data[op.offset : op.offset + chunk])]
            replies = []
            offsets = range(op.offset, len(sess.data), chunk)
            for n, offset in enumerate(offsets, start=1):
                last = n == len(offsets)
                data = sess.data[offset : offset + chunk]
                replies.append(self._ack(op, data, offset=offset, seq_step=n, burst=1 if last else 0))
            return replies
        if code == OP_TerminateSession:
            if self._session(op, peer) is None:
                return [self._nak(op, ERR_InvalidSession)]
            del self._sessions[peer]
            return [self._ack(op)]
        if code == OP_ResetSessions:
            self._sessions.pop(peer, None)
            return [self._ack(op)]
        if code == OP_ListDirectory:
            return [self._nak(op, ERR_FileNotFound)]
        if code in _WRITE_OPS:
            return [self._nak(op, ERR_FileProtected)]
        return [self._nak(op, ERR_UnknownCommand)]
