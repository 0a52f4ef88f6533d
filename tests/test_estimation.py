"""Estimator: attitude (Mahony), depth and ż (α-β), position fixes, and bad input.

Every test builds its sample stream from a true motion, through the sensor model of the
firmware link (noise, bias, SCALED_IMU / SCALED_PRESSURE quantisation), with a seeded Generator.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.config import EstimationConfig
from autopilot.estimation import MIN_DEPTH_M, Estimator, StateEstimate
from autopilot.kinematics import attitude_transform, attitude_transform_inv, rotation_nb, wrap_pi
from firmware_bridge.messages import ImuSample, PositionSample, PressureSample

G = 9.81
RHO = 1000.0
P0 = 101325.0
MAG_N = np.array([0.21, 0.0, 0.42])  # the SITL's earth field, NED, gauss
GYRO_BIAS = (0.002, -0.001, 0.0015)  # leonard.yaml's residual gyro bias
RATE_HZ = 20.0
DT = 1.0 / RATE_HZ
DEG = math.pi / 180.0
CFG = EstimationConfig(attitude_kp=1.0, attitude_ki=0.02, depth_filter_hz=2.0)


def _q(values: np.ndarray, step: float) -> tuple[float, float, float]:
    """Quantise as the wire does (SCALED_IMU carries integers)."""
    v = np.round(values / step) * step
    return (float(v[0]), float(v[1]), float(v[2]))


@dataclass
class Truth:
    eta: np.ndarray  # (6,)
    eta_dot: np.ndarray  # (6,)
    accel_n: np.ndarray  # (3,) earth-frame acceleration of the vehicle


class Sensors:
    """MPU-9250 + MS5803 + position fixes, as the SITL emulates them (noise, bias, quantisation)."""

    def __init__(
        self,
        seed: int = 0,
        *,
        noisy: bool = True,
        quantised: bool = True,
        gyro_bias: tuple[float, float, float] = GYRO_BIAS,
        accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0),
        surface_pa: float = P0,
    ) -> None:
        self.rng = np.random.default_rng(seed)
        self.k = 1.0 if noisy else 0.0
        self.quantised = quantised
        self.gyro_bias = np.asarray(gyro_bias)
        self.accel_bias = np.asarray(accel_bias)
        self.surface_pa = surface_pa

    def imu(self, t_s: float, truth: Truth) -> ImuSample:
        phi, theta, psi = truth.eta[3:]
        R = rotation_nb(phi, theta, psi)
        omega = attitude_transform_inv(phi, theta) @ truth.eta_dot[3:]
        f_b = R.T @ (truth.accel_n - np.array([0.0, 0.0, G]))
        m_b = R.T @ MAG_N
        n = self.rng.normal(size=9) * self.k
        return ImuSample(
            time_boot_ms=round(t_s * 1000),
            accel_m_s2=_q(f_b + self.accel_bias + 0.078 * n[0:3], 9.80665e-3),  # 1 mG
            gyro_rad_s=_q(omega + self.gyro_bias + 0.0017 * n[3:6], 1e-3),  # 1 mrad/s
            mag_gauss=_q(m_b + 0.004 * n[6:9], 1e-3),  # 1 mgauss
        )

    def pressure(self, t_s: float, depth_m: float) -> PressureSample:
        p = self.surface_pa + RHO * G * depth_m + 20.0 * self.k * float(self.rng.normal())
        if self.quantised:
            p = float(np.round(p / 10.0) * 10.0)  # 0.1 mbar steps
        return PressureSample(round(t_s * 1000), p, 20.0)

    def position(self, t_s: float, truth: Truth, noise_m: float = 0.05) -> PositionSample:
        n = self.rng.normal(size=3) * noise_m * self.k
        x, y, z = truth.eta[:3] + n
        return PositionSample(round(t_s * 1000), (float(x), float(y), float(z)))


def still(phi_deg: float = 0.0, theta_deg: float = 0.0, psi_deg: float = 0.0, depth_m: float = 0.0):
    eta = np.array([0.0, 0.0, depth_m, phi_deg * DEG, theta_deg * DEG, psi_deg * DEG])
    return lambda t: Truth(eta, np.zeros(6), np.zeros(3))


def fly(
    est: Estimator,
    sensors: Sensors,
    truth: Callable[[float], Truth],
    duration_s: float,
    *,
    t0_s: float = 0.0,
    pressure: bool = True,
    position_every: int = 0,
) -> tuple[list[Truth], list[StateEstimate]]:
    """Feed ``duration_s`` of samples at 20 Hz; a position fix every ``position_every`` samples."""
    truths, estimates = [], []
    for k in range(round(duration_s * RATE_HZ)):
        t = t0_s + k * DT
        tr = truth(t)
        fix = sensors.position(t, tr) if position_every and k % position_every == 0 else None
        p = sensors.pressure(t, float(tr.eta[2])) if pressure else None
        estimates.append(est.update(sensors.imu(t, tr), p, fix, DT))
        truths.append(tr)
    return truths, estimates


def attitude_error_deg(truths: list[Truth], estimates: list[StateEstimate]) -> np.ndarray:
    """(N, 3) |error| of φ, θ, ψ in degrees (ψ wrapped)."""
    err = np.array(
        [
            [wrap_pi(float(e.eta[i] - t.eta[i])) for i in (3, 4, 5)]
            for t, e in zip(truths, estimates, strict=True)
        ]
    )
    return np.abs(err) / DEG


def all_finite(e: StateEstimate) -> bool:
    return bool(
        np.all(np.isfinite(e.eta)) and np.all(np.isfinite(e.eta_dot)) and np.all(np.isfinite(e.nu_angular))
    )


def make(**kw: object) -> Estimator:
    kw.setdefault("surface_pressure_pa", P0)
    return Estimator(CFG, water_density_kg_m3=RHO, gravity_m_s2=G, **kw)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- attitude


@pytest.mark.parametrize(
    "attitude_deg", [(0.0, 0.0, 0.0), (5.0, -3.0, 30.0), (-8.0, 6.0, -150.0), (3.0, 2.0, 179.0)]
)
def test_static_attitude_accuracy_with_noise(attitude_deg: tuple[float, float, float]) -> None:
    truths, ests = fly(make(), Sensors(seed=1), still(*attitude_deg), 30.0)
    err = attitude_error_deg(truths, ests)[20:]  # from the second second on
    assert np.sqrt((err**2).mean(axis=0)).max() < 0.5  # measured ≤ 0.13° roll/pitch, ≤ 0.3° yaw
    assert err.max() < 1.0  # every sample (yaw: one 4 mgauss sample is ≈ 1.1°)
    assert all(e.attitude_valid for e in ests)
    assert all(-math.pi <= e.eta[5] < math.pi for e in ests)


def test_yaw_initialised_on_the_first_sample() -> None:
    truth = still(10.0, -5.0, -40.0)
    exact = make().update(Sensors(noisy=False).imu(0.0, truth(0.0)), None, None, DT)
    assert exact.attitude_valid
    assert abs(exact.eta[5] / DEG + 40.0) < 0.3  # quantisation only: tilt compensation is right
    assert abs(exact.eta[3] / DEG - 10.0) < 0.2 and abs(exact.eta[4] / DEG + 5.0) < 0.2
    for seed in range(5):
        first = make().update(Sensors(seed=seed).imu(0.0, truth(0.0)), None, None, DT)
        assert abs(first.eta[5] / DEG + 40.0) < 4.0  # one noisy magnetometer sample


def test_yaw_snaps_when_the_magnetometer_appears_late() -> None:
    est, sensors, truth = make(), Sensors(seed=2), still(0.0, 0.0, 120.0)
    for k in range(5):
        s = sensors.imu(k * DT, truth(k * DT))
        est.update(ImuSample(s.time_boot_ms, s.accel_m_s2, s.gyro_rad_s, (0.0, 0.0, 0.0)), None, None, DT)
    e = est.update(sensors.imu(5 * DT, truth(5 * DT)), None, None, DT)
    assert abs(wrap_pi(e.eta[5] - 120.0 * DEG)) < 4.0 * DEG


@pytest.mark.parametrize("rate_rad_s", [0.3, -0.3])
def test_heading_tracks_through_pi_without_a_jump(rate_rad_s: float) -> None:
    psi0 = 150.0 * DEG if rate_rad_s > 0 else -150.0 * DEG

    def truth(t: float) -> Truth:
        eta = np.array([0.0, 0.0, 0.0, 2.0 * DEG, -1.0 * DEG, wrap_pi(psi0 + rate_rad_s * t)])
        return Truth(eta, np.array([0, 0, 0, 0, 0, rate_rad_s]), np.zeros(3))

    truths, ests = fly(make(), Sensors(seed=3), truth, 10.0)
    err = attitude_error_deg(truths, ests)[20:, 2]
    assert err.max() < 1.2 and np.sqrt((err**2).mean()) < 0.5
    psi = np.array([e.eta[5] for e in ests])
    assert np.all((psi >= -math.pi) & (psi < math.pi))
    steps = np.abs([wrap_pi(b - a) for a, b in itertools.pairwise(psi)])
    assert steps.max() < abs(rate_rad_s) * DT + 0.5 * DEG  # wraps, never jumps
    assert np.ptp(psi) > 5.0  # it did cross ±π
    psi_dot = np.array([e.eta_dot[5] for e in ests[20:]])
    assert abs(psi_dot.mean() - rate_rad_s) < 0.002


def test_gyro_bias_is_estimated_and_heading_drift_bounded() -> None:
    est = make()
    truths, ests = fly(est, Sensors(seed=4, gyro_bias=(0.003, -0.002, 0.01)), still(2.0, 1.0, 60.0), 240.0)
    err = attitude_error_deg(truths, ests)
    assert err[:, 2].max() < 2.0  # gyro-only integration would have drifted 2.4 rad (137°)
    assert np.sqrt((err[-1200:, 2] ** 2).mean()) < 0.3  # once the bias is learnt (τ ≈ kp/ki = 50 s)
    assert est.gyro_bias_rad_s[2] == pytest.approx(0.01, abs=0.001)
    r = np.array([e.nu_angular[2] for e in ests[-200:]])
    assert abs(r.mean()) < 0.001  # bias-corrected yaw rate ≈ the true 0


def test_heave_acceleration_does_not_tilt_the_estimate() -> None:
    """0.5 m/s² along the body's z axis (the vertical thrusters) with the hull rolled 10°."""
    phi, theta = 10.0 * DEG, -4.0 * DEG
    R = rotation_nb(phi, theta, 0.3)

    def truth(t: float) -> Truth:
        a_b = np.array([0.0, 0.0, 0.5 * math.copysign(1.0, math.sin(2 * math.pi * 0.1 * t))])
        return Truth(np.array([0, 0, 1.0, phi, theta, 0.3]), np.zeros(6), R @ a_b)

    truths, ests = fly(make(), Sensors(seed=5), truth, 30.0)
    assert attitude_error_deg(truths, ests)[:, :2].max() < 1.0


def test_euler_rates_follow_eq_1() -> None:
    def truth(t: float) -> Truth:
        eta = np.array([0.0, 0.0, 0.0, 0.2 * math.sin(t), 0.1 * math.cos(t), 0.2 * t])
        return Truth(eta, np.array([0, 0, 0, 0.2 * math.cos(t), -0.1 * math.sin(t), 0.2]), np.zeros(3))

    truths, ests = fly(make(), Sensors(seed=6), truth, 5.0)
    for e in ests[1:]:
        expected = attitude_transform(float(e.eta[3]), float(e.eta[4])) @ e.nu_angular
        np.testing.assert_allclose(e.eta_dot[3:], expected, atol=1e-12)
    rates = np.array([e.eta_dot[3:] - t.eta_dot[3:] for t, e in zip(truths[20:], ests[20:], strict=True)])
    assert np.abs(rates).mean() < 0.01


# --------------------------------------------------------------------------- depth


def test_depth_calibration_and_recalibration() -> None:
    surface = 100870.0  # not the standard atmosphere: the calibration must find it
    est = Estimator(CFG, water_density_kg_m3=RHO, gravity_m_s2=G, calibration_samples=10)
    sensors = Sensors(seed=7, surface_pa=surface)
    _, ests = fly(est, sensors, still(), 1.0)
    assert [e.depth_valid for e in ests[:10]] == [False] * 9 + [True]
    assert est.calibrated
    assert all(abs(e.eta[2]) < 0.005 for e in ests[9:])

    sensors.surface_pa = surface + 150.0  # the weather changed: 1.5 cm of water
    est.calibrate_surface()
    assert not est.calibrated
    _, ests = fly(est, sensors, still(), 1.0, t0_s=1.0)
    assert [e.depth_valid for e in ests[:10]] == [False] * 9 + [True]
    assert all(abs(e.eta[2]) < 0.005 for e in ests[9:])


def test_given_surface_pressure_makes_depth_valid_at_once() -> None:
    est = make()
    assert est.calibrated
    e = est.update(
        Sensors(seed=8).imu(0.0, still()(0.0)), PressureSample(0, P0 + RHO * G * 0.3, 20.0), None, DT
    )
    assert e.depth_valid and e.eta[2] == pytest.approx(0.3, abs=1e-9)


def test_a_restored_surface_pressure_keeps_the_depth_of_a_restart_at_depth() -> None:
    """A service restart at 0.3 m (PREFLIGHT_REBOOT_SHUTDOWN) gives the new estimator the old
    zero: depth is valid at once and true, not re-zeroed where the vehicle floats."""
    est = Estimator(CFG, water_density_kg_m3=RHO, gravity_m_s2=G, calibration_samples=10)
    est.restore_surface(P0)
    e = est.update(
        Sensors(seed=8).imu(0.0, still()(0.0)), PressureSample(0, P0 + RHO * G * 0.3, 20.0), None, DT
    )
    assert e.depth_valid and e.eta[2] == pytest.approx(0.3, abs=1e-9)
    for bad in (float("nan"), -1.0, 0.0):
        est.restore_surface(bad)  # ignored: the zero stays
        assert est.surface_pressure_pa == P0


def descent(t: float) -> Truth:
    """0.5 m → descend at 0.1 m/s, entered and left at 0.05 m/s² (the trajectory's limits)."""
    a, v, t1 = 0.05, 0.1, 2.0
    if t < 1.0:
        z, w, acc = 0.5, 0.0, 0.0
    elif t < 1.0 + t1:
        s = t - 1.0
        z, w, acc = 0.5 + 0.5 * a * s * s, a * s, a
    else:
        s = t - 1.0 - t1
        z, w, acc = 0.5 + 0.5 * a * t1 * t1 + v * s, v, 0.0
    return Truth(np.array([0, 0, z, 0, 0, 0]), np.array([0, 0, w, 0, 0, 0]), np.array([0, 0, acc]))


@pytest.mark.parametrize("noisy", [False, True])
def test_descent_tracking(noisy: bool) -> None:
    """Noisy: 2 mm noise and 0.1 mbar steps; noiseless and unquantised: the lag alone."""
    truths, ests = fly(make(), Sensors(seed=9, noisy=noisy, quantised=noisy), descent, 15.0)
    z_err = np.array([e.eta[2] - t.eta[2] for t, e in zip(truths, ests, strict=True)])
    w_err = np.array([e.eta_dot[2] - t.eta_dot[2] for t, e in zip(truths, ests, strict=True)])
    cruise = slice(int(4.0 * RATE_HZ), None)  # 1 s after the cruise speed is reached
    if noisy:
        assert np.abs(z_err[1:]).max() < 0.01
        assert abs(w_err[cruise].mean()) < 0.002
    else:
        assert np.abs(z_err[1:]).max() < 0.001  # lag alone: a/ω_n² ≈ 0.3 mm
        assert np.abs(w_err[1:]).max() < 0.012  # 2a/ω_n ≈ 8 mm/s while accelerating
        assert np.abs(w_err[cruise]).max() < 0.001


def test_depth_rate_noise() -> None:
    _, ests = fly(make(), Sensors(seed=10), still(depth_m=1.0), 60.0)
    z = np.array([e.eta[2] for e in ests[20:]])
    w = np.array([e.eta_dot[2] for e in ests[20:]])
    assert w.std() < 0.0105  # ≲ 1 cm/s from 2 mm of depth noise at 20 Hz (measured 0.96 cm/s)
    assert abs(w.mean()) < 0.001
    assert (z - 1.0).std() < 0.002


def test_pressure_below_the_surface_clamps_depth() -> None:
    est = make()
    imu = Sensors(noisy=False).imu(0.0, still()(0.0))
    for k in range(5):
        e = est.update(imu, PressureSample(k * 50, P0 - 20000.0, 20.0), None, DT)
    assert e.depth_valid and e.eta[2] == MIN_DEPTH_M
    assert np.all(np.isfinite(e.eta_dot))


def test_missing_pressure_makes_depth_stale_then_invalid() -> None:
    est, sensors = make(), Sensors(seed=11)
    fly(est, sensors, still(depth_m=0.4), 1.0)
    _, ests = fly(est, sensors, still(depth_m=0.4), 1.0, t0_s=1.0, pressure=False)
    assert ests[0].depth_valid and abs(ests[0].eta[2] - 0.4) < 0.01  # one missing sample: predicted
    assert not ests[-1].depth_valid and ests[-1].eta[2] == 0.0
    _, ests = fly(est, sensors, still(depth_m=0.4), 0.5, t0_s=2.0)
    assert ests[0].depth_valid and abs(ests[0].eta[2] - 0.4) < 0.01 and ests[0].eta_dot[2] == 0.0


# --------------------------------------------------------------------------- time, gaps and bad input


def test_gap_resets_the_differentiator_and_the_attitude() -> None:
    est, sensors = make(), Sensors(seed=12)

    def moving(t: float) -> Truth:
        psi = 0.0 if t < 5.0 else 90.0 * DEG  # it turned during the gap
        return Truth(np.array([0, 0, 0.5 + 0.1 * t, 0, 0, psi]), np.array([0, 0, 0.1, 0, 0, 0]), np.zeros(3))

    fly(est, sensors, moving, 5.0)
    t = 8.0  # 3 s without samples, 0.3 m further down
    after = est.update(sensors.imu(t, moving(t)), sensors.pressure(t, 0.5 + 0.1 * t), None, 3.0 + DT)
    assert after.depth_valid and after.attitude_valid
    assert abs(after.eta_dot[2]) < 0.15  # no spike (the jump over one sample would read 6 m/s)
    assert abs(after.eta[2] - (0.5 + 0.1 * t)) < 0.01
    assert abs(wrap_pi(after.eta[5] - 90.0 * DEG)) < 4.0 * DEG  # re-initialised, not integrated
    _, ests = fly(est, sensors, moving, 3.0, t0_s=t + DT)
    assert abs(ests[-1].eta_dot[2] - 0.1) < 0.02


@pytest.mark.parametrize("dt_s", [0.0, -0.05, math.nan])
def test_non_positive_or_nan_dt_propagates_nothing(dt_s: float) -> None:
    est, sensors = make(), Sensors(seed=13)
    _, ests = fly(est, sensors, still(5.0, 0.0, 45.0, depth_m=0.7), 2.0)
    imu = ImuSample(2000, (0.0, 0.0, -G), (0.5, 0.5, 0.5), (0.21, 0.0, 0.42))
    e = est.update(imu, PressureSample(2000, P0 + RHO * G * 0.9, 20.0), None, dt_s)
    np.testing.assert_allclose(e.eta, ests[-1].eta, atol=1e-12)
    assert e.eta_dot[2] == ests[-1].eta_dot[2]


def test_nan_and_inf_samples_keep_the_last_good_estimate() -> None:
    est, sensors = make(), Sensors(seed=14)
    _, ests = fly(est, sensors, still(3.0, -2.0, -100.0, depth_m=0.6), 3.0, position_every=10)
    good = ests[-1]
    nan3 = (math.nan, math.nan, math.nan)
    inf3 = (math.inf, -math.inf, 0.0)
    tr = still(3.0, -2.0, -100.0, depth_m=0.6)(0.0)
    for k in range(10):
        t = 3.0 + k * DT
        s = sensors.imu(t, tr)
        bad = [
            ImuSample(s.time_boot_ms, nan3, s.gyro_rad_s, s.mag_gauss),
            ImuSample(s.time_boot_ms, s.accel_m_s2, inf3, s.mag_gauss),
            ImuSample(s.time_boot_ms, s.accel_m_s2, s.gyro_rad_s, nan3),
            ImuSample(s.time_boot_ms, nan3, nan3, nan3),
        ][k % 4]
        p = PressureSample(s.time_boot_ms, [math.nan, math.inf, -5.0][k % 3], math.nan)
        fix = PositionSample(s.time_boot_ms, nan3)
        e = est.update(bad, p, fix, DT)
        assert (
            np.all(np.isfinite(e.eta))
            and np.all(np.isfinite(e.eta_dot))
            and np.all(np.isfinite(e.nu_angular))
        )
        assert np.abs(e.eta[3:] - good.eta[3:]).max() < 0.02
        assert abs(e.eta[2] - good.eta[2]) < 0.01
    assert e.position_valid and e.depth_valid


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=9, max_size=9),
            st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)),
            st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)),
            st.floats(allow_nan=True, allow_infinity=True),
        ),
        min_size=1,
        max_size=6,
    )
)
def test_any_input_gives_a_finite_estimate(steps: list) -> None:
    est = make(calibration_samples=1, surface_pressure_pa=None)
    for k, (v, p, x, dt) in enumerate(steps):
        imu = ImuSample(k * 50, (v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]))
        pressure = None if p is None else PressureSample(k * 50, p, 20.0)
        fix = None if x is None else PositionSample(k * 50, (x, x, x))
        e = est.update(imu, pressure, fix, dt)
        assert (
            np.all(np.isfinite(e.eta))
            and np.all(np.isfinite(e.eta_dot))
            and np.all(np.isfinite(e.nu_angular))
        )
        assert -math.pi <= e.eta[5] < math.pi
        assert e.eta[2] >= MIN_DEPTH_M


def test_reset_keeps_the_calibration_and_restarts_the_attitude() -> None:
    est = Estimator(CFG, water_density_kg_m3=RHO, gravity_m_s2=G, calibration_samples=5)
    sensors = Sensors(seed=15)
    fly(est, sensors, still(0.0, 0.0, 10.0), 2.0)
    est.reset()
    assert est.calibrated
    e = est.update(sensors.imu(2.0, still(0.0, 0.0, -70.0)(0.0)), sensors.pressure(2.0, 0.2), None, DT)
    assert abs(wrap_pi(e.eta[5] + 70.0 * DEG)) < 4.0 * DEG
    assert e.depth_valid and abs(e.eta[2] - 0.2) < 0.01


def test_bad_construction_is_refused() -> None:
    with pytest.raises(ValueError, match="water_density"):
        Estimator(CFG, water_density_kg_m3=0.0)
    with pytest.raises(ValueError, match="calibration_samples"):
        Estimator(CFG, water_density_kg_m3=RHO, calibration_samples=0)


# --------------------------------------------------------------------------- position


def test_position_fixes_and_timeout() -> None:
    est, sensors = make(position_timeout_s=2.0), Sensors(seed=16)

    def cruising(t: float) -> Truth:
        eta = np.array([1.0 + 0.1 * t, -2.0 - 0.05 * t, 0.3, 0.0, 0.0, 0.0])
        return Truth(eta, np.array([0.1, -0.05, 0, 0, 0, 0]), np.zeros(3))

    _, ests = fly(est, sensors, cruising, 1.0)
    assert not any(e.position_valid for e in ests)
    assert all(e.eta[0] == 0.0 and e.eta_dot[0] == 0.0 for e in ests)

    truths, ests = fly(est, sensors, cruising, 30.0, t0_s=1.0, position_every=10)  # 2 Hz fixes
    assert all(e.position_valid for e in ests)
    late = slice(200, None)
    xy_err = np.array([e.eta[:2] - t.eta[:2] for t, e in zip(truths[late], ests[late], strict=True)])
    v_err = np.array([e.eta_dot[:2] - t.eta_dot[:2] for t, e in zip(truths[late], ests[late], strict=True)])
    assert np.abs(xy_err).max() < 0.15
    assert np.sqrt((xy_err**2).mean()) < 0.045  # better than one 5 cm fix (measured 4.1 cm)
    assert np.abs(v_err.mean(axis=0)).max() < 0.01 and np.abs(v_err).max() < 0.08  # σ ≈ 2.2 cm/s

    _, ests = fly(est, sensors, cruising, 3.0, t0_s=31.0)  # the last fix was at 30.5 s
    valid = [e.position_valid for e in ests]
    assert all(valid[:29]) and not any(valid[31:])  # invalid 2 s after the last fix (32.5 s)
    assert all(e.eta[0] == 0.0 and e.eta[1] == 0.0 and e.eta_dot[1] == 0.0 for e in ests[31:])

    truths, ests = fly(est, sensors, cruising, 0.5, t0_s=34.0, position_every=10)
    assert ests[0].position_valid and abs(ests[0].eta[0] - truths[0].eta[0]) < 0.2
    assert ests[0].eta_dot[0] == 0.0  # restarted, not differentiated across the outage
