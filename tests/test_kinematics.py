"""Kinematics (paper eq. 1, Fossen ch. 2) and restoring forces g(η) (Fossen eq. 4.6)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.kinematics import (
    J,
    J_inv,
    attitude_transform,
    attitude_transform_inv,
    euler_from_quaternion,
    rest_attitude,
    restoring_forces,
    rotation_nb,
    wrap_pi,
)

# keep clear of the Euler singularity at θ = ±90°
attitudes = st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.4, 1.4), st.floats(-math.pi, math.pi))


@settings(max_examples=100, deadline=None)
@given(att=attitudes, pos=st.tuples(*[st.floats(-100, 100)] * 3))
def test_J_times_J_inv_is_identity(att: tuple[float, float, float], pos: tuple[float, float, float]) -> None:
    eta = np.array([*pos, *att])
    np.testing.assert_allclose(J(eta) @ J_inv(eta), np.eye(6), atol=1e-9)
    np.testing.assert_allclose(J_inv(eta) @ J(eta), np.eye(6), atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(att=attitudes)
def test_rotation_is_proper_orthonormal(att: tuple[float, float, float]) -> None:
    R = rotation_nb(*att)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(att=attitudes)
def test_attitude_transform_inverse(att: tuple[float, float, float]) -> None:
    phi, theta, _ = att
    np.testing.assert_allclose(
        attitude_transform(phi, theta) @ attitude_transform_inv(phi, theta), np.eye(3), atol=1e-9
    )


def test_rotation_conventions() -> None:
    # yaw 90°: surge (body x) moves the vehicle east (NED y)
    eta = np.array([0, 0, 0, 0, 0, math.pi / 2])
    np.testing.assert_allclose(J(eta) @ np.array([1.0, 0, 0, 0, 0, 0]), [0, 1, 0, 0, 0, 0], atol=1e-12)
    # level: body yaw rate r is the yaw rate ψ̇
    np.testing.assert_allclose(J(np.zeros(6)) @ np.array([0, 0, 0, 0, 0, 0.3]), [0, 0, 0, 0, 0, 0.3])


def test_wrap_pi() -> None:
    assert wrap_pi(0.0) == 0.0
    assert wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_pi(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    assert wrap_pi(math.pi) == pytest.approx(-math.pi)  # [−π, π)
    for a in np.linspace(-20, 20, 101):
        w = wrap_pi(float(a))
        assert -math.pi <= w < math.pi
        assert math.cos(w) == pytest.approx(math.cos(a))


W_N, B_N = 28.0 * 9.81, 283.68
R_G, R_B = (0.0, 0.0, 0.05), (0.0, 0.0, 0.0)  # CG 5 cm below CB (z down)


def test_level_positive_buoyancy() -> None:
    g = restoring_forces(np.zeros(6), W_N, B_N, R_G, R_B)
    assert g[2] == pytest.approx(B_N - W_N)
    assert g[2] > 0  # on the left of eq. 2: ẇ < 0, the vehicle rises
    np.testing.assert_allclose(g[[0, 1, 3, 4, 5]], 0.0, atol=1e-12)


@pytest.mark.parametrize("angle", [0.1, 0.5, -0.3])
def test_roll_and_pitch_restoring_moments(angle: float) -> None:
    # CG below CB: the moment in g opposes the tilt, so (M ν̇ = −g) rights the vehicle
    g_roll = restoring_forces(np.array([0, 0, 0, angle, 0, 0]), W_N, B_N, R_G, R_B)
    assert math.copysign(1.0, g_roll[3]) == math.copysign(1.0, angle)
    assert g_roll[3] == pytest.approx(0.05 * W_N * math.sin(angle))
    g_pitch = restoring_forces(np.array([0, 0, 0, 0, angle, 0]), W_N, B_N, R_G, R_B)
    assert math.copysign(1.0, g_pitch[4]) == math.copysign(1.0, angle)
    # CG above CB would capsize: the sign flips
    g_up = restoring_forces(np.array([0, 0, 0, angle, 0, 0]), W_N, B_N, (0.0, 0.0, -0.05), R_B)
    assert math.copysign(1.0, g_up[3]) == -math.copysign(1.0, angle)


@settings(max_examples=50, deadline=None)
@given(att=attitudes)
def test_net_hydrostatic_force_is_vertical(att: tuple[float, float, float]) -> None:
    eta = np.array([0.0, 0.0, 0.0, *att])
    g = restoring_forces(eta, W_N, B_N, R_G, R_B)
    # −g is the hydrostatic force on the body; in NED it is (W − B) along +z at any attitude
    np.testing.assert_allclose(rotation_nb(*att) @ -g[:3], [0.0, 0.0, W_N - B_N], atol=1e-9)


def test_j_transpose_apply_equals_the_matrix_product() -> None:
    from autopilot.kinematics import J_transpose_apply

    rng = np.random.default_rng(11)
    for _ in range(500):
        eta = rng.uniform(-1.2, 1.2, 6)
        tau = rng.normal(size=6) * 50
        np.testing.assert_allclose(J_transpose_apply(eta, tau), J(eta).T @ tau, rtol=1e-12, atol=1e-9)


NEAR_90 = [math.pi / 2, -math.pi / 2, math.pi / 2 - 1e-12, -(math.pi / 2 - 1e-12), math.pi / 2 + 1e-12]


@pytest.mark.parametrize("theta", NEAR_90)
def test_j_transpose_apply_is_finite_and_bounded_at_the_euler_singularity(theta: float) -> None:
    """θ = ±90° (cos θ = 6e-17 in floats) and 1e-12 off it: the rows stay finite and bounded."""
    from autopilot.kinematics import MIN_COS_THETA, J_transpose_apply

    rng = np.random.default_rng(12)
    for _ in range(50):
        phi, psi = rng.uniform(-math.pi, math.pi, 2)
        tau = rng.normal(size=6) * 50
        out = np.array(J_transpose_apply(np.array([0.0, 0.0, 1.0, phi, theta, psi]), tau))
        assert np.all(np.isfinite(out))
        K, M, N = np.abs(tau[3:])
        bound = (K + N) / MIN_COS_THETA + M  # |tan θ|, 1/|cos θ| ≤ 1 / MIN_COS_THETA
        assert abs(out[3]) == K and abs(out[4]) <= bound and abs(out[5]) <= bound
        # the translational rows are a rotation: nothing to clamp, the norm is kept
        assert np.linalg.norm(out[:3]) == pytest.approx(np.linalg.norm(tau[:3]), rel=1e-12)
    huge = np.array([0.0, 0.0, 0.0, 1e300, 1e300, 1e300])
    assert np.all(np.isfinite(J_transpose_apply(np.array([0.0, 0.0, 0.0, 0.3, theta, 0.2]), huge)))


def test_j_transpose_apply_equals_the_matrix_product_up_to_the_clamp() -> None:
    """Where |cos θ| ≥ MIN_COS_THETA (|θ| ≤ 89.94°) the clamp changes nothing."""
    from autopilot.kinematics import MIN_COS_THETA, J_transpose_apply

    rng = np.random.default_rng(13)
    theta_max = math.acos(MIN_COS_THETA)
    for theta in (math.radians(89.0), math.radians(89.9), theta_max - 1e-9, -math.radians(89.9)):
        for _ in range(50):
            eta = np.array(
                [0.0, 0.0, 0.0, rng.uniform(-math.pi, math.pi), theta, rng.uniform(-math.pi, math.pi)]
            )
            tau = rng.normal(size=6) * 50
            expected = J(eta).T @ tau
            np.testing.assert_allclose(J_transpose_apply(eta, tau), expected, rtol=1e-9, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(
    cg=st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(0.002, 0.08)),
    cb=st.tuples(st.floats(-0.01, 0.01), st.floats(-0.01, 0.01), st.floats(-0.02, 0.0)),
    psi=st.floats(-math.pi, math.pi),
)
def test_the_rest_attitude_zeroes_the_restoring_moments_and_is_stable(
    cg: tuple[float, float, float], cb: tuple[float, float, float], psi: float
) -> None:
    rest = rest_attitude(W_N, B_N, cg, cb)
    assert rest is not None  # CG below the centre of buoyancy: an upright rest exists
    phi, theta = rest
    eta = np.array([0.0, 0.0, 0.0, phi, theta, psi])
    np.testing.assert_allclose(restoring_forces(eta, W_N, B_N, cg, cb)[3:], 0.0, atol=1e-9)
    # stable: tilting away from it in roll or pitch brings a moment back (M ν̇ = −g)
    for axis in (3, 4):
        for step in (-0.05, 0.05):
            tilted = eta.copy()
            tilted[axis] += step
            assert math.copysign(1.0, restoring_forces(tilted, W_N, B_N, cg, cb)[axis]) == math.copysign(
                1.0, step
            )


def test_a_payload_off_centre_rests_the_vehicle_tilted_towards_it() -> None:
    level = rest_attitude(W_N, B_N, R_G, R_B)  # on the vertical: level, and +0.0 (not −0.0)
    assert level == (0.0, 0.0) and all(math.copysign(1.0, a) == 1.0 for a in level)
    phi, theta = rest_attitude(W_N, B_N, (0.03, 0.0, 0.05), R_B)  # nose heavy
    assert phi == 0.0 and theta == pytest.approx(-math.atan2(0.03, 0.05))
    phi, theta = rest_attitude(W_N, B_N, (0.0, 0.03, 0.05), R_B)  # starboard heavy
    assert phi == pytest.approx(math.atan2(0.03, 0.05)) and theta == 0.0
    # CG at or above the centre of buoyancy: no upright rest
    assert rest_attitude(W_N, B_N, (0.01, 0.0, -0.01), R_B) is None
    assert rest_attitude(W_N, W_N, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) is None


@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1), st.floats(0.1, 10.0), st.booleans())
def test_euler_from_quaternion_inverts_the_rotation(phi, theta, psi, scale, negate) -> None:
    # q from the angles by pymavlink (an implementation of its own), at any scale and either sign
    from pymavlink.quaternion import QuaternionBase

    k = -scale if negate else scale
    got = euler_from_quaternion(tuple(k * float(c) for c in QuaternionBase([phi, theta, psi]).q))
    assert np.allclose(rotation_nb(*got), rotation_nb(phi, theta, psi), atol=1e-9)


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (math.inf, 0, 0, 0)])
def test_euler_from_quaternion_refuses_what_is_not_a_rotation(q) -> None:
    with pytest.raises(ValueError, match="not a rotation"):
        euler_from_quaternion(q)
