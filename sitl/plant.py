"""6-DOF rigid-body plant of the SITL: Fossen's model with thrusters, surface and current.

Paper eq. (2) in Fossen's relative-motion form, the one of his Property 8.1 (Fossen, Handbook
of Marine Craft Hydrodynamics and Motion Control, 2011)::

    M_RB ν̇ + C_RB(ν) ν + M_A ν̇_r + C_A(ν_r) ν_r + D(ν_r) ν_r + g(η) = τ + w(t),
    i.e.  M ν̇ = τ + w − C_RB(ν) ν − C_A(ν_r) ν_r − D(ν_r) ν_r − g(η) + M_A ν̇_c,
    η̇ = J(η) ν                                                                       (1)

- M = M_RB + M_A: M_RB of Fossen eq. (3.44) from the mass, r_g and the inertia about the body
  origin CO (``inertia_kg_m2`` is read as I_b, diagonal, about CO); M_A = diag(|X_u̇| … |N_ṙ|).
- C_RB and C_A in the skew-symmetric form of Fossen eq. (3.46)/(6.43): for a momentum split
  M ν = [a; b] (linear; angular), C(ν) ν = [ν₂ × a; ν₁ × a + ν₂ × b].
- D(ν_r) = diag(linear) + diag(quadratic)·|ν_r| (Fossen eq. 6.60–6.65, magnitudes).
- g(η) of Fossen eq. (4.6) (``autopilot.kinematics.restoring_forces``), with a surface model:
  above z = 0 the buoyancy falls linearly to 0 over ``surface_band_m``, so a positively
  buoyant vehicle floats at z = −(1 − W/B)·band instead of rising into the air.
- ν_r = ν − ν_c: the water current is constant in the earth frame, ν_c = [Rᵀ v_c; 0], so
  ν̇_c = [−ω × (Rᵀ v_c); 0] with ω = [p q r] (d/dt Rᵀ = −S(ω) Rᵀ). With the M_A ν̇_c term
  the model is passive in the current: for D = 0, g = 0, τ = 0 it reduces to
  M ν̇_r + C(ν_r) ν_r = 0 with C skew-symmetric, so ½ ν_rᵀ M ν_r is conserved (Fossen's
  Property 8.1, irrotational constant current).
- τ = T diag(ε) f_curve (paper eq. 7) with T the 6×N effectiveness matrix, ε the thrusters'
  ``efficiency`` (a weakened or fouled thruster; the autopilot's allocator believes ε = 1)
  and f = diag(ε) f_curve the thrusts actually delivered: each thruster follows the thrust
  its PWM asks for through a first-order lag, integrated exactly.
- w(t): an external wrench set in the earth frame (force along the NED axes, torque about
  the NED axes, both acting at CO); it enters (1) in the body frame as [Rᵀ F; Rᵀ T].

:func:`state_derivative` is the readable matrix form, ``x_dot = f(t, x, u, params)``;
:class:`Plant` integrates the same model with fixed-step RK4 in plain floats (a 6-vector
numpy call costs ~1 µs, so the hot path avoids them) and is tested against it. The default
step is 1/40 s: the fastest modes are the roll/pitch restoring oscillation (~2–3 rad/s) and
the heave bob at the surface (~7 rad/s), so ω h ≤ 0.17, and the thrust lag enters through the
exact exponential. Against a 2 kHz reference over a minute of aggressive manoeuvring the
40 Hz step stays within 0.012 mm and 0.015 mrad (tests/test_plant.py), at a tenth of the
derivative evaluations of the former 400 Hz default.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from autopilot.config import PlantConfig
from autopilot.kinematics import J, rest_attitude, restoring_forces, rotation_nb, wrap_pi
from autopilot.thrusters import ThrustCurve

_ZERO6 = [0.0] * 6
_Derivative = Callable[[list[float], list[float], list[float], float], list[float]]


NU_DIVERGED = 1000.0
"""|ν| (m/s or rad/s) beyond which the integration has diverged: no ROV moves at that speed."""


class PlantDiverged(ArithmeticError):
    """The plant's numerical integration blew up (ν beyond :data:`NU_DIVERGED` or not finite):
    the fixed-step RK4 is unstable for this plant, or a plant value is far from a real vehicle's."""


@dataclass
class PlantState:
    eta: np.ndarray  # (6,) earth frame: x y z (NED, m), φ θ ψ (rad)
    nu: np.ndarray  # (6,) body frame: u v w (m/s), p q r (rad/s)
    thrust_n: np.ndarray  # (N,) thrust each thruster delivers (after efficiency and lag)


@dataclass(frozen=True)
class PlantParams:
    """Constant matrices and the time-varying parameters of eq. (1), in numpy form."""

    M: np.ndarray  # 6×6, M_RB + M_A
    M_A: np.ndarray  # (6,) diagonal of the added mass
    D_lin: np.ndarray  # (6,) linear damping (positive)
    D_quad: np.ndarray  # (6,) quadratic damping (positive)
    mass_kg: float
    inertia_kg_m2: np.ndarray  # (3,) diagonal inertia about CO
    W_n: float
    B_n: float
    r_g_m: np.ndarray
    r_b_m: np.ndarray
    surface_band_m: float
    current_m_s: np.ndarray  # (3,) earth frame
    wrench_earth: np.ndarray  # (6,) [force NED; torque about NED axes]


def skew(v: np.ndarray) -> np.ndarray:
    """S(v), with S(a) b = a × b (Fossen eq. 2.10)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rigid_body_mass(mass_kg: float, inertia_kg_m2: Sequence[float], r_g_m: Sequence[float]) -> np.ndarray:
    """M_RB about CO, Fossen eq. (3.44): [[m I₃, −m S(r_g)], [m S(r_g), I_b]]."""
    S = skew(np.asarray(r_g_m, dtype=float))
    M = np.zeros((6, 6))
    M[:3, :3] = mass_kg * np.eye(3)
    M[:3, 3:] = -mass_kg * S
    M[3:, :3] = mass_kg * S
    M[3:, 3:] = np.diag(np.asarray(inertia_kg_m2, dtype=float))
    return M


def coriolis(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(ν) of a symmetric mass matrix, skew-symmetric form (Fossen eq. 3.46 / 6.43)."""
    a = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    b = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -skew(a)
    C[3:, :3] = -skew(a)
    C[3:, 3:] = -skew(b)
    return C


def effective_buoyancy(B_n: float, z_m: float, surface_band_m: float) -> float:
    """Buoyancy as the hull leaves the water: B · clip(1 + z/band, 0, 1) (z < 0 is above)."""
    return B_n * min(max(1.0 + z_m / surface_band_m, 0.0), 1.0)


def initial_eta(cfg: PlantConfig, depth_m: float = 0.0, yaw_rad: float = 0.0) -> list[float]:
    """η(0) of a vehicle put in the water and left to settle before it is armed: at ``depth_m``
    and heading ``yaw_rad``, at the roll and pitch where its restoring moments vanish
    (:func:`autopilot.kinematics.rest_attitude`, with the buoyancy it has at that depth). A
    centre of gravity off the vertical through the centre of buoyancy (a payload off centre)
    rests tilted; on the vertical, level. A plant with no upright rest (CG at or above the
    centre of buoyancy) starts level, and starts to capsize with the scenario."""
    B_eff = effective_buoyancy(cfg.buoyancy_n, depth_m, cfg.surface_band_m)
    rest = rest_attitude(cfg.weight_n, B_eff, cfg.r_g_m, cfg.r_b_m)
    phi, theta = rest if rest is not None else (0.0, 0.0)
    return [0.0, 0.0, float(depth_m), phi, theta, float(yaw_rad)]


def plant_params(cfg: PlantConfig) -> PlantParams:
    """The constant parts of eq. (1) from a plant configuration."""
    M_A = np.asarray(cfg.added_mass, dtype=float)
    return PlantParams(
        M=rigid_body_mass(cfg.mass_kg, cfg.inertia_kg_m2, cfg.r_g_m) + np.diag(M_A),
        M_A=M_A,
        D_lin=np.asarray(cfg.linear_damping, dtype=float),
        D_quad=np.asarray(cfg.quadratic_damping, dtype=float),
        mass_kg=cfg.mass_kg,
        inertia_kg_m2=np.asarray(cfg.inertia_kg_m2, dtype=float),
        W_n=cfg.weight_n,
        B_n=cfg.buoyancy_n,
        r_g_m=np.asarray(cfg.r_g_m, dtype=float),
        r_b_m=np.asarray(cfg.r_b_m, dtype=float),
        surface_band_m=cfg.surface_band_m,
        current_m_s=np.asarray(cfg.current_m_s, dtype=float),
        wrench_earth=np.zeros(6),
    )


def state_derivative(t: float, x: np.ndarray, u: np.ndarray, params: PlantParams) -> np.ndarray:
    """ẋ = f(t, x, u, params) of eq. (1), x = [η; ν], u = τ = T f (body frame, 6,).

    The reference (matrix) form; :class:`Plant` integrates a float transcription of it.
    """
    del t  # the model is time-invariant; w(t) comes in through params
    eta, nu = x[:6], x[6:]
    R = rotation_nb(eta[3], eta[4], eta[5])
    nu_c = np.concatenate([R.T @ params.current_m_s, np.zeros(3)])
    nu_r = nu - nu_c
    M_RB = rigid_body_mass(params.mass_kg, params.inertia_kg_m2, params.r_g_m)
    B_eff = effective_buoyancy(params.B_n, float(eta[2]), params.surface_band_m)
    g = restoring_forces(eta, params.W_n, B_eff, params.r_g_m, params.r_b_m)
    D = np.diag(params.D_lin + params.D_quad * np.abs(nu_r))
    w = np.concatenate([R.T @ params.wrench_earth[:3], R.T @ params.wrench_earth[3:]])
    # ν̇_c = [−ω × ν_c1; 0] for a current constant in the earth frame (d/dt Rᵀ = −S(ω) Rᵀ)
    nu_c_dot = np.concatenate([-np.cross(nu[3:], nu_c[:3]), np.zeros(3)])
    rhs = (
        u
        + w
        - coriolis(M_RB, nu) @ nu
        - coriolis(np.diag(params.M_A), nu_r) @ nu_r
        - D @ nu_r
        - g
        + params.M_A * nu_c_dot
    )
    return np.concatenate([J(eta) @ nu, np.linalg.solve(params.M, rhs)])


def _make_derivative(p: PlantParams) -> _Derivative:
    """Eq. (1) in plain floats: f(x, τ_c, Δτ, E) → ẋ with τ = τ_c + Δτ·E, constants bound once.

    τ_c + Δτ·E is the thrusters' wrench T f during the exact lag (E = e^(−s/T)).

    Every term is the same as in :func:`state_derivative` (tested to agree), written out
    element by element because numpy on 6-vectors is slower than Python floats.
    """
    m = p.mass_kg
    xg, yg, zg = (float(v) for v in p.r_g_m)
    xb, yb, zb = (float(v) for v in p.r_b_m)
    Ix, Iy, Iz = (float(v) for v in p.inertia_kg_m2)
    Xa, Ya, Za, Ka, Ma, Na = (float(v) for v in p.M_A)
    dl0, dl1, dl2, dl3, dl4, dl5 = (float(v) for v in p.D_lin)
    dq0, dq1, dq2, dq3, dq4, dq5 = (float(v) for v in p.D_quad)
    W, B, band = p.W_n, p.B_n, p.surface_band_m
    vcx, vcy, vcz = (float(v) for v in p.current_m_s)
    has_current = vcx != 0.0 or vcy != 0.0 or vcz != 0.0
    Fx, Fy, Fz, Tx, Ty, Tz = (float(v) for v in p.wrench_earth)
    has_wrench = any(v != 0.0 for v in p.wrench_earth)
    Mi = np.linalg.inv(p.M)
    (
        (a00, a01, a02, a03, a04, a05),
        (a10, a11, a12, a13, a14, a15),
        (a20, a21, a22, a23, a24, a25),
        (a30, a31, a32, a33, a34, a35),
        (a40, a41, a42, a43, a44, a45),
        (a50, a51, a52, a53, a54, a55),
    ) = Mi.tolist()
    # g(η) constants of the submerged vehicle (B_eff = B): W − B and the moment arms r_g W − r_b B
    d_sub = W - B
    Wx_sub, Wy_sub, Wz_sub = xg * W - xb * B, yg * W - yb * B, zg * W - zb * B
    cos, sin = math.cos, math.sin

    def f(x: list[float], tau_c: list[float], dtau: list[float], E: float) -> list[float]:
        _, _, z, phi, th, psi, u, v, w, pr, q, r = x
        tc0, tc1, tc2, tc3, tc4, tc5 = tau_c
        dt0, dt1, dt2, dt3, dt4, dt5 = dtau
        cphi, sphi = cos(phi), sin(phi)
        cth, sth = cos(th), sin(th)
        cpsi, spsi = cos(psi), sin(psi)
        ccp, ccs = cth * cphi, cth * sphi
        # R_b^n (Fossen eq. 2.18)
        R11, R12, R13 = cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth
        R21, R22, R23 = spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi
        R31, R32, R33 = -sth, ccs, ccp
        # T_Θ of Fossen eq. (2.29): φ̇ = p + t1 sin θ, θ̇ = q cos φ − r sin φ, ψ̇ = t1
        t1 = (sphi * q + cphi * r) / cth
        # ν_r = ν − [Rᵀ v_c; 0]
        if has_current:
            ncx = R11 * vcx + R21 * vcy + R31 * vcz
            ncy = R12 * vcx + R22 * vcy + R32 * vcz
            ncz = R13 * vcx + R23 * vcy + R33 * vcz
            ur, vr, wr = u - ncx, v - ncy, w - ncz
            # M_A ν̇_c with ν̇_c = −ω × ν_c
            mcx = Xa * (r * ncy - q * ncz)
            mcy = Ya * (pr * ncz - r * ncx)
            mcz = Za * (q * ncx - pr * ncy)
        else:
            ur, vr, wr = u, v, w
            mcx = mcy = mcz = 0.0
        # C_RB(ν) ν: a = m(ν₁ + ν₂ × r_g), b = m r_g × ν₁ + I_b ν₂ (Fossen eq. 3.44/3.46)
        ax = m * (u + q * zg - r * yg)
        ay = m * (v + r * xg - pr * zg)
        az = m * (w + pr * yg - q * xg)
        bx = m * (yg * w - zg * v) + Ix * pr
        by = m * (zg * u - xg * w) + Iy * q
        bz = m * (xg * v - yg * u) + Iz * r
        # C_A(ν_r) ν_r with M_A diagonal (Fossen eq. 6.43): a_A = M_A₁ ν_r₁, b_A = M_A₂ ν₂
        aAx, aAy, aAz = Xa * ur, Ya * vr, Za * wr
        Ax, Ay, Az = ax + aAx, ay + aAy, az + aAz  # a + a_A
        Bx, By, Bz = bx + Ka * pr, by + Ma * q, bz + Na * r  # b + b_A
        cx = q * Az - r * Ay
        cy = r * Ax - pr * Az
        cz = pr * Ay - q * Ax
        ck = v * az - w * ay + vr * aAz - wr * aAy + q * Bz - r * By
        cm = w * ax - u * az + wr * aAx - ur * aAz + r * Bx - pr * Bz
        cn = u * ay - v * ax + ur * aAy - vr * aAx + pr * By - q * Bx
        # g(η), Fossen eq. (4.6), with the surface model on B
        if z >= 0.0:
            d, Wx, Wy, Wz = d_sub, Wx_sub, Wy_sub, Wz_sub
        else:
            Be = B * min(max(1.0 + z / band, 0.0), 1.0)
            d = W - Be
            Wx, Wy, Wz = xg * W - xb * Be, yg * W - yb * Be, zg * W - zb * Be
        gx, gy, gz = d * sth, -d * ccs, -d * ccp
        gk = -Wy * ccp + Wz * ccs
        gm = Wz * sth + Wx * ccp
        gn = -Wx * ccs - Wy * sth
        # right-hand side τ + w − Cν − D ν_r − g
        r0 = tc0 + dt0 * E - cx - (dl0 + dq0 * abs(ur)) * ur - gx + mcx
        r1 = tc1 + dt1 * E - cy - (dl1 + dq1 * abs(vr)) * vr - gy + mcy
        r2 = tc2 + dt2 * E - cz - (dl2 + dq2 * abs(wr)) * wr - gz + mcz
        r3 = tc3 + dt3 * E - ck - (dl3 + dq3 * abs(pr)) * pr - gk
        r4 = tc4 + dt4 * E - cm - (dl4 + dq4 * abs(q)) * q - gm
        r5 = tc5 + dt5 * E - cn - (dl5 + dq5 * abs(r)) * r - gn
        if has_wrench:
            # earth-frame force and torque into the body frame: Rᵀ F, Rᵀ T
            r0 += R11 * Fx + R21 * Fy + R31 * Fz
            r1 += R12 * Fx + R22 * Fy + R32 * Fz
            r2 += R13 * Fx + R23 * Fy + R33 * Fz
            r3 += R11 * Tx + R21 * Ty + R31 * Tz
            r4 += R12 * Tx + R22 * Ty + R32 * Tz
            r5 += R13 * Tx + R23 * Ty + R33 * Tz
        # ẋ = [J(η) ν; M⁻¹ (τ + w − C ν − D ν_r − g + M_A ν̇_c)]
        return [
            R11 * u + R12 * v + R13 * w,
            R21 * u + R22 * v + R23 * w,
            R31 * u + R32 * v + R33 * w,
            pr + t1 * sth,
            cphi * q - sphi * r,
            t1,
            a00 * r0 + a01 * r1 + a02 * r2 + a03 * r3 + a04 * r4 + a05 * r5,
            a10 * r0 + a11 * r1 + a12 * r2 + a13 * r3 + a14 * r4 + a15 * r5,
            a20 * r0 + a21 * r1 + a22 * r2 + a23 * r3 + a24 * r4 + a25 * r5,
            a30 * r0 + a31 * r1 + a32 * r2 + a33 * r3 + a34 * r4 + a35 * r5,
            a40 * r0 + a41 * r1 + a42 * r2 + a43 * r3 + a44 * r4 + a45 * r5,
            a50 * r0 + a51 * r1 + a52 * r2 + a53 * r3 + a54 * r4 + a55 * r5,
        ]

    return f


def _vector(name: str, values: Sequence[float], n: int, *, non_negative: bool = False) -> np.ndarray:
    a = np.asarray(values, dtype=float).reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)) or (non_negative and np.any(a < 0.0)):
        kind = "non-negative finite" if non_negative else "finite"
        raise ValueError(f"{name}: expected {n} {kind} numbers, got {values!r}")
    return a


class Plant:
    """The vehicle: eq. (1) integrated with fixed-step RK4, PWM in, state out."""

    def __init__(
        self, cfg: PlantConfig, eta0: Sequence[float] | None = None, nu0: Sequence[float] | None = None
    ) -> None:
        self.cfg = cfg
        thr = cfg.thrusters
        self.curve = ThrustCurve(thr.curve, thr.pwm)
        self.T = thr.effectiveness_matrix()
        self.n_thrusters = thr.count
        # ε of each thruster: the plant delivers T diag(ε) f_curve; the allocator assumes ε = 1
        self.efficiency = np.array([t.efficiency for t in thr.layout], dtype=float)
        if not np.all(np.isfinite(self.efficiency) & (self.efficiency > 0.0)):
            raise ValueError(f"thruster efficiency: expected finite numbers > 0, got {self.efficiency}")
        self.neutral_us = thr.pwm.neutral_us
        self.time_constant_s = thr.time_constant_s
        self.h_s = 1.0 / cfg.integrator_rate_hz
        self._params = plant_params(cfg)
        self._deriv = _make_derivative(self._params)
        eta = np.zeros(6) if eta0 is None else _vector("eta0", eta0, 6)
        nu = np.zeros(6) if nu0 is None else _vector("nu0", nu0, 6)
        self._x: list[float] = [*eta.tolist(), *nu.tolist()]
        self._f = np.zeros(self.n_thrusters)
        self.state = PlantState(eta=eta.copy(), nu=nu.copy(), thrust_n=self._f.copy())
        self.nu_dot = np.array(self._deriv(self._x, _ZERO6, _ZERO6, 0.0)[6:])

    @property
    def params(self) -> PlantParams:
        """The parameters in force (with the current wrench, buoyancy and damping)."""
        return self._params

    def _rebuild(self, **changes: object) -> None:
        fields = {k: getattr(self._params, k) for k in PlantParams.__dataclass_fields__}
        fields.update(changes)
        self._params = PlantParams(**fields)  # type: ignore[arg-type]
        self._deriv = _make_derivative(self._params)

    def set_wrench(self, force_earth_n: Sequence[float], torque_earth_nm: Sequence[float]) -> None:
        """w(t): force along the NED axes and torque about them, at CO (held until changed)."""
        wrench = np.concatenate(
            [_vector("force_earth_n", force_earth_n, 3), _vector("torque_earth_nm", torque_earth_nm, 3)]
        )
        self._rebuild(wrench_earth=wrench)

    def set_buoyancy(self, buoyancy_n: float) -> None:
        """Replace B (N), e.g. the paper's S2 scenario (floatability raised)."""
        B = float(buoyancy_n)
        if not (math.isfinite(B) and B >= 0.0):
            raise ValueError(f"buoyancy_n: expected a finite number >= 0, got {buoyancy_n!r}")
        self._rebuild(B_n=B)

    def scale_damping(self, factors: Sequence[float]) -> None:
        """Linear and quadratic damping per DOF = config value × factor (not cumulative)."""
        k = _vector("damping factors", factors, 6, non_negative=True)
        self._rebuild(
            D_lin=np.asarray(self.cfg.linear_damping, dtype=float) * k,
            D_quad=np.asarray(self.cfg.quadratic_damping, dtype=float) * k,
        )

    def _commanded_thrust(self, pwm_us: np.ndarray | Sequence[float] | None) -> np.ndarray:
        """Thrust each PWM asks for, times the thruster's efficiency (what it can deliver);
        NaN, missing outputs (short or None) → neutral."""
        n, neutral = self.n_thrusters, self.neutral_us
        given = [] if pwm_us is None else np.asarray(pwm_us, dtype=float).reshape(-1)[:n].tolist()
        pwm = [p if math.isfinite(p) else neutral for p in given] + [neutral] * (n - len(given))
        return self.curve.thrust_n(pwm) * self.efficiency

    def step(self, pwm_us: np.ndarray | Sequence[float] | None, duration_s: float) -> None:
        """Integrate eq. (1) over ``duration_s`` with the PWM held constant.

        Fixed RK4 sub-steps of 1/integrator_rate_hz; if the duration is not a multiple, the
        last sub-step is shorter. The thrust lag f → f_c is exact: f(s) = f_c + (f₀ − f_c) e^(−s/T).
        """
        D = float(duration_s)
        if not (math.isfinite(D) and D >= 0.0):
            raise ValueError(f"duration_s: expected a finite number >= 0, got {duration_s!r}")
        if D == 0.0:
            return
        f_c = self._commanded_thrust(pwm_us)
        tau_c = (self.T @ f_c).tolist()
        dtau = (self.T @ (self._f - f_c)).tolist()
        Tc = self.time_constant_s
        h = self.h_s
        n = max(1, math.ceil(D / h - 1e-6))
        deriv = self._deriv
        x = self._x
        E0 = 1.0  # e^(−s/T) at the start of the sub-step
        for i in range(n):
            hh = h if i < n - 1 else D - (n - 1) * h
            if Tc > 0.0:
                Em = E0 * math.exp(-0.5 * hh / Tc)
                E1 = E0 * math.exp(-hh / Tc)
            else:
                Em = E1 = 0.0
            # classical RK4
            h2 = 0.5 * hh
            k1 = deriv(x, tau_c, dtau, E0)
            k2 = deriv([a + h2 * b for a, b in zip(x, k1, strict=True)], tau_c, dtau, Em)
            k3 = deriv([a + h2 * b for a, b in zip(x, k2, strict=True)], tau_c, dtau, Em)
            k4 = deriv([a + hh * b for a, b in zip(x, k3, strict=True)], tau_c, dtau, E1)
            s = hh / 6.0
            x = [
                a + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4, strict=True)
            ]
            E0 = E1
        if not all(-NU_DIVERGED < v < NU_DIVERGED for v in x[6:]) or not math.isfinite(sum(x[:6])):
            finite = [abs(v) for v in x if math.isfinite(v)]
            what = f"|x| reached {max(finite):.3g}" if len(finite) == len(x) else "the state is not finite"
            raise PlantDiverged(
                f"the plant's integration diverged ({what}): "
                f"RK4 at plant.integrator_rate_hz = {1.0 / self.h_s:g} Hz is unstable for this plant, "
                "or a plant value (mass_kg, inertia_kg_m2, added_mass, *_damping, r_g_m, current_m_s) "
                "is far from a real vehicle's"
            )
        # keep roll and yaw in [−π, π) (pitch stays away from ±90° on a stable ROV)
        x[3] = wrap_pi(x[3])
        x[5] = wrap_pi(x[5])
        self._x = x
        E_D = math.exp(-D / Tc) if Tc > 0.0 else 0.0
        self._f = f_c + (self._f - f_c) * E_D
        # ν̇ at the end, with τ = T f(D) = τ_c + Δτ e^(−D/T)
        self.nu_dot = np.array(deriv(x, tau_c, dtau, E_D)[6:])
        self.state = PlantState(eta=np.array(x[:6]), nu=np.array(x[6:]), thrust_n=self._f.copy())
