"""MAVProxy, a real third-party ground station, flies the SITL vehicle.

`autopilot sim --serve` waits disarmed; MAVProxy (headless, lean install) connects over UDP,
fetches the parameters, loads a QGC WPL mission of five depth/yaw waypoints (with its home line
at seq 0, kept as home and never flown, as ArduPilot does), sets a RAC gain,
arms and switches to AUTO. MAVProxy routes everything it hears to a pymavlink listener
(`--out`), which checks that every MISSION_ITEM_REACHED arrives in order and where the vehicle
ends. The service is then restarted and the gain is read back through MAVProxy.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from pathlib import Path

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil

from autopilot.config import load_vehicle
from autopilot.gcs.params import build_param_table
from tests.gcs_helpers import watch_mission
from tests.helpers import Proc, free_udp_port

MAVPROXY = shutil.which("mavproxy.py")
pytestmark = pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (see README)")
MISSION = Path("configs/missions/five_items.txt").resolve()
LAST_DEPTH_M = 0.3
_V = load_vehicle("leonard")
PARAM_COUNT = len(build_param_table(_V.autopilot, _V.thrusters))


def drain(conn: mavutil.mavfile) -> None:
    """Read what the listener's socket holds: it reads nothing while MAVProxy loads a mission, and
    a full kernel buffer would drop the datagram that a wait after this is for."""
    while conn.recv_match(blocking=False) is not None:
        pass


def wait_param(conn: mavutil.mavfile, name: str, value: float, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if m is not None and m.param_id == name and abs(m.param_value - value) < 1e-3:
            return True
    return False


def start_vehicle(state_dir: Path, port: int) -> Proc:
    proc = Proc(
        [
            sys.executable,
            "-m",
            "autopilot.cli",
            "sim",
            "--serve",
            "--speed",
            "5",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
            "--state-dir",
            str(state_dir),
        ]
    )
    proc.wait_for("serving leonard", 30)
    return proc


def start_mavproxy(port: int, out_port: int) -> Proc:
    assert MAVPROXY is not None
    mp = Proc(
        [
            MAVPROXY,
            f"--master=udpin:127.0.0.1:{port}",
            f"--out=udpout:127.0.0.1:{out_port}",
            "--no-state",
            "--default-modules=link,wp,param,cmdlong,mode,arm",
            "--cmd=set param_ftp False",
        ],
        stdin=True,  # MAVProxy reads its commands here and exits when it closes
    )
    mp.wait_for("Detected vehicle 1:1", 60)
    mp.wait_for(f"Received {PARAM_COUNT} parameters", 90)  # PARAM_REQUEST_LIST answered in full
    return mp


def test_mavproxy_flies_a_mission_and_keeps_a_gain(tmp_path: Path) -> None:
    port, out_port = free_udp_port(), free_udp_port()
    listener = mavutil.mavlink_connection(f"udpin:127.0.0.1:{out_port}", source_system=254)
    vehicle = start_vehicle(tmp_path / "state", port)
    mp = None
    try:
        mp = start_mavproxy(port, out_port)
        mp.send(f"wp load {MISSION}")
        mp.wait_for("Sent all 7 waypoints")  # the file's home line at 0, then six items
        mp.wait_for("TYPE_MISSION: ACCEPTED")
        drain(listener)
        mp.send("param set RAC_Z_GAMMA 450")
        # the vehicle echoes the new value to every ground station (the list streamed earlier too)
        assert wait_param(listener, "RAC_Z_GAMMA", 450.0, 20)
        mp.send("arm throttle")
        mp.wait_for("ARMED", 20)
        mp.send("mode AUTO")
        reached, depth_m, done_at = watch_mission(listener)
        assert reached == [1, 2, 3, 5, 6]  # every NAV item, ArduSub-numbered (4 is CONDITION_YAW)
        assert done_at is not None
        assert depth_m is not None and abs(depth_m - LAST_DEPTH_M) <= 0.05
    finally:
        if mp is not None:
            mp.stop()
        assert vehicle.stop() == 0

    # the service restarts: the gain and the accepted mission survive
    vehicle = start_vehicle(tmp_path / "state", port)
    mp = None
    try:
        mp = start_mavproxy(port, out_port)
        mp.send("param show RAC_Z_GAMMA")
        line = mp.wait_for("RAC_Z_GAMMA", 20)
        assert float(line.split()[-1]) == pytest.approx(450.0)
        mp.send("wp list")
        mp.wait_for("Requesting 7 waypoints", 20)  # home and the six
    finally:
        if mp is not None:
            mp.stop()
        assert vehicle.stop() == 0
        listener.close()
