"""State estimation without a velocity sensor: IMU + pressure (+ optional position fixes) → η, η̇.

Three independent parts, all plain-float arithmetic (numpy on 3-vectors costs more than it saves):

- **Attitude** — a Mahony complementary filter (Mahony, Hamel & Pflimlin, IEEE TAC 53(5), 2008,
  eq. 32) on the unit quaternion q (body → NED):

      q̇ = ½ q ⊗ (ω_m + b̂ + k_p e),   b̂̇ = k_i e,   e = e_acc + e_mag,

  with e_acc = v̂_meas × v̂_est (the direction of gravity measured by the accelerometer against the
  one predicted by q) for roll and pitch, and e_mag = δψ · v̂_est for heading, δψ being the
  tilt-compensated magnetometer heading minus the estimated one (declination ignored, ψ = 0 is
  magnetic north). e_mag lies along the earth vertical and e_acc is orthogonal to it, so the
  magnetometer never tilts the estimate and the accelerometer never turns it. b̂ (the integral
  term) is minus the gyro bias. The attitude starts from the first accelerometer/magnetometer
  sample (no convergence from zero), and again after a gap.

  The error loop is s² + k_p s + k_i: with the defaults (k_p = 1, k_i = 0.02) the attitude time
  constant is ≈ 1 s and the bias time constant ≈ 50 s; a constant gyro bias b holds the heading
  off by at most ≈ b / k_p while it is learnt. Vertical accelerations do not tilt the estimate
  (the specific force stays vertical); horizontal ones do, by up to atan(a / g) with a 1/k_p lag
  (0.5 m/s² sustained for 1 s → ≈ 1.8°). The accelerometer's weight falls linearly to zero as
  ‖f‖ leaves g by ``ACCEL_GATE`` (30 %).

- **Depth** — z = (p − p_surface) / (ρ g), clamped at ``MIN_DEPTH_M``. ż by a critically damped
  α-β tracking filter (constant-velocity model, the steady-state form of the 2-state Kalman
  filter) whose continuous-time error poles are both at −ω_n, ω_n = 2π · ``depth_filter_hz``.
  Its velocity output is ż̂ = ω_n² s / (s + ω_n)² · z — a differentiator behind a 2nd-order
  low-pass — and the gains are the exact discretisation for the elapsed time T between pressure
  samples: α = 1 − e^(−2ω_n T), β = (1 − e^(−ω_n T))².
  Measured (tests/test_estimation.py, 20 Hz, 2 mm noise, 0.1 mbar steps, depth_filter_hz = 2):
  ż noise σ = 0.96–0.99 cm/s and depth noise σ = 1.6 mm (three seeds, 60 s each); on a 0.1 m/s
  descent entered at 0.05 m/s² the depth error stays below 4.9 mm with noise (0.16 mm from lag
  alone), the ż error below 7 mm/s while accelerating (lag alone) and its mean in the cruise below
  0.2 mm/s; an abrupt 0.1 m/s velocity step costs 1.5 mm of depth. The lag at constant
  acceleration a is 2a/ω_n in ż (0.16 s · a) and a/ω_n² in z (6 ms² · a).
  ζ = 1 rather than the Butterworth 0.707 cuts the ż noise from 1.17 to 0.96 cm/s for a few ms
  more lag and gives no overshoot.
  The vertical accelerometer is *not* used as the filter's input: at 20 Hz the MPU-9250's
  accelerometer noise (≈ 0.08 m/s² per sample) exceeds the random acceleration (≈ 0.03 m/s² per
  sample) for which the 2 Hz constant-velocity filter is the optimal Kalman filter, so feeding it
  in would add noise, and it would bring a bias (≈ 0.06 m/s²) to estimate and tilt coupling.
  With ``depth_accel_hz`` > 0 it is used all the same (``_VerticalFilter``: a third-order
  complementary filter that estimates that bias, chosen for its lag in closed loop, see
  docs/tuning.md), as a discrete observer with gains for the time between pressure samples.
  Depth is invalid without a pressure sample for ``max_dt_s``, and when the filter's state is
  not finite (it restarts from the next pressure sample).

- **Position** — x, y from position fixes through the same α-β filter per axis (ω_n = 2π ·
  ``POSITION_FILTER_HZ``), extrapolated with ẋ, ẏ between fixes; without a fix for
  ``position_timeout_s`` they are reported invalid and zero.

Angular rates follow eq. (1): [φ̇ θ̇ ψ̇]ᵀ = T_Θ(Θ) ω (Fossen 2011, eq. 2.29), ω bias-corrected.

Time comes in as ``dt_s``. dt ≤ 0 or NaN propagates nothing (a repeated sample); dt > ``max_dt_s``
is a gap: the attitude restarts from the next accelerometer/magnetometer sample (the bias is
kept) and the tracking filters restart from their next measurement with zero rate, so a gap never
makes a spike in η̇. A non-finite sensor vector is skipped and the last good estimate kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from autopilot.config import EstimationConfig
from autopilot.kinematics import MIN_COS_THETA, wrap_pi
from firmware_bridge.messages import ImuSample, PositionSample, PressureSample

MIN_DEPTH_M = -0.5
"""Depth clamp: pressure below the surface reading (waves, a sensor out of water) reads no higher."""
ACCEL_GATE = 0.3
"""The accelerometer's weight is 1 − |‖f‖/g − 1| / ACCEL_GATE, floored at 0."""
MIN_MAG_HORIZONTAL_GAUSS = 0.02
"""Below this horizontal field the heading is undefined (near the magnetic poles, a dead sensor)."""
MAX_GYRO_BIAS_RAD_S = 0.2
"""Clamp of the bias estimate (the MPU-9250's zero-rate offset is ±5 °/s ≈ ±0.09 rad/s)."""
POSITION_FILTER_HZ = 0.2
"""Natural frequency of the x, y tracking filters (fixes at a few Hz with a few cm of noise)."""
MAX_PRESSURE_PA = 2.0e6
"""Pressures outside (0, MAX_PRESSURE_PA] are not physical for this sensor (14 bar) and are skipped."""


@dataclass(frozen=True)
class StateEstimate:
    """η and η̇ in the earth frame (eq. 1), with what is meaningful."""

    time_s: float
    eta: np.ndarray
    """(6,) [x y z φ θ ψ], NED, z = depth (m, positive down), ψ in [−π, π)."""
    eta_dot: np.ndarray
    """(6,) earth-frame rates: ẋ ẏ ż from the tracking filters, [φ̇ θ̇ ψ̇] = T_Θ(Θ) ω."""
    nu_angular: np.ndarray
    """(3,) bias-corrected body rates p q r."""
    position_valid: bool
    """x, y, ẋ, ẏ are meaningful only when True (a fix within ``position_timeout_s``)."""
    depth_valid: bool
    """False until the surface pressure is calibrated, while pressure samples are missing (none
    for ``max_dt_s``), and from a non-finite filter state until the next pressure sample."""
    attitude_valid: bool = True
    """False until the first usable accelerometer sample (and after a gap until the next one)."""


class _TrackingFilter:
    """Critically damped α-β filter (constant-velocity model) with gains for the elapsed time.

    Error poles at −ω_n in continuous time, discretised exactly: α = 1 − e^(−2ω_n T),
    β = (1 − e^(−ω_n T))². A measurement more than ``reset_after_s`` after the previous one
    restarts the filter at that measurement with zero rate.
    """

    __slots__ = ("age_s", "initialised", "omega_n", "reset_after_s", "v", "x")

    def __init__(self, bandwidth_hz: float, reset_after_s: float) -> None:
        self.omega_n = 2.0 * math.pi * bandwidth_hz
        self.reset_after_s = reset_after_s
        self.x = 0.0
        self.v = 0.0
        self.age_s = 0.0
        self.initialised = False

    def reset(self) -> None:
        self.x = 0.0
        self.v = 0.0
        self.age_s = 0.0
        self.initialised = False

    def correct(self, measured: float) -> None:
        T = self.age_s
        if not self.initialised or T > self.reset_after_s:
            self.x, self.v, self.initialised = measured, 0.0, True
        elif T <= 0.0:
            return  # a repeated sample: no time has passed, no information about the rate
        else:
            decay = math.exp(-self.omega_n * T)
            alpha = 1.0 - decay * decay
            beta = (1.0 - decay) * (1.0 - decay)
            predicted = self.x + self.v * T
            residual = measured - predicted
            self.x = predicted + alpha * residual
            self.v += beta * residual / T
        self.age_s = 0.0

    def output(self) -> tuple[float, float]:
        """Position and rate now, extrapolated at most ``reset_after_s`` past the last measurement."""
        return self.x + self.v * min(self.age_s, self.reset_after_s), self.v

    def finite(self) -> bool:
        return math.isfinite(self.x) and math.isfinite(self.v)


class _VerticalFilter:
    """Depth and vertical rate from pressure, aided by the accelerometer (third-order complementary).

    The IMU's vertical acceleration a = (R_b^n f)_z + g predicts ż and z between pressure
    samples; the pressure corrects them, and a bias b of that acceleration is estimated. The
    design is the continuous-time observer

        ẑ' = ŵ + k₁ r,   ŵ' = a − b̂ + k₂ r,   b̂' = −k₃ r,   r = z_p − ẑ,
        k₁ = 3ω, k₂ = 3ω², k₃ = ω³   (all error poles at −ω),

    but pressure is a sample every T (50 ms to 0.5 s), not a signal, so it is implemented as
    the discrete observer whose gains are computed for the T since the last pressure sample.
    Between samples the accelerometer integrates x̂, ŵ exactly (constant a per IMU period),
    so the estimation error e = (z̃, w̃, b̃) goes over T by F(T) = [[1, T, −T²/2], [0, 1, −T],
    [0, 0, 1]]; the correction at the sample, with p = e^(−ωT),

        ẑ += (1 − p³) r,   ŵ += 1.5 (1 − p)² (1 + p) / T · r,   b̂ −= (1 − p)³ / T² · r,

    makes the error map (I − L H) F(T) have its three eigenvalues at p (the critically damped
    α-β-γ, or fading-memory, filter: α = 1 − p³, β = 1.5 (1 − p)² (1 + p), γ = ½ (1 − p)³),
    i.e. exactly where sampling the continuous design's poles at −ω puts them. So |p| < 1 for
    every T > 0 and every ω: stable at any pressure rate and bandwidth, and for T → ∞ it
    tends to dead-beat. For ωT → 0 the gains tend to k₁T, k₂T, k₃T, the forward-Euler gains
    used before, which diverged once ωT was no longer small (pressure at ≤ 6.7 Hz with
    ω = 2π · 0.6, or ω = 2π · 2 at 20 Hz). (An exact discretisation of the continuous
    closed loop would need the pressure between samples; holding the last one would lag the
    depth by T/2.)

    Unlike differentiating depth alone, a push shows in ż at once (the accelerometer feels
    it), so the controller sees it a few samples earlier; the price is the accelerometer's
    noise in ż, which the pressure loop bounds. Measured (tests/test_vertical_filter.py, the
    sensors of tests/test_estimation.py, 20 Hz, 0.6 Hz, 60 s at rest): ż noise σ = 0.79–0.89
    cm/s over three seeds (0.80–0.89 with the forward-Euler gains), depth σ ≈ 1.3 mm.
    """

    __slots__ = ("age_s", "b", "initialised", "omega", "reset_after_s", "v", "x")

    def __init__(self, bandwidth_hz: float, reset_after_s: float) -> None:
        self.omega = 2.0 * math.pi * bandwidth_hz
        self.reset_after_s = reset_after_s
        self.reset()

    def reset(self) -> None:
        self.x = 0.0
        self.v = 0.0
        self.b = 0.0
        self.age_s = 0.0
        self.initialised = False

    def predict(self, accel_m_s2: float, dt_s: float) -> None:
        if not self.initialised or dt_s <= 0.0:
            return
        a = accel_m_s2 - self.b
        self.x += self.v * dt_s + 0.5 * a * dt_s * dt_s
        self.v += a * dt_s

    def correct(self, measured: float) -> None:
        dt_s = self.age_s  # time since the last pressure sample
        if not self.initialised or dt_s > self.reset_after_s:
            self.x, self.v, self.initialised = measured, 0.0, True
        elif dt_s > 0.0:
            p = math.exp(-self.omega * dt_s)  # the discrete error pole (triple)
            q = 1.0 - p
            r = measured - self.x
            self.x += (1.0 - p * p * p) * r
            self.v += 1.5 * q * q * (1.0 + p) / dt_s * r
            self.b -= q * q * q / (dt_s * dt_s) * r
        self.age_s = 0.0

    def output(self) -> tuple[float, float]:
        return self.x, self.v

    def finite(self) -> bool:
        return math.isfinite(self.x) and math.isfinite(self.v) and math.isfinite(self.b)


def _finite3(v: tuple[float, float, float]) -> bool:
    # a finite sum proves the three finite; an overflowing one is checked value by value
    return len(v) == 3 and (_isfinite(v[0] + v[1] + v[2]) or all(map(_isfinite, v)))


_isfinite = math.isfinite
_new_object = object.__new__


class Estimator:
    """η, η̇ from IMU, pressure and optional position fixes; see the module docstring for the laws."""

    def __init__(
        self,
        cfg: EstimationConfig,
        *,
        water_density_kg_m3: float,
        gravity_m_s2: float = 9.81,
        surface_pressure_pa: float | None = None,
        calibration_samples: int = 10,
        position_timeout_s: float = 2.0,
        max_dt_s: float = 0.5,
    ) -> None:
        for name, value in (
            ("water_density_kg_m3", water_density_kg_m3),
            ("gravity_m_s2", gravity_m_s2),
            ("position_timeout_s", position_timeout_s),
            ("max_dt_s", max_dt_s),
            ("cfg.depth_filter_hz", cfg.depth_filter_hz),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"Estimator: {name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(cfg.attitude_kp) and cfg.attitude_kp >= 0.0):
            raise ValueError(f"Estimator: cfg.attitude_kp must be >= 0, got {cfg.attitude_kp!r}")
        if not (math.isfinite(cfg.attitude_ki) and cfg.attitude_ki >= 0.0):
            raise ValueError(f"Estimator: cfg.attitude_ki must be >= 0, got {cfg.attitude_ki!r}")
        if calibration_samples < 1:
            raise ValueError(f"Estimator: calibration_samples must be >= 1, got {calibration_samples!r}")
        if surface_pressure_pa is not None and not (0.0 < surface_pressure_pa <= MAX_PRESSURE_PA):
            raise ValueError(f"Estimator: surface_pressure_pa out of range, got {surface_pressure_pa!r}")
        self.cfg = cfg
        self.kp = float(cfg.attitude_kp)
        self.ki = float(cfg.attitude_ki)
        self.gravity_m_s2 = float(gravity_m_s2)
        self.rho_g = float(water_density_kg_m3) * self.gravity_m_s2
        self.calibration_samples = int(calibration_samples)
        self.position_timeout_s = float(position_timeout_s)
        self.max_dt_s = float(max_dt_s)
        self._configured_surface_pa = surface_pressure_pa
        self._surface_pa: float | None = surface_pressure_pa
        self.accel_offset_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
        """INS_ACCOFFS_X/Y/Z: subtracted from every accelerometer sample before it is used (the
        simple accelerometer calibration measures them, autopilot.gcs.accel_cal)."""
        self._cal_sum = 0.0
        self._cal_count = 0
        self._depth: _TrackingFilter | _VerticalFilter = (
            _VerticalFilter(cfg.depth_accel_hz, self.max_dt_s)
            if cfg.depth_accel_hz > 0.0
            else _TrackingFilter(cfg.depth_filter_hz, self.max_dt_s)
        )
        self._pos_x = _TrackingFilter(POSITION_FILTER_HZ, self.position_timeout_s)
        self._pos_y = _TrackingFilter(POSITION_FILTER_HZ, self.position_timeout_s)
        self.reset()

    # -- commands ---------------------------------------------------------------------------

    def calibrate_surface(self) -> None:
        """PREFLIGHT_CALIBRATION: re-zero depth on the next ``calibration_samples`` pressure samples.

        The vehicle must be at the surface; depth is invalid (``calibrated`` False) until done.
        """
        self._surface_pa = None
        self._cal_sum = 0.0
        self._cal_count = 0
        self._depth.reset()

    def restore_surface(self, pressure_pa: float) -> None:
        """Take a surface pressure measured before (a service restart at depth must not zero
        the depth where the vehicle is); a value out of range is ignored."""
        if math.isfinite(pressure_pa) and 0.0 < pressure_pa <= MAX_PRESSURE_PA:
            self._surface_pa = float(pressure_pa)
            self._depth.reset()

    @property
    def surface_pressure_pa(self) -> float | None:
        """The calibrated surface pressure (None until calibrated)."""
        return self._surface_pa

    @property
    def calibrated(self) -> bool:
        """Whether the surface pressure is known (given, or averaged from samples)."""
        return self._surface_pa is not None

    @property
    def gyro_bias_rad_s(self) -> tuple[float, float, float]:
        """The estimated gyro bias (what is subtracted from the gyro), body frame."""
        return (-self._bx, -self._by, -self._bz)

    def reset(self) -> None:
        """Forget the dynamic state (attitude, gyro bias, filters, position); keep the surface calibration."""
        self._q = (1.0, 0.0, 0.0, 0.0)  # body → NED, Hamilton, (w, x, y, z)
        self._have_attitude = False
        self._yaw_from_mag = False
        self._bx = self._by = self._bz = 0.0
        self._p = self._q_rate = self._r = 0.0
        self._depth.reset()
        self._pos_x.reset()
        self._pos_y.reset()
        self._has_fix = False

    # -- the update -------------------------------------------------------------------------

    def update(
        self,
        imu: ImuSample,
        pressure: PressureSample | None,
        position: PositionSample | None,
        dt_s: float,
    ) -> StateEstimate:
        """Fold one sample period in and return η, η̇ at ``imu.time_boot_ms``."""
        if self.accel_offset_m_s2 != (0.0, 0.0, 0.0):
            (ax, ay, az), (ox, oy, oz) = imu.accel_m_s2, self.accel_offset_m_s2
            imu = replace(imu, accel_m_s2=(ax - ox, ay - oy, az - oz))
        if not math.isfinite(dt_s) and dt_s != math.inf:
            dt_s = 0.0  # NaN: treat as a repeated sample
        if dt_s < 0.0:
            dt_s = 0.0
        if dt_s > self.max_dt_s:
            self._have_attitude = False  # restart from the next accel/mag sample, keep the bias
            self._depth.age_s = math.inf
            self._pos_x.age_s = self._pos_y.age_s = math.inf
            dt_s = 0.0
        else:
            self._depth.age_s += dt_s
            self._pos_x.age_s += dt_s
            self._pos_y.age_s += dt_s

        accel = imu.accel_m_s2
        accel_ok = _finite3(accel)
        self._update_attitude(imu, dt_s, accel_ok)
        if accel_ok and self._have_attitude and isinstance(self._depth, _VerticalFilter):
            self._depth.predict(self._vertical_accel(accel), dt_s)
        if pressure is not None:
            self._update_depth(pressure.pressure_pa)
        if not self._depth.finite():
            # (an absurd accelerometer sample can overflow it) a non-finite state never recovers
            # by itself: depth is invalid until the next pressure sample restarts the filter
            self._depth.reset()
        if position is not None:
            self._update_position(position.position_m)
        return self._estimate(imu.time_boot_ms * 1e-3)

    # -- attitude ---------------------------------------------------------------------------

    def _update_attitude(self, imu: ImuSample, dt_s: float, accel_ok: bool) -> None:
        mag_ok = _finite3(imu.mag_gauss)
        gyro_ok = _finite3(imu.gyro_rad_s)
        if not self._have_attitude:
            if accel_ok:
                self._initialise_attitude(imu.accel_m_s2, imu.mag_gauss if mag_ok else None)
                if gyro_ok:
                    gx, gy, gz = imu.gyro_rad_s
                    self._p, self._q_rate, self._r = gx + self._bx, gy + self._by, gz + self._bz
            return
        if not gyro_ok:
            return  # no rate this sample: hold the attitude
        gx, gy, gz = imu.gyro_rad_s
        if dt_s <= 0.0:
            self._p, self._q_rate, self._r = gx + self._bx, gy + self._by, gz + self._bz
            return
        # predict with the bias-corrected gyro, then correct against this sample's accel and mag
        # (correcting the previous attitude against them would lag the heading by one sample)
        self._rotate_body(gx + self._bx, gy + self._by, gz + self._bz, dt_s)
        w, x, y, z = self._q
        # v̂_est = R(q)ᵀ [0 0 1]: the earth's down direction in the body frame (third row of R)
        vx = 2.0 * (x * z - w * y)
        vy = 2.0 * (y * z + w * x)
        vz = 1.0 - 2.0 * (x * x + y * y)
        ex = ey = ez = 0.0
        if accel_ok:
            fx, fy, fz = imu.accel_m_s2
            n = math.sqrt(fx * fx + fy * fy + fz * fz)
            weight = 1.0 - abs(n / self.gravity_m_s2 - 1.0) / ACCEL_GATE
            if weight > 0.0:
                # at rest f = −g·(down): the measured down direction is −f/‖f‖
                s = -weight / n
                ax, ay, az = fx * s, fy * s, fz * s
                ex = ay * vz - az * vy
                ey = az * vx - ax * vz
                ez = ax * vy - ay * vx
        if mag_ok:
            mx, my, mz = imu.mag_gauss
            # first two rows of R(q): the field in the earth frame with the estimated attitude
            hx = (1.0 - 2.0 * (y * y + z * z)) * mx + 2.0 * (x * y - w * z) * my + 2.0 * (x * z + w * y) * mz
            hy = 2.0 * (x * y + w * z) * mx + (1.0 - 2.0 * (x * x + z * z)) * my + 2.0 * (y * z - w * x) * mz
            if hx * hx + hy * hy > MIN_MAG_HORIZONTAL_GAUSS * MIN_MAG_HORIZONTAL_GAUSS:
                dpsi = -math.atan2(hy, hx)  # measured ψ − estimated ψ
                if self._yaw_from_mag:
                    ex += dpsi * vx
                    ey += dpsi * vy
                    ez += dpsi * vz
                else:
                    # the first usable magnetometer reading: snap the heading, don't converge to it
                    self._rotate_yaw(dpsi)
                    self._yaw_from_mag = True
        if self.ki > 0.0:
            # min(max(b, −lim), lim) per axis, as conditionals (what the builtins return)
            lim, nlim, ki = MAX_GYRO_BIAS_RAD_S, -MAX_GYRO_BIAS_RAD_S, self.ki
            b = self._bx + ki * ex * dt_s
            b = nlim if nlim > b else b
            self._bx = lim if lim < b else b
            b = self._by + ki * ey * dt_s
            b = nlim if nlim > b else b
            self._by = lim if lim < b else b
            b = self._bz + ki * ez * dt_s
            b = nlim if nlim > b else b
            self._bz = lim if lim < b else b
        self._p, self._q_rate, self._r = gx + self._bx, gy + self._by, gz + self._bz
        kp = self.kp
        self._rotate_body(kp * ex, kp * ey, kp * ez, dt_s)

    def _rotate_body(self, ox: float, oy: float, oz: float, dt_s: float) -> None:
        """q ← q ⊗ exp(½ ω dt), ω in the body frame: exact for a rate constant over dt."""
        norm = math.sqrt(ox * ox + oy * oy + oz * oz)
        half = 0.5 * norm * dt_s
        if half < 1e-12:
            return
        c = math.cos(half)
        s = math.sin(half) / norm
        dx, dy, dz = ox * s, oy * s, oz * s
        w, x, y, z = self._q
        w, x, y, z = (
            w * c - x * dx - y * dy - z * dz,
            w * dx + x * c + y * dz - z * dy,
            w * dy - x * dz + y * c + z * dx,
            w * dz + x * dy - y * dx + z * c,
        )
        inv = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
        self._q = (w * inv, x * inv, y * inv, z * inv)

    def _initialise_attitude(
        self, accel: tuple[float, float, float], mag: tuple[float, float, float] | None
    ) -> None:
        """Roll and pitch from gravity, yaw from the tilt-compensated magnetometer (or 0 without one)."""
        fx, fy, fz = accel
        if fx * fx + fy * fy + fz * fz < 1e-6:
            return  # a zero vector says nothing about gravity
        # f = g·(sin θ, −cos θ sin φ, −cos θ cos φ) at rest (zyx Euler angles)
        phi = math.atan2(-fy, -fz)
        theta = math.atan2(fx, math.hypot(fy, fz))
        psi = 0.0
        self._yaw_from_mag = False
        if mag is not None:
            mx, my, mz = mag
            sphi, cphi = math.sin(phi), math.cos(phi)
            sth, cth = math.sin(theta), math.cos(theta)
            # the field rotated into the level frame: Ry(θ) Rx(φ) m_b = Rz(ψ)ᵀ m_n
            xh = cth * mx + sth * (sphi * my + cphi * mz)
            yh = cphi * my - sphi * mz
            if xh * xh + yh * yh > MIN_MAG_HORIZONTAL_GAUSS * MIN_MAG_HORIZONTAL_GAUSS:
                psi = math.atan2(-yh, xh)
                self._yaw_from_mag = True
        cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
        cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
        cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
        self._q = (
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        )
        self._have_attitude = True

    def _rotate_yaw(self, dpsi: float) -> None:
        """q ← q_z(dψ) ⊗ q: turn the attitude about the earth vertical."""
        c, s = math.cos(0.5 * dpsi), math.sin(0.5 * dpsi)
        w, x, y, z = self._q
        self._q = (c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w)

    # -- depth and position -----------------------------------------------------------------

    def _vertical_accel(self, f: tuple[float, float, float]) -> float:
        """Earth-frame vertical acceleration (down +): (R_b^n f)_z + g, from the specific force f."""
        w, x, y, z = self._q
        return (
            2.0 * (x * z - w * y) * f[0] + 2.0 * (y * z + w * x) * f[1] + (1.0 - 2.0 * (x * x + y * y)) * f[2]
        ) + self.gravity_m_s2

    def _update_depth(self, pressure_pa: float) -> None:
        if not (math.isfinite(pressure_pa) and 0.0 < pressure_pa <= MAX_PRESSURE_PA):
            return
        if self._surface_pa is None:
            self._cal_sum += pressure_pa
            self._cal_count += 1
            if self._cal_count >= self.calibration_samples:
                self._surface_pa = self._cal_sum / self._cal_count
                self._depth.reset()
            else:
                return
        depth_m = max((pressure_pa - self._surface_pa) / self.rho_g, MIN_DEPTH_M)
        self._depth.correct(depth_m)

    def _update_position(self, position_m: tuple[float, float, float]) -> None:
        if len(position_m) < 2 or not (math.isfinite(position_m[0]) and math.isfinite(position_m[1])):
            return
        self._pos_x.correct(float(position_m[0]))
        self._pos_y.correct(float(position_m[1]))
        self._has_fix = True

    # -- output -----------------------------------------------------------------------------

    def _estimate(self, time_s: float) -> StateEstimate:
        w, x, y, z = self._q
        phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        theta = math.asin(min(max(2.0 * (w * y - x * z), -1.0), 1.0))
        psi = wrap_pi(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
        p, q, r = self._p, self._q_rate, self._r
        # T_Θ(Θ) ω, Fossen eq. 2.29 (autopilot.kinematics.attitude_transform) written out
        sphi, cphi = math.sin(phi), math.cos(phi)
        cth = max(math.cos(theta), MIN_COS_THETA)  # θ from asin: cos θ ≥ 0
        tth = math.sin(theta) / cth
        phi_dot = p + (sphi * q + cphi * r) * tth
        theta_dot = cphi * q - sphi * r
        psi_dot = (sphi * q + cphi * r) / cth

        depth_valid = self._surface_pa is not None and self._depth.initialised
        depth_valid = depth_valid and self._depth.age_s <= self.max_dt_s
        z_m, z_dot = self._depth.output() if depth_valid else (0.0, 0.0)
        z_m = max(z_m, MIN_DEPTH_M)

        position_valid = self._has_fix and self._pos_x.age_s <= self.position_timeout_s
        if position_valid:
            x_m, x_dot = self._pos_x.output()
            y_m, y_dot = self._pos_y.output()
        else:
            x_m = x_dot = y_m = y_dot = 0.0

        # StateEstimate(...) without the frozen dataclass's per-field object.__setattr__ (the same
        # object: its fields are its __dict__)
        est = _new_object(StateEstimate)
        est.__dict__.update(
            time_s=time_s,
            eta=np.array((x_m, y_m, z_m, phi, theta, psi)),
            eta_dot=np.array((x_dot, y_dot, z_dot, phi_dot, theta_dot, psi_dot)),
            nu_angular=np.array((p, q, r)),
            position_valid=position_valid,
            depth_valid=depth_valid,
            attitude_valid=self._have_attitude,
        )
        return est
