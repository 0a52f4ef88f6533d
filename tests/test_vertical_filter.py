"""Depth and ż from pressure aided by the accelerometer (EstimationConfig.depth_accel_hz > 0).

Same synthetic sensors as tests/test_estimation.py (MPU-9250 / MS5803 noise and quantisation).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autopilot.estimation import Estimator
from firmware_bridge.messages import ImuSample
from tests.test_estimation import CFG, DT, P0, RATE_HZ, RHO, G, Sensors, Truth, descent, fly, still

AIDED = dataclasses.replace(CFG, depth_accel_hz=0.6)  # as configs/leonard.yaml


def make(cfg=AIDED) -> Estimator:
    return Estimator(cfg, water_density_kg_m3=RHO, gravity_m_s2=G, surface_pressure_pa=P0)


def push(t: float) -> Truth:
    """At rest at 0.5 m, then from t = 2 s a constant 1 m/s² downwards (a push)."""
    if t < 2.0:
        return Truth(np.array([0, 0, 0.5, 0, 0, 0.0]), np.zeros(6), np.zeros(3))
    s = t - 2.0
    return Truth(
        np.array([0, 0, 0.5 + 0.5 * s * s, 0, 0, 0]), np.array([0, 0, s, 0, 0, 0]), np.array([0, 0, 1.0])
    )


def test_descent_tracking_with_noise() -> None:
    truths, ests = fly(make(), Sensors(seed=9), descent, 15.0)
    z_err = np.array([e.eta[2] - t.eta[2] for t, e in zip(truths, ests, strict=True)])
    w_err = np.array([e.eta_dot[2] - t.eta_dot[2] for t, e in zip(truths, ests, strict=True)])
    assert np.abs(z_err[1:]).max() < 0.01
    assert np.abs(w_err[int(4 * RATE_HZ) :]).mean() < 0.01


def test_rate_noise_at_rest_is_bounded() -> None:
    _, ests = fly(make(), Sensors(seed=10), still(depth_m=1.0), 60.0)
    w = np.array([e.eta_dot[2] for e in ests[100:]])
    z = np.array([e.eta[2] for e in ests[100:]])
    assert w.std() < 0.012 and abs(w.mean()) < 0.002
    assert (z - 1.0).std() < 0.003


def test_a_push_shows_in_the_rate_sooner_than_pressure_alone() -> None:
    """Within 0.25 s of the push the aided ż has seen most of it; differentiating depth has not."""

    def rate_after(cfg, n_after: int) -> float:
        _, ests = fly(make(cfg), Sensors(seed=3, noisy=False, quantised=False), push, 2.0 + n_after * DT + DT)
        return float(ests[-1].eta_dot[2])

    n = 5  # 0.25 s after the push started: true ż = 0.25 m/s
    aided, alone = rate_after(AIDED, n), rate_after(CFG, n)
    assert aided > 0.2
    assert alone < aided - 0.05


def test_accelerometer_bias_is_estimated() -> None:
    """A 0.1 m/s² vertical accelerometer bias leaves no lasting rate or depth error."""
    _, ests = fly(make(), Sensors(seed=4, accel_bias=(0.0, 0.0, 0.1)), still(depth_m=0.8), 30.0)
    tail = ests[-100:]
    assert abs(np.mean([e.eta_dot[2] for e in tail])) < 0.003
    assert abs(np.mean([e.eta[2] for e in tail]) - 0.8) < 0.003


# --------------------------------------------------------------------------- any rate, any bandwidth

# Max |z error| (mm) and RMS ż error (mm/s) from t = 1 s on, over 20 s of tests/test_estimation.py's
# descent (seed 9), IMU at 20 Hz, a pressure sample every n IMU samples, per depth_accel_hz.
# Measured with the gains for T (discrete poles at e^(−ωT)); the bounds are 1.3 × these. The
# forward-Euler gains used before diverged (10⁹–10²⁷⁷ m, or NaN) wherever ωT was not small: 2 and
# 5 Hz at every pressure rate, 0.6 Hz from 6.7 Hz down.
PRESSURE_EVERY = {20.0: 1, 10.0: 2, 6.7: 3, 5.0: 4, 2.0: 10}
DESCENT_MEASURED = {  # (pressure Hz, depth_accel_hz): (z mm, ż mm/s)
    (20.0, 0.1): (19.5, 21.0),
    (20.0, 0.6): (3.95, 8.24),
    (20.0, 2.0): (5.30, 23.3),
    (20.0, 5.0): (6.13, 63.1),
    (10.0, 0.1): (14.7, 13.5),
    (10.0, 0.6): (6.29, 10.1),
    (10.0, 2.0): (9.02, 28.8),
    (10.0, 5.0): (12.9, 59.3),
    (6.7, 0.1): (20.6, 18.4),
    (6.7, 0.6): (7.58, 11.3),
    (6.7, 2.0): (11.7, 34.5),
    (6.7, 5.0): (16.2, 52.3),
    (5.0, 0.1): (20.5, 15.2),
    (5.0, 0.6): (8.74, 11.4),
    (5.0, 2.0): (14.0, 30.5),
    (5.0, 5.0): (16.8, 38.6),
    (2.0, 0.1): (27.5, 22.2),
    (2.0, 0.6): (14.7, 14.6),
    (2.0, 2.0): (14.2, 16.3),
    (2.0, 5.0): (14.2, 16.3),
}


def fly_with_pressure_every(cfg, every: int, duration_s: float = 20.0, seed: int = 9):
    """IMU at 20 Hz, a pressure sample with every ``every``-th IMU sample."""
    est, sensors = make(cfg), Sensors(seed=seed)
    truths, ests = [], []
    for k in range(round(duration_s * RATE_HZ)):
        t = k * DT
        tr = descent(t)
        p = sensors.pressure(t, float(tr.eta[2])) if k % every == 0 else None
        ests.append(est.update(sensors.imu(t, tr), p, None, DT))
        truths.append(tr)
    return truths, ests


@pytest.mark.parametrize(("pressure_hz", "bandwidth_hz"), sorted(DESCENT_MEASURED))
def test_stable_at_every_pressure_rate_and_bandwidth(pressure_hz: float, bandwidth_hz: float) -> None:
    z_mm, w_mm_s = DESCENT_MEASURED[(pressure_hz, bandwidth_hz)]
    cfg = dataclasses.replace(CFG, depth_accel_hz=bandwidth_hz)
    with np.errstate(all="ignore"):  # the forward-Euler gains overflowed here
        truths, ests = fly_with_pressure_every(cfg, PRESSURE_EVERY[pressure_hz])
    pairs = list(zip(truths, ests, strict=True))[int(RATE_HZ) :]
    z_err = np.array([e.eta[2] - t.eta[2] for t, e in pairs])
    w_err = np.array([e.eta_dot[2] - t.eta_dot[2] for t, e in pairs])
    assert all(e.depth_valid for e in ests)  # 2 Hz pressure is the slowest that counts as a stream
    assert np.abs(z_err).max() < 1.3 * z_mm * 1e-3
    assert np.sqrt(np.mean(w_err**2)) < 1.3 * w_mm_s * 1e-3


def test_nominal_rate_noise_is_what_it_was() -> None:
    """20 Hz, 0.6 Hz (leonard.yaml): ż σ 0.790 cm/s (0.801 with the forward-Euler gains), z σ 1.21 mm."""
    _, ests = fly(make(), Sensors(seed=10), still(depth_m=1.0), 60.0)
    w = np.array([e.eta_dot[2] for e in ests[100:]])
    z = np.array([e.eta[2] for e in ests[100:]])
    assert 0.0076 < w.std() < 0.0083
    assert (z - 1.0).std() < 0.0014


def test_depth_goes_invalid_when_pressure_stops() -> None:
    """The accelerometer keeps predicting, but without pressure for max_dt_s depth is not valid."""
    est, sensors, truth = make(), Sensors(seed=5), still(depth_m=1.0)
    for k in range(40):
        e = est.update(sensors.imu(k * DT, truth(k * DT)), sensors.pressure(k * DT, 1.0), None, DT)
    assert e.depth_valid
    valid = [
        est.update(sensors.imu(t, truth(t)), None, None, DT).depth_valid for t in (40 + np.arange(20)) * DT
    ]
    assert valid == [True] * 10 + [False] * 10  # 0.5 s (max_dt_s) of prediction, then invalid


def test_a_non_finite_filter_state_is_invalid_and_restarts_on_pressure() -> None:
    """An absurd (finite) accelerometer sample overflows the vertical acceleration to ∞: depth is then
    invalid, never NaN and valid, and the next pressure sample restarts the filter."""
    truth = still(phi_deg=45.0, depth_m=1.0)
    est, sensors = make(), Sensors(seed=6)
    for k in range(40):
        est.update(sensors.imu(k * DT, truth(k * DT)), sensors.pressure(k * DT, 1.0), None, DT)
    good = sensors.imu(40 * DT, truth(40 * DT))
    # rolled 45°: (R f)_z = 0.71 f_y + 0.71 f_z overflows for f_y = f_z = 1.3e308
    absurd = ImuSample(good.time_boot_ms, (0.0, 1.3e308, 1.3e308), good.gyro_rad_s, good.mag_gauss)
    e = est.update(absurd, None, None, DT)
    assert not e.depth_valid and math.isfinite(e.eta[2]) and math.isfinite(e.eta_dot[2])
    e = est.update(sensors.imu(41 * DT, truth(41 * DT)), None, None, DT)
    assert not e.depth_valid
    e = est.update(sensors.imu(42 * DT, truth(42 * DT)), sensors.pressure(42 * DT, 1.0), None, DT)
    assert e.depth_valid and abs(e.eta[2] - 1.0) < 0.005
