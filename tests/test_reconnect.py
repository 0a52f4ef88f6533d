"""ReconnectingStream: the device reopened by path with back-off; writes dropped while it is away."""

from __future__ import annotations

import asyncio

import pytest

from firmware_bridge.reconnect import MAX_BACKOFF_S, ReconnectingStream


class FakeDevice:
    """An in-memory ByteStream: ``incoming`` gives the reader bytes, ``unplug`` ends it with EOF."""

    def __init__(self) -> None:
        self.incoming: asyncio.Queue[bytes] = asyncio.Queue()
        self.written: list[bytes] = []
        self.closed = False
        self.description = "fake"

    async def read(self) -> bytes:
        return await self.incoming.get()

    async def write(self, data: bytes) -> None:
        self.written.append(data)

    async def close(self) -> None:  # as every ByteStream: a pending read() returns b""
        self.closed = True
        self.incoming.put_nowait(b"")

    def unplug(self) -> None:
        self.incoming.put_nowait(b"")


class Opener:
    """Fails while ``present`` is False (ENOENT, as a missing /dev node), else a new device."""

    def __init__(self) -> None:
        self.present = False
        self.attempts: list[float] = []
        self.devices: list[FakeDevice] = []
        self.opened = asyncio.Event()

    async def __call__(self, url: str) -> FakeDevice:
        self.attempts.append(asyncio.get_running_loop().time())
        if not self.present:
            raise FileNotFoundError(2, "No such file or directory", url)
        dev = FakeDevice()
        self.devices.append(dev)
        self.opened.set()
        return dev


async def _wait(event: asyncio.Event, timeout_s: float = 5.0) -> None:
    await asyncio.wait_for(event.wait(), timeout_s)


async def test_waits_for_the_device_then_reads_and_reopens() -> None:
    opener = Opener()
    lost: list[str] = []
    link = ReconnectingStream("serial:/dev/rov-firmware:115200", opener=opener, on_lost=lost.append)
    task = asyncio.create_task(link.run())
    await link.write(b"dropped")  # no device: nothing to write to, no error
    while len(opener.attempts) < 5:
        await asyncio.sleep(0.05)
    gaps = [b - a for a, b in zip(opener.attempts, opener.attempts[1:], strict=False)]
    assert gaps[0] < gaps[-1] <= MAX_BACKOFF_S + 0.1  # back-off grows, and is capped
    assert "No such file" in link.last_error and not link.connected.is_set()

    opener.present = True
    await _wait(opener.opened)
    first = opener.devices[0]
    first.incoming.put_nowait(b"abc")
    assert await link.read() == b"abc"
    await link.write(b"cmd")
    assert first.written == [b"cmd"]

    opener.opened.clear()
    first.unplug()  # EOF: closed, reopened at once (the device is there again)
    await _wait(opener.opened)
    assert first.closed and lost == ["the device closed (EOF)"] and link.opens == 2
    opener.devices[1].incoming.put_nowait(b"def")
    assert await link.read() == b"def"

    await link.close()
    assert await link.read() == b""
    await asyncio.wait_for(task, 5.0)


async def test_backlog_tells_a_consumer_that_stopped_reading() -> None:
    opener = Opener()
    opener.present = True
    now = [100.0]
    link = ReconnectingStream("serial:/dev/x", opener=opener, clock=lambda: now[0])
    task = asyncio.create_task(link.run())
    await _wait(opener.opened)
    opener.devices[0].incoming.put_nowait(b"sample")
    while link.last_data_s is None:
        await asyncio.sleep(0.01)
    now[0] = 100.7
    assert link.backlog_age_s(now[0]) == pytest.approx(0.7)  # nobody read it for 0.7 s
    assert await link.read() == b"sample"
    assert link.backlog_age_s(now[0]) == 0.0
    await link.close()
    await asyncio.wait_for(task, 5.0)
