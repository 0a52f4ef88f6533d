"""asyncio byte streams behind the connection strings of ``firmware_bridge.connection``.

Thin shells: they move bytes and nothing else (framing is ``firmware_bridge.link``'s job). No
threads: file descriptors (serial, pty) are non-blocking and waited on with
``loop.add_reader``/``add_writer``; sockets use asyncio's own transports.

Semantics every stream shares (:class:`ByteStream`):

- ``read()`` returns the next chunk (≥ 1 byte), or ``b""`` once the stream is closed or at EOF;
- ``write(data)`` sends all of ``data`` (whole, never interleaved with another ``write``), or
  raises ``ConnectionError`` when the peer is gone; a socket with no peer yet (``udpin``,
  ``tcpin``) drops the data, as a UART with nobody listening would;
- ``close()`` is idempotent and wakes a pending ``read()`` with ``b""``.

Pseudo-terminals: both ends are put in raw mode (a cooked pty turns ``\\n`` into ``\\r\\n`` and
echoes). :func:`open_pty_pair` keeps its own fd on the slave open until the master's stream is
closed, so the master never reads EIO (or spins on POLLHUP) while the peer has not opened the
slave yet, or between two peers.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import os
import termios
import tty
from collections.abc import Callable
from pathlib import Path
from typing import Protocol, runtime_checkable

from firmware_bridge.connection import ConnectionSpec, parse_connection

__all__ = [
    "ByteStream",
    "FdStream",
    "TcpClientStream",
    "TcpServerStream",
    "UdpStream",
    "open_pty_pair",
    "open_stream",
    "stream_from_fd",
]

_READ_SIZE = 65536
_PENDING_MAX = 1 << 20  # bytes an FdStream keeps for a busy consumer before it stops reading
_UDP_QUEUE = 1024  # datagrams held for a slow reader before the oldest is dropped
_EOF_ERRNOS = (errno.EIO, errno.ENXIO, errno.EBADF)  # a pty/serial whose other side is gone


@runtime_checkable
class ByteStream(Protocol):
    description: str

    async def read(self) -> bytes: ...

    async def write(self, data: bytes) -> None: ...

    async def close(self) -> None: ...


# --------------------------------------------------------------------------- file descriptors

# master fd → the slave fd open_pty_pair keeps open (closed with the master's stream)
_held_slaves: dict[int, int] = {}


def open_pty_pair() -> tuple[int, str]:
    """A pseudo-terminal pair in raw mode: (master fd, slave path).

    The peer opens the slave path (e.g. ``autopilot-sitl --link serial:/dev/pts/N``); wrap the
    master with :func:`stream_from_fd`, whose ``close()`` also closes the slave fd held here.
    """
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)  # the line discipline lives with the slave; a peer opening it plainly gets raw bytes
    _held_slaves[master] = slave
    return master, os.ttyname(slave)


class FdStream:
    """A :class:`ByteStream` over a non-blocking file descriptor (pty master, serial device).

    One reader at a time; writers are serialised by a lock so frames never interleave.

    The fd stays registered with the event loop for reading from the first read that has to
    wait until the stream is closed, and the loop's readable callback does the ``os.read``
    itself (everything available, up to 64 KiB), as a protocol's ``data_received`` would: the
    waiting reader wakes with the bytes already read, one loop iteration and one ``os.read``
    per wake-up, and the drained fd is not reported again, so a level-triggered poll neither
    spins nor calls back twice and no read registers or unregisters anything. Bytes that arrive
    while the consumer is busy are kept for its next ``read``; only when more than
    ``_PENDING_MAX`` of them wait is the registration paused (back-pressure on the peer through
    the kernel's buffer), and the next read resumes it.
    A write is one ``os.write`` when the fd takes it whole; the writer is registered only while a
    write waits for room.
    """

    def __init__(
        self,
        fd: int,
        description: str,
        *,
        on_close: Callable[[], None] | None = None,
        close_fd: bool = True,
        slave_path: str | None = None,
    ) -> None:
        os.set_blocking(fd, False)
        if os.isatty(fd):
            _read_returns_eagain(fd)
        self.description = description
        self.slave_path = slave_path
        """for ``pty:PATH``: the slave device the symlink points at."""
        self._fd = fd
        self._on_close = on_close
        self._close_fd = close_fd  # False when the owner (pyserial) closes it in on_close
        self._loop = asyncio.get_running_loop()
        self._closed = False
        self._eof = False
        self._read_waiter: asyncio.Future[None] | None = None
        self._pending = bytearray()  # read by the callback, not yet returned by read()
        self._read_error: OSError | None = None  # raised by the callback's os.read, for read()
        self._write_waiter: asyncio.Future[None] | None = None
        self._reading = False  # the fd is registered with the loop for reading
        self._write_lock = asyncio.Lock()
        self.reader_registrations = 0
        """times the fd was registered for reading (1 for a reader that keeps up)."""

    @property
    def fd(self) -> int:
        return self._fd

    async def read(self) -> bytes:
        while True:
            if self._closed:
                return b""
            if self._pending:
                data = bytes(self._pending)
                self._pending.clear()
                if not self._reading and not self._eof:
                    self._start_reading()  # paused on a full backlog: resume
                return data
            if self._read_error is not None:
                exc, self._read_error = self._read_error, None
                raise exc
            if self._eof:
                return b""
            if not self._reading:
                # nothing registered yet (or resumed after a pause): what the kernel holds now
                if self._read_now():
                    continue
                self._start_reading()
            await self._wait_readable()

    def _read_now(self) -> bool:
        """One ``os.read`` into the pending bytes; False when the fd had nothing (EAGAIN)."""
        try:
            data = os.read(self._fd, _READ_SIZE)
        except BlockingIOError:
            return False
        except OSError as exc:
            if exc.errno in _EOF_ERRNOS:
                self._eof = True
            else:
                self._read_error = exc
            self._stop_reading()
            return True
        if data:
            self._pending += data
        else:
            self._eof = True
            self._stop_reading()
        return True

    def _start_reading(self) -> None:
        self._loop.add_reader(self._fd, self._on_readable)
        self._reading = True
        self.reader_registrations += 1

    def _stop_reading(self) -> None:
        if self._reading:
            self._loop.remove_reader(self._fd)
            self._reading = False

    async def _wait_readable(self) -> None:
        fut: asyncio.Future[None] = self._loop.create_future()
        self._read_waiter = fut
        try:
            await fut
        finally:
            self._read_waiter = None

    def _on_readable(self) -> None:
        if not self._read_now():
            return  # spurious wake-up: nothing to read
        if len(self._pending) > _PENDING_MAX:
            self._stop_reading()  # nobody drains it: let the kernel's buffer push back
        fut = self._read_waiter
        if fut is not None and not fut.done():
            fut.set_result(None)

    async def write(self, data: bytes) -> None:
        view = memoryview(data)
        async with self._write_lock:
            while view:
                if self._closed:
                    raise ConnectionError(f"{self.description}: closed")
                try:
                    n = os.write(self._fd, view)
                except BlockingIOError:
                    await self._wait_writable()
                    continue
                except OSError as exc:
                    if exc.errno in _EOF_ERRNOS:
                        raise ConnectionError(f"{self.description}: the other side is gone") from None
                    raise
                view = view[n:]

    async def _wait_writable(self) -> None:
        fut: asyncio.Future[None] = self._loop.create_future()
        self._write_waiter = fut
        self._loop.add_writer(self._fd, _wake, fut)
        try:
            await fut
        finally:
            if not self._closed:
                self._loop.remove_writer(self._fd)
            self._write_waiter = None

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for fut in (self._read_waiter, self._write_waiter):
            if fut is not None:
                _wake(fut)
        self._loop.remove_reader(self._fd)
        self._loop.remove_writer(self._fd)
        self._reading = False
        if self._close_fd:
            with contextlib.suppress(OSError):
                os.close(self._fd)
        slave = _held_slaves.pop(self._fd, None)
        if slave is not None:
            with contextlib.suppress(OSError):
                os.close(slave)
        if self._on_close is not None:
            self._on_close()


def _read_returns_eagain(fd: int) -> None:
    """VMIN=1, VTIME=0: with VMIN=0 (pyserial's ``timeout=0``) an empty tty read returns 0 bytes,
    indistinguishable from EOF; with VMIN=1 a non-blocking read says EAGAIN, and 0 means hang-up."""
    attrs = termios.tcgetattr(fd)
    cc = attrs[6]
    if cc[termios.VMIN] != 1 or cc[termios.VTIME] != 0:
        cc[termios.VMIN] = 1
        cc[termios.VTIME] = 0
        termios.tcsetattr(fd, termios.TCSANOW, attrs)


def _wake(fut: asyncio.Future[None]) -> None:
    if not fut.done():
        fut.set_result(None)


async def stream_from_fd(fd: int, description: str | None = None) -> FdStream:
    """Wrap an already-open fd (e.g. the pty master of :func:`open_pty_pair`); it is made non-blocking."""
    return FdStream(fd, description or f"fd:{fd}")


async def _open_serial(spec: ConnectionSpec, *, flush_input: bool) -> FdStream:
    import serial  # pyserial: only for opening and configuring the port (baud, raw, 8N1)

    class KeepInputSerial(serial.Serial):
        def _reset_input_buffer(self) -> None:
            pass  # pyserial 3.5's open() calls this (tcflush); keep what the peer already sent

    assert spec.path is not None
    cls = serial.Serial if flush_input else KeepInputSerial
    try:
        # exclusive: an flock on the device, so that a second topside (a manual `autopilot run`
        # beside the service, a stale process reconnecting) cannot share the link and send its
        # own thruster commands between ours
        port = cls(spec.path, spec.baud or 115200, timeout=0, write_timeout=0, exclusive=True)
    except (serial.SerialException, OSError, ValueError) as exc:
        if isinstance(exc, serial.SerialException) and exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
            raise ConnectionError(
                f"serial port {spec.path} is in use by another process{_holders(spec.path)}: "
                "only one program may drive the link"
            ) from None
        raise ConnectionError(f"cannot open serial port {spec.path}: {exc}") from None
    return FdStream(port.fileno(), str(spec), on_close=port.close, close_fd=False)


def _holders(path: str) -> str:
    """' (PID 123 autopilot, …)': the other processes with ``path`` open, read from /proc."""
    try:
        target = os.path.realpath(path)
        found = []
        for pid in filter(str.isdigit, os.listdir("/proc")):
            if int(pid) == os.getpid():
                continue
            with contextlib.suppress(OSError):
                fds = Path(f"/proc/{pid}/fd")
                if any(os.readlink(fd) == target for fd in fds.iterdir()):
                    name = Path(f"/proc/{pid}/comm").read_text().strip()
                    found.append(f"PID {pid} {name}")
    except OSError:
        return ""
    return f" ({', '.join(found)})" if found else ""


async def _open_pty(spec: ConnectionSpec) -> FdStream:
    assert spec.path is not None
    link = Path(spec.path)
    if link.is_symlink():
        link.unlink()  # left by an earlier run
    elif link.exists():
        raise FileExistsError(f"pty: {link} exists and is not a symlink; refusing to replace it")
    master, slave_path = open_pty_pair()
    try:
        link.symlink_to(slave_path)
    except OSError:
        os.close(_held_slaves.pop(master))
        os.close(master)
        raise

    def unlink() -> None:
        with contextlib.suppress(OSError):
            if link.is_symlink() and os.readlink(link) == slave_path:
                link.unlink()

    return FdStream(master, f"{spec} ({slave_path})", on_close=unlink, slave_path=slave_path)


# --------------------------------------------------------------------------- UDP


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, stream: UdpStream) -> None:
        self._stream = stream

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self._stream._received(data, addr)

    def error_received(self, exc: Exception) -> None:
        pass  # ICMP port unreachable while nobody listens yet: not an error of the link

    def connection_lost(self, exc: Exception | None) -> None:
        self._stream._queue_eof()


class UdpStream:
    """``udpin`` (replies to the last peer heard from) or ``udpout`` (sends to the address)."""

    def __init__(self, description: str) -> None:
        self.description = description
        self._queue: asyncio.Queue[bytes] = asyncio.Queue()
        self._transport: asyncio.DatagramTransport | None = None
        self._peer: tuple[str, int] | None = None
        self._connected = False
        self._closed = False
        self.dropped_datagrams = 0

    @classmethod
    async def open(cls, spec: ConnectionSpec) -> UdpStream:
        loop = asyncio.get_running_loop()
        assert spec.host is not None and spec.port is not None
        stream = cls(str(spec))
        try:
            if spec.kind == "udpin":
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(stream), local_addr=(spec.host, spec.port)
                )
            else:
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(stream), remote_addr=(spec.host, spec.port)
                )
                stream._connected = True
        except OSError as exc:
            raise ConnectionError(f"cannot open {spec}: {exc}") from None
        stream._transport = transport
        if spec.kind == "udpin":
            host, port = transport.get_extra_info("sockname")[:2]
            stream.description = f"udpin:{host}:{port}"
        return stream

    @property
    def local_address(self) -> tuple[str, int]:
        assert self._transport is not None
        return self._transport.get_extra_info("sockname")[:2]

    def _received(self, data: bytes, addr: tuple[str, int]) -> None:
        if not data or self._closed:
            return
        if not self._connected:
            self._peer = addr
        if self._queue.qsize() >= _UDP_QUEUE:
            self._queue.get_nowait()  # a slow reader wants the newest data, not the oldest
            self.dropped_datagrams += 1
        self._queue.put_nowait(data)

    def _queue_eof(self) -> None:
        self._queue.put_nowait(b"")

    async def read(self) -> bytes:
        if self._closed:
            return b""
        data = await self._queue.get()
        if not data:
            self._queue.put_nowait(b"")  # keep answering b"" to later reads
        return data

    async def write(self, data: bytes) -> None:
        if self._closed or self._transport is None:
            raise ConnectionError(f"{self.description}: closed")
        if self._connected:
            self._transport.sendto(data)
        elif self._peer is not None:
            self._transport.sendto(data, self._peer)
        # udpin with no peer heard from yet: nobody to send to

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._transport is not None:
            self._transport.close()
        self._queue_eof()


# --------------------------------------------------------------------------- TCP


class TcpClientStream:
    """``tcp:HOST:PORT``: one connection; EOF when the server closes it."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, description: str) -> None:
        self.description = description
        self._reader = reader
        self._writer = writer
        self._closed = False

    @classmethod
    async def open(cls, spec: ConnectionSpec) -> TcpClientStream:
        try:
            reader, writer = await asyncio.open_connection(spec.host, spec.port)
        except OSError as exc:
            raise ConnectionError(f"cannot connect to {spec}: {exc}") from None
        return cls(reader, writer, str(spec))

    async def read(self) -> bytes:
        if self._closed:
            return b""
        try:
            return await self._reader.read(_READ_SIZE)
        except ConnectionError:
            return b""

    async def write(self, data: bytes) -> None:
        if self._closed:
            raise ConnectionError(f"{self.description}: closed")
        self._writer.write(data)
        await self._writer.drain()

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._writer.close()
        with contextlib.suppress(OSError, ConnectionError):
            await self._writer.wait_closed()


class TcpServerStream:
    """``tcpin:HOST:PORT``: serves one peer at a time; a second peer is turned away while the
    first is connected.

    ``read()`` waits for a peer and, when it leaves, for the next one; ``b""`` only after close.
    """

    def __init__(self, description: str) -> None:
        self.description = description
        self._server: asyncio.Server | None = None
        self._peer: tuple[asyncio.StreamReader, asyncio.StreamWriter] | None = None
        self._changed = asyncio.Event()
        self._closed = False
        self.refused_peers = 0

    @classmethod
    async def open(cls, spec: ConnectionSpec) -> TcpServerStream:
        stream = cls(str(spec))
        try:
            stream._server = await asyncio.start_server(stream._accept, spec.host, spec.port)
        except OSError as exc:
            raise ConnectionError(f"cannot listen on {spec}: {exc}") from None
        host, port = stream.local_address
        stream.description = f"tcpin:{host}:{port}"
        return stream

    @property
    def local_address(self) -> tuple[str, int]:
        assert self._server is not None
        return self._server.sockets[0].getsockname()[:2]

    def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self._closed or (self._peer is not None and not self._peer[0].at_eof()):
            self.refused_peers += 1
            writer.close()
            return
        self._drop_peer()  # one that left without anybody reading its EOF yet
        self._peer = (reader, writer)
        self._changed.set()

    def _drop_peer(self) -> None:
        if self._peer is not None:
            self._peer[1].close()
            self._peer = None

    async def read(self) -> bytes:
        while not self._closed:
            if self._peer is None:
                self._changed.clear()
                await self._changed.wait()
                continue
            reader = self._peer[0]
            try:
                data = await reader.read(_READ_SIZE)
            except ConnectionError:
                data = b""
            if data:
                return data
            if self._peer is not None and self._peer[0] is reader:
                self._drop_peer()  # that peer left; wait for the next
        return b""

    async def write(self, data: bytes) -> None:
        if self._closed:
            raise ConnectionError(f"{self.description}: closed")
        if self._peer is None:
            return  # nobody connected: drop, as a UART with no listener
        writer = self._peer[1]
        try:
            writer.write(data)
            await writer.drain()
        except ConnectionError:
            self._drop_peer()

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._drop_peer()
        self._changed.set()
        if self._server is not None:
            self._server.close()
            with contextlib.suppress(OSError):
                await self._server.wait_closed()


# --------------------------------------------------------------------------- entry point


async def open_stream(url: str | ConnectionSpec, *, flush_input: bool = True) -> ByteStream:
    """Open the stream a connection string names (``ValueError`` for a bad string,
    ``ConnectionError``/``OSError`` when the device or socket cannot be opened).

    ``flush_input`` (serial only): drop bytes that arrived before the port was opened, as
    pyserial does. The topside wants that (no stale samples); the SITL's firmware opens with
    ``False`` so the HEARTBEAT a topside sent first is not lost and lockstep starts at once.
    """
    spec = url if isinstance(url, ConnectionSpec) else parse_connection(url)
    if spec.kind == "serial":
        return await _open_serial(spec, flush_input=flush_input)
    if spec.kind == "pty":
        return await _open_pty(spec)
    if spec.kind in ("udpin", "udpout"):
        return await UdpStream.open(spec)
    if spec.kind == "tcp":
        return await TcpClientStream.open(spec)
    return await TcpServerStream.open(spec)
