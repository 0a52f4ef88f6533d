"""The sans-IO vehicle: a mode starts from the true state, never from an invalid depth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from autopilot.config import load_vehicle
from autopilot.gcs.modes import Mode
from autopilot.vehicle import Vehicle
from firmware_bridge.messages import ImuSample, PressureSample

G = 9.80665
P0 = 101325.0
P_HALF_M = P0 + 1000.0 * 9.81 * 0.5


def imu(t_ms: int) -> ImuSample:
    return ImuSample(t_ms, (0.0, 0.0, -G), (0.0, 0.0, 0.0), (0.21, 0.0, 0.42))


def test_a_mode_entered_while_depth_is_invalid_starts_from_the_depth_when_it_returns() -> None:
    v = Vehicle(load_vehicle("leonard"))
    t = 0

    def sample(pressure_pa: float | None):
        nonlocal t
        t += 50
        if pressure_pa is not None:
            v.on_firmware_message(PressureSample(t, pressure_pa, 20.0))
        r = v.on_firmware_message(imu(t))
        assert r is not None
        return r

    for _ in range(10):
        sample(P0)  # surface calibration
    for _ in range(100):
        sample(P_HALF_M)  # the pilot took it to 0.5 m (disarmed here: the plant is not simulated)
    v.set_mode(Mode.DEPTH_HOLD)
    v.arm()
    for _ in range(15):
        r = sample(None)  # the pressure stream stops: depth goes invalid, outputs neutral
    assert not r.estimate.depth_valid and set(r.pwm_us) == {1500}
    refs = [sample(P_HALF_M).reference for _ in range(20)]  # it comes back, still at 0.5 m
    assert all(ref is not None for ref in refs)
    assert np.allclose([ref.eta_d[2] for ref in refs], 0.5, atol=0.02)  # held there, not at 0


def test_a_gap_in_the_samples_restarts_the_estimator_not_the_controller() -> None:
    v = Vehicle(load_vehicle("leonard"))
    t = 0
    for _ in range(20):
        t += 50
        v.on_firmware_message(PressureSample(t, P0, 20.0))
        r = v.on_firmware_message(imu(t))
    assert r is not None and r.estimate.depth_valid
    t += 3000  # three seconds with no samples (a link outage)
    v.on_firmware_message(PressureSample(t, P0, 20.0))
    r = v.on_firmware_message(imu(t))
    assert r is not None and r.dt_s == 0.05  # the controller gets one nominal period
    t += 50
    r = v.on_firmware_message(imu(t))  # and the repeated sample time integrates nothing
    r2 = v.on_firmware_message(imu(t))
    assert r2 is not None and r2.dt_s == 0.0


# --------------------------------------------------------------------------- controller state per flight


class _Flight:
    """A sans-IO vehicle fed level IMU samples and a pressure stream whose depth the test sets."""

    def __init__(self, controller: str = "rac") -> None:
        self.v = Vehicle(load_vehicle("leonard"), controller=controller)
        self.t_ms = 0
        self.depth_m = 0.5
        for _ in range(10):
            self.step(depth_m=0.0)  # surface calibration
        for _ in range(40):
            self.step()  # at 0.5 m, disarmed (the plant is not simulated)

    def step(self, n: int = 1, depth_m: float | None = None) -> None:
        d = self.depth_m if depth_m is None else depth_m
        for _ in range(n):
            self.t_ms += 50
            self.v.on_firmware_message(PressureSample(self.t_ms, P0 + 1000.0 * 9.81 * d, 20.0))
            assert self.v.on_firmware_message(imu(self.t_ms)) is not None


def _rac_z_params(v: Vehicle):
    from autopilot.control import RacController

    assert isinstance(v.core.controller, RacController)
    return v.core.controller, v.core.controller.axis_params("z")


def test_rearming_starts_the_rac_from_the_current_lambda0() -> None:
    f = _Flight()
    rac, p = _rac_z_params(f.v)
    f.v.set_mode(Mode.DEPTH_HOLD)
    f.v.arm()
    f.step(2)  # holds 0.5 m
    f.depth_m = 1.5  # pushed a metre down: a big error, so Λ_z adapts up (eq. 14)
    f.step(20)
    grown = rac.Lambda[2]
    assert grown > 10.0 * p.Lambda0
    f.v.disarm()
    f.step(5)
    rac.set_axis_params("z", replace(p, Lambda0=20.0))  # RAC_Z_L0 changed on the bench
    assert rac.Lambda[2] == grown  # live tuning keeps the adaptation ...
    f.v.arm()
    assert rac.Lambda[2] == 20.0  # ... but the next flight starts from the new Λ(0)
    assert rac.Lambda[5] == rac.axis_params("yaw").Lambda0
    assert rac.sigma == [0.0] * 6


def test_rearming_empties_the_pid_integrators() -> None:
    from autopilot.control import PidController

    f = _Flight(controller="pid")
    pid = f.v.core.controller
    assert isinstance(pid, PidController)
    f.v.set_mode(Mode.DEPTH_HOLD)
    f.v.arm()
    f.step(2)
    f.depth_m = 0.51  # 1 cm deep of the hold: integrates, without saturating
    f.step(20)
    assert pid.integral[2] < -1.0
    f.v.disarm()
    f.v.arm()
    assert pid.integral == [0.0] * 6


def test_a_mode_change_while_armed_keeps_the_controller_state() -> None:
    """Bumpless: DEPTH_HOLD → STABILIZE → DEPTH_HOLD does not restart Λ (only arming does)."""
    f = _Flight()
    rac, p = _rac_z_params(f.v)
    f.v.set_mode(Mode.DEPTH_HOLD)
    f.v.arm()
    f.step(2)
    f.depth_m = 1.5
    f.step(20)
    grown = rac.Lambda[2]
    f.v.set_mode(Mode.STABILIZE)  # z is the pilot's: the z axis is inactive and keeps Λ_z
    f.step(5)
    assert rac.Lambda[2] == grown
    f.v.set_mode(Mode.DEPTH_HOLD)  # the hold restarts at 1.5 m, Λ_z from where it was
    f.step(1)
    assert abs(rac.Lambda[2] - grown) < 0.05 * (grown - p.Lambda0)
    f.v.arm()  # already armed: not a new flight
    assert abs(rac.Lambda[2] - grown) < 0.05 * (grown - p.Lambda0)
