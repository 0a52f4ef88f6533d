"""Connection strings and the asyncio byte streams over real ptys (pyserial as the peer) and
loopback sockets."""

from __future__ import annotations

import asyncio
import os
import tty
from collections.abc import AsyncIterator, Callable
from pathlib import Path

import pytest
import serial

from firmware_bridge import transport
from firmware_bridge.connection import ConnectionSpec, parse_connection
from firmware_bridge.link import FirmwareLink, TopsideLink
from firmware_bridge.messages import ImuSample, PressureSample, ThrusterCommand, TopsideHeartbeat
from firmware_bridge.transport import ByteStream, open_pty_pair, open_stream, stream_from_fd
from tests.helpers import port_held
from tests.test_link_codec import sample_bytes

TIMEOUT_S = 5.0


# --------------------------------------------------------------------------- connection strings


@pytest.mark.parametrize(
    ("url", "spec"),
    [
        ("serial:/dev/ttyUSB0:115200", ConnectionSpec("serial", path="/dev/ttyUSB0", baud=115200)),
        ("serial:/dev/ttyACM0:57600", ConnectionSpec("serial", path="/dev/ttyACM0", baud=57600)),
        ("serial:./ttyV0", ConnectionSpec("serial", path="./ttyV0", baud=115200)),
        ("/dev/ttyUSB1", ConnectionSpec("serial", path="/dev/ttyUSB1", baud=115200)),
        ("pty:./ttyV0", ConnectionSpec("pty", path="./ttyV0")),
        ("udpin:0.0.0.0:14550", ConnectionSpec("udpin", host="0.0.0.0", port=14550)),
        ("udpout:192.168.2.1:14550", ConnectionSpec("udpout", host="192.168.2.1", port=14550)),
        ("udpout:[::1]:14550", ConnectionSpec("udpout", host="::1", port=14550)),
        ("tcp:localhost:5760", ConnectionSpec("tcp", host="localhost", port=5760)),
        ("tcpin:0.0.0.0:0", ConnectionSpec("tcpin", host="0.0.0.0", port=0)),
    ],
)
def test_parse_connection(url: str, spec: ConnectionSpec) -> None:
    assert parse_connection(url) == spec
    assert parse_connection(str(spec)) == spec  # str() is canonical and parses back


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("", "empty"),
        ("ttyUSB0", "no KIND: prefix"),
        ("bluetooth:aa:bb", "unknown kind"),
        ("serial:", "path is missing"),
        ("serial:/dev/ttyUSB0:fast", "baud must be a positive integer"),
        ("serial:/dev/ttyUSB0:0", "baud must be a positive integer"),
        ("pty:", "pty needs the path"),
        ("udpin:14550", "needs HOST:PORT"),
        ("udpout:host:port", "port must be an integer"),
        ("udpout:127.0.0.1:0", r"port must be in \[1, 65535\]"),
        ("tcpin:0.0.0.0:70000", r"port must be in \[0, 65535\]"),
        ("tcp::5760", "host is missing"),
        ("udpin:::1:14550", "in brackets"),
    ],
)
def test_parse_connection_errors(url: str, message: str) -> None:
    with pytest.raises(ValueError, match=message) as info:
        parse_connection(url)
    assert "expected serial:PATH" in str(info.value)


# --------------------------------------------------------------------------- helpers


async def read_until(stream: ByteStream, link: TopsideLink, count: int) -> list[object]:
    out: list[object] = []
    while len(out) < count:
        data = await asyncio.wait_for(stream.read(), TIMEOUT_S)
        assert data, "unexpected EOF"
        out += link.receive(data, 0.0)
    return out


@pytest.fixture
async def pty_master_and_serial() -> AsyncIterator[tuple[ByteStream, serial.Serial]]:
    """A real pty: our stream on the master, pyserial (as real firmware tools use) on the slave."""
    master, slave = os.openpty()
    tty.setraw(master)
    port = serial.Serial(os.ttyname(slave), 115200, timeout=TIMEOUT_S)
    os.close(slave)  # pyserial holds its own fd on the slave
    stream = await stream_from_fd(master)
    yield stream, port
    await stream.close()
    port.close()


# --------------------------------------------------------------------------- ptys


async def test_pty_firmware_to_topside_with_corruption_on_the_wire(
    pty_master_and_serial: tuple[ByteStream, serial.Serial],
) -> None:
    stream, port = pty_master_and_serial
    fw = FirmwareLink(sample_copies=1)  # the framing of single frames (copies: test_link_codec)
    samples = [sample_bytes(fw, k * 50) for k in range(6)]
    damaged = bytearray(samples[2])
    damaged[-5] ^= 0xFF  # inside the IMU frame
    wire = b"\x00\xfd\x13garbage" + b"".join([*samples[:2], bytes(damaged), *samples[3:]])
    await asyncio.to_thread(port.write, wire)
    link = TopsideLink()
    out = await read_until(stream, link, 11)  # 6 pressures + 5 IMUs survive
    imus = [m.time_boot_ms for m in out if isinstance(m, ImuSample)]
    assert imus == [0, 50, 150, 200, 250]
    assert sum(isinstance(m, PressureSample) for m in out) == 6
    assert link.health.crc_errors == 1
    assert link.health.dropped_bytes == 10 + 34


async def test_pty_topside_to_firmware(pty_master_and_serial: tuple[ByteStream, serial.Serial]) -> None:
    stream, port = pty_master_and_serial
    top = TopsideLink()
    data = top.encode_heartbeat(TopsideHeartbeat(True)) + b"".join(
        top.encode_command(ThrusterCommand(k * 50, (1500 + k,) * 6)) for k in range(20)
    )
    await stream.write(data)
    received = await asyncio.to_thread(port.read, len(data))
    assert received == data  # raw mode: not a byte changed (no \n → \r\n, no echo)
    fw = FirmwareLink(output_count=6)
    msgs = fw.receive(received, 0.0)
    assert msgs[:2] == [TopsideHeartbeat(True)] * 2  # the heartbeat twice; command copies ignored
    assert [m.pwm_us[0] for m in msgs[2:]] == [1500 + k for k in range(20)]


async def test_serial_url_on_a_pty_slave_both_ways() -> None:
    master, slave_path = open_pty_pair()
    top = await stream_from_fd(master)
    fw = await open_stream(f"serial:{slave_path}:115200")
    try:
        assert fw.description == f"serial:{slave_path}:115200"
        big = bytes(range(256)) * 200  # larger than the pty buffer: write must wait, not fail
        writer = asyncio.create_task(fw.write(big))
        got = bytearray()
        while len(got) < len(big):
            got += await asyncio.wait_for(top.read(), TIMEOUT_S)
        await asyncio.wait_for(writer, TIMEOUT_S)
        assert bytes(got) == big
        await top.write(b"\xfdhello")
        assert await asyncio.wait_for(fw.read(), TIMEOUT_S) == b"\xfdhello"
    finally:
        await fw.close()
        await top.close()


@pytest.mark.parametrize("flush_input", [True, False])
async def test_serial_open_flushes_earlier_input_unless_asked_not_to(flush_input: bool) -> None:
    master, slave_path = open_pty_pair()
    top = await stream_from_fd(master)
    await top.write(b"early heartbeat")  # written before the serial side opens
    fw = await open_stream(f"serial:{slave_path}", flush_input=flush_input)
    try:
        await top.write(b"|later")
        got = bytearray()
        while not got.endswith(b"|later"):
            got += await asyncio.wait_for(fw.read(), TIMEOUT_S)
        assert bytes(got) == (b"|later" if flush_input else b"early heartbeat|later")
    finally:
        await fw.close()
        await top.close()


async def test_serial_side_sees_eof_when_the_master_closes() -> None:
    master, slave_path = open_pty_pair()
    top = await stream_from_fd(master)
    fw = await open_stream(f"serial:{slave_path}")
    pending = asyncio.create_task(fw.read())
    await asyncio.sleep(0)  # let the read block on the empty pty
    await top.close()
    assert await asyncio.wait_for(pending, TIMEOUT_S) == b""
    assert await fw.read() == b""
    await fw.close()


async def test_close_wakes_a_pending_read() -> None:
    master, _ = open_pty_pair()
    stream = await stream_from_fd(master)
    pending = asyncio.create_task(stream.read())
    await asyncio.sleep(0)
    await stream.close()
    assert await asyncio.wait_for(pending, TIMEOUT_S) == b""
    await stream.close()  # idempotent
    with pytest.raises(ConnectionError):
        await stream.write(b"x")


async def test_a_reader_that_keeps_up_registers_its_fd_once() -> None:
    """Ping-pong over a real pty, both ends FdStreams, each read waiting before the peer writes:
    the reader is woken with the bytes the readable callback read, so the fd is registered once
    for the whole exchange (no epoll register/unregister per read, issue 9) and nothing is lost
    or reordered."""
    master, slave_path = open_pty_pair()
    top = await stream_from_fd(master)
    fw = await open_stream(f"serial:{slave_path}")

    async def exchange(reader: ByteStream, writer: ByteStream, msg: bytes) -> None:
        pending = asyncio.create_task(reader.read())
        await until(lambda: reader._read_waiter is not None)  # type: ignore[attr-defined]
        await writer.write(msg)
        got = await asyncio.wait_for(pending, TIMEOUT_S)
        while len(got) < len(msg):
            got += await asyncio.wait_for(reader.read(), TIMEOUT_S)
        assert got == msg

    try:
        for k in range(200):
            await exchange(top, fw, b"ping %d;" % k)
            await exchange(fw, top, b"pong %d;" % k)
        assert top.reader_registrations == 1
        assert fw.reader_registrations == 1  # type: ignore[attr-defined]
    finally:
        await fw.close()
        await top.close()


async def until(condition: Callable[[], bool], turns: int = 1000) -> None:
    """Let the event loop run until ``condition()`` holds (a bounded number of turns)."""
    for _ in range(turns):
        if condition():
            return
        await asyncio.sleep(0)
    raise AssertionError("condition not reached")


async def test_bytes_for_a_busy_reader_wait_in_order_and_a_full_backlog_pauses_reading(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A pipe (its bytes readable at once): while nobody reads, the callback keeps what arrives;
    past the backlog cap it stops reading (the kernel's buffer pushes back), and the next read
    returns everything in order and resumes."""
    monkeypatch.setattr(transport, "_PENDING_MAX", 100)
    r, w = os.pipe()
    stream = await stream_from_fd(r, "pipe")
    try:
        first = asyncio.create_task(stream.read())
        await until(lambda: stream._reading)  # the read waits: the fd is registered
        os.write(w, b"a" * 50)
        assert await asyncio.wait_for(first, TIMEOUT_S) == b"a" * 50
        os.write(w, b"b" * 60)  # nobody reads now: kept
        await until(lambda: len(stream._pending) == 60)
        os.write(w, b"c" * 60)  # 120 > 100: kept, and reading pauses
        await until(lambda: not stream._reading)
        os.write(w, b"d" * 10)  # stays in the pipe while paused
        assert await stream.read() == b"b" * 60 + b"c" * 60
        assert stream._reading and stream.reader_registrations == 2
        assert await asyncio.wait_for(stream.read(), TIMEOUT_S) == b"d" * 10
        os.close(w)
        assert await asyncio.wait_for(stream.read(), TIMEOUT_S) == b""  # EOF
    finally:
        await stream.close()


async def test_a_serial_port_another_process_holds_is_refused_naming_it() -> None:
    """Two topsides on one link would both command the thrusters: the port is opened with an
    exclusive lock, and a second opener is told who holds it; once it is free it opens."""
    master, slave_path = open_pty_pair()
    top = await stream_from_fd(master)
    with port_held(slave_path) as holder:
        with pytest.raises(ConnectionError) as refused:
            await open_stream(f"serial:{slave_path}")
        assert f"serial port {slave_path} is in use by another process (PID {holder.pid} python" in str(
            refused.value
        )
        assert "only one program may drive the link" in str(refused.value)
    fw = await open_stream(f"serial:{slave_path}")
    await fw.close()
    await top.close()


async def test_pty_url_symlinks_the_slave_for_a_pyserial_peer(tmp_path: Path) -> None:
    link_path = tmp_path / "ttyV0"
    link_path.symlink_to("/nonexistent")  # a stale link from an earlier run is replaced
    stream = await open_stream(f"pty:{link_path}")
    try:
        assert link_path.is_symlink() and os.readlink(link_path) == stream.slave_path  # type: ignore[attr-defined]
        peer = serial.Serial(str(link_path), 115200, timeout=TIMEOUT_S)
        try:
            await stream.write(b"to peer\n")
            assert await asyncio.to_thread(peer.read, 8) == b"to peer\n"
            await asyncio.to_thread(peer.write, b"to sitl\n")
            assert await asyncio.wait_for(stream.read(), TIMEOUT_S) == b"to sitl\n"
        finally:
            peer.close()
        # the peer left; the master does not see EOF (it holds the slave) and a new peer can come
        peer2 = serial.Serial(str(link_path), 115200, timeout=TIMEOUT_S)
        await asyncio.to_thread(peer2.write, b"again")
        assert await asyncio.wait_for(stream.read(), TIMEOUT_S) == b"again"
        peer2.close()
    finally:
        await stream.close()
    assert not link_path.exists() and not link_path.is_symlink()


async def test_pty_url_refuses_to_replace_a_regular_file(tmp_path: Path) -> None:
    target = tmp_path / "notalink"
    target.write_text("keep me")
    with pytest.raises(FileExistsError):
        await open_stream(f"pty:{target}")
    assert target.read_text() == "keep me"


async def test_serial_open_failure_is_a_clear_connection_error(tmp_path: Path) -> None:
    with pytest.raises(ConnectionError, match="cannot open serial port"):
        await open_stream(f"serial:{tmp_path / 'missing'}")


# --------------------------------------------------------------------------- sockets


async def test_udp_loopback_round_trip() -> None:
    server = await open_stream("udpin:127.0.0.1:0")
    port = int(server.description.rsplit(":", 1)[1])
    client = await open_stream(f"udpout:127.0.0.1:{port}")
    try:
        await server.write(b"nobody yet")  # udpin with no peer: dropped, no error
        fw, top = FirmwareLink(), TopsideLink()
        await client.write(sample_bytes(fw, 0))
        out = top.receive(await asyncio.wait_for(server.read(), TIMEOUT_S), 0.0)
        assert [type(m) for m in out] == [PressureSample, ImuSample]
        await server.write(b"reply")  # udpin answers the last peer heard from
        assert await asyncio.wait_for(client.read(), TIMEOUT_S) == b"reply"
    finally:
        await client.close()
        await server.close()
    assert await server.read() == b""


async def test_tcp_one_peer_at_a_time() -> None:
    server = await open_stream("tcpin:127.0.0.1:0")
    port = int(server.description.rsplit(":", 1)[1])
    first = await open_stream(f"tcp:127.0.0.1:{port}")
    try:
        await first.write(b"one")
        assert await asyncio.wait_for(server.read(), TIMEOUT_S) == b"one"
        second = await open_stream(f"tcp:127.0.0.1:{port}")
        assert await asyncio.wait_for(second.read(), TIMEOUT_S) == b""  # turned away
        await second.close()
        await server.write(b"back")
        assert await asyncio.wait_for(first.read(), TIMEOUT_S) == b"back"
        await first.close()
        third = await open_stream(f"tcp:127.0.0.1:{port}")  # the next peer is served
        await third.write(b"three")
        assert await asyncio.wait_for(server.read(), TIMEOUT_S) == b"three"
        await third.close()
    finally:
        await server.close()


async def test_tcp_connect_refused_is_a_connection_error() -> None:
    server = await open_stream("tcpin:127.0.0.1:0")
    port = int(server.description.rsplit(":", 1)[1])
    await server.close()
    with pytest.raises(ConnectionError, match="cannot connect"):
        await open_stream(f"tcp:127.0.0.1:{port}")
