"""Joystick as ArduSub flies it: MANUAL_CONTROL with QGC's Sub scaling and the buttons bitmask,
and RC_CHANNELS_OVERRIDE on ArduSub's channels (what pymavlink scripts for ArduSub send).

Over real UDP against `autopilot sim --serve` with ArduSub's default button map (BTN6 arm,
BTN4 disarm, BTN2 depth hold, BTN5 shift, BTN11/12 gain up/down), plus sans-IO checks of
`autopilot.gcs.buttons`. QGC sends the raw bitmask at 5 Hz; a function acts on the press.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.gcs.buttons import DEFAULTS, ButtonAction, ButtonFunction, JoystickButtons, next_gain
from tests.gcs_helpers import VEHICLE_SYSTEM, Station, ready_vehicle

DEPTH_HOLD, MANUAL = 2, 19
ARMED = mav.MAV_MODE_FLAG_SAFETY_ARMED


def joystick(st: Station, buttons: int = 0, z: int = 500, x: int = 0, y: int = 0, r: int = 0) -> None:
    """One MANUAL_CONTROL as QGC's Joystick.cc sends it for a Sub (z 0..1000, 500 = centre)."""
    st.mav.manual_control_send(VEHICLE_SYSTEM, x, y, z, r, buttons)


def fly_stick(st: Station, z: int, vehicle_s: float) -> list[float]:
    """Hold the throttle stick at ``z`` (one MANUAL_CONTROL per LOCAL_POSITION_NED) for
    ``vehicle_s`` of the vehicle's own time (its time_boot_ms: plant time, whatever the load on
    the machine); the depths it reported."""
    depths: list[float] = []
    t0_ms = None
    while True:
        joystick(st, z=z)
        m = st.wait_for("LOCAL_POSITION_NED")
        t0_ms = m.time_boot_ms if t0_ms is None else t0_ms
        depths.append(m.z)
        if m.time_boot_ms - t0_ms >= vehicle_s * 1000.0:
            return depths


def press(st: Station, *buttons: int) -> None:
    mask = sum(1 << b for b in buttons)
    joystick(st, mask)
    joystick(st, 0)


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Station]:
    with ready_vehicle(tmp_path_factory.mktemp("joystick")) as (_, st):
        yield st


def test_button_mapped_to_arm_arms_and_disarm_disarms(vehicle: Station) -> None:
    st = vehicle
    press(st, 6)  # ArduSub default: BTN6 = arm
    st.wait_for("HEARTBEAT", lambda m: m.base_mode & ARMED)
    press(st, 4)  # BTN4 = disarm
    st.wait_for("HEARTBEAT", lambda m: not m.base_mode & ARMED)


def test_a_button_changes_mode_and_z_500_holds_depth(vehicle: Station) -> None:
    st = vehicle
    press(st, 6)
    st.wait_for("HEARTBEAT", lambda m: m.base_mode & ARMED)
    try:
        press(st, 2)  # BTN2 = depth hold
        st.wait_for("HEARTBEAT", lambda m: m.custom_mode == DEPTH_HOLD)
        # stick down below the dead band: the depth target moves down, then centre holds it
        fly_stick(st, 0, 15.0)
        held = fly_stick(st, 500, 20.0)  # centre: hold depth
        settled = held[len(held) // 2 :]
        assert held[-1] > 0.05  # it went down
        assert max(settled) - min(settled) < 0.03  # and holds (measured ≈ 0.01 m)
    finally:
        press(st, 4)
        st.wait_for("HEARTBEAT", lambda m: not m.base_mode & ARMED)


def fly_rc_throttle(st: Station, pwm_us: int, vehicle_s: float) -> list[float]:
    """As :func:`fly_stick`, with the throttle on RC channel 3 (RC_CHANNELS_OVERRIDE, as scripts
    written for ArduSub pilot it; 0 releases it); the other channels left alone (UINT16_MAX)."""
    depths: list[float] = []
    t0_ms = None
    keep = 0xFFFF
    while True:
        st.mav.rc_channels_override_send(VEHICLE_SYSTEM, 1, keep, keep, pwm_us, keep, keep, keep, keep, keep)
        m = st.wait_for("LOCAL_POSITION_NED")
        t0_ms = m.time_boot_ms if t0_ms is None else t0_ms
        depths.append(m.z)
        if m.time_boot_ms - t0_ms >= vehicle_s * 1000.0:
            return depths


def test_an_rc_override_throttle_moves_the_depth_target_and_its_release_holds(vehicle: Station) -> None:
    st = vehicle
    press(st, 6)
    st.wait_for("HEARTBEAT", lambda m: m.base_mode & ARMED)
    try:
        press(st, 2)  # depth hold
        st.wait_for("HEARTBEAT", lambda m: m.custom_mode == DEPTH_HOLD)
        start = fly_rc_throttle(st, 1500, 2.0)[-1]
        down = fly_rc_throttle(st, 1100, 10.0)  # full down stick: PILOT_SPEED_Z (0.25 m/s)
        held = fly_rc_throttle(st, 0, 20.0)  # released: hold the depth reached
        settled = held[len(held) // 2 :]
        assert down[-1] - start > 2.0  # it went down (measured 2.7-3.0 m)
        assert max(settled) - min(settled) < 0.015  # and holds (measured 5-9 mm)
    finally:
        press(st, 4)
        st.wait_for("HEARTBEAT", lambda m: not m.base_mode & ARMED)


def test_shift_functions(vehicle: Station) -> None:
    st = vehicle
    assert st.param_set("BTN3_SFUNCTION", float(ButtonFunction.ARM)).param_value == 3.0
    try:
        joystick(st, 1 << 5)  # hold shift (BTN5)
        joystick(st, 1 << 5 | 1 << 3)  # and press BTN3: its shift function (arm), not STABILIZE
        joystick(st, 0)
        hb = st.wait_for("HEARTBEAT", lambda m: m.base_mode & ARMED)
        assert hb.custom_mode != 0  # not STABILIZE
        joystick(st, 1 << 11)  # gain up (no shift)
        gain = st.wait_for("NAMED_VALUE_FLOAT", lambda m: m.name == "PilotGain" and m.value > 0.5)
        assert gain.value == pytest.approx(0.75)
        joystick(st, 0)
    finally:
        st.param_set("BTN3_SFUNCTION", 0.0)
        press(st, 4)
        st.wait_for("HEARTBEAT", lambda m: not m.base_mode & ARMED)


def test_unfitted_function_is_told(vehicle: Station) -> None:
    st = vehicle
    joystick(st, 1 << 7)  # BTN7 = mount centre: no mount here
    got = st.collect("STATUSTEXT", lambda m: "mount_center" in m.text)
    joystick(st, 0)
    assert got[-1].text == "Button 7: mount_center: not fitted"


# --- sans-IO -----------------------------------------------------------------------------------


def _params(overrides: dict[str, float] | None = None) -> dict[str, float]:
    p = {}
    for n, (f, sf) in enumerate(DEFAULTS):
        p[f"BTN{n}_FUNCTION"], p[f"BTN{n}_SFUNCTION"] = float(f), float(sf)
    p.update(overrides or {})
    return p


def test_presses_are_edges_and_shift_selects_sfunction() -> None:
    params = _params()
    js = JoystickButtons(params.__getitem__)
    assert js.update(1 << 6) == [ButtonAction(ButtonFunction.ARM, 6)]
    assert js.update(1 << 6) == []  # held: nothing more
    assert js.update(0) == []
    assert js.update(1 << 5) == []  # shift alone does nothing
    assert js.update(1 << 5 | 1 << 11) == [ButtonAction(ButtonFunction.TRIM_PITCH_DEC, 11)]
    assert js.update(1 << 11) == []
    assert js.update(0) == [] and js.update(1 << 11) == [ButtonAction(ButtonFunction.GAIN_INC, 11)]
    params["BTN0_FUNCTION"] = 250.0  # not an ArduSub function: ignored
    assert JoystickButtons(params.__getitem__).update(1) == []


def test_gain_steps_are_ardusubs() -> None:
    assert next_gain(0.5, ButtonFunction.GAIN_INC) == pytest.approx(0.75)
    assert next_gain(1.0, ButtonFunction.GAIN_INC) == 1.0
    assert next_gain(0.25, ButtonFunction.GAIN_DEC) == 0.25
    assert next_gain(1.0, ButtonFunction.GAIN_TOGGLE) == 0.25
