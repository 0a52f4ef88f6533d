"""Depth and attitude targets in DEPTH_HOLD, as scripts written for ArduSub's ALT_HOLD send them.

Blue Robotics' pymavlink examples for the BlueROV2 pilot a depth-holding vehicle this way:
SET_POSITION_TARGET_GLOBAL_INT with only the altitude (alt −0.5 = 0.5 m deep) for the depth,
SET_ATTITUDE_TARGET with THROTTLE_IGNORE for roll, pitch and heading. Over real UDP against
`autopilot sim --serve` (leonard, 5× real time); depth and heading read back from
LOCAL_POSITION_NED and ATTITUDE in the vehicle's own time.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest
from pymavlink.dialects.v20 import common as mav
from pymavlink.quaternion import QuaternionBase

from tests.gcs_helpers import VEHICLE_COMPONENT, VEHICLE_SYSTEM, Station, ready_vehicle

DEPTH_HOLD, GUIDED = 2, 4
ONLY_Z = 0b110111111011  # every field ignored but z (the altitude), as the BlueROV2 examples
THROTTLE_IGNORE = mav.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Station]:
    with ready_vehicle(tmp_path_factory.mktemp("targets")) as (_, st):
        yield st


def depth_target(st: Station, depth_m: float) -> None:
    st.mav.set_position_target_global_int_send(
        0, VEHICLE_SYSTEM, VEHICLE_COMPONENT, mav.MAV_FRAME_GLOBAL_INT, ONLY_Z,
        0, 0, -depth_m, 0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip


def attitude_target(st: Station, roll_deg: float, pitch_deg: float, yaw_deg: float) -> None:
    q = QuaternionBase([math.radians(a) for a in (roll_deg, pitch_deg, yaw_deg)])
    st.mav.set_attitude_target_send(
        0, VEHICLE_SYSTEM, VEHICLE_COMPONENT, THROTTLE_IGNORE, list(q), 0, 0, 0, 0
    )


def fly(st: Station, vehicle_s: float, each=None) -> tuple[float, float]:
    """Wait ``vehicle_s`` of the vehicle's time (calling ``each`` at every LOCAL_POSITION_NED);
    the depth (m) and heading (deg) reported last."""
    t0 = None
    yaw_deg = math.nan
    while True:
        if each is not None:
            each()
        m = st.wait_for("LOCAL_POSITION_NED")
        a = st.wait_for("ATTITUDE")
        yaw_deg = math.degrees(a.yaw)
        t0 = m.time_boot_ms if t0 is None else t0
        if m.time_boot_ms - t0 >= vehicle_s * 1000.0:
            return m.z, yaw_deg


def test_depth_and_attitude_targets_fly_in_depth_hold_and_are_refused_elsewhere(vehicle: Station) -> None:
    st = vehicle
    depth_target(st, 0.5)  # disarmed, in MANUAL: not the mode for it
    assert st.arm()[0].result == mav.MAV_RESULT_ACCEPTED
    try:
        assert st.set_mode(DEPTH_HOLD)[0].result == mav.MAV_RESULT_ACCEPTED
        depth_target(st, 0.5)
        depth, _ = fly(st, 6.0)
        assert depth == pytest.approx(0.5, abs=0.015)  # at PILOT_SPEED_Z, 0.25 m/s (measured 0.494-0.495)
        # heading 90°, sent at the examples' rate (every sample here): turned to (4.5 s at
        # 0.35 rad/s) and held; measured 89.90-89.95° after 8 s alone, 91.6° after 8 s in a
        # loaded CI run (still settling), so 12 s and 2°
        _, yaw = fly(st, 12.0, each=lambda: attitude_target(st, 0.0, 0.0, 90.0))
        assert yaw == pytest.approx(90.0, abs=2.0)
        depth, yaw = fly(st, 8.0)  # no more targets: the heading and the depth stay
        assert yaw == pytest.approx(90.0, abs=2.0) and depth == pytest.approx(0.5, abs=0.015)
        depth_target(st, 500.0)  # beyond max_depth_m
        told = st.collect("STATUSTEXT", lambda m: "Depth target" in m.text)[-1]
        assert told.text == "Depth target 500.0 m outside 0..100"
        attitude_target(st, 60.0, 0.0, 0.0)
        told = st.collect("STATUSTEXT", lambda m: "Attitude target" in m.text)[-1]
        assert told.text == "Attitude target: roll or pitch beyond 45 deg"
        assert st.set_mode(GUIDED)[0].result == mav.MAV_RESULT_ACCEPTED
        for _ in range(20):  # a script still streaming in the wrong mode: said once, not 20 times
            attitude_target(st, 0.0, 0.0, 0.0)
        texts = [m.text for m in st.fence() if m.get_type() == "STATUSTEXT"]
        assert texts.count("SET_ATTITUDE_TARGET: only in DEPTH_HOLD") == 1, texts
    finally:
        st.arm(False)
