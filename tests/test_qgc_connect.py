"""QGroundControl's ArduSub plugin, replayed step by step against `autopilot sim --serve --speed 1`.

QGC cannot run here; this drives the vehicle as its sources do (../shared/docs/qgc-ardusub.md,
whose § numbers are cited below), over real UDP with pymavlink:

- InitialConnectStateMachine (§7): REQUEST_DATA_STREAM for every group, REQUEST_MESSAGE
  AUTOPILOT_VERSION, then 435, 397 and 395, each acked by component 1 within QGC's 1.2 s (§3);
- ParameterManager (§2): MAVFTP `@PARAM/param.pck?withdefaults=1` first;
- MissionManager (§1, §7): the mission list (home at seq 0), then fence and rally;
- the popup conditions of §4 and §7 checked on what arrived;
- "Start Mission" (Guided, arm, MAV_CMD_MISSION_START) and "Go to location" on a Sub (a float
  MISSION_ITEM, current = 2, in GUIDED), with QGC's 1.2 s ack and 1.3 s HEARTBEAT checks (§3).

First heartbeat → complete parameter set and mission: measured 0.02 s on loopback (issue bound 3 s;
the test allows 1 s for a loaded machine).
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.config import load_vehicle
from autopilot.gcs.params import build_param_table
from tests.gcs_helpers import VEHICLE_COMPONENT, VEHICLE_SYSTEM, SimService, Station, waypoint
from tests.helpers import free_udp_port
from tests.test_ftp import _fetch, param_ftp
from tests.test_qgc_mission import QgcPlanManager

ACK_TIMEOUT_S = 1.2  # MavCommandQueue
MODE_VALIDATE_S = 1.3  # _setFlightModeAndValidate
GUIDED, AUTO, MANUAL, DEPTH_HOLD = 4, 3, 19, 2
DATA_STREAMS = (  # InitialConnectStateMachine / ArduSubFirmwarePlugin::initializeStreamRates
    (mav.MAV_DATA_STREAM_RAW_SENSORS, 2),
    (mav.MAV_DATA_STREAM_EXTENDED_STATUS, 2),
    (mav.MAV_DATA_STREAM_RC_CHANNELS, 2),
    (mav.MAV_DATA_STREAM_POSITION, 3),
    (mav.MAV_DATA_STREAM_EXTRA1, 20),
    (mav.MAV_DATA_STREAM_EXTRA2, 10),
    (mav.MAV_DATA_STREAM_EXTRA3, 3),
)
UNGUARDED = (  # §4: APMSensorsComponent and the setup summaries
    [
        "COMPASS_DEV_ID",
        "COMPASS_DEV_ID2",
        "COMPASS_DEV_ID3",
        "INS_ACCOFFS_X",
        "INS_ACCOFFS_Y",
        "INS_ACCOFFS_Z",
    ]
    + [f"FLTMODE{i}" for i in range(1, 7)]
    + ["BATT_CAPACITY", "BATT_MONITOR", "FS_GCS_ENABLE", "FS_LEAK_ENABLE", "LEAK1_PIN", "LEAK1_LOGIC"]
    + ["ARMING_CHECK"]
    + ["FS_PILOT_INPUT", "FS_PILOT_TIMEOUT", "FS_PRESS_ENABLE", "FS_PRESS_MAX"]
    + ["FS_TEMP_ENABLE", "FS_TEMP_MAX"]
    + ["FS_EKF_ACTION", "FS_EKF_THRESH"]  # APMSafetyComponentSub.qml, APMFailsafesComponentSummarySub.qml
    + [f"SERVO{n}_FUNCTION" for n in range(5, 15)]
)


class Qgc:
    """The requests QGC makes of a new ArduSub vehicle, with what it would complain about."""

    def __init__(self, st: Station, state_dir: Path | None = None) -> None:
        self.st = st
        self.state_dir = state_dir
        self.popups: list[str] = []
        self.params: dict[str, float] = {}

    def command(self, command: int, *params: float) -> object:
        """COMMAND_LONG; its ACK must come from component 1 within 1.2 s (one try only)."""
        start = time.monotonic()
        self.st.command_long_send(command, *params)
        ack = self.st.wait_for("COMMAND_ACK", lambda m: m.command == command, timeout_s=3.0)
        took = time.monotonic() - start
        if ack.get_srcComponent() != 1 or took > ACK_TIMEOUT_S:
            self.popups.append(f"Vehicle did not respond to command {command} ({took:.2f} s)")
        return ack

    def connect(self) -> float:
        """The whole InitialConnectStateMachine; seconds from the first HEARTBEAT to the end."""
        self.st.wait_for("HEARTBEAT", lambda m: m.get_srcComponent() == 1, timeout_s=30)
        t0 = time.monotonic()
        for stream, hz in DATA_STREAMS:
            self.st.mav.request_data_stream_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, stream, hz, 1)
        ack = self.command(mav.MAV_CMD_REQUEST_MESSAGE, float(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
        assert ack.result == mav.MAV_RESULT_ACCEPTED
        version = self.st.wait_for("AUTOPILOT_VERSION")
        if version.flight_sw_version & 0xFF == 255:  # FIRMWARE_VERSION_TYPE_OFFICIAL (§8)
            self.popups.append("Vehicle is not running latest stable firmware!")
        for msg_id in (435, 397, 395):  # AVAILABLE_MODES, COMPONENT_METADATA / INFORMATION_BASIC
            ack = self.command(mav.MAV_CMD_REQUEST_MESSAGE, float(msg_id))
            if ack.result != mav.MAV_RESULT_UNSUPPORTED:
                self.popups.append(f"request {msg_id}: {ack.result} (QGC retries 3 x 1.2 s)")
        data, _ = _fetch(self.st)  # FTP first (§2); PARAM_VALUE would be ignored meanwhile
        decoded = param_ftp.ftp_param_decode(data)
        assert decoded is not None, "param.pck does not decode"
        self.params = {n.decode(): v for n, v, _t in decoded.params}
        missing = [n for n in UNGUARDED if n not in self.params]
        if missing:
            self.popups.append(f"Parameters are missing from firmware: {missing}")
        home, _items = QgcPlanManager(self.st).download()
        assert home.seq == 0
        caps = version.capabilities
        # Without the MISSION_FENCE/RALLY bits QGC does not ask (GeoFenceManager::supported);
        # asked anyway, as an older QGC or a failed AUTOPILOT_VERSION would: it needs a count of 0.
        for kind in (mav.MAV_MISSION_TYPE_FENCE, mav.MAV_MISSION_TYPE_RALLY):
            self.st.mav.mission_request_list_send(VEHICLE_SYSTEM, VEHICLE_COMPONENT, kind)
            count = self.st.wait_for("MISSION_COUNT", lambda m, k=kind: m.mission_type == k)
            if count.count != 0:
                self.popups.append(f"GeoFence/Rally Point transfer failed ({kind})")
        took = time.monotonic() - t0
        if not caps & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2:
            self.popups.append("no MAVLINK2 capability")
        return took

    def set_mode(self, custom_mode: int) -> None:
        """MAV_CMD_DO_SET_MODE, acked within 1.2 s and seen in HEARTBEAT within 1.3 s (§3)."""
        start = time.monotonic()
        ack = self.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, float(custom_mode))
        assert ack.result == mav.MAV_RESULT_ACCEPTED, ack
        hb = self.st.wait_for("HEARTBEAT", lambda m: m.custom_mode == custom_mode, timeout_s=3.0)
        assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # else QGC shows "Unknown"
        assert time.monotonic() - start <= MODE_VALIDATE_S, "QGC would re-send the mode change"

    def arm(self) -> None:
        ack = self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        assert ack.result == mav.MAV_RESULT_ACCEPTED
        self.st.wait_for("HEARTBEAT", lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED, timeout_s=1.0)


@pytest.fixture(scope="module")
def qgc(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Qgc]:
    state: Path = tmp_path_factory.mktemp("qgc_connect")
    sim = SimService(state, free_udp_port(), "--speed", "1")
    sim.wait_for_line("serving leonard", 30.0)
    st = Station(sim.port, 255)
    try:
        yield Qgc(st, state)
        assert sim.alive(), sim.output()
    finally:
        st.close()
        code = sim.stop()
    assert code == 0, sim.output()


def test_connect_is_complete_within_3_s_and_hits_no_popup(qgc: Qgc) -> None:
    took = qgc.connect()
    print(f"QGC connect: first HEARTBEAT -> parameters and mission in {took:.3f} s")
    assert took <= 1.0  # measured 0.02 s; the bound is 3 s
    assert qgc.popups == []
    v = load_vehicle("leonard")
    assert len(qgc.params) == len(build_param_table(v.autopilot, v.thrusters))  # a complete set


def accel_setup_needed(params: dict[str, float]) -> bool:
    """APMSensorsComponent::accelSetupNeeded: INS_ACCOFFS_X, _Y and _Z all 0."""
    return all(params[f"INS_ACCOFFS_{a}"] == 0.0 for a in "XYZ")


def compass_setup_needed(params: dict[str, float]) -> bool:
    """APMSensorsComponent::compassSetupNeeded: a compass with DEV_ID and USE != 0 and a 0 offset."""
    ids = ("COMPASS_DEV_ID", "COMPASS_DEV_ID2", "COMPASS_DEV_ID3")
    return any(params[i] != 0 for i in ids)  # every id is 0 here, so USE and OFS are never read


def test_sensor_setup_is_complete(qgc: Qgc) -> None:
    """A fresh vehicle is uncalibrated, as QGC says; the pilot runs QGC's Simple Accelerometer
    Calibration (APMSensorsComponentController::calibrateAccel(true) → Vehicle::startCalibration,
    MAV_CMD_PREFLIGHT_CALIBRATION param5 = 4, sent once without QGC's command queue), then QGC
    refreshes INS_* and the Sensors page is complete."""
    st = qgc.st
    if not qgc.params:
        qgc.connect()
    assert not compass_setup_needed(qgc.params)
    assert accel_setup_needed(qgc.params)  # fresh state: "setup required" is the truth
    st.wait_ready()
    start = time.monotonic()
    st.command_long_send(mav.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 4, 0, 0)
    acks = st.collect("COMMAND_ACK", lambda m: m.command == mav.MAV_CMD_PREFLIGHT_CALIBRATION, 3.0)
    assert acks[-1].result == mav.MAV_RESULT_IN_PROGRESS  # QGC logs "In progress"
    got = st.collect(
        ["COMMAND_ACK", "STATUSTEXT", "PARAM_VALUE"],
        lambda m: m.get_type() == "COMMAND_ACK" and m.command == mav.MAV_CMD_PREFLIGHT_CALIBRATION,
        timeout_s=30.0,
    )
    took = time.monotonic() - start
    assert got[-1].result == mav.MAV_RESULT_ACCEPTED, got  # QGC: "Successfully completed"
    assert got[-1].get_srcComponent() == 1
    texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert any(t.startswith("Accel offsets ") for t in texts), texts  # shown in QGC's log
    pushed = {m.param_id for m in got if m.get_type() == "PARAM_VALUE"}
    assert pushed >= {"INS_ACCOFFS_X", "INS_ACCOFFS_Y", "INS_ACCOFFS_Z"}
    print(f"simple accel calibration: {took:.1f} s; {texts}")
    assert took < 12.0  # 100 samples at 20 Hz: 5 s at rest
    for a in "XYZ":  # APMSensorsComponentController::_refreshParams
        qgc.params[f"INS_ACCOFFS_{a}"] = st.param_read(f"INS_ACCOFFS_{a}").param_value
    assert not accel_setup_needed(qgc.params)
    # the offsets are the simulated accelerometer's bias (configs/leonard.yaml) at rest, level
    offsets = [qgc.params[f"INS_ACCOFFS_{a}"] for a in "XYZ"]
    bias = load_vehicle("leonard").plant.sensors.imu.accel_bias_m_s2
    print(f"offsets {offsets} against the bias {list(bias)}")
    # measured within 0.013 … 0.020 m/s² (three runs: the vehicle floating at the surface is not
    # perfectly still, and the 100-sample mean has σ = 0.0078)
    assert all(abs(o - b) < 0.03 for o, b in zip(offsets, bias, strict=True)), offsets
    # persisted like any parameter (autopilot params show reads the state directory)
    assert qgc.state_dir is not None
    cli = str(Path(sys.executable).with_name("autopilot"))
    shown = subprocess.run(
        [cli, "params", "show", "--state-dir", str(qgc.state_dir)],
        capture_output=True, text=True, timeout=60, check=True,
    ).stdout  # fmt: skip
    saved = {line.split()[0]: float(line.split()[1]) for line in shown.splitlines() if line.strip()}
    assert all(abs(saved[f"INS_ACCOFFS_{a}"] - o) < 1e-6 for a, o in zip("XYZ", offsets, strict=True)), shown


def test_calibration_refused_while_armed(qgc: Qgc) -> None:
    st = qgc.st
    st.wait_ready()
    qgc.arm()
    st.command_long_send(mav.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 4, 0, 0)
    got = st.collect(
        ["COMMAND_ACK", "STATUSTEXT"],
        lambda m: m.get_type() == "COMMAND_ACK" and m.command == mav.MAV_CMD_PREFLIGHT_CALIBRATION,
        timeout_s=3.0,
    )
    assert got[-1].result == mav.MAV_RESULT_TEMPORARILY_REJECTED  # ArduPilot: "*preflight*"
    assert "Calibration: disarm first" in [m.text for m in got if m.get_type() == "STATUSTEXT"]
    qgc.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)


def test_start_mission_as_qgc_sends_it(qgc: Qgc) -> None:
    st = qgc.st
    st.wait_ready()
    assert st.upload([waypoint(0, 0.3, hold_s=100.0)])[0].type == mav.MAV_MISSION_ACCEPTED
    qgc.popups.clear()
    # APMFirmwarePlugin::startMission, not flying: Guided, arm, then MISSION_START
    qgc.set_mode(GUIDED)
    qgc.arm()
    ack = qgc.command(mav.MAV_CMD_MISSION_START, 0.0, 0.0)
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    st.wait_for("HEARTBEAT", lambda m: m.custom_mode == AUTO, timeout_s=MODE_VALIDATE_S)
    assert st.wait_for("MISSION_CURRENT", lambda m: m.mission_state == mav.MISSION_STATE_ACTIVE).seq == 1
    assert qgc.popups == []


def test_go_to_location_on_a_sub(qgc: Qgc) -> None:
    st = qgc.st
    if not qgc.st.wait_for("HEARTBEAT").base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED:
        st.wait_ready()
        qgc.arm()
    qgc.popups.clear()
    qgc.set_mode(GUIDED)
    rel_alt_m = st.wait_for("GLOBAL_POSITION_INT").relative_alt / 1000.0
    # MissionManager::writeArduPilotGuidedMissionItem: float MISSION_ITEM, seq 0, current 2
    item = mav.MAVLink_mission_item_message(
        VEHICLE_SYSTEM, VEHICLE_COMPONENT, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_CMD_NAV_WAYPOINT,
        2, 1, 0, 0, 0, 0, 43.61, 3.87, rel_alt_m - 0.2,
    )  # fmt: skip
    start = time.monotonic()
    st.mav.send(item)
    ack = st.wait_for("MISSION_ACK", lambda m: m.target_system == st.system_id, timeout_s=3.0)
    assert ack.type == mav.MAV_MISSION_ACCEPTED and time.monotonic() - start <= ACK_TIMEOUT_S
    target = -(rel_alt_m - 0.2)
    st.wait_for("GLOBAL_POSITION_INT", lambda m: abs(-m.relative_alt / 1000.0 - target) < 0.05, timeout_s=30)
    # not in GUIDED: refused with a reason
    qgc.set_mode(DEPTH_HOLD)
    st.mav.send(item)
    got = st.collect("MISSION_ACK", lambda m: m.target_system == st.system_id, timeout_s=3.0)
    assert got[-1].type == mav.MAV_MISSION_ERROR
    assert any("not in GUIDED" in m.text for m in got if m.get_type() == "STATUSTEXT")
    qgc.set_mode(MANUAL)
    qgc.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
    assert qgc.popups == []
