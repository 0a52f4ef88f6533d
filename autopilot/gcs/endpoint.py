"""The ground-station links: several MAVLink 2 endpoints, several ground stations on each (asyncio, thin).

Connection strings (parsed by ``firmware_bridge.connection``):

=====================  ==========================================================================
``udpin:HOST:PORT``    UDP server: every datagram source address is a ground station of its own
``udpout:HOST:PORT``   UDP to that address (QGC listens on 14550); ground stations learnt from replies
``tcpin:HOST:PORT``    TCP server: several clients at once
``tcp:HOST:PORT``      TCP client, reconnects with back-off when the server goes away
``serial:DEV:BAUD``    a telemetry radio or serial cable (also ``pty:PATH``)
=====================  ==========================================================================

pymavlink's generated ``MAVLink`` class is the codec: one encoder for everything sent (one
sequence counter, ``srcSystem``/``srcComponent`` of the vehicle) and one parser per channel —
per UDP source address and per TCP connection — so interleaved datagrams of two ground stations
never corrupt each other's parse state. Bad frames are dropped and counted (``robust_parsing``).

With a :class:`~autopilot.gcs.signing.SigningPolicy` holding a key, every decoded frame is
judged by it before anything else sees it (dropped frames are counted per link by reason), the
encoder signs everything sent, and an authenticated SETUP_SIGNING rotates the key. Peer tables
and the receive queue are fair (docs/security.md): channels that sent a verified signed frame,
or a frame from an allow-listed system id, and ``udpout`` targets are never evicted by unknown
senders, who share a bounded table (``_UDP_MAX_ADDRESSES``) and a bounded queue; trusted
channels each have a queue of their own, read round-robin before the strangers' one.

Sending never blocks the control loop: UDP ``sendto`` and TCP ``write`` are non-blocking, and a
channel whose kernel and asyncio buffers hold more than ``max_buffer_bytes`` (a slow TCP client,
a stalled radio) drops the frame and counts it in ``tx_dropped``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.base import MAVLinkMessage, Peer, Send, statustext
from autopilot.gcs.signing import DropReason, SigningPolicy
from autopilot.gcs.tlog import TlogWriter
from firmware_bridge.connection import ConnectionSpec, parse_connection
from firmware_bridge.transport import ByteStream, open_stream

__all__ = ["GcsHub", "LinkStats", "PeerInfo"]

log = logging.getLogger(__name__)

DEFAULT_MAX_BUFFER_BYTES = 64 * 1024
_RX_QUEUE = 1024  # decoded messages of one trusted channel held for a slow consumer (oldest dropped)
_RX_QUEUE_UNTRUSTED = 512  # the share of messages from senders not (yet) trusted, all together
_UDP_PEER_TIMEOUT_S = 60.0  # a udpin source silent this long gets no more broadcasts
_UDP_MAX_ADDRESSES = 16
"""source addresses of untrusted senders kept at once (the least recently heard goes first)."""
_UDP_MAX_TRUSTED = 32
"""trusted source addresses kept at once; only another trusted one displaces them."""
_RECONNECT_MIN_S = 0.2
_RECONNECT_MAX_S = 5.0


@dataclass
class LinkStats:
    """Counters of one link (all its channels together)."""

    rx_frames: int = 0
    tx_frames: int = 0
    rx_bytes: int = 0
    tx_bytes: int = 0
    parse_errors: int = 0
    """frames dropped by the parser: bad CRC, truncated, junk between frames."""
    tx_dropped: int = 0
    """frames not sent because the channel's buffer was full or the channel was down."""
    ignored_own: int = 0
    """frames with our own system and component id (a routing loop echoing us back)."""
    signing_drops: dict[str, int] = field(default_factory=lambda: {r.value: 0 for r in DropReason})
    """frames refused by the signing policy, by reason (unsigned, bad_signature, replayed, mavlink1)."""
    evicted: int = 0
    """untrusted source addresses dropped to make room for a new one."""


@dataclass
class PeerInfo:
    """What the hub knows about one ground station (system id, component id)."""

    last_heard_s: float
    """monotonic time of the last frame from it."""
    link: str
    """description of the link it was last heard on."""
    is_gcs: bool = False
    """it sent a HEARTBEAT with type MAV_TYPE_GCS."""
    routes: set[_Channel] = field(default_factory=set, repr=False, compare=False)
    """channels it was heard on; replies addressed to it go there."""


# --------------------------------------------------------------------------- channels


class _Channel:
    """One conversation on a link: a UDP source address, a TCP connection, a serial port."""

    def __init__(self, link: _Link) -> None:
        self.link = link
        self.parser = _new_parser(link.hub)
        self.last_heard_s = time.monotonic()
        self.trusted = False
        """sent a verified signed frame, or one from an allow-listed system id, or is a udpout target."""

    @property
    def alive(self) -> bool:
        return True

    def write(self, data: bytes) -> bool:
        """Queue ``data`` without blocking; False if it was dropped."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{type(self).__name__} on {self.link.description}>"


def _new_parser(hub: GcsHub) -> Any:
    parser = mavlink.MAVLink(None, srcSystem=hub.system_id, srcComponent=hub.component_id)
    parser.robust_parsing = True  # a bad frame becomes a BAD_DATA item, never an exception
    return parser


_MAGICS = (b"\xfd", b"\xfe")  # MAVLink 2 and MAVLink 1 frame start


def _pending_bytes(parser: Any) -> int:
    """Bytes of an unfinished frame held by a pymavlink parser."""
    return len(parser.buf) - parser.buf_index


class _UdpChannel(_Channel):
    def __init__(self, link: _UdpLink, addr: Any) -> None:
        super().__init__(link)
        self.addr = addr
        self._udp = link

    @property
    def alive(self) -> bool:
        return self._udp.transport is not None and not self._udp.transport.is_closing()

    def write(self, data: bytes) -> bool:
        transport = self._udp.transport
        if transport is None or transport.is_closing():
            return False
        if transport.get_write_buffer_size() + len(data) > self.link.hub.max_buffer_bytes:
            return False
        if self._udp.connected:
            transport.sendto(data)
        else:
            transport.sendto(data, self.addr)
        return True


class _StreamChannel(_Channel, asyncio.Protocol):
    """A TCP connection (server or client side): asyncio Protocol, so writes never await."""

    def __init__(self, link: _Link, on_lost: Any = None) -> None:
        _Channel.__init__(self, link)
        self.transport: asyncio.Transport | None = None
        self._on_lost = on_lost

    @property
    def alive(self) -> bool:
        return self.transport is not None and not self.transport.is_closing()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = cast(asyncio.Transport, transport)
        self.link.channel_opened(self)

    def data_received(self, data: bytes) -> None:
        self.link.hub._on_bytes(self, data)

    def connection_lost(self, exc: Exception | None) -> None:
        self.transport = None
        self.link.channel_closed(self)
        if self._on_lost is not None:
            self._on_lost()

    def write(self, data: bytes) -> bool:
        transport = self.transport
        if transport is None or transport.is_closing():
            return False
        if transport.get_write_buffer_size() + len(data) > self.link.hub.max_buffer_bytes:
            return False  # a slow client: drop rather than grow without bound
        transport.write(data)
        return True

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()


class _ByteStreamChannel(_Channel):
    """A serial port or pty behind ``firmware_bridge.transport`` (its ``write`` awaits)."""

    def __init__(self, link: _SerialLink) -> None:
        super().__init__(link)
        self._serial = link

    @property
    def alive(self) -> bool:
        return self._serial.stream is not None

    def write(self, data: bytes) -> bool:
        return self._serial.enqueue(data)


# --------------------------------------------------------------------------- links


class _Link:
    def __init__(self, hub: GcsHub, spec: ConnectionSpec, url: str = "") -> None:
        self.hub = hub
        self.spec = spec
        self.url = url or str(spec)
        """the connection string as configured (what ``allow_unsigned_readonly`` names)."""
        self.allow_unsigned_read_only = False
        self.description = str(spec)
        self.stats = LinkStats()
        self.local_address: tuple[str, int] | None = None
        """the bound address of a listening socket (port 0 resolved)."""

    def channels(self) -> list[_Channel]:
        raise NotImplementedError

    async def start(self) -> None:
        raise NotImplementedError

    async def close(self) -> None:
        raise NotImplementedError

    def channel_opened(self, channel: _Channel) -> None:
        pass

    def channel_closed(self, channel: _Channel) -> None:
        self.hub._forget_channel(channel)


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, link: _UdpLink) -> None:
        self._link = link
        self.closed = asyncio.get_running_loop().create_future()
        """done once the socket is closed (``transport.close`` only schedules it)."""

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.closed.done():
            self.closed.set_result(None)

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self._link.datagram(data, addr)

    def error_received(self, exc: Exception) -> None:
        pass  # ICMP port unreachable while the ground station is not up: not a fault of ours


class _UdpLink(_Link):
    def __init__(self, hub: GcsHub, spec: ConnectionSpec, url: str = "") -> None:
        super().__init__(hub, spec, url)
        self.connected = spec.kind == "udpout"
        self.transport: asyncio.DatagramTransport | None = None
        self._protocol: _UdpProtocol | None = None
        self._by_addr: dict[Any, _UdpChannel] = {}

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        assert self.spec.host is not None and self.spec.port is not None
        address = (self.spec.host, self.spec.port)
        if self.connected:
            self.transport, self._protocol = await loop.create_datagram_endpoint(
                lambda: _UdpProtocol(self), remote_addr=address
            )
            target = self._by_addr[address] = _UdpChannel(self, address)  # sent to before anyone answers
            target.trusted = True  # a configured target: never evicted
        else:
            self.transport, self._protocol = await loop.create_datagram_endpoint(
                lambda: _UdpProtocol(self), local_addr=address
            )
            host, port = self.transport.get_extra_info("sockname")[:2]
            self.local_address = (host, port)
            self.description = f"udpin:{host}:{port}"

    def datagram(self, data: bytes, addr: Any) -> None:
        if self.connected:
            channel = next(iter(self._by_addr.values()))
        else:
            channel = self._by_addr.get(addr)
            if channel is None:
                channel = self._add_address(addr)
        channel.last_heard_s = time.monotonic()
        if data[:1] in _MAGICS and _pending_bytes(channel.parser) > 0:
            # senders put whole frames in a datagram: one that starts with a frame start ends the
            # partial frame junk left behind (which would otherwise swallow this one, and more)
            self.stats.parse_errors += 1
            channel.parser = _new_parser(self.hub)
        self.hub._on_bytes(channel, data)

    def _add_address(self, addr: Any) -> _UdpChannel:
        # a new address is untrusted: it can only displace another untrusted one
        untrusted = [c for c in self._by_addr.values() if not c.trusted]
        if len(untrusted) >= _UDP_MAX_ADDRESSES:
            self._drop_address(min(untrusted, key=lambda c: c.last_heard_s))
            self.stats.evicted += 1
        channel = _UdpChannel(self, addr)
        self._by_addr[addr] = channel
        return channel

    def promote(self, channel: _Channel) -> None:
        """``channel`` became trusted; beyond ``_UDP_MAX_TRUSTED`` the oldest trusted goes."""
        channel.trusted = True
        trusted = [c for c in self._by_addr.values() if c.trusted and c is not channel]
        if len(trusted) >= _UDP_MAX_TRUSTED:
            self._drop_address(min(trusted, key=lambda c: c.last_heard_s))

    def _drop_address(self, channel: _UdpChannel) -> None:
        self._by_addr.pop(channel.addr, None)
        self.channel_closed(channel)

    def channels(self) -> list[_Channel]:
        if not self.connected:
            stale_before = time.monotonic() - _UDP_PEER_TIMEOUT_S
            for channel in [c for c in self._by_addr.values() if c.last_heard_s < stale_before]:
                self._drop_address(channel)
        return list(self._by_addr.values())

    async def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
        for channel in list(self._by_addr.values()):
            self.channel_closed(channel)
        if self._protocol is not None:
            # the port is free once this returns: a restarted service binds it again at once
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(asyncio.shield(self._protocol.closed), 1.0)
        self._by_addr.clear()


class _TcpServerLink(_Link):
    def __init__(self, hub: GcsHub, spec: ConnectionSpec, url: str = "") -> None:
        super().__init__(hub, spec, url)
        self._server: asyncio.Server | None = None
        self._clients: set[_StreamChannel] = set()

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._server = await loop.create_server(lambda: _StreamChannel(self), self.spec.host, self.spec.port)
        host, port = self._server.sockets[0].getsockname()[:2]
        self.local_address = (host, port)
        self.description = f"tcpin:{host}:{port}"

    def channel_opened(self, channel: _Channel) -> None:
        assert isinstance(channel, _StreamChannel)
        self._clients.add(channel)

    def channel_closed(self, channel: _Channel) -> None:
        self._clients.discard(channel)  # type: ignore[arg-type]
        super().channel_closed(channel)

    def channels(self) -> list[_Channel]:
        return [c for c in self._clients if c.alive]

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
        for channel in list(self._clients):
            channel.close()
        if self._server is not None:
            with contextlib.suppress(OSError):
                await self._server.wait_closed()


class _TcpClientLink(_Link):
    def __init__(self, hub: GcsHub, spec: ConnectionSpec, url: str = "") -> None:
        super().__init__(hub, spec, url)
        self._channel: _StreamChannel | None = None
        self._lost = asyncio.Event()
        self._closed = False
        self.connects = 0
        """successful connections so far (reconnects after the first)."""

    async def start(self) -> None:
        self.hub._spawn(self._run(), f"gcs {self.description}")

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        delay_s = _RECONNECT_MIN_S
        while not self._closed:
            self._lost.clear()
            try:
                _, channel = await loop.create_connection(
                    lambda: _StreamChannel(self, on_lost=self._lost.set), self.spec.host, self.spec.port
                )
            except OSError as exc:
                log.debug("gcs %s: connect failed (%s), retrying in %.1f s", self.description, exc, delay_s)
                await asyncio.sleep(delay_s)  # back-off between attempts, not synchronisation
                delay_s = min(2 * delay_s, _RECONNECT_MAX_S)
                continue
            self._channel = channel
            self.connects += 1
            delay_s = _RECONNECT_MIN_S
            await self._lost.wait()
            self._channel = None
            if not self._closed:
                log.info("gcs %s: connection lost, reconnecting", self.description)
                await asyncio.sleep(delay_s)

    def channels(self) -> list[_Channel]:
        return [self._channel] if self._channel is not None and self._channel.alive else []

    async def close(self) -> None:
        self._closed = True
        if self._channel is not None:
            self._channel.close()
        self._lost.set()


class _SerialLink(_Link):
    def __init__(self, hub: GcsHub, spec: ConnectionSpec, url: str = "") -> None:
        super().__init__(hub, spec, url)
        self.stream: ByteStream | None = None
        self._channel = _ByteStreamChannel(self)
        self._queue: asyncio.Queue[bytes] = asyncio.Queue()
        self._queued_bytes = 0
        self._closed = False

    async def start(self) -> None:
        self.stream = await open_stream(self.spec)
        self.description = self.stream.description
        self.hub._spawn(self._reader(), f"gcs {self.description} reader")
        self.hub._spawn(self._writer(), f"gcs {self.description} writer")

    def enqueue(self, data: bytes) -> bool:
        if self.stream is None or self._queued_bytes + len(data) > self.hub.max_buffer_bytes:
            return False
        self._queued_bytes += len(data)
        self._queue.put_nowait(data)
        return True

    async def _reader(self) -> None:
        while not self._closed:
            stream = self.stream
            if stream is None:
                await asyncio.sleep(1.0)  # the device went away: try to reopen it once a second
                with contextlib.suppress(OSError, ConnectionError):
                    self.stream = await open_stream(self.spec)
                continue
            try:
                data = await stream.read()
            except OSError as exc:
                log.warning("gcs %s: read failed: %s", self.description, exc)
                data = b""
            if data:
                self.hub._on_bytes(self._channel, data)
            elif not self._closed:
                log.warning("gcs %s: device closed; will try to reopen it", self.description)
                self.stream = None
                with contextlib.suppress(OSError, ConnectionError):
                    await stream.close()

    async def _writer(self) -> None:
        while not self._closed:
            data = await self._queue.get()
            self._queued_bytes -= len(data)
            stream = self.stream
            if stream is None:
                self.stats.tx_dropped += 1
                continue
            try:
                await stream.write(data)
            except (OSError, ConnectionError):
                self.stats.tx_dropped += 1

    def channels(self) -> list[_Channel]:
        return [self._channel] if self.stream is not None else []

    async def close(self) -> None:
        self._closed = True
        if self.stream is not None:
            with contextlib.suppress(OSError, ConnectionError):
                await self.stream.close()
        self.stream = None


_LINK_KINDS: dict[str, type[_Link]] = {
    "udpin": _UdpLink,
    "udpout": _UdpLink,
    "tcpin": _TcpServerLink,
    "tcp": _TcpClientLink,
    "serial": _SerialLink,
    "pty": _SerialLink,
}


# --------------------------------------------------------------------------- the hub


class GcsHub:
    """Every ground-station link of the vehicle: decode what comes in, pack and route what goes out."""

    def __init__(
        self,
        urls: Sequence[str],
        *,
        system_id: int,
        component_id: int = 1,
        tlog: TlogWriter | None = None,
        max_buffer_bytes: int = DEFAULT_MAX_BUFFER_BYTES,
        signing: SigningPolicy | None = None,
        unsigned_read_only: Sequence[str] = (),
        trusted_sysids: frozenset[int] | None = None,
        on_key_rotated: Callable[[SigningPolicy], None] | None = None,
    ) -> None:
        """``ValueError`` for a bad connection string (nothing is opened until :meth:`start`).

        ``signing``: the policy every frame goes through (None or no key: signing off).
        ``unsigned_read_only``: connection strings (as in ``urls``) whose unsigned peers may
        still read (``autopilot.gcs.signing.READ_ONLY``). ``trusted_sysids``: the allow-list;
        their channels are protected from eviction. ``on_key_rotated``: persist a new key.
        """
        if isinstance(urls, str):
            urls = [urls]
        if not 1 <= system_id <= 255 or not 0 <= component_id <= 255:
            raise ValueError(f"system id {system_id} / component id {component_id} out of range")
        self.system_id = system_id
        self.component_id = component_id
        self.max_buffer_bytes = max_buffer_bytes
        self.tlog = tlog
        self.signing = signing if signing is not None and signing.enabled else None
        self.trusted_sysids = trusted_sysids
        self.on_key_rotated = on_key_rotated
        self.links: list[_Link] = []
        for url in urls:
            spec = parse_connection(url)
            self.links.append(_LINK_KINDS[spec.kind](self, spec, url))
        unknown = set(unsigned_read_only) - {link.url for link in self.links}
        if unknown:
            raise ValueError(f"allow_unsigned_readonly names links that are not open: {sorted(unknown)}")
        for link in self.links:
            link.allow_unsigned_read_only = link.url in set(unsigned_read_only)
        self.peers: dict[Peer, PeerInfo] = {}
        self.rx_dropped = 0
        """decoded messages dropped because :meth:`recv` fell behind."""
        self.pack_errors = 0
        """messages that could not be packed (a field out of range): logged and skipped."""
        self._encoder = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        if self.signing is not None:
            self._encoder.signing = self.signing.signing  # one state: sign with the latest timestamp
        # one queue per trusted channel, read round-robin: a station with the key that floods
        # (a runaway script) delays another station by one message at most
        self._rx: dict[_Channel, deque[tuple[MAVLinkMessage, Peer]]] = {}
        self._rx_ring: deque[_Channel] = deque()
        """trusted channels with messages waiting, in the order they are served."""
        self._rx_untrusted: deque[tuple[MAVLinkMessage, Peer]] = deque()
        self._rx_ready = asyncio.Event()
        self._tasks: set[asyncio.Task[None]] = set()
        self._started = False

    @property
    def stats(self) -> dict[str, LinkStats]:
        """Counters per link, by link description."""
        return {link.description: link.stats for link in self.links}

    async def start(self) -> None:
        """Open every link; ``ConnectionError`` naming the link if one cannot be opened.

        A ``tcp:`` client does not need its server up yet: it keeps trying in the background.
        """
        self._started = True
        for link in self.links:
            try:
                await link.start()
            except (OSError, ConnectionError) as exc:
                await self.close()
                raise ConnectionError(f"GCS link {link.spec}: cannot open: {exc}") from None
            log.info("gcs link open: %s", link.description)

    async def close(self) -> None:
        """Close every link and stop the background tasks; idempotent."""
        for link in self.links:
            with contextlib.suppress(Exception):
                await link.close()
        tasks = list(self._tasks)
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task

    async def __aenter__(self) -> GcsHub:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    # ----------------------------------------------------------------- receive

    async def recv(self) -> tuple[MAVLinkMessage, Peer]:
        """The next decoded message from any ground station, with its (system, component) id:
        trusted channels' first, so a flood of strangers delays nobody else."""
        while True:
            item = self.recv_nowait()
            if item is not None:
                return item
            self._rx_ready.clear()
            await self._rx_ready.wait()

    def recv_nowait(self) -> tuple[MAVLinkMessage, Peer] | None:
        """The next decoded message if one is waiting, else None (for a control step that polls)."""
        while self._rx_ring:
            channel = self._rx_ring.popleft()
            queue = self._rx.get(channel)
            if not queue:
                continue
            item = queue.popleft()
            if queue:
                self._rx_ring.append(channel)
            else:
                del self._rx[channel]
            return item
        if self._rx_untrusted:
            return self._rx_untrusted.popleft()
        return None

    def signing_drops(self) -> int:
        """Frames refused by the signing policy on every link."""
        return sum(sum(link.stats.signing_drops.values()) for link in self.links)

    def _on_bytes(self, channel: _Channel, data: bytes) -> None:
        stats = channel.link.stats
        stats.rx_bytes += len(data)
        try:
            msgs = channel.parser.parse_buffer(data) or []
        except Exception as exc:  # robust parsing should not raise; if it does, start afresh
            log.warning("gcs %s: parser error %s; resetting the parser", channel.link.description, exc)
            stats.parse_errors += 1
            channel.parser = _new_parser(self)
            return
        now_s = time.monotonic()
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                stats.parse_errors += 1
                continue
            src: Peer = (msg.get_srcSystem(), msg.get_srcComponent())
            if src == (self.system_id, self.component_id):
                stats.ignored_own += 1
                continue
            authenticated = False
            if self.signing is not None:
                verdict = self.signing.check(
                    msg, allow_unsigned_read_only=channel.link.allow_unsigned_read_only
                )
                if not verdict.accept:
                    assert verdict.reason is not None
                    stats.signing_drops[verdict.reason.value] += 1
                    continue
                authenticated = verdict.authenticated
            msg._signed = authenticated  # pymavlink's own flag: "its signature verified"
            stats.rx_frames += 1
            kind = msg.get_type()
            if self.tlog is not None and kind != "SETUP_SIGNING":  # a key never goes into a log
                self.tlog.record(msg.get_msgbuf())
            if not channel.trusted and (
                authenticated
                or (
                    self.signing is None and self.trusted_sysids is not None and src[0] in self.trusted_sysids
                )
            ):
                self._promote(channel)
            self._heard(src, msg, channel, now_s)
            if kind == "SETUP_SIGNING":
                self._setup_signing(msg, src, authenticated)
                continue
            if channel.trusted:
                queue, limit = self._rx.get(channel), _RX_QUEUE
                if queue is None:
                    queue = self._rx[channel] = deque()
                    self._rx_ring.append(channel)
            else:
                queue, limit = self._rx_untrusted, _RX_QUEUE_UNTRUSTED
            if len(queue) >= limit:
                queue.popleft()  # the newest commands matter more than the oldest
                self.rx_dropped += 1
            queue.append((msg, src))
            self._rx_ready.set()

    def _promote(self, channel: _Channel) -> None:
        if isinstance(channel.link, _UdpLink):
            channel.link.promote(channel)
        else:
            channel.trusted = True

    def _setup_signing(self, msg: MAVLinkMessage, src: Peer, authenticated: bool) -> None:
        """SETUP_SIGNING: a new key, only from an authenticated peer of a signing vehicle."""
        if msg.target_system not in (0, self.system_id):
            return
        if self.signing is None or not authenticated:
            why = "signing is off here" if self.signing is None else "not signed with the current key"
            text = f"SETUP_SIGNING refused: {why}"
        else:
            problem = self.signing.rotate(bytes(msg.secret_key), int(msg.initial_timestamp))
            text = f"SETUP_SIGNING refused: {problem}" if problem else "Signing key changed"
            if problem is None:
                log.warning("gcs: signing key rotated by %s", src)
                if self.on_key_rotated is not None:
                    self.on_key_rotated(self.signing)
        severity = (
            mavlink.MAV_SEVERITY_NOTICE if text == "Signing key changed" else mavlink.MAV_SEVERITY_WARNING
        )
        self.send([Send(statustext(text, severity), to=src)])

    def _heard(self, src: Peer, msg: MAVLinkMessage, channel: _Channel, now_s: float) -> None:
        info = self.peers.get(src)
        if info is None:
            info = self.peers[src] = PeerInfo(now_s, channel.link.description)
            log.info("gcs: new peer %s on %s", src, channel.link.description)
        info.last_heard_s = now_s
        info.link = channel.link.description
        info.routes.add(channel)
        if msg.get_type() == "HEARTBEAT":
            info.is_gcs = msg.type == mavlink.MAV_TYPE_GCS

    def _forget_channel(self, channel: _Channel) -> None:
        for info in self.peers.values():
            info.routes.discard(channel)

    # ----------------------------------------------------------------- send

    def send(self, items: Iterable[Send]) -> None:
        """Pack each message once and route it: ``to=None`` → every link; ``to=peer`` → the
        channels that peer was heard on (every link if it was never heard, or its channels are down)."""
        for item in items:
            try:
                frame = item.msg.pack(self._encoder)
            except Exception as exc:  # a field out of range must not take the vehicle down
                self.pack_errors += 1
                log.error("gcs: cannot pack %s: %s", _msg_name(item.msg), exc)
                continue
            if self.tlog is not None:
                self.tlog.record(frame)
            for channel in self._route(item.to):
                stats = channel.link.stats
                if channel.write(frame):
                    stats.tx_frames += 1
                    stats.tx_bytes += len(frame)
                else:
                    stats.tx_dropped += 1

    def _route(self, to: Peer | None) -> list[_Channel]:
        if to is not None:
            info = self.peers.get(to)
            if info is not None:
                routes = [c for c in info.routes if c.alive]
                if routes:
                    return routes
        return [c for link in self.links for c in link.channels()]

    # ----------------------------------------------------------------- tasks

    def _spawn(self, coro: Any, name: str) -> None:
        task = asyncio.get_running_loop().create_task(self._guard(coro, name), name=name)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    @staticmethod
    async def _guard(coro: Any, name: str) -> None:
        try:
            await coro
        except asyncio.CancelledError:
            raise
        except Exception:  # a link's task failing must not end the service; the link is down
            log.exception("gcs: %s failed", name)


def _msg_name(msg: MAVLinkMessage) -> str:
    try:
        return str(msg.get_type())
    except Exception:
        return type(msg).__name__
