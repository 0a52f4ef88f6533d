"""ArduSub 4.x's depth and heading controllers, behind this project's interface.

Read beside shared/docs/ardusub-control.md (facts from AC_PosControl, AC_AttitudeControl,
AC_PID, AP_Motors6DOF). The interface gives e = η_d − η, ė = η̇_d − η̇ and dt; the law returns
the earth-frame τ(η) in N / N·m. Per axis i:

Translation (z; x and y the same way):

    v_corr = sqrt_controller(e, P_pos, a_max, dt)              position P (AC_P_1D)
    e_v    = v_target − v = v_corr + ė                          (v_target = v_corr + v_d)
    a_t    = PID_vel(e_v)                                       PSC_VELZ, FLTE on e_v, FLTD on D
    e_a    = a_target − a = a_t + ë                             (a_target = a_t + a_d, ë = a_d − a)
    thr    = PID_acc(e_a)                                       PSC_ACCZ, throttle around hover
    u      = 2 · thr                                            get_throttle_bidirectional()
    y     ← y + α(dt, 2 Hz) · (u − y),  y ∈ [−1, 1]             throttle cutoff filter
    τ_i    = y · A_i                                            A_i: the vehicle's authority

Rotation (yaw; roll and pitch the same way):

    ω_corr = sqrt_controller(e, P_ang, α_max, dt)              angle P
    e_ω    = ω_target − ω = LPF_T(ω_corr) + ė                   ATC_RAT_<AX>, FLTT on the target
    y      = clamp(PID_rate(e_ω), −1, 1),   τ_i = y · A_i

    sqrt_controller(e, P, a, dt) = P e                        for |e| ≤ a/P²
                                 = sgn(e) √(2a(|e| − a/(2P²)))  beyond (continuous in value and slope),
                                   clamped to |e|/dt; linear when a = 0.
    PID(x): x_f ← x_f + α_E (x − x_f);  d ← d + α_D ((x_f − x_f,prev)/dt − d);
            I ← clamp(I + K_I x_f dt, ±I_max);  out = K_P x_f + I + K_D d        (AC_PID)
    α(dt, f_c) = dt / (dt + 1/(2π f_c))                       (ArduPilot's calc_lowpass_alpha_dt)

ArduSub's defaults in SI (cm → m; ArduSub's throttle is 0..1 with hover 0.5, and ACCZ's output
is throttle × 1000):

| ArduSub | default | field | SI |
|---|---|---|---|
| PSC_POSZ_P | 3.0 (cm/s)/cm | pos_p | 3.0 1/s |
| PILOT_ACCEL_Z | 100 cm/s² | accel_max | 1.0 m/s² |
| PSC_VELZ_P / I / D | 8 / 0 / 0 (cm/s² per cm/s …) | vel_p / vel_i / vel_d | 8 1/s / 0 / 0 (cm/cm) |
| PSC_VELZ_IMAX | 1000 cm/s² | vel_imax | 10 m/s² |
| PSC_VELZ_FLTE / FLTD | 5 / 5 Hz | vel_flt_e_hz / vel_flt_d_hz | 5 / 5 Hz |
| PSC_ACCZ_P | 0.5 ‰ per cm/s² | acc_p | 0.5 × 0.001 × 100 = 0.05 throttle per m/s² |
| PSC_ACCZ_I | 0.1 ‰ per cm/s²·s | acc_i | 0.01 throttle per m/s²·s |
| PSC_ACCZ_D | 0 | acc_d | 0 |
| PSC_ACCZ_IMAX | 100 ‰ | acc_imax | 0.1 throttle; in effect max(0.1, hover 0.5) = 0.5 |
| PSC_ACCZ_FLTE / FLTD | 20 / 0 Hz | acc_flt_e_hz / acc_flt_d_hz | 20 / 0 Hz |
| ATC_ANG_YAW_P | 6.0 | pos_p | 6.0 1/s |
| ATC_ACCEL_Y_MAX | 110000 cdeg/s² | accel_max | clamp(1100/2, 10, 120) = 120 °/s² = 2.094 rad/s² |
| ATC_RAT_YAW_P / I / D | 0.180 / 0.018 / 0 | vel_p / vel_i / vel_d | unchanged (rate loops are in rad/s) |
| ATC_RAT_YAW_IMAX | 0.222 | vel_imax | 0.222 (output) |
| ATC_RAT_YAW_FLTT / E / D | 5 / 0 / 5 Hz | vel_flt_t_hz / _e_hz / _d_hz | 5 / 0 / 5 Hz |
| ATC_ANG_RLL/PIT_P | 6.0 | pos_p | 6.0 1/s |
| ATC_ACCEL_R/P_MAX | 110000 cdeg/s² | accel_max | 120 °/s² = 2.094 rad/s², as yaw |
| ATC_RAT_RLL/PIT_P / I / D | 0.135 / 0.090 / 0.0036 | vel_p / vel_i / vel_d | unchanged |
| ATC_RAT_RLL/PIT_IMAX | 0.444 | vel_imax | 0.444 |
| ATC_RAT_RLL/PIT_FLTT / E / D | 30 / 0 / 30 Hz | vel_flt_t_hz / _e_hz / _d_hz | 30 / 0 / 30 Hz |
| PSC_POSXY_P | 1.0 | pos_p | 1.0 1/s |
| POSCONTROL_ACCEL_XY | 100 cm/s² | accel_max | 1.0 m/s² |
| PSC_VELXY_P / I / D | 1.0 / 0.5 / 0 (ArduSub block) | vel_p / vel_i / vel_d | unchanged |
| PSC_VELXY_IMAX | 1000 cm/s² | vel_imax | 10 m/s² |
| PSC_VELXY_FILT / D_FILT | 5 / 5 Hz | vel_flt_e_hz / vel_flt_d_hz | 5 / 5 Hz |

So ACCZ_P 0.05 throttle per m/s² is 0.1 of the vertical authority per m/s² (the mixer's ×2), and
the acceleration integrator alone can hold ±A_z. ``authority`` A_i (N or N·m at output 1.0) is
the largest pure force or moment on that axis the thruster layout delivers in both directions
within the curve's thrust limits (:func:`vehicle_authority`): ArduSub's gains "scaled to the
vehicle", as its throttle ±1 is full thrust of the thrusters that serve the axis.

Implementation choices (ArduSub's behaviour unless said otherwise):

- the reference generator (autopilot.guidance) plays the role of ArduSub's jerk-limited shaper
  and ATC_INPUT_TC input shaping: η_d and η̇_d come in through e and ė, so the velocity and rate
  feed-forward is exact; the pilot-speed clamp on the position error is not modelled (the
  reference is speed-limited already);
- a_d alone is not available (the interface carries no η̈_d, and there is no measured
  acceleration either): the acceleration error a_target − a = a_t + ë is formed with ë, the
  derivative of ė between samples, which contains a_d − a in one signal. The ACCZ FLTE filter
  (20 Hz) is the only filter on it, as on ArduSub's accelerometer path; ACCZ's FF and FLTT
  (both 0 by default) are left out;
- FLTT filters the target of a rate loop. With ė given as one signal, target and measurement
  cannot be told apart: FLTT filters the loop's own correction ω_corr, and the reference rate
  (already smooth) enters unfiltered;
- anti-windup as AC_PID: while the axis is limited an integrator may only shrink (AC_PID) or
  may not grow in the limited direction (AC_PID_Basic, PSC_VELZ). "Limited" is the allocator's
  ``saturated`` flag of the last step (direction: the sign of the last output) or the output
  itself at ±1 (ArduSub's throttle limit flags). An integral gain of 0 clears its integrator;
- x and y (position source only): the z cascade with PSC_POSXY/VELXY defaults; the
  acceleration target becomes throttle through a P-only stage of 0.05 per m/s² (a/g of full
  thrust, the small-angle lean conversion of a Copter-style position controller), with no
  throttle filter. The 2 Hz throttle filter is z's only; rotations have no output filter;
- ArduSub runs everything at 400 Hz; here every stage runs once per control step with the
  step's dt (the filters' α follows dt, so their corner frequencies stay where ArduSub puts
  them). The one-sample lag between ArduSub's rate and angle loops is not modelled;
- dt ≤ 0 (a repeated or reordered sample): nothing advances (filters hold, no derivative, no
  integration, no ÷dt clamp in sqrt_controller); unfiltered paths follow the current error,
  so τ is the command for the current state. A non-finite dt gives 0 on every axis, state
  untouched. A non-finite e_i or ė_i gives τ_i = 0 and leaves axis i's state as it was, except
  that the next valid sample forms no derivative (it would span the gap);
- an axis that becomes active starts with fresh filters (ArduSub's ``reset_filter``: the error
  filters take the current error, derivatives 0, the throttle filter 0) and keeps its
  integrators, as PID and RAC keep theirs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from autopilot.allocation import layout_pinv
from autopilot.config import AXES, ArdusubAxisParams, ThrusterConfig
from autopilot.control.base import N_AXES, PerAxisController, as_flags, as_floats, check_params

THROTTLE_HOVER = 0.5
"""MOT_THST_HOVER, which ArduSub forces to 0.5 at every boot (neutral buoyancy)."""
THROTTLE_CUTOFF_HZ = 2.0
"""POSCONTROL_THROTTLE_CUTOFF_FREQ_HZ: the motors' throttle low-pass of the z controller."""
_TWO_PI = 2.0 * math.pi
_Z = AXES.index("z")

_isfinite = math.isfinite
_sqrt = math.sqrt

_XY = dict(pos_p=1.0, accel_max=1.0, vel_p=1.0, vel_i=0.5, vel_d=0.0, vel_imax=10.0)
_XY_FLT = dict(vel_flt_t_hz=0.0, vel_flt_e_hz=5.0, vel_flt_d_hz=5.0)
_XY_ACC = dict(acc_p=0.05, acc_i=0.0, acc_d=0.0, acc_imax=0.1, acc_flt_e_hz=20.0, acc_flt_d_hz=0.0)
_NO_ACC = dict(acc_p=0.0, acc_i=0.0, acc_d=0.0, acc_imax=0.0, acc_flt_e_hz=0.0, acc_flt_d_hz=0.0)
_RP = dict(pos_p=6.0, accel_max=math.radians(120.0), vel_p=0.135, vel_i=0.090, vel_d=0.0036)
_RP_FLT = dict(vel_imax=0.444, vel_flt_t_hz=30.0, vel_flt_e_hz=0.0, vel_flt_d_hz=30.0)

ARDUSUB_DEFAULTS: Mapping[str, ArdusubAxisParams] = {
    "x": ArdusubAxisParams(**_XY, **_XY_FLT, **_XY_ACC, authority=0.0),
    "y": ArdusubAxisParams(**_XY, **_XY_FLT, **_XY_ACC, authority=0.0),
    "z": ArdusubAxisParams(
        pos_p=3.0,
        accel_max=1.0,
        vel_p=8.0,
        vel_i=0.0,
        vel_d=0.0,
        vel_imax=10.0,
        vel_flt_t_hz=0.0,
        vel_flt_e_hz=5.0,
        vel_flt_d_hz=5.0,
        acc_p=0.05,
        acc_i=0.01,
        acc_d=0.0,
        acc_imax=0.1,
        acc_flt_e_hz=20.0,
        acc_flt_d_hz=0.0,
        authority=0.0,
    ),
    "roll": ArdusubAxisParams(**_RP, **_RP_FLT, **_NO_ACC, authority=0.0),
    "pitch": ArdusubAxisParams(**_RP, **_RP_FLT, **_NO_ACC, authority=0.0),
    "yaw": ArdusubAxisParams(
        pos_p=6.0,
        accel_max=math.radians(120.0),
        vel_p=0.180,
        vel_i=0.018,
        vel_d=0.0,
        vel_imax=0.222,
        vel_flt_t_hz=5.0,
        vel_flt_e_hz=0.0,
        vel_flt_d_hz=5.0,
        **_NO_ACC,
        authority=0.0,
    ),
}
"""ArduSub 4.x's defaults per axis in SI (table above); ``authority`` 0 = from the vehicle."""

TRANSLATION: tuple[bool, ...] = tuple(a in ("x", "y", "z") for a in AXES)
"""Axes flown by the three-stage cascade (position → velocity → acceleration → throttle)."""


# --------------------------------------------------------------------------- ArduPilot's pieces


def sqrt_controller(error: float, p: float, second_ord_lim: float, dt_s: float) -> float:
    """AP_Math's sqrt_controller: P inside ±a/P², then the square root that brakes at ``a``.

    ``p`` ≥ 0 and ``second_ord_lim`` ≥ 0 (0: purely linear). With dt > 0 the correction is
    clamped to |error|/dt so one step never overshoots the error.
    """
    if second_ord_lim <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = math.copysign(_sqrt(2.0 * second_ord_lim * abs(error)), error) if error != 0.0 else 0.0
    else:
        linear_dist = second_ord_lim / (p * p)
        if error > linear_dist:
            rate = _sqrt(2.0 * second_ord_lim * (error - linear_dist / 2.0))
        elif error < -linear_dist:
            rate = -_sqrt(2.0 * second_ord_lim * (-error - linear_dist / 2.0))
        else:
            rate = error * p
    if dt_s > 0.0:
        lim = abs(error) / dt_s
        rate = max(-lim, min(lim, rate))
    return rate


def lowpass_alpha(dt_s: float, cutoff_hz: float) -> float:
    """First-order low-pass gain α = dt/(dt + 1/(2π f_c)); 1 (no filter) for f_c ≤ 0, 0 (hold)
    for dt ≤ 0 (ArduPilot returns 1 there; here a repeated sample must not move a filter)."""
    if cutoff_hz <= 0.0:
        return 1.0
    if dt_s <= 0.0:
        return 0.0
    return dt_s / (dt_s + 1.0 / (_TWO_PI * cutoff_hz))


def pure_axis_authority(
    T: np.ndarray, f_min_n: Sequence[float], f_max_n: Sequence[float], axis: int
) -> float:
    """Largest F such that ±F along ``axis`` alone is delivered by f = T⁺ (F e_axis) within
    f_min ≤ f ≤ f_max: the allocator's minimum-norm solution (autopilot.allocation), so the
    number is what this autopilot can actually command. 0 if the axis is not actuated."""
    c = layout_pinv(T)[:, axis].tolist()
    reach = [math.inf, math.inf]  # +F, −F
    for ci, lo, hi in zip(c, f_min_n, f_max_n, strict=True):
        if abs(ci) < 1e-12:
            continue
        # +F asks c_i F of thruster i, −F asks −c_i F
        reach[0] = min(reach[0], hi / ci if ci > 0 else lo / ci)
        reach[1] = min(reach[1], -lo / ci if ci > 0 else -hi / ci)
    out = min(reach)
    return 0.0 if math.isinf(out) else float(out)


def vehicle_authority(thrusters: ThrusterConfig, axis: str) -> float:
    """The authority of ``axis`` (N or N·m at output 1.0) from the layout and the thrust curve.

    Needs only the ``thrusters`` section (what the autopilot believes), never the plant.
    """
    n = thrusters.count
    f_max = [float(thrusters.curve.max_forward_n)] * n
    f_min = [-float(thrusters.curve.max_reverse_n)] * n
    return pure_axis_authority(thrusters.effectiveness_matrix(), f_min, f_max, AXES.index(axis))


# --------------------------------------------------------------------------- the controller


class ArdusubController(PerAxisController[ArdusubAxisParams]):
    """ArduSub's cascades, one per axis (three stages on x, y, z; two on roll, pitch, yaw)."""

    name = "ardusub"

    def __init__(self, params: dict[str, ArdusubAxisParams], active: Sequence[bool]) -> None:
        n = N_AXES
        self.vel_corr: list[float] = [0.0] * n
        """FLTT-filtered correction of the outer P loop (m/s or rad/s)."""
        self.vel_error: list[float] = [0.0] * n
        """FLTE-filtered velocity / rate error e_v."""
        self.vel_deriv: list[float] = [0.0] * n
        self.vel_integrator: list[float] = [0.0] * n
        """I of the velocity (m/s²) or rate (output) PID."""
        self.acc_error: list[float] = [0.0] * n
        """FLTE-filtered acceleration error e_a (translation only)."""
        self.acc_deriv: list[float] = [0.0] * n
        self.acc_integrator: list[float] = [0.0] * n
        """I of the acceleration PID (throttle around hover)."""
        self.e_dot_last: list[float] = [0.0] * n
        self.e_ddot: list[float] = [0.0] * n
        """ë between the last two samples (m/s², a_d − a)."""
        self.output: list[float] = [0.0] * n
        """y ∈ [−1, 1]: τ_i = y · authority (z: after the throttle filter)."""
        self._fresh: list[bool] = [True] * n
        self._gap: list[bool] = [False] * n
        super().__init__(params, active)

    # ------------------------------------------------------------------ parameters

    def _validate(self, axis: str, params: object) -> None:
        check_params(
            axis,
            params,
            ArdusubAxisParams,
            positive=("authority",),
            nonneg=(
                "pos_p",
                "accel_max",
                "vel_p",
                "vel_i",
                "vel_d",
                "vel_imax",
                "vel_flt_t_hz",
                "vel_flt_e_hz",
                "vel_flt_d_hz",
                "acc_p",
                "acc_i",
                "acc_d",
                "acc_imax",
                "acc_flt_e_hz",
                "acc_flt_d_hz",
            ),
        )

    def _on_params(self, i: int, params: ArdusubAxisParams) -> None:
        # Live tuning keeps the filters; the integrators go into the new clamps.
        self.vel_integrator[i] = max(-params.vel_imax, min(params.vel_imax, self.vel_integrator[i]))
        lim = self._acc_imax(i, params)
        self.acc_integrator[i] = max(-lim, min(lim, self.acc_integrator[i]))

    @staticmethod
    def _acc_imax(i: int, p: ArdusubAxisParams) -> float:
        # "ensure imax is always large enough to overpower hover throttle" (AC_PosControl)
        return max(p.acc_imax, THROTTLE_HOVER) if i == _Z else p.acc_imax

    def set_active(self, active: Sequence[bool]) -> None:
        before = self._active
        super().set_active(active)
        for i in range(N_AXES):
            if self._active[i] and not before[i]:
                self._fresh[i] = True  # re-engaged: ArduSub resets its filters

    # ------------------------------------------------------------------ Controller

    def reset(self) -> None:
        for state in (
            self.vel_corr,
            self.vel_error,
            self.vel_deriv,
            self.vel_integrator,
            self.acc_error,
            self.acc_deriv,
            self.acc_integrator,
            self.e_dot_last,
            self.e_ddot,
            self.output,
        ):
            state[:] = [0.0] * N_AXES
        self._fresh[:] = [True] * N_AXES
        self._gap[:] = [False] * N_AXES

    def update(
        self,
        e: np.ndarray,
        e_dot: np.ndarray,
        eta: np.ndarray,
        dt_s: float,
        saturated: np.ndarray | None = None,
    ) -> np.ndarray:
        """One pass through every active axis' cascade; τ_i = y_i · authority_i."""
        ev = as_floats(e)
        edv = as_floats(e_dot)
        sat = as_flags(saturated)
        dt = float(dt_s)
        tau = [0.0] * N_AXES
        if not _isfinite(dt):
            return np.array(tau)  # no step at all: zeros, state untouched
        integrate = dt > 0.0
        sqrt_dt = dt if integrate else 0.0
        fresh, gap, out = self._fresh, self._gap, self.output
        for i in range(N_AXES):
            if not self._active[i]:
                continue
            ei, edi = ev[i], edv[i]
            if not (_isfinite(ei) and _isfinite(edi)):
                gap[i] = True  # 0 for this axis, state kept; no derivative across the hole
                continue
            p = self._params[i]
            assert p is not None
            start = fresh[i]
            y_last = 0.0 if start else out[i]
            # ArduSub's limit flags: the allocator could not deliver, or the output is at ±1
            lim = sat[i] or abs(y_last) >= 1.0
            lim_pos = lim and y_last > 0.0
            lim_neg = lim and y_last < 0.0
            derive = integrate and not start and not gap[i]

            # -- outer P loop: position / angle error → velocity / rate correction
            corr = sqrt_controller(ei, p.pos_p, p.accel_max, sqrt_dt)

            # -- velocity / rate PID on e_v = v_target − v = corr + ė
            if start:
                vc = corr
                ve = corr + edi
                vd = 0.0
            else:
                vc = self.vel_corr[i] + lowpass_alpha(dt, p.vel_flt_t_hz) * (corr - self.vel_corr[i])
                ve_last = self.vel_error[i]
                ve = ve_last + lowpass_alpha(dt, p.vel_flt_e_hz) * (vc + edi - ve_last)
                vd = self.vel_deriv[i]
                if derive:
                    vd += lowpass_alpha(dt, p.vel_flt_d_hz) * ((ve - ve_last) / dt - vd)
            vI = self.vel_integrator[i]
            if p.vel_i == 0.0:
                vI = 0.0
            elif integrate:
                if TRANSLATION[i]:
                    grow = not ((lim_neg and ve < 0.0) or (lim_pos and ve > 0.0))  # AC_PID_Basic
                else:
                    grow = not lim or (vI > 0.0 > ve) or (vI < 0.0 < ve)  # AC_PID: only shrink
                if grow:
                    vI = max(-p.vel_imax, min(p.vel_imax, vI + p.vel_i * ve * dt))
            vel_out = p.vel_p * ve + vI + p.vel_d * vd
            self.vel_corr[i], self.vel_error[i] = vc, ve
            self.vel_deriv[i], self.vel_integrator[i] = vd, vI

            if not TRANSLATION[i]:
                y = max(-1.0, min(1.0, vel_out))  # rate PID output −1..1 (the mixer clips at ±1)
            else:
                # -- acceleration PID on e_a = a_target − a = a_t + ë (ë = a_d − a)
                edd = self.e_ddot[i]
                if start:
                    edd = 0.0
                elif derive:
                    edd = (edi - self.e_dot_last[i]) / dt
                if integrate or start:
                    self.e_dot_last[i] = edi
                acc_raw = vel_out + edd
                if start:
                    ae = acc_raw
                    ad = 0.0
                else:
                    ae_last = self.acc_error[i]
                    ae = ae_last + lowpass_alpha(dt, p.acc_flt_e_hz) * (acc_raw - ae_last)
                    ad = self.acc_deriv[i]
                    if derive:
                        ad += lowpass_alpha(dt, p.acc_flt_d_hz) * ((ae - ae_last) / dt - ad)
                aI = self.acc_integrator[i]
                if p.acc_i == 0.0:
                    aI = 0.0
                elif integrate and (not lim or (aI > 0.0 > ae) or (aI < 0.0 < ae)):
                    a_imax = self._acc_imax(i, p)
                    aI = max(-a_imax, min(a_imax, aI + p.acc_i * ae * dt))
                thr = p.acc_p * ae + aI + p.acc_d * ad  # throttle − hover, ArduSub's 0..1 scale
                self.e_ddot[i] = edd
                self.acc_error[i], self.acc_deriv[i], self.acc_integrator[i] = ae, ad, aI
                u = 2.0 * thr  # get_throttle_bidirectional() = 2 (thr_out − hover)
                if i == _Z:
                    y = y_last + lowpass_alpha(dt, THROTTLE_CUTOFF_HZ) * (u - y_last)
                    y = max(-1.0, min(1.0, y))  # the filter's state is clamped to 0..1 throttle
                else:
                    y = max(-1.0, min(1.0, u))
            out[i] = y
            fresh[i] = False
            if integrate:
                gap[i] = False
            tau[i] = y * p.authority
        return np.array(tau)

    def telemetry(self) -> dict[str, np.ndarray]:
        return {
            "output": np.array(self.output),
            "vel_integrator": np.array(self.vel_integrator),
            "acc_integrator": np.array(self.acc_integrator),
        }
