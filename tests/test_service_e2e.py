"""End-to-end tests of the service: `autopilot sim --serve` (or `autopilot run` against a separate
SITL) driven by real ground-station clients over loopback UDP, in MAVLink 2.

Each test starts its own service in a temporary state directory; waits are on messages and
output lines with timeouts, never on sleeps. Plant time runs 5× the wall clock.
"""

from __future__ import annotations

import math
import shutil
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

from autopilot.gcs.mission import MissionItem
from autopilot.gcs.mission_files import load_mission_file, save_mission_file
from autopilot.vehicle import waypoints_to_items
from tests.e2e_helpers import (
    MODE_DEPTH_HOLD,
    MODE_GUIDED,
    MODE_MANUAL,
    MODE_SURFACE,
    REPO,
    VEHICLE_SYSTEM,
    GcsClient,
    Proc,
    cli_args,
    free_udp_port,
    start_sim,
    wrap_pi,
)

FIVE_ITEMS = REPO / "configs" / "missions" / "five_items.txt"
CLI_TIMEOUT_S = 60.0


@dataclass
class Service:
    proc: Proc
    client: GcsClient
    port: int


@pytest.fixture
def service(tmp_path: Path) -> Iterator[Service]:
    """A fresh `sim --serve` and a connected ground station."""
    port = free_udp_port()
    proc = start_sim(port, tmp_path / "state")
    client = GcsClient(f"udpout:127.0.0.1:{port}")
    try:
        client.connect()
        yield Service(proc, client, port)
    finally:
        client.close()
        rc = proc.stop()
    assert rc == 0, proc.output()


def _run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        cli_args(*args),
        capture_output=True,
        text=True,
        timeout=CLI_TIMEOUT_S,
        stdin=subprocess.DEVNULL,
        cwd=REPO,
    )


def _f32(v: float) -> float | None:
    """What a float survives as in a MAVLink float field (NaN as None, so it compares equal)."""
    return None if math.isnan(v) else float(np.float32(v))


def _wire(items: Sequence[MissionItem]) -> list[tuple[object, ...]]:
    """Items as they cross MAVLink (``current`` aside: the vehicle marks its own)."""
    return [
        (
            i.seq,
            i.frame,
            i.command,
            i.autocontinue,
            i.x,
            i.y,
            *map(_f32, (i.param1, i.param2, i.param3, i.param4, i.z)),
        )
        for i in items
    ]


# --------------------------------------------------------------------------- 1. mission CLI


def test_mission_upload_and_download_cli_round_trip(tmp_path: Path) -> None:
    port = free_udp_port()
    url = f"udpout:127.0.0.1:{port}"
    proc = start_sim(port, tmp_path / "state")
    try:
        up = _run_cli("mission", "upload", str(FIVE_ITEMS), "--gcs", url, "--timeout-s", "20")
        assert up.returncode == 0, up.stderr
        assert "uploaded 6 items" in up.stdout
        out = tmp_path / "down.txt"
        down = _run_cli("mission", "download", str(out), "--gcs", url, "--timeout-s", "20")
        assert down.returncode == 0, down.stderr
        assert _wire(load_mission_file(out)) == _wire(load_mission_file(FIVE_ITEMS))

        # a .plan written by our own writer: depth/yaw waypoints and a CONDITION_YAW
        items = waypoints_to_items([(0.5, 45.0, 2.0), (0.7, -30.0, 3.0), (0.2, math.nan, 1.0)])
        items.insert(
            2,
            MissionItem(
                seq=2,
                frame=mav.MAV_FRAME_MISSION,
                command=mav.MAV_CMD_CONDITION_YAW,
                param1=90.0,
                param2=10.0,
                param3=1.0,
            ),
        )
        items = [replace(it, seq=n) for n, it in enumerate(items)]
        plan = tmp_path / "mission.plan"
        save_mission_file(plan, items)
        up = _run_cli("mission", "upload", str(plan), "--gcs", url, "--timeout-s", "20")
        assert up.returncode == 0, up.stderr
        assert "uploaded 4 items" in up.stdout
        plan_out = tmp_path / "down.plan"
        down = _run_cli("mission", "download", str(plan_out), "--gcs", url, "--timeout-s", "20")
        assert down.returncode == 0, down.stderr
        assert _wire(load_mission_file(plan_out)) == _wire(items)

        # a bad file is refused before any link is opened: exit 2, naming the file
        bad = tmp_path / "bad.txt"
        bad.write_text("QGC WPL 110\n0\t0\t1\t16\tfive\n", encoding="utf-8")
        refused = _run_cli("mission", "upload", str(bad), "--gcs", url, "--timeout-s", "20")
        assert refused.returncode == 2
        assert str(bad) in refused.stderr
        wrong = tmp_path / "down.xyz"  # refused before the download, not after it
        refused = _run_cli("mission", "download", str(wrong), "--gcs", url, "--timeout-s", "20")
        assert refused.returncode == 2
        assert str(wrong) in refused.stderr and not wrong.exists()
        missing = tmp_path / "missing.plan"
        refused = _run_cli("mission", "upload", str(missing), "--gcs", url, "--timeout-s", "20")
        assert refused.returncode == 2
        assert str(missing) in refused.stderr
    finally:
        rc = proc.stop()
    assert rc == 0, proc.output()


def test_mission_cli_leaves_the_gcs_failsafe_alone(tmp_path: Path) -> None:
    """The CLI is heard (it must be, on udpout) without passing for the pilot's ground station."""
    port = free_udp_port()
    url = f"udpout:127.0.0.1:{port}"
    proc = start_sim(port, tmp_path / "state")
    try:
        with GcsClient(url, source_system=250, heartbeat_type=mav.MAV_TYPE_ONBOARD_CONTROLLER) as c:
            c.connect()
            c.send("param_set", VEHICLE_SYSTEM, 1, b"FS_GCS_TOUT", 1.0, mav.MAV_PARAM_TYPE_REAL32)
            c.wait_for("PARAM_VALUE", lambda m: m.param_id == "FS_GCS_TOUT" and m.param_value == 1.0)
            c.arm()
            down = _run_cli("mission", "download", str(tmp_path / "m.txt"), "--gcs", url, "--timeout-s", "20")
            assert down.returncode == 0, down.stderr
            c.wait_for("HEARTBEAT", None, 5.0)
            seen = c.collect(["STATUSTEXT", "HEARTBEAT"], _nth_heartbeat(3), 10.0)
            assert not [m.text for m in seen if m.get_type() == "STATUSTEXT" and "Failsafe" in m.text]
            assert seen[-1].custom_mode == MODE_MANUAL
            assert seen[-1].base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
            # a ground station's heartbeat does arm it: 1 s of silence later, DEPTH_HOLD
            c.send("heartbeat", mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)
            c.wait_for("STATUSTEXT", lambda m: "Failsafe: GCS" in m.text, 10.0)
            c.wait_for("HEARTBEAT", lambda m: m.custom_mode == MODE_DEPTH_HOLD, 5.0)
    finally:
        rc = proc.stop()
    assert rc == 0, proc.output()


def _nth_heartbeat(n: int) -> Callable[[Any], bool]:
    count = [0]

    def until(m: Any) -> bool:
        count[0] += m.get_type() == "HEARTBEAT"
        return count[0] >= n

    return until


# --------------------------------------------------------------------------- 2. persistence


def _mission_count(client: GcsClient) -> int:
    client.send("mission_request_list", VEHICLE_SYSTEM, 1, mav.MAV_MISSION_TYPE_MISSION)
    count = client.wait_for("MISSION_COUNT", None, 10.0).count
    client.send("mission_ack", VEHICLE_SYSTEM, 1, mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_MISSION)
    return int(count)


def _read_param(client: GcsClient, name: str) -> float:
    client.send("param_request_read", VEHICLE_SYSTEM, 1, name.encode(), -1)
    return float(client.wait_for("PARAM_VALUE", lambda m: m.param_id == name, 10.0).param_value)


def test_mission_and_parameter_survive_a_restart(tmp_path: Path) -> None:
    state = tmp_path / "state"
    port = free_udp_port()
    url = f"udpout:127.0.0.1:{port}"
    proc = start_sim(port, state)
    try:
        up = _run_cli("mission", "upload", str(FIVE_ITEMS), "--gcs", url, "--timeout-s", "20")
        assert up.returncode == 0, up.stderr
        with GcsClient(url) as client:
            client.connect()
            assert _mission_count(client) == 7  # home at seq 0 and the six items
            assert _read_param(client, "PILOT_SPEED_Z") == pytest.approx(0.25)
            client.send("param_set", VEHICLE_SYSTEM, 1, b"PILOT_SPEED_Z", 0.4, mav.MAV_PARAM_TYPE_REAL32)
            echo = client.wait_for("PARAM_VALUE", lambda m: m.param_id == "PILOT_SPEED_Z", 10.0)
            assert echo.param_value == pytest.approx(0.4)
    finally:
        rc = proc.stop()
    assert rc == 0, proc.output()

    proc = start_sim(port, state)
    try:
        with GcsClient(url) as client:
            client.connect()
            assert _mission_count(client) == 7
            assert _read_param(client, "PILOT_SPEED_Z") == pytest.approx(0.4)
    finally:
        rc = proc.stop()
    assert rc == 0, proc.output()


# --------------------------------------------------------------------------- 3. tlog


def test_tlog_records_frames_in_and_out(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    port = free_udp_port()
    proc = start_sim(port, tmp_path / "state", log_dir=logs)
    try:
        with GcsClient(f"udpout:127.0.0.1:{port}") as client:
            client.connect()
            # two more vehicle heartbeats: by then ours have been heard (and logged) too
            client.wait_for("HEARTBEAT", None, 5.0)
            client.wait_for("HEARTBEAT", None, 5.0)
    finally:
        rc = proc.stop()
    assert rc == 0, proc.output()

    tlogs = sorted(logs.glob("*.tlog"))
    assert len(tlogs) == 1, tlogs
    log = mavutil.mavlink_connection(str(tlogs[0]))
    senders: set[tuple[int, int, int]] = set()
    while (m := log.recv_match(type="HEARTBEAT")) is not None:
        senders.add((m.get_srcSystem(), m.get_srcComponent(), m.type))
    log.close()
    assert (VEHICLE_SYSTEM, 1, mav.MAV_TYPE_SUBMARINE) in senders  # out
    assert (255, 190, mav.MAV_TYPE_GCS) in senders  # in

    dump = shutil.which("mavlogdump.py")
    if dump is not None:
        res = subprocess.run(
            [dump, "--types", "HEARTBEAT", str(tlogs[0])], capture_output=True, text=True, timeout=60
        )
        assert res.returncode == 0, res.stderr
        assert "HEARTBEAT" in res.stdout


# --------------------------------------------------------------------------- 4. GUIDED

GUIDED_MASK = (
    mav.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


def _depth_near(target_m: float, tol_m: float = 0.05) -> Callable[[Any], bool]:
    return lambda m: abs(m.z - target_m) <= tol_m


def _hold_depth(client: GcsClient, target_m: float, tol_m: float, heartbeats: int) -> list[float]:
    """Every LOCAL_POSITION_NED depth over ``heartbeats`` vehicle heartbeats; all within tol."""
    seen: list[float] = []
    for _ in range(heartbeats):
        for m in client.collect(
            ["LOCAL_POSITION_NED", "HEARTBEAT"], lambda m: m.get_type() == "HEARTBEAT", 5.0
        ):
            if m.get_type() == "LOCAL_POSITION_NED":
                seen.append(m.z)
    assert seen and all(abs(z - target_m) <= tol_m for z in seen), seen
    return seen


def test_guided_position_target_and_reposition(service: Service) -> None:
    c = service.client
    c.arm()
    # MAV_CMD_DO_SET_MODE (SET_MODE is used by the other tests)
    result = c.command_long(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODE_GUIDED)
    assert result == mav.MAV_RESULT_ACCEPTED
    c.wait_for("HEARTBEAT", lambda m: m.custom_mode == MODE_GUIDED, 5.0)
    c.send(
        "set_position_target_local_ned",
        0, VEHICLE_SYSTEM, 1, mav.MAV_FRAME_LOCAL_NED, GUIDED_MASK,
        0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
    )  # fmt: skip
    c.wait_for("LOCAL_POSITION_NED", _depth_near(0.5), 15.0)
    c.wait_for("ATTITUDE", lambda m: abs(wrap_pi(m.yaw - 1.0)) <= 0.1, 15.0)
    _hold_depth(c, 0.5, 0.05, 2)
    att = c.wait_for("ATTITUDE", None, 5.0)
    assert abs(wrap_pi(att.yaw - 1.0)) <= 0.1

    # DO_REPOSITION, relative frame: altitude −0.3 m = depth 0.3 m
    result = c.command_int(
        mav.MAV_CMD_DO_REPOSITION,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        params=(-1.0, 0.0, 0.0, math.nan),
        z=-0.3,
    )
    assert result == mav.MAV_RESULT_ACCEPTED
    c.wait_for("LOCAL_POSITION_NED", _depth_near(0.3), 15.0)
    _hold_depth(c, 0.3, 0.05, 2)


VELOCITY_MASK = (
    mav.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_Z_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


def test_guided_velocity_target(service: Service) -> None:
    """A streamed vertical velocity moves the vehicle; when the stream stops, it comes to rest."""
    c = service.client
    c.arm()
    c.set_mode(MODE_GUIDED)
    start = c.wait_for("LOCAL_POSITION_NED", None, 5.0).z
    deadline = time.monotonic() + 30.0
    depth = start
    while depth < start + 0.3 and time.monotonic() < deadline:
        c.send(
            "set_position_target_local_ned",
            0, VEHICLE_SYSTEM, 1, mav.MAV_FRAME_LOCAL_NED, VELOCITY_MASK,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.08, 0.0, 0.0, 0.0, 0.0, 0.0,
        )  # fmt: skip
        depth = c.wait_for("LOCAL_POSITION_NED", None, 5.0).z  # streamed at the telemetry rate
    assert depth >= start + 0.3
    # the stream stops: the reference comes to rest at most the look-ahead beyond the last target
    seen = _hold_depth(c, depth, 0.3, 4)
    assert max(seen) - min(seen[-5:]) < 0.3
    # at rest: after the first heartbeat's worth of samples (the stop, which a loaded machine
    # stretches), the last samples' median is where the first ones' was (measured 0–2.3 mm
    # apart). One sample is noisy: ±5 mm, and once, under a loaded CI run, a single 3 cm spike;
    # and once, in a loaded full suite, the first samples were still 1 cm short of the rest.
    rest = seen[len(seen) // 4 :]
    assert abs(statistics.median(rest[-4:]) - statistics.median(rest[:4])) < 0.01, seen
    assert c.wait_for("HEARTBEAT", None, 5.0).custom_mode == MODE_GUIDED


# --------------------------------------------------------------------------- 5. DEPTH_HOLD


def test_depth_hold_with_manual_control(service: Service) -> None:
    c = service.client
    c.arm()
    c.set_mode(MODE_DEPTH_HOLD)
    start = c.wait_for("LOCAL_POSITION_NED", None, 5.0).z
    c.sticks(z=200)  # throttle down: descend at half PILOT_SPEED_Z
    c.wait_for("LOCAL_POSITION_NED", lambda m: m.z >= start + 0.3, 15.0)
    c.release_sticks()
    # the hold target stops where the stick was released; the vehicle settles on it
    c.wait_for("HEARTBEAT", None, 5.0)
    held = c.wait_for("LOCAL_POSITION_NED", None, 5.0).z
    assert held >= start + 0.3
    _hold_depth(c, held, 0.05, 3)
    assert c.wait_for("HEARTBEAT", None, 5.0).custom_mode == MODE_DEPTH_HOLD

    # the r stick turns the held heading
    yaw0 = c.wait_for("ATTITUDE", None, 5.0).yaw
    c.sticks(r=600)
    c.wait_for("ATTITUDE", lambda m: wrap_pi(m.yaw - yaw0) >= 0.5, 15.0)
    c.release_sticks()
    depth = c.wait_for("LOCAL_POSITION_NED", None, 5.0).z
    assert abs(depth - held) <= 0.1  # turning did not lose the depth


# --------------------------------------------------------------------------- 6. SURFACE, MANUAL


def test_surface_mode_and_manual_surge(service: Service) -> None:
    c = service.client
    c.arm()
    c.set_mode(MODE_DEPTH_HOLD)
    c.sticks(z=100)
    c.wait_for("LOCAL_POSITION_NED", lambda m: m.z >= 0.4, 15.0)
    c.release_sticks()
    c.set_mode(MODE_SURFACE)
    c.wait_for("LOCAL_POSITION_NED", lambda m: m.z < 0.05, 20.0)

    c.set_mode(MODE_MANUAL)
    c.sticks(x=600)  # forward: both surge thrusters push forward
    servo = c.wait_for("SERVO_OUTPUT_RAW", lambda m: m.servo1_raw > 1500 and m.servo2_raw > 1500, 10.0)
    assert servo.servo1_raw > 1525 and servo.servo2_raw > 1525  # beyond the thrusters' deadband


def test_reboot_is_refused_by_sim_with_the_reason(service: Service) -> None:
    """`autopilot sim` owns its SITL and a throw-away state: QGC's "Reboot Vehicle" is answered
    UNSUPPORTED with why (`autopilot run` restarts: tests/test_run_service.py)."""
    c = service.client
    c.send("command_long", VEHICLE_SYSTEM, 1, mav.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 1, 0, 0, 0, 0, 0, 0)
    got = c.collect(["STATUSTEXT", "COMMAND_ACK"], lambda m: m.get_type() == "COMMAND_ACK", 5.0)
    assert got[-1].result == mav.MAV_RESULT_UNSUPPORTED
    assert "Reboot: not here; restart the program" in [m.text for m in got[:-1]]
    c.wait_for("HEARTBEAT", None, 5.0)  # still serving


# --------------------------------------------------------------------------- 7. motor test


def _servos(m: object) -> list[int]:
    return [getattr(m, f"servo{i}_raw") for i in range(1, 7)]


def test_motor_test_while_disarmed(service: Service) -> None:
    c = service.client
    # SERVO_OUTPUT_RAW at 20 Hz, so a 2 s (plant time) test is seen several times at 5×
    result = c.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, 50_000)
    assert result == mav.MAV_RESULT_ACCEPTED
    c.wait_for(
        "SYS_STATUS", lambda m: m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_3D_GYRO, 10.0
    )
    result = c.command_long(mav.MAV_CMD_DO_MOTOR_TEST, 1, mav.MOTOR_TEST_THROTTLE_PWM, 1600, 2.0, 1)
    assert result == mav.MAV_RESULT_ACCEPTED
    during = c.wait_for("SERVO_OUTPUT_RAW", lambda m: m.servo1_raw != 1500, 5.0)
    assert abs(during.servo1_raw - 1600) <= 1
    assert _servos(during)[1:] == [1500] * 5
    after = c.wait_for("SERVO_OUTPUT_RAW", lambda m: m.servo1_raw == 1500, 5.0)
    assert _servos(after) == [1500] * 6
    hb = c.wait_for("HEARTBEAT", None, 5.0)
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED

    # arming ends a running test: the controller (MANUAL, sticks neutral) drives from then on
    result = c.command_long(mav.MAV_CMD_DO_MOTOR_TEST, 2, mav.MOTOR_TEST_THROTTLE_PWM, 1700, 10.0, 1)
    assert result == mav.MAV_RESULT_ACCEPTED
    started = c.wait_for("SERVO_OUTPUT_RAW", lambda m: m.servo2_raw == 1700, 5.0)
    assert c.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
    armed = c.wait_for("SERVO_OUTPUT_RAW", lambda m: m.servo2_raw != 1700, 5.0)
    assert armed.time_usec - started.time_usec < 8_000_000  # long before the test's own end
    assert _servos(armed) == [1500] * 6


# --------------------------------------------------------------------------- 8. streams


def _per_heartbeat(client: GcsClient, kind: str) -> int:
    """How many ``kind`` arrive between the next two vehicle HEARTBEATs (1 Hz, wall clock)."""
    client.wait_for("HEARTBEAT", None, 5.0)
    msgs = client.collect([kind, "HEARTBEAT"], lambda m: m.get_type() == "HEARTBEAT", 5.0)
    return sum(1 for m in msgs if m.get_type() == kind)


def test_autopilot_version_and_stream_rates(service: Service) -> None:
    c = service.client
    result = c.command_long(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert result == mav.MAV_RESULT_ACCEPTED
    version = c.wait_for("AUTOPILOT_VERSION", None, 5.0)
    assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT

    assert 8 <= _per_heartbeat(c, "ATTITUDE") <= 12  # the 10 Hz default
    result = c.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 50_000)
    assert result == mav.MAV_RESULT_ACCEPTED
    assert 17 <= _per_heartbeat(c, "ATTITUDE") <= 23
    result = c.command_long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, -1)
    assert result == mav.MAV_RESULT_ACCEPTED
    assert _per_heartbeat(c, "ATTITUDE") == 0

    # MAVProxy's and QGC's legacy request: EXTRA1 (ATTITUDE) at 4 Hz, then stopped
    c.send("request_data_stream", VEHICLE_SYSTEM, 1, mav.MAV_DATA_STREAM_EXTRA1, 4, 1)
    assert 3 <= _per_heartbeat(c, "ATTITUDE") <= 5
    c.send("request_data_stream", VEHICLE_SYSTEM, 1, mav.MAV_DATA_STREAM_EXTRA1, 4, 0)
    assert _per_heartbeat(c, "ATTITUDE") == 0
    # POSITION (LOCAL_POSITION_NED) faster than its 5 Hz default
    c.send("request_data_stream", VEHICLE_SYSTEM, 1, mav.MAV_DATA_STREAM_POSITION, 15, 1)
    assert 12 <= _per_heartbeat(c, "LOCAL_POSITION_NED") <= 18


# --------------------------------------------------------------------------- 9. autopilot run


def test_run_against_a_separate_sitl(tmp_path: Path) -> None:
    link = tmp_path / "ttyV0"
    sitl = Proc(
        [sys.executable, "-m", "sitl", "--link", f"pty:{link}", "--pace", "realtime", "--speed", "5", "-v"]
    )
    run = None
    try:
        sitl.wait_for("link pty:", 30.0)
        port = free_udp_port()
        run = Proc(
            cli_args(
                "run",
                "--config",
                "configs/leonard.yaml",
                "--link",
                f"serial:{link}:115200",
                "--gcs",
                f"udpin:127.0.0.1:{port}",
                "--state-dir",
                str(tmp_path / "state"),
            )
        )
        with GcsClient(f"udpout:127.0.0.1:{port}") as c:
            c.connect()
            c.arm()
            c.set_mode(MODE_DEPTH_HOLD)
            hb = c.wait_for("HEARTBEAT", None, 5.0)
            assert hb.custom_mode == MODE_DEPTH_HOLD and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
            assert run.stop() == 0, run.output()
        # the firmware saw the topside go neutral (disarmed heartbeat / neutral command)
        sitl.wait_for("outputs neutral", 10.0)
    finally:
        if run is not None and run.p.poll() is None:
            run.stop()
        rc = sitl.stop()
    assert rc == 0, sitl.output()
    assert "commands" in sitl.output()
