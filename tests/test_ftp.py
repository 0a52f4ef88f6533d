"""MAVLink FTP: @PARAM/param.pck in ArduPilot's packed format, NAKs for everything else.

Sans-IO against the FtpServer (the codes and layout checked against MAVProxy's own module, the
file decoded by MAVProxy's own decoder), then over real UDP against `autopilot sim --serve`
with pymavlink, and MAVProxy's `param` fetch by FTP.
"""

from __future__ import annotations

import shutil
import struct
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.config import load_vehicle
from autopilot.gcs import ftp
from autopilot.gcs.ftp import FtpOp, FtpServer, pack_params
from autopilot.gcs.params import build_param_table
from tests.gcs_helpers import VEHICLE_COMPONENT, VEHICLE_SYSTEM, Station, start_sim
from tests.helpers import Proc, free_udp_port

param_ftp = pytest.importorskip("MAVProxy.modules.lib.param_ftp")
GCS = (255, 190)
PARAMS = [("BATT_CAPACITY", 0.0), ("BATT_MONITOR", 4.0), ("FS_GCS_ENABLE", 1.0), ("RAC_Z_GAMMA", 450.5)]
DEFAULTS = {"BATT_CAPACITY": 0.0, "BATT_MONITOR": 4.0, "FS_GCS_ENABLE": 0.0, "RAC_Z_GAMMA": 400.0}


def test_codes_and_header_are_mavproxys() -> None:
    mp = pytest.importorskip("MAVProxy.modules.mavproxy_ftp")
    ours = [n for n in dir(ftp) if n.startswith(("OP_", "ERR_"))] + ["HDR_Len", "MAX_Payload"]
    assert len(ours) > 25
    for name in ours:
        assert getattr(ftp, name) == getattr(mp, name), name  # a MAVProxy-only extension is not served
    op = mp.FTP_OP(7, 3, mp.OP_ReadFile, 5, 0, 1, 1234, bytearray(b"hello"))
    assert FtpOp.unpack(bytes(op.pack()).ljust(251, b"\0")) == FtpOp(
        7, 3, 5, 5, 0, 1, 1234, b"hello".ljust(239, b"\0")
    )
    assert FtpOp(7, 3, 5, 5, 0, 1, 1234, b"hello").pack()[:17] == bytes(op.pack())


@pytest.mark.parametrize("with_defaults", [False, True])
def test_param_file_decodes_with_mavproxys_decoder(with_defaults: bool) -> None:
    data = pack_params(PARAMS, DEFAULTS if with_defaults else None)
    decoded = param_ftp.ftp_param_decode(data)
    assert decoded is not None
    assert [(n.decode(), pytest.approx(v)) for n, v, _t in decoded.params] == PARAMS
    assert all(t == 4 for _n, _v, t in decoded.params)  # REAL32, as PARAM_VALUE sends them
    if with_defaults:
        assert {n.decode(): v for n, v, _t in decoded.defaults} == DEFAULTS
    else:
        assert decoded.defaults is None


def test_names_sharing_long_prefixes_and_sixteen_characters() -> None:
    names = ["SERVO10_FUNCTION", "SERVO11_FUNCTION", "SERVO1_FUNCTION", "S", "SERVO10_FUNCTIONX"[:16]]
    data = pack_params([(n, float(i)) for i, n in enumerate(names)])
    assert [n.decode() for n, _v, _t in param_ftp.ftp_param_decode(data).params] == names


def _request(op: FtpOp) -> object:
    return mav.MAVLink_file_transfer_protocol_message(0, 1, 1, list(op.pack()))


def _server() -> FtpServer:
    return FtpServer(system_id=1, component_id=1, params=lambda: PARAMS, defaults=lambda: DEFAULTS)


def _ops(sends: list) -> list[FtpOp]:
    assert all(s.to == GCS for s in sends)
    return [FtpOp.unpack(s.msg.payload) for s in sends]


def _open(server: FtpServer, path: bytes, seq: int = 10) -> FtpOp:
    (reply,) = _ops(
        server.handle(_request(FtpOp(seq, 0, ftp.OP_OpenFileRO, len(path), 0, 0, 0, path)), GCS, 0.0)
    )
    return reply


def test_unknown_file_is_file_not_found_as_qgc_expects() -> None:
    reply = _open(_server(), b"@SYS/threads.txt", seq=41)
    # QGC's "File Not Found" branch: NAK, size 1, error 10, seq = request seq + 1
    assert (reply.opcode, reply.size, reply.data[0], reply.seq, reply.req_opcode) == (
        ftp.OP_Nack,
        1,
        ftp.ERR_FileNotFound,
        42,
        ftp.OP_OpenFileRO,
    )


def test_open_burst_read_terminate() -> None:
    server = _server()
    opened = _open(server, b"@PARAM/param.pck?withdefaults=1")
    assert opened.opcode == ftp.OP_Ack and opened.size == 4
    (size,) = struct.unpack("<I", opened.data[:4])
    burst = _ops(
        server.handle(_request(FtpOp(11, opened.session, ftp.OP_BurstReadFile, 16, 0, 0, 0)), GCS, 0.1)
    )
    assert [op.burst_complete for op in burst] == [0] * (len(burst) - 1) + [1]
    data = b"".join(op.data[: op.size] for op in burst)
    assert len(data) == size and [op.seq for op in burst] == list(range(12, 12 + len(burst)))
    assert struct.unpack("<H", data[:2])[0] == ftp.PARAM_MAGIC_DEFAULTS
    eof = _ops(server.handle(_request(FtpOp(30, opened.session, ftp.OP_ReadFile, 100, 0, 0, size)), GCS, 0.2))
    assert (eof[0].opcode, eof[0].data[0]) == (ftp.OP_Nack, ftp.ERR_EndOfFile)
    read = _ops(server.handle(_request(FtpOp(31, opened.session, ftp.OP_ReadFile, 5, 0, 0, 2)), GCS, 0.3))
    assert read[0].data[: read[0].size] == data[2:7]
    done = _ops(
        server.handle(_request(FtpOp(32, opened.session, ftp.OP_TerminateSession, 0, 0, 0, 0)), GCS, 0.4)
    )
    assert done[0].opcode == ftp.OP_Ack
    again = _ops(server.handle(_request(FtpOp(33, opened.session, ftp.OP_ReadFile, 5, 0, 0, 0)), GCS, 0.5))
    assert (again[0].opcode, again[0].data[0]) == (ftp.OP_Nack, ftp.ERR_InvalidSession)


@pytest.mark.parametrize(
    ("opcode", "error"),
    [
        (ftp.OP_ListDirectory, ftp.ERR_FileNotFound),
        (ftp.OP_OpenFileWO, ftp.ERR_FileProtected),
        (ftp.OP_WriteFile, ftp.ERR_FileProtected),
        (ftp.OP_RemoveFile, ftp.ERR_FileProtected),
        (ftp.OP_CalcFileCRC32, ftp.ERR_UnknownCommand),
        (99, ftp.ERR_UnknownCommand),
    ],
)
def test_every_other_request_is_a_nak(opcode: int, error: int) -> None:
    path = b"@PARAM/param.pck"
    (reply,) = _ops(_server().handle(_request(FtpOp(1, 0, opcode, len(path), 0, 0, 0, path)), GCS, 0.0))
    assert (reply.opcode, reply.size, reply.data[0], reply.req_opcode) == (ftp.OP_Nack, 1, error, opcode)


def test_messages_for_another_vehicle_are_ignored() -> None:
    msg = mav.MAVLink_file_transfer_protocol_message(0, 2, 1, list(FtpOp(1, 0, 4, 0, 0, 0, 0).pack()))
    assert _server().handle(msg, GCS, 0.0) == []


# --- over UDP ----------------------------------------------------------------------------------


def _fetch(st: Station) -> tuple[bytes, float]:
    """Open, burst-read and close @PARAM/param.pck as QGC's FTPManager does; (file, seconds)."""
    start = time.monotonic()
    path = b"@PARAM/param.pck?withdefaults=1"
    st.mav.file_transfer_protocol_send(
        0,
        VEHICLE_SYSTEM,
        VEHICLE_COMPONENT,
        list(FtpOp(1, 0, ftp.OP_OpenFileRO, len(path), 0, 0, 0, path).pack()),
    )
    opened = FtpOp.unpack(st.wait_for("FILE_TRANSFER_PROTOCOL").payload)
    assert opened.opcode == ftp.OP_Ack
    (size,) = struct.unpack("<I", opened.data[:4])
    data = bytearray()
    seq = opened.seq
    while len(data) < size:
        req = FtpOp(seq, opened.session, ftp.OP_BurstReadFile, ftp.MAX_Payload, 0, 0, len(data))
        st.mav.file_transfer_protocol_send(0, VEHICLE_SYSTEM, VEHICLE_COMPONENT, list(req.pack()))
        while True:
            op = FtpOp.unpack(st.wait_for("FILE_TRANSFER_PROTOCOL").payload)
            assert op.opcode == ftp.OP_Ack and op.offset == len(data)
            data += op.data[: op.size]
            seq = op.seq
            if op.burst_complete:
                break
    bye = FtpOp(seq, opened.session, ftp.OP_TerminateSession, 0, 0, 0, 0)
    st.mav.file_transfer_protocol_send(0, VEHICLE_SYSTEM, VEHICLE_COMPONENT, list(bye.pack()))
    assert FtpOp.unpack(st.wait_for("FILE_TRANSFER_PROTOCOL").payload).opcode == ftp.OP_Ack
    return bytes(data), time.monotonic() - start


def test_pymavlink_fetches_the_parameters_by_ftp(tmp_path: Path) -> None:
    sim = start_sim(tmp_path / "state")
    st = Station(sim.port, 255)
    try:
        st.connect()
        st.param_set("PILOT_SPEED_Z", 0.4)
        data, seconds = _fetch(st)
        decoded = param_ftp.ftp_param_decode(data)
        values = {n.decode(): v for n, v, _t in decoded.params}
        v = load_vehicle("leonard")
        assert len(values) == len(build_param_table(v.autopilot, v.thrusters))
        assert values["PILOT_SPEED_Z"] == pytest.approx(0.4)
        assert {n.decode(): d for n, d, _t in decoded.defaults}["PILOT_SPEED_Z"] == pytest.approx(0.25)
        assert values["SYSID_THISMAV"] == 1.0
        assert seconds < 1.0  # measured ≈ 0.01 s on loopback
    finally:
        st.close()
        assert sim.stop() == 0


MAVPROXY = shutil.which("mavproxy.py")


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (see README)")
def test_mavproxy_fetches_the_parameters_by_ftp(tmp_path: Path) -> None:
    port = free_udp_port()
    sim = Proc(
        [sys.executable, "-m", "autopilot.cli", "sim", "--serve", "--speed", "1", "--gcs",
         f"udpout:127.0.0.1:{port}", "--state-dir", str(tmp_path / "state"), "--no-tlog"]
    )  # fmt: skip
    sim.wait_for("serving leonard", 30)
    v = load_vehicle("leonard")
    count = len(build_param_table(v.autopilot, v.thrusters))
    assert MAVPROXY is not None
    mp = Proc(
        [
            MAVPROXY,
            f"--master=udpin:127.0.0.1:{port}",
            "--no-state",
            "--default-modules=link,param,ftp,cmdlong",
        ],
        stdin=True,
    )
    try:
        mp.wait_for("Detected vehicle 1:1", 60)
        start = time.monotonic()
        mp.wait_for(f"Received {count} parameters (ftp)", 30)  # not the PARAM_REQUEST_LIST fallback
        assert time.monotonic() - start < 10.0
        mp.send("param show PILOT_SPEED_Z")
        assert float(mp.wait_for("PILOT_SPEED_Z", 20).split()[-1]) == pytest.approx(0.25)
    finally:
        mp.stop()
        assert sim.stop() == 0
