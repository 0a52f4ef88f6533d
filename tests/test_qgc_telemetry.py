"""Telemetry QGroundControl's ArduSub plugin reads (../shared/docs/qgc-ardusub.md §6, §9).

Over real UDP against `autopilot sim --serve`: GLOBAL_POSITION_INT.relative_alt = −depth in mm
(the depth QGC shows on a Sub; lat/lon 0/0 without a position source), the SYS_STATUS
MAV_SYS_STATUS_PREARM_CHECK bit from the same checks an arm request runs (QGC's Ready / Not
Ready), and the Sub panel's PilotGain NAMED_VALUE_FLOAT. HOME_POSITION is in test_qgc_mission.py.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.gcs.telemetry import TelemetryScheduler, TelemetrySnapshot
from tests.gcs_helpers import Station, ready_vehicle, waypoint

PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK
DEPTH_HOLD, MANUAL, GUIDED = 2, 19, 4


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Station]:
    with ready_vehicle(tmp_path_factory.mktemp("qgc_telemetry")) as (_, st):
        yield st


def test_global_position_int_carries_minus_depth_in_mm(vehicle: Station) -> None:
    st = vehicle
    assert st.upload([waypoint(0, 0.5, hold_s=100.0)])[0].type == mav.MAV_MISSION_ACCEPTED
    assert st.arm()[0].result == mav.MAV_RESULT_ACCEPTED
    try:
        ack, texts = st.command(mav.MAV_CMD_MISSION_START, 0.0, 0.0)
        assert ack.result == mav.MAV_RESULT_ACCEPTED, texts
        st.wait_for("MISSION_ITEM_REACHED", timeout_s=60)
        local = st.wait_for("LOCAL_POSITION_NED")
        glob = st.wait_for("GLOBAL_POSITION_INT")
        assert glob.relative_alt == pytest.approx(-local.z * 1000.0, abs=20.0)  # one step apart
        assert glob.relative_alt == pytest.approx(-500.0, abs=50.0) and glob.alt == glob.relative_alt
        assert (glob.lat, glob.lon) == (0, 0)  # no position source: QGC still shows the depth
        assert 0 <= glob.hdg < 36000
    finally:
        st.set_mode(MANUAL)
        st.arm(False)


def test_prearm_bit_follows_the_arming_checks(vehicle: Station) -> None:
    st = vehicle
    status = st.wait_for("SYS_STATUS")
    assert status.onboard_control_sensors_present & PREARM and status.onboard_control_sensors_enabled & PREARM
    assert status.onboard_control_sensors_health & PREARM  # ready: an arm would be accepted
    battery_v = st.wait_for("SYS_STATUS", lambda m: m.voltage_battery != 65535).voltage_battery / 1000.0
    assert st.param_set("FS_BATT_VOLT", battery_v + 1.0).param_value == pytest.approx(battery_v + 1.0)
    try:
        st.wait_for("SYS_STATUS", lambda m: not m.onboard_control_sensors_health & PREARM)
        ack, texts = st.arm()
        assert ack.result != mav.MAV_RESULT_ACCEPTED and any("battery" in t for t in texts)
    finally:
        st.param_set("FS_BATT_VOLT", 0.0)
    st.wait_for("SYS_STATUS", lambda m: m.onboard_control_sensors_health & PREARM)


def test_pilot_gain_named_value(vehicle: Station) -> None:
    gain = vehicle.wait_for("NAMED_VALUE_FLOAT", lambda m: m.name == "PilotGain")
    assert gain.value == pytest.approx(vehicle.param_read("PILOT_GAIN").param_value)


def _snap(**kw: object) -> TelemetrySnapshot:
    base: dict[str, object] = dict(
        time_boot_ms=1000, armed=False, custom_mode=DEPTH_HOLD, system_status=mav.MAV_STATE_STANDBY,
        eta=(1.0, 2.0, 0.75, 0.0, 0.0, 0.5), eta_dot=(0.1, 0.2, 0.05, 0, 0, 0), nu_angular=(0.0, 0.0, 0.0),
        position_valid=False, pressure_pa=None, temperature_c=None, surface_pressure_pa=None,
        servo_pwm_us=(1500,) * 6, battery_v=None, battery_a=None, battery_remaining_pct=None,
        sensors_present=0, sensors_enabled=0, sensors_health=0, sensors_present_ext=0,
        sensors_enabled_ext=0, sensors_health_ext=0, mission_seq=0, mission_total=0,
        mission_state=mav.MISSION_STATE_NO_MISSION, heading_deg=28.6, depth_m=0.75,
    )  # fmt: skip
    base.update(kw)
    return TelemetrySnapshot(**base)  # type: ignore[arg-type]


def test_global_position_int_fields_sans_io() -> None:
    sched = TelemetryScheduler(system_id=1, component_id=1)
    msg = sched.build(mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, _snap())
    assert (msg.lat, msg.lon, msg.relative_alt, msg.alt, msg.vx, msg.vy, msg.vz, msg.hdg) == (
        0, 0, -750, -750, 0, 0, 5, 2860,
    )  # fmt: skip
    msg = sched.build(
        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, _snap(position_valid=True, lat_lon_deg=(43.5, 3.25))
    )
    assert (msg.lat, msg.lon, msg.vx, msg.vy) == (435000000, 32500000, 10, 20)
    assert sched.build(mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, _snap(depth_m=float("nan"))) is None
