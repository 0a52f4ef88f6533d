"""Floods from strangers against a signing vehicle (`autopilot sim --serve --signing-key`), real
loopback UDP: 64 source ports at 200 and 5,000 frames/s, and a PARAM_SET flood at 5,000/s from
a station that has the key. The owner keeps HEARTBEAT at 1 Hz with no gap over 1.5 s, ATTITUDE
at >= 90 % of its 10 Hz, and its parameter reads are answered within 1 s.
"""

from __future__ import annotations

import itertools
import re
import socket
import threading
import time
from pathlib import Path

import pytest

from autopilot.gcs.signing import passphrase_to_key, timestamp_from_unix
from autopilot.gcs.signing_files import write_key_file
from tests.e2e_helpers import GcsClient
from tests.gcs_helpers import SimService, mav
from tests.helpers import free_udp_port

KEY = passphrase_to_key("flood-owner")
WRONG = passphrase_to_key("flood-stranger")
WINDOW_S = 10.0
PORTS = 64


def stranger_frames(kind: str) -> list[bytes]:
    """One frame per source port (different system ids), as a stranger would send them."""
    frames = []
    for i in range(PORTS):
        enc = mav.MAVLink(None, srcSystem=1 + i, srcComponent=190)
        if kind == "wrong-key" and i % 2:
            enc.signing.secret_key = WRONG
            enc.signing.sign_outgoing = True
            enc.signing.timestamp = timestamp_from_unix(time.time())
        msgs = [
            mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
            mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0),
            mav.MAVLink_param_request_list_message(1, 1),
        ]
        frames.append(msgs[i % 3].pack(enc))
    return frames


class Flood(threading.Thread):
    """``rate_hz`` frames a second, round-robin over the sockets and the frames, in 10 ms batches."""

    def __init__(self, port: int, rate_hz: float, frames: list[bytes], sockets: list[socket.socket]) -> None:
        super().__init__(daemon=True)
        self.port, self.rate_hz, self.frames, self.sockets = port, rate_hz, frames, sockets
        self.stop = threading.Event()
        self.sent = 0

    def run(self) -> None:
        start = time.monotonic()
        while not self.stop.is_set():
            due = int((time.monotonic() - start) * self.rate_hz)
            while self.sent < due:
                sock = self.sockets[self.sent % len(self.sockets)]
                try:
                    sock.sendto(self.frames[self.sent % len(self.frames)], ("127.0.0.1", self.port))
                except OSError:
                    pass  # a full socket buffer: the flood is as hard as the kernel lets it be
                self.sent += 1
            self.stop.wait(0.01)


@pytest.mark.parametrize(
    ("kind", "rate_hz"),
    [("unsigned", 200.0), ("wrong-key", 5000.0), ("param-set", 5000.0)],
    ids=["unsigned-200", "unsigned-and-wrong-key-5000", "signed-param-set-5000"],
)
def test_the_owner_keeps_its_telemetry_under_a_flood(tmp_path: Path, kind: str, rate_hz: float) -> None:
    key = tmp_path / "k"
    write_key_file(key, KEY, overwrite=False)
    sim = SimService(tmp_path / "state", free_udp_port(), "--signing-key", str(key))
    sockets = [
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(PORTS if kind != "param-set" else 1)
    ]
    if kind == "param-set":  # a station with the key, hammering PARAM_SET
        enc = mav.MAVLink(None, srcSystem=250, srcComponent=190)
        enc.signing.secret_key, enc.signing.sign_outgoing = KEY, True
        enc.signing.timestamp = timestamp_from_unix(time.time())
        frames = [
            mav.MAVLink_param_set_message(
                1, 1, b"RAC_Z_GAMMA", 400.0 + (n % 2), mav.MAV_PARAM_TYPE_REAL32
            ).pack(enc)
            for n in range(int(rate_hz * (WINDOW_S + 2)))
        ]
        flood = Flood(sim.port, rate_hz, frames, sockets)
    else:
        flood = Flood(sim.port, rate_hz, stranger_frames(kind), sockets)
    owner = None
    try:
        sim.wait_for_line("serving leonard", 30.0)
        owner = GcsClient(f"udpout:127.0.0.1:{sim.port}", source_system=255)
        owner.conn.setup_signing(KEY, sign_outgoing=True)
        owner.connect()
        flood.start()
        owner.wait_for("HEARTBEAT")
        owner.drain()
        heartbeats: list[float] = []
        attitudes = 0
        read_s: list[float] = []
        lost = 0
        end = time.monotonic() + WINDOW_S
        next_read = time.monotonic() + 1.0
        asked_at = None
        while (now := time.monotonic()) < end:
            if asked_at is not None and now - asked_at > 1.0:  # no answer within 1 s: lost; ask again
                lost += 1
                asked_at = None
            if asked_at is None and now >= next_read:
                owner.send("param_request_read", 1, 1, b"FS_GCS_TOUT", -1)
                asked_at = now
            try:
                msg = owner.inbox.get(timeout=0.05)
            except Exception:
                continue
            kind_ = msg.get_type()
            if kind_ == "HEARTBEAT" and msg.get_srcSystem() == 1:
                heartbeats.append(time.monotonic())
            elif kind_ == "ATTITUDE":
                attitudes += 1
            elif kind_ == "PARAM_VALUE" and msg.param_id == "FS_GCS_TOUT" and asked_at is not None:
                read_s.append(time.monotonic() - asked_at)
                asked_at, next_read = None, time.monotonic() + 1.0
        flood.stop.set()
        flood.join()
        gaps = [b - a for a, b in itertools.pairwise(heartbeats)]
        print(
            f"{kind} at {rate_hz:.0f}/s (sent {flood.sent / WINDOW_S:.0f}/s): {len(heartbeats)} HEARTBEAT,"
            f" max gap {max(gaps, default=float('inf')):.2f} s, ATTITUDE {attitudes / WINDOW_S:.1f} Hz,"
            f" reads answered in max {max(read_s, default=float('inf')):.3f} s ({len(read_s)}, {lost} lost)"
        )
        assert len(heartbeats) >= WINDOW_S - 1 and max(gaps, default=float("inf")) <= 1.5
        assert attitudes >= 0.9 * 10.0 * WINDOW_S
        # a GCS asks again after a second; on a loaded machine the kernel may drop a request in a
        # 5,000/s flood before the vehicle reads it (measured: 0 lost alone, 1 of 5 in the full suite)
        assert len(read_s) >= 4 and lost <= 0.25 * (len(read_s) + lost)
        assert max(read_s, default=float("inf")) <= 1.0
    finally:
        flood.stop.set()
        if owner is not None:
            owner.close()
        for s in sockets:
            s.close()
        assert sim.stop() == 0
    out = sim.output()
    assert "Traceback" not in out
    line = next(x for x in reversed(out.splitlines()) if "gcs security:" in x)
    counts = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}
    print(f"sent {flood.sent}; {line.split('gcs security: ')[1]}")
    # (on a loaded machine the kernel drops part of a 5,000/s flood before the vehicle reads it:
    # the counts are judged against what arrived, and against half of what was sent)
    if kind == "param-set":  # beyond the burst of 100 and 50/s, dropped and counted
        taken = counts["signed"] - counts["rate_limited"]  # PARAM_SETs applied, plus the owner's
        assert counts["rate_limited"] >= 0.5 * flood.sent
        assert taken <= 100 + 50 * (WINDOW_S + 5) + 100
    else:
        assert counts["unsigned"] + counts["bad_signature"] >= 0.5 * flood.sent
