"""Narrowed PWM limits (MOT_PWM_MIN/MAX) reach the allocator: the achieved wrench is the truth."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.config import load_vehicle
from autopilot.core import ControlCore
from autopilot.estimation import StateEstimate
from autopilot.gcs.modes import Mode
from autopilot.gcs.params import ParamStore, build_param_table
from autopilot.groundstation import GroundStation
from autopilot.vehicle import Vehicle

VEHICLE = load_vehicle("leonard")  # thrusters 3-5 vertical (z down: −1 each), 21.6 N / −16.6 N
GCS = (255, 190)
UP_40_N = np.array([0.0, 0.0, -40.0, 0.0, 0.0, 0.0])  # body z is down: 40 N up


def _estimate() -> StateEstimate:
    return StateEstimate(0.0, np.zeros(6), np.zeros(6), np.zeros(3), False, True)


def _delivered(core: ControlCore, pwm_us: tuple[int, ...]) -> np.ndarray:
    """The wrench the thrusters give at these PWM values (the plant's view: T · f(PWM))."""
    f_n = core.curve.thrust_n(np.array(pwm_us, dtype=float)) * core.direction
    return core.T @ f_n


def _step(core: ControlCore, tau_body: np.ndarray):
    return core.control(_estimate(), core.nominal_dt_s, None, tau_body)


def test_narrowed_limits_saturate_in_the_allocator_and_report_the_truth() -> None:
    core = ControlCore(VEHICLE)
    core.set_pwm_limits(1300, 1700)
    r = _step(core, UP_40_N)
    delivered = _delivered(core, r.pwm_us)
    assert delivered[2] == pytest.approx(-19.14, abs=0.05)  # 3 × f(1700 µs): all there is
    # what the step says it achieved is what the thrusters give (PWM rounding only) ...
    assert np.allclose(r.tau_body, delivered, atol=0.05)
    # ... and the heave it could not give is flagged, for the controllers' anti-windup
    assert r.saturated[2] and not r.saturated[[0, 1, 5]].any()
    assert r.pwm_us[2:5] == (1700, 1700, 1700)


def test_a_demand_within_the_narrowed_range_is_delivered_unsaturated() -> None:
    core = ControlCore(VEHICLE)
    core.set_pwm_limits(1300, 1700)
    r = _step(core, np.array([0.0, 0.0, -12.0, 0.0, 0.0, 0.0]))
    assert not r.saturated.any()
    assert np.allclose(_delivered(core, r.pwm_us), r.tau_body, atol=0.05)
    assert r.tau_body[2] == pytest.approx(-12.0, abs=1e-9)


def test_the_pwm_clamp_is_only_a_guard() -> None:
    """Allocated thrust maps inside the narrowed range without the clamp, for every thruster."""
    core = ControlCore(VEHICLE)
    core.set_pwm_limits(1300, 1700)
    rng = np.random.default_rng(1)
    for _ in range(200):
        alloc = core.allocator.allocate(rng.normal(0.0, 40.0, 6))
        raw = [core.curve.pwm_one(f * d) for f, d in zip(alloc.f_n, core.direction, strict=True)]
        assert min(raw) >= 1300 - 1e-6 and max(raw) <= 1700 + 1e-6


def test_a_reversed_thruster_gets_the_mirrored_limits() -> None:
    core = ControlCore(VEHICLE)
    core.direction[2] = -1.0  # MOT_3_DIRECTION = −1: its forward push is the vehicle's −f
    core.set_pwm_limits(1300, 1700)
    f_rev_n, f_fwd_n = core.curve.thrust_n(np.array([1300.0, 1700.0]))
    assert core.allocator.f_min_n[2] == pytest.approx(-f_fwd_n)
    assert core.allocator.f_max_n[2] == pytest.approx(-f_rev_n)
    assert core.allocator.f_min_n[3] == pytest.approx(f_rev_n)
    r = _step(core, UP_40_N)
    assert np.allclose(r.tau_body, _delivered(core, r.pwm_us), atol=0.05)


def test_the_full_range_gives_the_configured_curve() -> None:
    core = ControlCore(VEHICLE)
    before = (core.allocator.f_min_n.copy(), core.allocator.f_max_n.copy())
    core.set_pwm_limits(VEHICLE.thrusters.pwm.min_us, VEHICLE.thrusters.pwm.max_us)
    assert np.array_equal(core.allocator.f_min_n, before[0])
    assert np.array_equal(core.allocator.f_max_n, before[1])


@pytest.mark.parametrize(
    ("lo", "hi"),
    [(1480, 1700), (1300, 1520), (1475, 1700), (1300, 1525), (1600, 1400), (float("nan"), 1700)],
)
def test_a_range_not_straddling_the_dead_band_is_refused_and_changes_nothing(lo: float, hi: float) -> None:
    core = ControlCore(VEHICLE)  # neutral 1500 µs, dead band 25 µs
    allocator, limits = core.allocator, (core.pwm_min_us, core.pwm_max_us)
    with pytest.raises(ValueError, match="PWM"):
        core.set_pwm_limits(lo, hi)
    assert core.allocator is allocator and (core.pwm_min_us, core.pwm_max_us) == limits


def test_full_stick_is_the_narrowed_authority() -> None:
    """MANUAL's stick is a fraction of the wrench the thrusters can give within MOT_PWM_MIN/MAX."""
    v = Vehicle(VEHICLE, mode=Mode.MANUAL)
    v.core.set_pwm_limits(1300, 1700)
    v.set_pilot_input(0.0, 0.0, 1000.0, 0.0)  # full up
    wrench = v._pilot_wrench()
    assert wrench is not None
    # PILOT_GAIN 0.5 of the heave authority, which (taken symmetric) is 3 × |f(1300 µs)| = 14.71 N
    assert wrench[2] == pytest.approx(-0.5 * 14.71, abs=0.01)
    assert wrench[2] == pytest.approx(0.5 * 3 * float(v.core.curve.thrust_n(1300.0)), rel=1e-9)


def _param_set(name: str, value: float) -> mav.MAVLink_param_set_message:
    return mav.MAVLink_param_set_message(1, 1, name.encode(), value, mav.MAV_PARAM_TYPE_INT32)


def test_mot_pwm_params_reach_the_allocator() -> None:
    v = Vehicle(VEHICLE)
    gs = GroundStation(
        v, ParamStore(build_param_table(VEHICLE.autopilot, VEHICLE.thrusters), None), mission_path=None
    )
    gs.handle(_param_set("MOT_PWM_MIN", 1300), GCS, 0.0)
    gs.handle(_param_set("MOT_PWM_MAX", 1700), GCS, 0.0)
    assert (v.core.pwm_min_us, v.core.pwm_max_us) == (1300.0, 1700.0)
    r = _step(v.core, UP_40_N)
    assert r.saturated[2]
    assert r.tau_body[2] == pytest.approx(-19.14, abs=0.05)
    assert np.allclose(r.tau_body, _delivered(v.core, r.pwm_us), atol=0.05)
