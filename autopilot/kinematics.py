"""Kinematics and restoring forces in Fossen's notation (Handbook of Marine Craft Hydrodynamics, 2011).

η = [x y z φ θ ψ]ᵀ (earth, NED), ν = [u v w p q r]ᵀ (body). Paper eq. (1): η̇ = J(η) ν.
"""

from __future__ import annotations

import math

import numpy as np

MIN_COS_THETA = 1e-3
"""|cos θ| floor where T_Θ(Θ) (Fossen eq. 2.29) is used on a live estimate: T_Θ has 1/cos θ
and tan θ, singular at θ = ±90° (gimbal lock of the zyx Euler angles), so clamping keeps the
result finite and bounded (by 1000× the input) instead of 10¹⁶× at θ = ±π/2 in floating point.
Exact for |θ| ≤ 89.94°; the SITL plant's ``J`` is left exact (the truth is never clamped)."""


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped to [−π, π): the short way round."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def euler_from_quaternion(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """(φ, θ, ψ) of the unit quaternion q = [w x y z] (MAVLink's order), zyx as :func:`rotation_nb`
    (Fossen eq. 2.69); q is normalised first, θ clamped at ±π/2. Raises ValueError for a q that
    is not finite or has zero norm."""
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(n) and n > 1e-9):
        raise ValueError(f"quaternion {q!r}: not a rotation")
    w, x, y, z = w / n, x / n, y / n, z / n
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def rotation_nb(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_b^n(Θ): body → NED rotation, zyx convention (Fossen eq. 2.18)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ]
    )


def attitude_transform(phi: float, theta: float) -> np.ndarray:
    """T_Θ(Θ): body rates → Euler-angle rates (Fossen eq. 2.29); singular at θ = ±90°."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    return np.array(
        [
            [1.0, sphi * tth, cphi * tth],
            [0.0, cphi, -sphi],
            [0.0, sphi / cth, cphi / cth],
        ]
    )


def attitude_transform_inv(phi: float, theta: float) -> np.ndarray:
    """T_Θ⁻¹(Θ): Euler-angle rates → body rates (Fossen eq. 2.28)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    return np.array(
        [
            [1.0, 0.0, -sth],
            [0.0, cphi, cth * sphi],
            [0.0, -sphi, cth * cphi],
        ]
    )


def J(eta: np.ndarray) -> np.ndarray:
    """J(η) = diag(R_b^n(Θ), T_Θ(Θ)) of eq. (1), 6×6."""
    phi, theta, psi = float(eta[3]), float(eta[4]), float(eta[5])
    out = np.zeros((6, 6))
    out[:3, :3] = rotation_nb(phi, theta, psi)
    out[3:, 3:] = attitude_transform(phi, theta)
    return out


def J_inv(eta: np.ndarray) -> np.ndarray:
    """J⁻¹(η) = diag(R_b^nᵀ, T_Θ⁻¹), 6×6."""
    phi, theta, psi = float(eta[3]), float(eta[4]), float(eta[5])
    out = np.zeros((6, 6))
    out[:3, :3] = rotation_nb(phi, theta, psi).T
    out[3:, 3:] = attitude_transform_inv(phi, theta)
    return out


def restoring_forces(
    eta: np.ndarray,
    W_n: float,
    B_n: float,
    r_g_m: np.ndarray | tuple[float, float, float],
    r_b_m: np.ndarray | tuple[float, float, float],
) -> np.ndarray:
    """g(η): restoring forces and moments of weight W and buoyancy B (Fossen eq. 4.6).

    Appears on the left of eq. (2), M ν̇ + C ν + D ν + g(η) = τ: a positively buoyant vehicle
    (B > W) has g_z = B − W > 0 when level, so ẇ < 0 and it rises (towards −z).
    """
    phi, theta = float(eta[3]), float(eta[4])
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    xg, yg, zg = (float(v) for v in r_g_m)
    xb, yb, zb = (float(v) for v in r_b_m)
    d = W_n - B_n
    return np.array(
        [
            d * sth,
            -d * cth * sphi,
            -d * cth * cphi,
            -(yg * W_n - yb * B_n) * cth * cphi + (zg * W_n - zb * B_n) * cth * sphi,
            (zg * W_n - zb * B_n) * sth + (xg * W_n - xb * B_n) * cth * cphi,
            -(xg * W_n - xb * B_n) * cth * sphi - (yg * W_n - yb * B_n) * sth,
        ]
    )


def rest_attitude(
    W_n: float,
    B_n: float,
    r_g_m: np.ndarray | tuple[float, float, float],
    r_b_m: np.ndarray | tuple[float, float, float],
) -> tuple[float, float] | None:
    """(φ, θ) at which the restoring moments of :func:`restoring_forces` vanish with the vehicle
    upright, or None when it has no upright rest (its weighted CG at or above its buoyancy's).

    The moments are (W r_g − B r_b) × Rᵀe₃, zero when the body's down direction
    Rᵀe₃ = (−sin θ, cos θ sin φ, cos θ cos φ) is parallel to a = W r_g − B r_b, and stable when
    it points along a: θ = −asin(a_x / |a|), φ = atan2(a_y, a_z), with a_z > 0. A payload
    forward (x_g > 0) rests nose down (θ < 0), one to starboard rests rolled to starboard (φ > 0).
    """
    a = [W_n * float(g) - B_n * float(b) for g, b in zip(r_g_m, r_b_m, strict=True)]
    norm = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if not (math.isfinite(norm) and a[2] > 0.0):
        return None
    return math.atan2(a[1], a[2]) + 0.0, -math.asin(a[0] / norm) + 0.0  # + 0.0: no −0.0 for level


def J_transpose_apply(eta: np.ndarray, tau_eta: np.ndarray) -> list[float]:
    """Jᵀ(η) τ(η) in plain floats: the body-frame command of paper eq. (15), τ = Jᵀ(η) τ(η).

    Jᵀ = diag(R_b^nᵀ, T_Θᵀ); written out because it runs every control step and a 6×6 numpy
    product costs more than the arithmetic. T_Θ's 1/cos θ and tan θ use cos θ clamped to
    ``MIN_COS_THETA`` in magnitude (sign kept), as the estimator's η̇ does: near θ = ±90° the
    roll and yaw rows of τ(η) would otherwise reach the body frame multiplied by up to 10¹⁶
    (or as inf/NaN), and the allocator cannot scale a non-finite wrench into anything useful.
    Equal to ``J(eta).T @ tau_eta`` wherever |cos θ| ≥ ``MIN_COS_THETA``.
    """
    phi, theta, psi = float(eta[3]), float(eta[4]), float(eta[5])
    X, Y, Z, K, M, N = (float(v) for v in tau_eta)
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    # R_b^nᵀ [X Y Z] (columns of R become rows)
    u = cpsi * cth * X + spsi * cth * Y - sth * Z
    v = (-spsi * cphi + cpsi * sth * sphi) * X + (cpsi * cphi + sphi * sth * spsi) * Y + cth * sphi * Z
    w = (spsi * sphi + cpsi * cphi * sth) * X + (-cpsi * sphi + sth * spsi * cphi) * Y + cth * cphi * Z
    # T_Θᵀ [K M N]; T_Θ = [[1, sφ tθ, cφ tθ], [0, cφ, −sφ], [0, sφ/cθ, cφ/cθ]], cθ kept off zero
    cth_t = math.copysign(max(abs(cth), MIN_COS_THETA), cth)
    tth = sth / cth_t
    p = K
    q = sphi * tth * K + cphi * M + sphi / cth_t * N
    r = cphi * tth * K - sphi * M + cphi / cth_t * N
    return [u, v, w, p, q, r]
