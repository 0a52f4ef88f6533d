"""The signing policy, sans-IO: real pymavlink frames (signed by pymavlink's encoder) in, verdicts out."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.signing import (
    READ_ONLY,
    DropReason,
    SigningPolicy,
    SigningState,
    passphrase_to_key,
    timestamp_from_unix,
)
from autopilot.gcs.signing_files import (
    KeyFileError,
    load_signing_state,
    read_key_file,
    save_signing_state,
    write_key_file,
)
from autopilot.gcs.statefiles import StateReport

KEY = passphrase_to_key("correct horse battery staple")
WRONG = passphrase_to_key("tr0ub4dor&3")
NOW_UNIX_S = 1.8e9
NOW_TS = timestamp_from_unix(NOW_UNIX_S)


def signer(key: bytes | None, sysid: int = 255, compid: int = 190, ts: int = NOW_TS, link_id: int = 0) -> Any:
    """A ground station's encoder, signing as mavutil's setup_signing sets it up."""
    m = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        m.signing.secret_key = key
        m.signing.sign_outgoing = True
        m.signing.link_id = link_id
        m.signing.timestamp = ts
    return m


def decode(frame: bytes) -> Any:
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    msgs = parser.parse_buffer(frame)
    assert msgs and msgs[0].get_type() != "BAD_DATA", msgs
    return msgs[0]


def heartbeat() -> Any:
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def arm() -> Any:
    return mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
    )


EMPTY = SigningState()


def policy(key: bytes | None = KEY, state: SigningState = EMPTY) -> SigningPolicy:
    return SigningPolicy(key, state, now_unix_s=NOW_UNIX_S)


def test_signed_frames_are_accepted_and_authenticated() -> None:
    p, gcs = policy(), signer(KEY)
    for msg in (heartbeat(), arm(), heartbeat()):
        v = p.check(decode(msg.pack(gcs)))
        assert v.accept and v.authenticated
    assert p.accepted_signed == 3 and sum(p.drops.values()) == 0


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda: arm().pack(signer(None)), DropReason.UNSIGNED),
        (lambda: arm().pack(signer(WRONG)), DropReason.BAD_SIGNATURE),
        (lambda: arm().pack(signer(None), force_mavlink1=True), DropReason.MAVLINK1),
        (lambda: heartbeat().pack(signer(None), force_mavlink1=True), DropReason.MAVLINK1),
        # a new stream more than 60 s behind our clock: a recording played back later
        (lambda: arm().pack(signer(KEY, ts=NOW_TS - 61 * 100_000)), DropReason.REPLAYED),
    ],
    ids=["unsigned", "wrong-key", "mavlink1-command", "mavlink1-heartbeat", "old-new-stream"],
)
def test_refused_frames_are_counted_by_reason(make: Any, reason: DropReason) -> None:
    p = policy()
    v = p.check(decode(make()))
    assert not v.accept and v.reason == reason
    assert p.drops[reason] == 1 and sum(p.drops.values()) == 1


def test_a_replayed_frame_is_dropped() -> None:
    p, gcs = policy(), signer(KEY)
    first, second = arm().pack(gcs), heartbeat().pack(gcs)
    assert p.check(decode(first)).accept
    assert p.check(decode(second)).accept
    again = p.check(decode(first))  # the same bytes, captured and sent again
    assert not again.accept and again.reason == DropReason.REPLAYED
    assert p.check(decode(second)).reason == DropReason.REPLAYED  # the newest one too (<=)


def test_a_link_id_seen_with_a_newer_timestamp_refuses_older_ones() -> None:
    p = policy()
    assert p.check(decode(arm().pack(signer(KEY, ts=NOW_TS + 500, link_id=3)))).accept
    older = p.check(decode(arm().pack(signer(KEY, ts=NOW_TS + 100, link_id=3))))
    assert older.reason == DropReason.REPLAYED
    # another link id of the same station is another stream
    assert p.check(decode(arm().pack(signer(KEY, ts=NOW_TS + 100, link_id=4)))).accept


def test_unsigned_read_only_traffic_only_where_allowed() -> None:
    p, plain = policy(), signer(None)
    hb = decode(heartbeat().pack(plain))
    assert p.check(hb).reason == DropReason.UNSIGNED
    v = p.check(hb, allow_unsigned_read_only=True)
    assert v.accept and not v.authenticated
    reads = [
        mavlink.MAVLink_param_request_list_message(1, 1),
        mavlink.MAVLink_param_request_read_message(1, 1, b"RAC_Z_GAMMA", -1),
        mavlink.MAVLink_mission_request_list_message(1, 1, 0),
        mavlink.MAVLink_mission_request_int_message(1, 1, 0, 0),
        mavlink.MAVLink_request_data_stream_message(1, 1, 0, 4, 1),
    ]
    for msg in reads:
        assert msg.id in READ_ONLY
        assert p.check(decode(msg.pack(plain)), allow_unsigned_read_only=True).accept
    writes = [
        arm(),
        mavlink.MAVLink_param_set_message(1, 1, b"FS_GCS_ENABLE", 0, mavlink.MAV_PARAM_TYPE_REAL32),
        mavlink.MAVLink_mission_count_message(1, 1, 0, 0),
        mavlink.MAVLink_mission_clear_all_message(1, 1, 0),
        mavlink.MAVLink_mission_item_int_message(1, 1, 0, 1, 16, 0, 1, 0, 0, 0, 0, 0, 0, 1.0, 0),
        mavlink.MAVLink_manual_control_message(1, 0, 0, 500, 0, 0),
        mavlink.MAVLink_rc_channels_override_message(1, 1, 1500, 1500, 1900, 1500, 1900, 1500, 0, 0),
        mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 64, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0),
        mavlink.MAVLink_set_mode_message(1, 1, 2),
        mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0),
        mavlink.MAVLink_setup_signing_message(1, 1, list(WRONG), 0),
    ]
    for msg in writes:
        assert msg.id not in READ_ONLY
        assert p.check(decode(msg.pack(plain)), allow_unsigned_read_only=True).reason == DropReason.UNSIGNED


def test_a_wrongly_signed_read_never_passes_as_unsigned() -> None:
    """The allow_unsigned_callback trap: a bad signature is not "unsigned"."""
    p = policy()
    v = p.check(decode(heartbeat().pack(signer(WRONG))), allow_unsigned_read_only=True)
    assert not v.accept and v.reason == DropReason.BAD_SIGNATURE


def test_a_forged_frame_cannot_poison_a_stream() -> None:
    """pymavlink records a stream's timestamp before it compares the MAC; we undo it."""
    p = policy()
    forged = arm().pack(signer(WRONG, ts=2**48 - 10))
    assert p.check(decode(forged)).reason == DropReason.BAD_SIGNATURE
    assert p.check(decode(arm().pack(signer(KEY)))).accept
    assert p.state().timestamp < 2**48 - 10 and len(p.state().streams) == 1


def test_signing_off_accepts_everything_unauthenticated() -> None:
    p = policy(None)
    for frame in (
        arm().pack(signer(None)),
        arm().pack(signer(WRONG)),
        arm().pack(signer(None), force_mavlink1=True),
    ):
        v = p.check(decode(frame))
        assert v.accept and not v.authenticated


def test_the_state_survives_a_restart_and_refuses_old_frames(tmp_path: Path) -> None:
    p, gcs = policy(), signer(KEY)
    frames = [arm().pack(gcs) for _ in range(3)]
    for f in frames:
        assert p.check(decode(f)).accept
    path = tmp_path / "signing.json"
    save_signing_state(path, p.take_state())  # type: ignore[arg-type]
    restored = load_signing_state(path, StateReport())
    assert restored.timestamp >= NOW_TS + 2
    q = policy(state=restored)
    assert [q.check(decode(f)).reason for f in frames] == [DropReason.REPLAYED] * 3
    assert q.check(decode(arm().pack(gcs))).accept  # the station goes on where it was
    # our own timestamp never goes back, even if the wall clock does
    assert SigningPolicy(KEY, restored, now_unix_s=0.0).state().timestamp == restored.timestamp


def test_rotation_takes_a_new_key_but_never_disables_signing() -> None:
    p = policy()
    assert p.rotate(bytes(32), 0) is not None  # all zero: "disable" is refused
    assert p.rotate(b"short", 0) is not None
    assert p.rotate(WRONG, NOW_TS) is None
    assert p.key == WRONG and p.key_changed
    assert p.check(decode(arm().pack(signer(KEY, ts=NOW_TS + 9)))).reason == DropReason.BAD_SIGNATURE
    assert p.check(decode(arm().pack(signer(WRONG, ts=NOW_TS + 9)))).accept


def test_outgoing_frames_are_signed_with_a_timestamp_never_below_an_accepted_one() -> None:
    p = policy()
    assert p.check(decode(arm().pack(signer(KEY, ts=NOW_TS + 10**6)))).accept
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    vehicle.signing = p.signing  # what GcsHub does with its encoder
    frame = heartbeat().pack(vehicle)
    gcs = mavlink.MAVLink(None)
    gcs.signing.secret_key = KEY
    msg = gcs.parse_buffer(frame)[0]
    assert msg._signed and int.from_bytes(frame[-12:-6], "little") >= NOW_TS + 10**6


def test_passphrase_to_key_is_mavproxys() -> None:
    pytest.importorskip("MAVProxy")
    from MAVProxy.modules.mavproxy_signing import SigningModule

    assert SigningModule.passphrase_to_key(None, "abc") == passphrase_to_key("abc")  # type: ignore[arg-type]


# --------------------------------------------------------------------------- key files


def test_key_files_are_owner_only_and_checked(tmp_path: Path) -> None:
    path = tmp_path / "k"
    write_key_file(path, KEY, overwrite=False)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert read_key_file(path) == KEY
    with pytest.raises(FileExistsError):
        write_key_file(path, KEY, overwrite=False)
    hexfile = tmp_path / "hex"
    hexfile.write_text(KEY.hex() + "\n")
    os.chmod(hexfile, 0o600)
    assert read_key_file(hexfile) == KEY
    os.chmod(hexfile, 0o644)
    with pytest.raises(KeyFileError, match="owner-only"):
        read_key_file(hexfile)
    for name, data in (("short", b"abc"), ("zero", bytes(32))):
        bad = tmp_path / name
        bad.write_bytes(data)
        os.chmod(bad, 0o600)
        with pytest.raises(KeyFileError, match=str(bad)):
            read_key_file(bad)
    with pytest.raises(KeyFileError, match="keygen"):
        read_key_file(tmp_path / "missing")


@pytest.mark.parametrize(
    "content",
    [
        b"{",
        b"garbage",
        b'{"version": 1, "timestamp": ' + b"9" * 400 + b"}",
        b'{"version": 1, "timestamp": NaN}',
        b"[]",
    ],
    ids=["truncated", "garbage", "huge-integer", "nan", "wrong-shape"],
)
def test_a_bad_signing_state_is_moved_aside(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "signing.json"
    path.write_bytes(content)
    report = StateReport()
    assert load_signing_state(path, report) == SigningState()
    assert not path.exists() and report.problems[0].file == "signing.json"
    assert (tmp_path / report.problems[0].moved_to).read_bytes() == content  # type: ignore[operator]
