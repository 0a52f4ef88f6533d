"""A firmware link that outlives its device: reopened by path, with back-off, whenever it goes.

A USB serial adapter on a tether re-enumerates (a connector knocked, a brown-out of the
firmware board); the device node vanishes and comes back, often under a udev symlink such as
``/dev/rov-firmware``. :class:`ReconnectingStream` is a :class:`ByteStream` for the service's
pump that hides this: its own task (:meth:`run`) opens the connection string, reads into a
bounded queue, and on EOF or an error closes the device and opens the same *path* again
(0.05 s, doubling to ``max_backoff_s``), so a returning device is read within that bound.

While the device is away, ``read()`` waits and ``write()`` drops the data, as a UART with
nobody listening would; the service sees no frames, and its firmware-link failsafe and status
say so. ``read()`` returns ``b""`` only after :meth:`close`.

The queue also tells whether the consumer (the control task) keeps up: :meth:`backlog_age_s`
is how long the oldest unread chunk has waited, the measure the service's watchdog uses.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import time
from collections.abc import Awaitable, Callable

from firmware_bridge.transport import ByteStream, open_stream

log = logging.getLogger("firmware_bridge.reconnect")

MIN_BACKOFF_S = 0.05
MAX_BACKOFF_S = 0.5
"""a device back at the path is opened at most this long after it returns."""
QUEUE_CHUNKS = 4096
"""chunks held for a consumer that stopped reading (oldest dropped past this, as a UART overruns)."""


class ReconnectingStream:
    """The connection string ``url`` as one stream that survives the device going away."""

    def __init__(
        self,
        url: str,
        *,
        opener: Callable[[str], Awaitable[ByteStream]] = open_stream,
        max_backoff_s: float = MAX_BACKOFF_S,
        clock: Callable[[], float] = time.monotonic,
        on_open: Callable[[str], None] | None = None,
        on_lost: Callable[[str], None] | None = None,
    ) -> None:
        self.description = url
        self.url = url
        self._opener = opener
        self._max_backoff_s = max_backoff_s
        self._clock = clock
        self._on_open = on_open
        self._on_lost = on_lost
        self._inner: ByteStream | None = None
        self._queue: collections.deque[tuple[float, bytes]] = collections.deque()
        self._waiter: asyncio.Future[None] | None = None
        self._closed = asyncio.Event()
        self.connected = asyncio.Event()
        """set while a device is open."""
        self.opens = 0
        """successful opens (1 after the first, +1 per reconnection)."""
        self.last_error = ""
        """why the last open failed or the device was lost ("" while it is open)."""
        self.dropped_chunks = 0
        self.last_data_s: float | None = None
        """``clock()`` when the device last gave bytes (whether or not anyone read them yet)."""
        self.hold_reads = asyncio.Event()
        """test hook of the watchdog: while set, ``read()`` delivers nothing (a stalled consumer)."""

    # -- the device side: one task -------------------------------------------------------------

    async def run(self) -> None:
        """Open, read, reopen … until :meth:`close`; run it beside the consumer."""
        backoff_s = MIN_BACKOFF_S
        told = ""
        while not self._closed.is_set():
            try:
                inner = await self._opener(self.url)
            except (OSError, ValueError) as exc:
                self.last_error = str(exc) or type(exc).__name__
                if self.last_error != told:  # once per distinct reason, not once per attempt
                    log.info("firmware link %s not available (%s); retrying", self.url, self.last_error)
                    told = self.last_error
                await self._sleep(backoff_s)
                backoff_s = min(backoff_s * 2.0, self._max_backoff_s)
                continue
            backoff_s, told = MIN_BACKOFF_S, ""
            self._inner, self.last_error = inner, ""
            self.opens += 1
            self.connected.set()
            if self._on_open is not None:
                self._on_open(self.url)
            try:
                why = await self._pump(inner)
            finally:
                self._inner = None
                self.connected.clear()
                with contextlib.suppress(Exception):
                    await inner.close()
            if self._closed.is_set():
                break
            self.last_error = why
            if self._on_lost is not None:
                self._on_lost(why)

    async def _pump(self, inner: ByteStream) -> str:
        while not self._closed.is_set():
            try:
                data = await inner.read()
            except OSError as exc:
                return str(exc) or type(exc).__name__
            if not data:
                return "the device closed (EOF)"
            if len(self._queue) >= QUEUE_CHUNKS:
                self._queue.popleft()
                self.dropped_chunks += 1
            self.last_data_s = now_s = self._clock()
            self._queue.append((now_s, data))
            self._wake()
        return "closed"

    async def _sleep(self, delay_s: float) -> None:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._closed.wait(), delay_s)

    # -- the consumer side: ByteStream ----------------------------------------------------------

    async def read(self) -> bytes:
        """Everything queued, as one chunk (waits for the device's next bytes when none is)."""
        while not self._closed.is_set():
            queue = self._queue
            if queue and not self.hold_reads.is_set():
                if len(queue) == 1:
                    return queue.popleft()[1]
                data = b"".join(chunk for _, chunk in queue)
                queue.clear()
                return data
            fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
            self._waiter = fut  # woken by new bytes or close()
            try:
                await fut
            finally:
                self._waiter = None
        return b""

    def _wake(self) -> None:
        fut = self._waiter
        if fut is not None and not fut.done():
            fut.set_result(None)

    async def write(self, data: bytes) -> None:
        inner = self._inner
        if inner is None:
            return  # no device: dropped, as on a UART nobody listens to
        try:
            await inner.write(data)
        except (ConnectionError, OSError) as exc:
            log.debug("firmware link write dropped: %s", exc)  # the reader task notices the loss

    async def close(self) -> None:
        self._closed.set()
        self._wake()
        inner = self._inner
        if inner is not None:
            with contextlib.suppress(Exception):
                await inner.close()

    def backlog_age_s(self, now_s: float) -> float:
        """How long the oldest chunk not yet read has waited (0 when the consumer keeps up)."""
        return now_s - self._queue[0][0] if self._queue else 0.0
