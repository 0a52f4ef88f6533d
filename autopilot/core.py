"""The control step, sans-IO: one IMU sample in, one PWM per thruster out.

    sample ─ estimation (η, η̇) ─ reference (η_d, η̇_d) ─ e, ė ─ controller τ(η) ─ τ = Jᵀ(η) τ(η)
           ─ allocation f = T⁺τ (saturation keeps τ's direction) ─ inverse thrust curve ─ PWM

No sockets, no clock: the sample's firmware timestamp is the only time. The asyncio service
(``autopilot.service``) feeds it; the benchmark (``bench/bench_control_step.py``) times it.
Every path that cannot compute a safe command returns neutral PWM.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from autopilot.allocation import Allocator, frame_axes, health_scaled
from autopilot.config import AXES, VehicleConfig
from autopilot.control import make_controller
from autopilot.estimation import Estimator, StateEstimate
from autopilot.guidance import Reference
from autopilot.kinematics import J_transpose_apply
from autopilot.thrusters import ThrustCurve
from firmware_bridge.messages import ImuSample, PositionSample, PressureSample

MAX_STEP_S = 0.5
"""A longer time between two samples is a gap: the estimator restarts (its ``max_dt_s``)."""
ATTITUDE_AXES = (3, 4, 5)
_PI = math.pi
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class StepResult:
    """What one control step decided, for telemetry, logs and performance indices."""

    time_s: float
    dt_s: float
    pwm_us: tuple[int, ...]
    estimate: StateEstimate
    reference: Reference | None
    e: np.ndarray  # (6,) η_d − η (yaw wrapped); zeros when not controlling
    tau_eta: np.ndarray  # (6,) earth-frame command τ(η)
    tau_body: np.ndarray  # (6,) achieved body-frame wrench T f
    saturated: np.ndarray  # (6,) bool
    controlling: bool


class ControlCore:
    """Estimation → control → allocation → PWM, for one vehicle configuration."""

    def __init__(self, vehicle: VehicleConfig, controller: str | None = None) -> None:
        ap = vehicle.autopilot
        self.vehicle = vehicle
        self.nominal_dt_s = 1.0 / ap.sample_rate_hz
        self.estimator = Estimator(ap.estimation, water_density_kg_m3=ap.water_density_kg_m3)
        self.controller_name = controller or ap.controller
        self._held = tuple(False for _ in AXES)
        self.controller = make_controller(self.controller_name, ap, self._held)
        thr = vehicle.thrusters
        self.curve = ThrustCurve(thr.curve, thr.pwm)
        n = thr.count
        self.T = thr.effectiveness_matrix()
        self.frame_axes: tuple[bool, ...] = frame_axes(thr, ap.low_priority_axes)
        """the axes the healthy layout drives (all 6, or fewer on a reduced frame such as a
        SimpleROV-3: the others are passive, their demand dropped by the allocator)."""
        self.health = np.ones(n)
        """per thruster, 0 (dead) … 1 (nominal): what the allocator believes each delivers."""
        self._f_limits_n = (np.full(n, self.curve.f_min_n), np.full(n, self.curve.f_max_n))
        self.allocator = self._build_allocator(np.full(n, self.curve.f_min_n), np.full(n, self.curve.f_max_n))
        self.neutral_pwm: tuple[int, ...] = tuple(round(thr.pwm.neutral_us) for _ in range(n))
        self.pwm_min_us = float(thr.pwm.min_us)
        self.pwm_max_us = float(thr.pwm.max_us)
        self.direction = np.ones(n)
        self._last_time_ms: int | None = None
        self._saturated = np.zeros(6, dtype=bool)
        self._saturated_flags = [False] * 6
        """``_saturated`` as a list of bools, for the controllers' plain-float path."""
        self._zeros6 = np.zeros(6)

    # -- configuration that modes and parameters change -----------------------------------

    def set_held_axes(self, held: Sequence[bool], position_valid: bool) -> None:
        """Which axes the controller holds; x and y only with a position source."""
        mask = tuple(bool(h) and (i >= 2 or position_valid) for i, h in enumerate(held))
        if mask != self._held:
            self._held = mask
            self.controller.set_active(mask)

    @property
    def held_axes(self) -> tuple[bool, ...]:
        return self._held

    def set_controller(self, name: str) -> None:
        self.controller_name = name
        self.controller = make_controller(name, self.vehicle.autopilot, self._held)

    def set_pwm_limits(self, min_us: float, max_us: float) -> None:
        """Narrow the PWM range (MOT_PWM_MIN/MAX) and give the allocator the thrust it leaves.

        Each thruster's limits are the thrust curve at the range's ends, f_i ∈ [f(min_us),
        f(max_us)] on the propeller's own axis, swapped and negated for a reversed thruster
        (``direction`` −1, read now: set it first). Allocating within them is what keeps τ's
        direction (paper eq. 7) and makes ``tau_achieved`` and ``saturated`` (the controllers'
        anti-windup) the truth; clamping PWM afterwards instead would cut each thruster
        alone, the achieved wrench turning away from the demand unseen. The PWM clamp in
        :meth:`thrust_to_pwm` is then only a guard against rounding. A range wider than the
        curve's own gains nothing (the curve saturates there).

        Raises ValueError, changing nothing, unless min_us < neutral − dead band and max_us >
        neutral + dead band: the allocator needs f_min < 0 < f_max for every thruster.
        """
        lo, hi = float(min_us), float(max_us)
        c = self.curve
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"PWM limits must be finite, got {min_us!r}, {max_us!r}")
        if not (lo < c.neutral_us - c.deadband_us and hi > c.neutral_us + c.deadband_us):
            raise ValueError(
                f"PWM range {lo:g}-{hi:g} us must straddle neutral {c.neutral_us:g} us "
                f"± dead band {c.deadband_us:g} us"
            )
        f_rev_n, f_fwd_n = (float(f) for f in c.thrust_n(np.array((lo, hi))))  # f_rev < 0 < f_fwd
        reversed_ = self.direction < 0.0
        f_min_n = np.where(reversed_, -f_fwd_n, f_rev_n)
        f_max_n = np.where(reversed_, -f_rev_n, f_fwd_n)
        self.allocator = self._build_allocator(f_min_n, f_max_n)
        self.pwm_min_us = lo
        self.pwm_max_us = hi

    def set_thruster_health(self, health: Sequence[float]) -> tuple[str, ...]:
        """Rebuild the allocation over the thrusters weighted by ``health`` (0 dead … 1 nominal,
        one per thruster; non-finite counts as 0) and return the axes lost (empty: every axis
        the frame drives is held; a reduced frame's passive axes are not counted lost).

        Raises ValueError, changing nothing, for the wrong number of values.
        """
        h = np.asarray([float(x) for x in health], dtype=float)
        if h.shape != self.health.shape:
            raise ValueError(f"expected {self.health.size} thruster health values, got {h.size}")
        h = np.clip(np.where(np.isfinite(h), h, 0.0), 0.0, 1.0)
        self.health = h
        self.allocator = self._build_allocator(*self._f_limits_n)
        passive = self.passive_axes
        return tuple(a for a in self.allocator.lost_axes if a not in passive)

    @property
    def passive_axes(self) -> tuple[str, ...]:
        """Axes the frame itself does not drive (empty on a fully actuated layout)."""
        return tuple(a for a, d in zip(AXES, self.frame_axes, strict=True) if not d)

    def _build_allocator(self, f_min_n: np.ndarray, f_max_n: np.ndarray) -> Allocator:
        """The allocator for per-thruster thrust limits (N) and health; the one place it is
        constructed. The limits are on the nominal thrust the curve is inverted for."""
        self._f_limits_n = (f_min_n, f_max_n)
        low = self.vehicle.autopilot.low_priority_axes
        return Allocator(
            health_scaled(self.T, self.health),
            f_min_n,
            f_max_n,
            priority=tuple(int(a in low) for a in AXES),
            # a healthy full layout must be full rank; a reduced frame drives what it can
            allow_lost_axes=bool(np.any(self.health < 1.0)) or not all(self.frame_axes),
        )

    # -- the step ----------------------------------------------------------------------------

    def estimate(
        self, imu: ImuSample, pressure: PressureSample | None, position: PositionSample | None
    ) -> tuple[StateEstimate, float]:
        """Update the state estimate; dt comes from the firmware timestamps.

        A gap (or a firmware reboot: time going backwards) reaches the estimator as an infinite
        dt, so it restarts its filters instead of integrating across the gap; the controller
        gets the nominal period then, so no integrator or adaptive gain jumps.
        """
        t_ms = imu.time_boot_ms
        last = self._last_time_ms
        self._last_time_ms = t_ms
        if last is None:
            return self.estimator.update(imu, pressure, position, self.nominal_dt_s), self.nominal_dt_s
        dt_s = (t_ms - last) / 1000.0
        if 0.0 <= dt_s <= MAX_STEP_S:  # 0: the same sample again, nothing integrates
            return self.estimator.update(imu, pressure, position, dt_s), dt_s
        return self.estimator.update(imu, pressure, position, math.inf), self.nominal_dt_s

    def control(
        self,
        est: StateEstimate,
        dt_s: float,
        ref: Reference | None,
        tau_pilot_body: np.ndarray | None = None,
    ) -> StepResult:
        """One control step from an estimate and a reference (None → no closed-loop axes).

        ``tau_pilot_body`` is a body-frame wrench added for the axes the pilot flies directly
        (MANUAL, and the horizontal axes in STABILIZE/DEPTH_HOLD).
        """
        # Plain floats from here to the PWM (numpy's per-call cost exceeds the arithmetic on
        # six elements); every operation is the one the array code did, in the same order.
        time_s = est.time_s
        controlling = any(self._held)
        if ref is not None and controlling:
            eta = est.eta.tolist()
            x, y, z, phi, theta, psi = eta
            xd, yd, zd, phid, thetad, psid = ref.eta_d.tolist()
            # η_d − η, the angles wrapped (wrap_pi written out: (a + π) mod 2π − π)
            e_l = [
                xd - x,
                yd - y,
                zd - z,
                (phid - phi + _PI) % _TWO_PI - _PI,
                (thetad - theta + _PI) % _TWO_PI - _PI,
                (psid - psi + _PI) % _TWO_PI - _PI,
            ]
            e = np.array(e_l)
            update_lists = getattr(self.controller, "update_lists", None)
            if update_lists is not None:
                v0, v1, v2, v3, v4, v5 = est.eta_dot.tolist()
                w0, w1, w2, w3, w4, w5 = ref.eta_d_dot.tolist()
                ed_l = [w0 - v0, w1 - v1, w2 - v2, w3 - v3, w4 - v4, w5 - v5]
                tau_l = update_lists(e_l, ed_l, eta, dt_s, self._saturated_flags)
                tau_eta = np.array(tau_l)
            else:
                e_dot = ref.eta_d_dot - est.eta_dot
                tau_eta = self.controller.update(e, e_dot, est.eta, dt_s, self._saturated)
                tau_l = tau_eta.tolist()
            tau_body = J_transpose_apply(eta, tau_l)  # τ = Jᵀ(η) τ(η), paper eq. (15)
        else:
            e = self._zeros6
            tau_eta = self._zeros6
            tau_body = [0.0] * 6
        if tau_pilot_body is not None:
            pilot = np.asarray(tau_pilot_body, dtype=float).tolist()
            tau_body = [a + b for a, b in zip(tau_body, pilot, strict=True)]
        alloc = self.allocator.allocate_list(tau_body)  # a non-finite τ comes back as zero thrust
        self._saturated = alloc.saturated
        self._saturated_flags = alloc.saturated.tolist()
        pwm = self.thrust_to_pwm(alloc.f_n)
        sat = alloc.saturated
        return StepResult(time_s, dt_s, pwm, est, ref, e, tau_eta, alloc.tau_achieved, sat, controlling)

    def thrust_to_pwm(self, f_n: np.ndarray) -> tuple[int, ...]:
        """Inverse thrust curve, thruster direction, clamp to the configured PWM range; never NaN.

        ``ThrustCurve.pwm_one`` written out in the loop (the same operations in the same order),
        each ``min(a, b)`` as ``b if b < a else a`` and ``max(a, b)`` as ``b if b > a else a``:
        what the builtins return, NaN and signed zeros included, without a call each.
        """
        lo, hi = self.pwm_min_us, self.pwm_max_us
        c = self.curve
        f_max, f_min, inv_exp = c.f_max_n, c.f_min_n, c._inv_exponent
        fwd0, span_fwd, max_us = c.neutral_us + c.deadband_us, c._span_fwd_us, c.max_us
        rev0, span_rev, min_us = c.neutral_us - c.deadband_us, c._span_rev_us, c.min_us
        neutral_us = c.neutral_us
        isfinite = math.isfinite
        out = []
        for f, d, neutral in zip(f_n.tolist(), self.direction.tolist(), self.neutral_pwm, strict=True):
            t = f * d
            if t > 0.0:
                x = t / f_max
                v = fwd0 + (1.0 if 1.0 < x else x) ** inv_exp * span_fwd
                if max_us < v:
                    v = max_us
            elif t < 0.0:
                x = t / f_min
                v = rev0 - (1.0 if 1.0 < x else x) ** inv_exp * span_rev
                if min_us > v:
                    v = min_us
            else:
                v = neutral_us  # exactly zero, or NaN
            if isfinite(v):
                v = lo if lo > v else v
                out.append(round(hi if hi < v else v))
            else:
                out.append(neutral)
        return tuple(out)

    def _neutral_result(self, est: StateEstimate, dt_s: float, ref: Reference | None) -> StepResult:
        z = np.zeros(6)
        return StepResult(est.time_s, dt_s, self.neutral_pwm, est, ref, z, z, z, np.zeros(6, bool), False)

    def neutral(self, est: StateEstimate, dt_s: float) -> StepResult:
        """Disarmed, calibrating or faulted: every output neutral."""
        self._saturated = np.zeros(6, dtype=bool)
        self._saturated_flags = [False] * 6
        return self._neutral_result(est, dt_s, None)
