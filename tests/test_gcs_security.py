"""Signing and ground-station identity end to end: `autopilot sim --serve` with a signing key,
pymavlink ground stations on real loopback UDP — the owner (signed with the key), strangers on
the same port (unsigned, with a wrong key, MAVLink 1, a replay of the owner's own frames).

A stranger cannot arm, disarm, change the mode, a parameter or the mission, and its heartbeats
do not hold off the GCS failsafe; every refused frame is counted (SYS_STATUS errors_count1 and
the service's exit summary).
"""

from __future__ import annotations

import re
import socket
import sys
import time
from pathlib import Path

import pytest

from autopilot.gcs.signing import passphrase_to_key
from autopilot.gcs.signing_files import write_key_file
from tests.e2e_helpers import GcsClient
from tests.gcs_helpers import (
    VEHICLE_COMPONENT,
    VEHICLE_SYSTEM,
    SimService,
    Station,
    mav,
    same_items,
    texts_of,
    waypoint,
)
from tests.helpers import REPO, free_udp_port

PASSPHRASE = "rov-owner-passphrase"
KEY = passphrase_to_key(PASSPHRASE)
WRONG = passphrase_to_key("a-stranger-guess")
MODE_MANUAL, MODE_DEPTH_HOLD, MODE_SURFACE = 19, 2, 9


def key_file(tmp_path: Path, key: bytes = KEY) -> Path:
    path = tmp_path / "signing.key"
    write_key_file(path, key, overwrite=True)
    return path


def start(tmp_path: Path, *extra: str) -> SimService:
    sim = SimService(tmp_path / "state", free_udp_port(), *extra)
    sim.wait_for_line("serving leonard", 30.0)
    return sim


def signed_station(port: int, key: bytes, system_id: int = 255) -> Station:
    st = Station(port, system_id)
    st.conn.setup_signing(key, sign_outgoing=True)
    return st


def stranger_writes(st: Station, *, arm: bool) -> None:
    """Everything a stranger would try, sent without waiting (nothing answers a dropped frame)."""
    st.command_long_send(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)
    st.command_long_send(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, float(MODE_SURFACE))
    st.mav.set_mode_send(VEHICLE_SYSTEM, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_SURFACE)
    st.param_set_send("FS_GCS_ENABLE", 0.0)
    st.mav.mission_clear_all_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, mav.MAV_MISSION_TYPE_MISSION)
    st.mission_count_send(0)
    st.mav.manual_control_send(VEHICLE_SYSTEM, 1000, 0, 1000, 0, 0)
    st.mav.rc_channels_override_send(VEHICLE_SYSTEM, 1, 1500, 1500, 1900, 1500, 1900, 1500, 0, 0)


def summary(sim: SimService) -> dict[str, int]:
    line = next(x for x in reversed(sim.output().splitlines()) if "gcs security:" in x)
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}


def test_strangers_cannot_command_a_signing_vehicle_nor_hold_off_its_failsafe(tmp_path: Path) -> None:
    sim = start(tmp_path, "--signing-key", str(key_file(tmp_path)))
    owner = signed_station(sim.port, KEY)
    unsigned = Station(sim.port, 255)  # the owner's own system id: ids prove nothing unsigned
    wrong = signed_station(sim.port, WRONG, 254)
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    spoofers: list[GcsClient] = []
    try:
        owner.connect()
        owner.wait_ready()
        mission = [waypoint(0, 0.2), waypoint(1, 0.3)]
        ack, texts = owner.upload(mission)
        assert ack.type == mav.MAV_MISSION_ACCEPTED, texts
        fs_before = owner.param_read("FS_GCS_ENABLE").param_value

        # disarmed: no stranger arms it, changes its mode, a parameter or the mission
        unsigned.connect()  # it hears the vehicle: signing authenticates, it does not hide
        for st in (unsigned, wrong):  # (a wrong key refuses the vehicle's frames: it sends blind)
            stranger_writes(st, arm=True)
        got = owner.fence()
        assert not any(m.get_type() == "COMMAND_ACK" for m in got)
        hb = owner.wait_for("HEARTBEAT")
        assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == MODE_MANUAL
        assert owner.param_read("FS_GCS_ENABLE").param_value == fs_before
        assert same_items(owner.download(), mission)

        # armed by the owner (its signed frame kept): no stranger disarms it or changes its mode
        arm_frame = mav.MAVLink_command_long_message(
            VEHICLE_SYSTEM, VEHICLE_COMPONENT, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        ).pack(owner.mav)
        owner.conn.write(arm_frame)
        ack = owner.wait_for("COMMAND_ACK", lambda m: m.command == mav.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack.result == mav.MAV_RESULT_ACCEPTED
        for st in (unsigned, wrong):
            stranger_writes(st, arm=False)
        owner.fence()
        hb = owner.wait_for("HEARTBEAT")
        assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == MODE_MANUAL

        # disarmed again; the captured arm frame replayed, and a MAVLink 1 arm: both refused
        assert owner.arm(False)[0].result == mav.MAV_RESULT_ACCEPTED
        raw.sendto(arm_frame, ("127.0.0.1", sim.port))
        v1 = mav.MAVLink(None, srcSystem=255, srcComponent=190)
        raw.sendto(
            mav.MAVLink_command_long_message(
                VEHICLE_SYSTEM, VEHICLE_COMPONENT, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
            ).pack(v1, force_mavlink1=True),
            ("127.0.0.1", sim.port),
        )
        owner.fence()
        hb = owner.wait_for("HEARTBEAT")
        assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        status = owner.wait_for("SYS_STATUS")
        assert status.errors_count1 >= 2 * 7 * 2 + 2  # every stranger frame above, counted

        # the owner goes silent while strangers send GCS heartbeats: the failsafe still fires
        assert owner.param_set("FS_GCS_TOUT", 1.0).param_value == 1.0
        assert owner.param_set("FS_GCS_ENABLE", 4.0).param_value == 4.0  # surface (ArduSub numbering)
        owner.wait_ready()
        assert owner.arm()[0].result == mav.MAV_RESULT_ACCEPTED
        url = f"udpout:127.0.0.1:{sim.port}"
        spoofers = [GcsClient(url, source_system=255), GcsClient(url, source_system=255)]
        spoofers[1].conn.setup_signing(WRONG, sign_outgoing=True)
        spoofers[0].connect()
        owner.heartbeats = False
        silent_at = time.monotonic()
        got = owner.collect("HEARTBEAT", lambda m: m.custom_mode == MODE_SURFACE, timeout_s=10.0)
        reaction_s = time.monotonic() - silent_at
        assert "Failsafe: GCS heartbeat lost" in texts_of(got)
        assert reaction_s < 1.0 + 2.0  # FS_GCS_TOUT plus a telemetry period or two
        print(f"GCS failsafe with spoofed heartbeats: {reaction_s:.2f} s after the owner went silent")
        owner.heartbeats = True
        assert owner.arm(False)[0].result == mav.MAV_RESULT_ACCEPTED
    finally:
        for s in spoofers:
            s.close()
        for st in (owner, unsigned, wrong):
            st.close()
        raw.close()
        assert sim.stop() == 0
    counts = summary(sim)
    print(counts)
    for reason in ("unsigned", "bad_signature", "replayed", "mavlink1"):
        assert counts[reason] >= 1, counts
    assert counts["unsigned"] >= 14 and counts["bad_signature"] >= 14
    assert "Traceback" not in sim.output()


def test_vehicle_file_signing_with_unsigned_readers_and_an_allow_list(tmp_path: Path) -> None:
    """autopilot.gcs.signing (key_file, allow_unsigned_readonly) and allowed_sysids from the
    vehicle file: an unsigned reader reads parameters and the mission, writes nothing; a
    station with the key but a system id off the list is DENIED."""
    port = free_udp_port()
    key = key_file(tmp_path)
    text = (REPO / "configs" / "leonard.yaml").read_text()
    link = f"udpin:127.0.0.1:{port}"
    gcs = (
        "  gcs:\n"
        f"    signing:\n      key_file: {key}\n      allow_unsigned_readonly: [{link}]\n"
        "    allowed_sysids: [255]\n"
    )
    assert text.count("  gcs:\n") == 1
    vehicle = tmp_path / "leonard.yaml"
    vehicle.write_text(text.replace("  gcs:\n", gcs))
    sim = SimService(tmp_path / "state", port, "--vehicle", str(vehicle))
    sim.wait_for_line("serving leonard", 30.0)
    owner = signed_station(port, KEY)
    reader = Station(port, 253)
    other = signed_station(port, KEY, 200)  # has the key, is not on the list
    try:
        owner.connect()
        ack, texts = owner.upload([waypoint(0, 0.25), waypoint(1, 0.25)])
        assert ack.type == mav.MAV_MISSION_ACCEPTED, texts
        reader.connect()
        value = reader.param_read("FS_GCS_ENABLE").param_value
        listed = len(reader.download())
        assert listed >= 1
        reader.param_set_send("FS_GCS_ENABLE", 0.0)
        reader.command_long_send(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        assert all(m.get_type() != "COMMAND_ACK" for m in reader.fence())
        assert owner.param_read("FS_GCS_ENABLE").param_value == value

        other.connect()
        ack, texts = other.arm()
        assert ack.result == mav.MAV_RESULT_DENIED and "Refused: sysid 200 not allowed" in texts
        assert other.clear_mission().type == mav.MAV_MISSION_DENIED
        other.param_set_send("FS_GCS_ENABLE", 0.0)
        assert "PARAM_SET refused: sysid 200 not allowed" in texts_of(other.fence())
        assert owner.param_read("FS_GCS_ENABLE").param_value == value
        assert len(owner.download()) == listed
        status = owner.wait_for("SYS_STATUS")
        assert status.errors_count1 >= 2 and status.errors_count2 >= 3
    finally:
        for st in (owner, reader, other):
            st.close()
        assert sim.stop() == 0
    counts = summary(sim)
    assert counts["unsigned"] >= 2 and counts["refused"] >= 3, counts


@pytest.mark.parametrize("key", [None, "bad"], ids=["missing", "not-a-key"])
def test_a_bad_key_file_is_a_cli_error_naming_it(tmp_path: Path, key: str | None) -> None:
    from tests.helpers import run_cli

    path = tmp_path / "k"
    if key is not None:
        path.write_text(key)
        path.chmod(0o600)
    proc = run_cli("sim", "--serve", "--signing-key", str(path), "--gcs", "udpin:127.0.0.1:0", timeout_s=60)
    assert proc.returncode == 2
    assert str(path) in proc.stderr and "--signing-key" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_keygen_writes_an_owner_only_key_and_prints_the_passphrase(tmp_path: Path) -> None:
    from tests.helpers import run_cli

    out = tmp_path / "keys" / "rov.key"
    proc = run_cli("keygen", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    key = out.read_bytes()
    assert len(key) == 32 and stat_mode(out) == 0o600
    lines = dict(line.split(":", 1) for line in proc.stdout.splitlines() if ":" in line)
    passphrase = lines["passphrase"].strip()
    assert passphrase_to_key(passphrase) == key  # what MAVProxy's `signing setup` derives
    assert lines["key (hex)"].strip() == key.hex()
    assert f"signing key {passphrase}" in proc.stdout
    again = run_cli("keygen", "--out", str(out))
    assert again.returncode == 2 and str(out) in again.stderr and "--force" in again.stderr
    assert out.read_bytes() == key
    assert run_cli("keygen", "--out", str(out), "--force").returncode == 0
    assert out.read_bytes() != key


def stat_mode(path: Path) -> int:
    return path.stat().st_mode & 0o777


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_run_warns_loudly_when_an_exposed_link_is_unsigned(tmp_path: Path, signed: bool) -> None:
    from tests.helpers import Proc

    extra = ["--signing-key", str(key_file(tmp_path))] if signed else []
    run = Proc(
        [
            sys.executable,
            "-m",
            "autopilot.cli",
            "run",
            "--config",
            str(REPO / "configs" / "leonard.yaml"),
            "--link",
            f"serial:{tmp_path}/no-such-tty:115200",  # no firmware: the GCS side starts anyway
            "--gcs",
            "udpin:0.0.0.0:0",
            "--state-dir",
            str(tmp_path / "state"),
            *extra,
        ]
    )
    run.wait_for("gcs link open", 30.0)  # the warning, if any, comes before the links open
    run.stop()
    out = run.output()
    assert ("WARNING: UNSIGNED ground-station link(s) udpin:0.0.0.0:0" in out) != signed, out
    assert "Traceback" not in out


def test_a_rotated_key_and_the_replay_state_survive_a_restart(tmp_path: Path) -> None:
    """SETUP_SIGNING from the authenticated owner rotates the key, written back to the key file;
    after a restart the new key is the key, and a frame accepted before the restart is a replay."""
    key_path = key_file(tmp_path)
    new_key = passphrase_to_key("rotated-passphrase")
    state = tmp_path / "state"
    port = free_udp_port()
    arm = mav.MAVLink_command_long_message(
        VEHICLE_SYSTEM, VEHICLE_COMPONENT, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0
    )  # a disarm: harmless to accept, harmless to replay
    sim = SimService(state, port, "--signing-key", str(key_path))
    owner = signed_station(port, KEY)
    try:
        sim.wait_for_line("serving leonard", 30.0)
        owner.connect()
        owner.mav.send(mav.MAVLink_setup_signing_message(VEHICLE_SYSTEM, VEHICLE_COMPONENT, list(new_key), 0))
        owner.mav.signing.secret_key = new_key  # as MAVProxy's `signing setup` does: the answer is signed
        assert "Signing key changed" in texts_of(owner.collect("STATUSTEXT", lambda m: "Signing" in m.text))
        kept = arm.pack(owner.mav)  # signed with the new key, accepted, kept for later
        owner.conn.write(kept)
        assert owner.wait_for("COMMAND_ACK", lambda m: m.command == 400).result == mav.MAV_RESULT_ACCEPTED
    finally:
        assert sim.stop() == 0
    assert key_path.read_bytes() == new_key and stat_mode(key_path) == 0o600
    assert (state / "signing.json").is_file()

    sim = SimService(state, port, "--signing-key", str(key_path))
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sim.wait_for_line("serving leonard", 30.0)
        owner.wait_for("HEARTBEAT", timeout_s=30.0)  # the new key verifies the vehicle's frames
        raw.sendto(kept, ("127.0.0.1", port))
        got = owner.fence()
        assert not any(m.get_type() == "COMMAND_ACK" for m in got)
    finally:
        owner.close()
        raw.close()
        assert sim.stop() == 0
    counts = summary(sim)
    assert counts["replayed"] == 1 and counts["bad_signature"] == 0, counts
