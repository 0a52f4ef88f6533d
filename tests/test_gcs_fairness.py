"""GcsHub over real loopback UDP under strangers: signed and allow-listed stations are never
evicted by unknown senders, who share a bounded table and queue; SETUP_SIGNING rotates the key
only from an authenticated station, and the new key is written back owner-only."""

from __future__ import annotations

import asyncio
import stat
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.base import Send
from autopilot.gcs.endpoint import _UDP_MAX_ADDRESSES, GcsHub
from autopilot.gcs.guard import GcsGuard
from autopilot.gcs.security import GcsSecurity
from autopilot.gcs.signing import SigningPolicy, passphrase_to_key, timestamp_from_unix
from autopilot.gcs.signing_files import read_key_file, write_key_file
from autopilot.gcs.statefiles import StateReport
from tests.test_gcs_endpoint import VEHICLE, UdpClient, gcs_heartbeat, open_hub, port_of, vehicle_heartbeat

KEY = passphrase_to_key("fairness-owner")
NEW_KEY = passphrase_to_key("fairness-rotated")
WRONG = passphrase_to_key("fairness-stranger")
STRANGERS = 64


@pytest.fixture
async def hubs() -> AsyncIterator[list[GcsHub]]:
    opened: list[GcsHub] = []
    yield opened
    for hub in opened:
        await hub.close()


def encoder(key: bytes | None, sysid: int = 255, compid: int = 190) -> Any:
    m = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        m.signing.secret_key = key
        m.signing.sign_outgoing = True
        m.signing.timestamp = timestamp_from_unix(time.time())
    return m


async def received(client: UdpClient, kind: str, n: int, timeout_s: float = 5.0) -> int:
    """How many ``kind`` the client got, waiting until ``n`` or the timeout."""
    got = 0

    async def wait() -> None:
        nonlocal got
        while got < n:
            msg, _ = await client.inbox.get()
            got += msg.get_type() == kind

    try:
        await asyncio.wait_for(wait(), timeout_s)
    except TimeoutError:
        pass
    return got


def rx_bytes(hub: GcsHub) -> int:
    return sum(link.stats.rx_bytes for link in hub.links)


async def read_by(hub: GcsHub, n_bytes: int, timeout_s: float = 10.0) -> None:
    """Wait until the hub's links have read ``n_bytes`` in all (an event, not a sleep): what the
    kernel holds for the hub's socket stays small, so it never overflows, however loaded the
    machine is, and every frame sent is one the hub saw."""
    deadline = time.monotonic() + timeout_s
    while rx_bytes(hub) < n_bytes:
        assert time.monotonic() < deadline, f"the hub read {rx_bytes(hub)} of {n_bytes} bytes"
        await asyncio.sleep(0.001)


async def send_all(hub: GcsHub, client: UdpClient, frames: list[bytes], chunk: int = 50) -> None:
    """``frames`` from ``client`` to the hub, ``chunk`` at a time, each chunk read by the hub before
    the next is sent: a backlog in the hub's queues, never in the kernel's buffer."""
    target = rx_bytes(hub)
    for i in range(0, len(frames), chunk):
        for frame in frames[i : i + chunk]:
            client.send(frame, port_of(hub))
            target += len(frame)
        await read_by(hub, target)


async def flood(hub: GcsHub, frames_each: int, key: bytes | None) -> list[UdpClient]:
    strangers = [await UdpClient.open() for _ in range(STRANGERS)]
    port = port_of(hub)
    for _ in range(frames_each):
        target = rx_bytes(hub)
        for j, s in enumerate(strangers):
            frame = gcs_heartbeat().pack(encoder(key, sysid=1 + j))
            s.send(frame, port)
            target += len(frame)
        # one round of 64 datagrams at a time, each round read before the next (about 256 small
        # datagrams fit in the kernel's buffer): a flood the hub reads, not a buffer overflow
        await read_by(hub, target)
    return strangers


async def owner_heard(hub: GcsHub, owner: UdpClient, codec: Any) -> None:
    owner.send(gcs_heartbeat().pack(codec), port_of(hub))
    while True:
        msg, _ = await asyncio.wait_for(hub.recv(), 5.0)
        if msg.get_srcSystem() == 255:
            return


async def test_a_signed_station_keeps_its_place_under_a_64_port_flood(hubs: list[GcsHub]) -> None:
    policy = SigningPolicy(KEY, now_unix_s=time.time())
    hub = await open_hub(hubs, ["udpin:127.0.0.1:0"], signing=policy)
    owner, codec = await UdpClient.open(), encoder(KEY)
    await owner_heard(hub, owner, codec)
    strangers = await flood(hub, 20, None) + await flood(hub, 5, WRONG)
    link = hub.links[0]
    stats = link.stats
    assert stats.evicted >= 2 * STRANGERS - _UDP_MAX_ADDRESSES
    assert len(link.channels()) <= _UDP_MAX_ADDRESSES + 1
    print(f"flood: {stats.signing_drops}, evicted {stats.evicted}")
    # every frame of the flood reached the hub (read_by), and every one is counted
    assert stats.signing_drops["unsigned"] == 20 * STRANGERS
    assert stats.signing_drops["bad_signature"] == 5 * STRANGERS
    for _ in range(5):
        hub.send([Send(vehicle_heartbeat())])
    assert await received(owner, "HEARTBEAT", 5) == 5  # still a peer: broadcasts reach it
    for s in strangers:
        assert s.transport is not None
        s.transport.close()


async def test_an_allow_listed_station_keeps_its_place_without_signing(hubs: list[GcsHub]) -> None:
    hub = await open_hub(hubs, ["udpin:127.0.0.1:0"], trusted_sysids=frozenset({255}))
    owner, codec = await UdpClient.open(), encoder(None)
    await owner_heard(hub, owner, codec)
    strangers = await flood(hub, 5, None)
    hub.send([Send(vehicle_heartbeat())])
    assert await received(owner, "HEARTBEAT", 1) == 1
    # without a list, the same flood pushes the station out (the "telemetry denial")
    hub2 = await open_hub(hubs, ["udpin:127.0.0.1:0"])
    owner2 = await UdpClient.open()
    await owner_heard(hub2, owner2, codec)
    await flood(hub2, 5, None)
    hub2.send([Send(vehicle_heartbeat())])
    assert await received(owner2, "HEARTBEAT", 1, timeout_s=1.0) == 0
    for s in strangers:
        assert s.transport is not None
        s.transport.close()


async def test_trusted_frames_are_read_before_a_backlog_of_strangers(hubs: list[GcsHub]) -> None:
    hub = await open_hub(hubs, ["udpin:127.0.0.1:0"], trusted_sysids=frozenset({255}))
    owner, codec = await UdpClient.open(), encoder(None)
    await owner_heard(hub, owner, codec)
    stranger = await UdpClient.open()
    await send_all(hub, stranger, [gcs_heartbeat().pack(encoder(None, sysid=7)) for _ in range(600)])
    arm = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    await send_all(hub, owner, [arm.pack(codec)])  # everything is in the hub's queues, unread
    msg, src = await hub.recv()
    assert src == (255, 190) and msg.get_type() == "COMMAND_LONG"
    assert hub.rx_dropped == 600 - 512  # the strangers' share is bounded


async def test_a_flooding_station_with_the_key_delays_another_by_one_message(hubs: list[GcsHub]) -> None:
    policy = SigningPolicy(KEY, now_unix_s=time.time())
    hub = await open_hub(hubs, ["udpin:127.0.0.1:0"], signing=policy)
    owner, codec = await UdpClient.open(), encoder(KEY)
    await owner_heard(hub, owner, codec)
    runaway, rcodec = await UdpClient.open(), encoder(KEY, sysid=250)
    target = rx_bytes(hub)
    for i in range(1500):  # PARAM_SETs from a station that has the key
        frame = mavlink.MAVLink_param_set_message(1, 1, b"RAC_Z_GAMMA", 400.0, 9).pack(rcodec)
        runaway.send(frame, port_of(hub))
        target += len(frame)
        if i % 50 == 49:
            await read_by(hub, target)  # the kernel's buffer never overflows: the hub sees all 1500
    request = mavlink.MAVLink_param_request_read_message(1, 1, b"FS_GCS_TOUT", -1).pack(codec)
    owner.send(request, port_of(hub))
    await read_by(hub, target + len(request))  # everything is in the hub's queues, unread
    first = [await hub.recv() for _ in range(2)]
    assert ((255, 190), "PARAM_REQUEST_READ") in [(src, m.get_type()) for m, src in first]
    assert hub.rx_dropped == 1500 - 1024  # one channel's backlog is bounded too


async def test_setup_signing_rotates_the_key_only_from_an_authenticated_station(
    hubs: list[GcsHub], tmp_path: Path
) -> None:
    path = tmp_path / "signing.key"
    write_key_file(path, KEY, overwrite=False)
    guard = GcsGuard(
        GcsSecurity(key=KEY, key_file=path), tmp_path, StateReport(), links=[], system_id=1, component_id=1
    )
    hub = await open_hub(hubs, ["udpin:127.0.0.1:0"], **guard.hub_kwargs())
    port = port_of(hub)
    owner, codec = await UdpClient.open(), encoder(KEY)
    await owner_heard(hub, owner, codec)
    stranger = await UdpClient.open()
    offer = mavlink.MAVLink_setup_signing_message(1, 1, list(WRONG), 0)
    stranger.send(offer.pack(encoder(None, sysid=9)), port)  # unsigned: dropped
    stranger.send(offer.pack(encoder(WRONG, sysid=9)), port)  # wrong key: dropped
    owner.send(mavlink.MAVLink_setup_signing_message(1, 1, list(NEW_KEY), 0).pack(codec), port)
    msg, _ = await owner.next("STATUSTEXT")
    assert msg.text == "Signing key changed"
    assert guard.policy.key == NEW_KEY
    assert read_key_file(path) == NEW_KEY and stat.S_IMODE(path.stat().st_mode) == 0o600
    drops = hub.links[0].stats.signing_drops
    assert drops["unsigned"] == 1 and drops["bad_signature"] == 1
    # the old key no longer works; the new one does
    owner.send(gcs_heartbeat().pack(codec), port)
    codec.signing.secret_key = NEW_KEY
    owner.send(gcs_heartbeat().pack(codec), port)
    msg, src = await asyncio.wait_for(hub.recv(), 5.0)
    assert src == (255, 190) and msg._signed
    assert drops["bad_signature"] == 2
    assert VEHICLE == (1, 1)
