"""Pilot input: MANUAL_CONTROL (and RC_CHANNELS_OVERRIDE) → demand per mode, clamping, unused
axes, the input timeout."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from autopilot.config import load_vehicle
from autopilot.gcs.modes import HELD_AXES, Mode
from autopilot.gcs.pilot import (
    UNUSED,
    ZERO_WRENCH,
    PilotDemand,
    PilotParams,
    RcOverride,
    current_demand,
    neutral_demand,
    pilot_demand,
    pilot_demand_from_msg,
    pilot_input_timed_out,
)
from autopilot.vehicle import Vehicle

P = PilotParams(gain=0.5, speed_z_m_s=0.4, yaw_rate_max_rad_s=0.4, z_dead_zone=100, timeout_s=1.0)


@pytest.mark.parametrize(
    ("sticks", "wrench"),
    [
        ((0, 0, 500, 0), (0, 0, 0, 0, 0, 0)),
        ((1000, 0, 500, 0), (0.5, 0, 0, 0, 0, 0)),
        ((0, -1000, 500, 0), (0, -0.5, 0, 0, 0, 0)),
        ((0, 0, 1000, 0), (0, 0, -0.5, 0, 0, 0)),  # full throttle = up = −z body
        ((0, 0, 0, 0), (0, 0, 0.5, 0, 0, 0)),
        ((0, 0, 500, 500), (0, 0, 0, 0, 0, 0.25)),
    ],
)
def test_manual_is_a_wrench_fraction(sticks, wrench) -> None:
    d = pilot_demand(*sticks, Mode.MANUAL, P)
    assert d.wrench == pytest.approx(wrench)
    assert d.yaw_rate_rad_s == 0.0 and d.climb_rate_m_s == 0.0 and not d.hold_depth


def test_stabilize_holds_attitude_and_gives_yaw_rate() -> None:
    d = pilot_demand(500, 250, 750, -1000, Mode.STABILIZE, P)
    assert d.wrench == pytest.approx((0.25, 0.125, -0.25, 0, 0, 0))
    assert d.yaw_rate_rad_s == pytest.approx(-0.5 * 0.4)


@pytest.mark.parametrize("mode", [Mode.DEPTH_HOLD, Mode.POSHOLD])
@pytest.mark.parametrize(
    ("z", "climb", "hold"),
    [
        (500, 0.0, True),
        (600, 0.0, True),  # the edge of the dead zone
        (400, 0.0, True),
        (1000, 0.4, False),  # full stick: PILOT_SPEED_Z up
        (0, -0.4, False),
        (800, 0.4 * 200 / 400, False),  # scaled from the dead zone's edge
        (300, -0.4 * 100 / 400, False),
    ],
)
def test_depth_hold_climb_rate(mode: Mode, z: int, climb: float, hold: bool) -> None:
    d = pilot_demand(1000, 0, z, 1000, mode, P)
    assert d.climb_rate_m_s == pytest.approx(climb)
    assert d.hold_depth is hold
    assert d.wrench == pytest.approx((0.5, 0, 0, 0, 0, 0))  # horizontal still the pilot's
    assert d.yaw_rate_rad_s == pytest.approx(0.2)


def test_surface_leaves_horizontal_to_the_pilot() -> None:
    d = pilot_demand(-1000, 1000, 0, 200, Mode.SURFACE, P)
    assert d.wrench == pytest.approx((-0.5, 0.5, 0, 0, 0, 0))
    assert d.climb_rate_m_s == 0.0 and d.yaw_rate_rad_s == pytest.approx(0.5 * 0.2 * 0.4)


@pytest.mark.parametrize("mode", [Mode.AUTO, Mode.GUIDED])
def test_auto_and_guided_ignore_the_sticks(mode: Mode) -> None:
    assert pilot_demand(1000, 1000, 0, 1000, mode, P) == neutral_demand(mode)
    assert neutral_demand(mode).wrench == ZERO_WRENCH


@pytest.mark.parametrize("mode", list(Mode), ids=lambda m: m.name)
def test_pilot_never_drives_a_held_axis(mode: Mode) -> None:
    d = pilot_demand(1000, -1000, 1000, 1000, mode, P)
    for axis, (held, value) in enumerate(zip(HELD_AXES[mode], d.wrench, strict=True)):
        if mode == Mode.POSHOLD and axis < 2:
            continue  # ArduSub POSHOLD: horizontal sticks override the hold
        if held:
            assert value == 0.0


@pytest.mark.parametrize(
    ("sticks", "expected"),
    [
        ((5000, -5000, 500, 0), (0.5, -0.5, 0, 0, 0, 0)),  # clamped to ±1000
        ((0, 0, 2000, 0), (0, 0, -0.5, 0, 0, 0)),  # z clamped to 1000
        ((0, 0, -300, 0), (0, 0, 0.5, 0, 0, 0)),  # z clamped to 0
        ((UNUSED, UNUSED, UNUSED, UNUSED), (0, 0, 0, 0, 0, 0)),  # 0x7FFF: unused → neutral
        ((math.nan, math.inf, math.nan, -math.inf), (0, 0, 0, 0, 0, 0)),
    ],
)
def test_out_of_range_clamped_or_ignored(sticks, expected) -> None:
    assert pilot_demand(*sticks, Mode.MANUAL, P).wrench == pytest.approx(expected)


def test_bad_params_do_not_make_nan() -> None:
    bad = PilotParams(gain=math.nan, speed_z_m_s=math.inf, yaw_rate_max_rad_s=math.nan, z_dead_zone=900)
    for mode in Mode:
        d = pilot_demand(1000, 1000, 1000, 1000, mode, bad)
        assert all(math.isfinite(v) for v in (*d.wrench, d.yaw_rate_rad_s, d.climb_rate_m_s))


@given(
    x=st.floats(allow_nan=True, allow_infinity=True) | st.integers(-40000, 40000),
    y=st.integers(-40000, 40000),
    z=st.floats(allow_nan=True, allow_infinity=True) | st.integers(-40000, 40000),
    r=st.integers(-40000, 40000),
    mode=st.sampled_from(list(Mode)),
)
def test_any_input_gives_a_bounded_finite_demand(x, y, z, r, mode: Mode) -> None:
    d = pilot_demand(x, y, z, r, mode, P)
    assert all(math.isfinite(v) and abs(v) <= 1.0 for v in d.wrench)
    assert abs(d.yaw_rate_rad_s) <= P.yaw_rate_max_rad_s
    assert abs(d.climb_rate_m_s) <= P.speed_z_m_s


def test_from_message() -> None:
    msg = mavlink.MAVLink_manual_control_message(1, 1000, 0, 500, 0, 0)
    assert pilot_demand_from_msg(msg, 1, Mode.MANUAL, P) == PilotDemand((0.5, 0, 0, 0, 0, 0))
    broadcast = mavlink.MAVLink_manual_control_message(0, 0, 0, 500, 0, 0)
    assert pilot_demand_from_msg(broadcast, 1, Mode.MANUAL, P) is not None
    other = mavlink.MAVLink_manual_control_message(2, 1000, 0, 500, 0, 0)
    assert pilot_demand_from_msg(other, 1, Mode.MANUAL, P) is None
    heartbeat = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    assert pilot_demand_from_msg(heartbeat, 1, Mode.MANUAL, P) is None


@pytest.mark.parametrize(
    ("last_s", "now_s", "timed_out"),
    [(None, 0.0, True), (10.0, 10.5, False), (10.0, 11.0, False), (10.0, 11.01, True), (math.nan, 1.0, True)],
)
def test_input_timeout(last_s, now_s, timed_out) -> None:
    assert pilot_input_timed_out(last_s, now_s, 1.0) is timed_out


def test_current_demand_times_out_to_neutral_in_the_current_mode() -> None:
    sticks = (1000, 0, 1000, 0)
    assert current_demand(sticks, 10.0, 10.5, Mode.MANUAL, P).wrench == pytest.approx((0.5, 0, -0.5, 0, 0, 0))
    assert current_demand(sticks, 10.0, 10.5, Mode.DEPTH_HOLD, P).climb_rate_m_s == pytest.approx(0.4)
    stale = current_demand(sticks, 10.0, 12.0, Mode.DEPTH_HOLD, P)
    assert stale.wrench == ZERO_WRENCH and stale.hold_depth and stale.climb_rate_m_s == 0.0
    assert current_demand(None, None, 0.0, Mode.MANUAL, P) == neutral_demand(Mode.MANUAL)


def rc(*chans: int) -> mavlink.MAVLink_rc_channels_override_message:
    """RC_CHANNELS_OVERRIDE for system 1 with channels 1.. as given (the rest UINT16_MAX: ignore)."""
    raw = [*chans, *([0xFFFF] * (8 - len(chans)))]
    return mavlink.MAVLink_rc_channels_override_message(1, 1, *raw)


def test_rc_override_channels_are_ardusubs_and_ignore_keeps_release_frees() -> None:
    o = RcOverride()
    assert not o.active and o.sticks() == (0.0, 0.0, 500.0, 0.0)
    # ch1 pitch, ch2 roll (not used), ch3 throttle, ch4 yaw, ch5 forward, ch6 lateral
    o.update(rc(1900, 1100, 1300, 1600, 1700, 1400))
    assert o.active and o.sticks() == pytest.approx((500.0, -250.0, 250.0, 250.0))
    o.update(rc(0xFFFF, 0xFFFF, 0xFFFF, 0xFFFF, 1500))  # forward to neutral, the rest kept
    assert o.sticks() == pytest.approx((0.0, -250.0, 250.0, 250.0))
    o.update(rc(0, 0, 0, 0, 0, 0))  # released: neutral, and nothing held any more
    assert not o.active and o.sticks() == (0.0, 0.0, 500.0, 0.0)
    o.update(rc(0xFFFF, 0xFFFF, 2000, 0xFFFF, 900))  # beyond 1100…1900: full stick
    assert o.sticks() == (-1000.0, 0.0, 1000.0, 0.0)


def test_rc_override_is_not_scaled_by_the_pilot_gain() -> None:
    vehicle = Vehicle(load_vehicle("leonard"))  # MANUAL, PILOT_GAIN 0.5
    o = RcOverride()
    o.update(rc(1500, 1500, 1500, 1500, 1900, 1500))
    # a full forward channel is a full surge wrench fraction; the same MANUAL_CONTROL stick
    # gives gain × full: ArduSub scales the joystick, not a channel
    vehicle.set_pilot_input(*o.sticks(), full_gain=True)
    assert vehicle.pilot.wrench == (1.0, 0, 0, 0, 0, 0)
    vehicle.set_pilot_input(1000, 0, 500, 0)
    assert vehicle.pilot.wrench == (0.5, 0, 0, 0, 0, 0)
