"""Allocation on the Leonard layout: exact round trip when feasible, direction kept when not."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.allocation import Allocator
from autopilot.config import load_vehicle

_V = load_vehicle("leonard")
T = _V.thrusters.effectiveness_matrix()
F_MAX = np.full(T.shape[1], _V.thrusters.curve.max_forward_n)
F_MIN = np.full(T.shape[1], -_V.thrusters.curve.max_reverse_n)
ALLOC = Allocator(T, F_MIN, F_MAX)

# A box of τ that is feasible everywhere: Σ_j |T⁺_ij| b_j ≤ min(f_max, |f_min|) for every thruster.
_W = np.array([1.0, 1.0, 1.0, 0.2, 0.2, 0.2])
_BOX = _W * float(np.min(np.minimum(F_MAX, -F_MIN) / (np.abs(ALLOC.T_pinv) @ _W)))

unit = st.floats(-1.0, 1.0, allow_nan=False)
vec6 = st.lists(unit, min_size=6, max_size=6)


@settings(max_examples=200, deadline=None)
@given(u=vec6)
def test_feasible_round_trip(u: list[float]) -> None:
    tau = np.array(u) * _BOX
    r = ALLOC.allocate(tau)
    np.testing.assert_allclose(T @ r.f_n, tau, atol=1e-9)
    np.testing.assert_allclose(r.tau_achieved, tau, atol=1e-9)
    assert r.scale == 1.0
    assert not r.saturated.any()
    assert np.all(r.f_n <= F_MAX) and np.all(r.f_n >= F_MIN)


@settings(max_examples=200, deadline=None)
@given(u=vec6, k=st.floats(1.0, 1e4))
def test_saturated_keeps_direction_and_limits(u: list[float], k: float) -> None:
    d = np.array(u)
    if np.linalg.norm(d) < 1e-3:
        return
    tau = d * _BOX * 6.0 * k  # well outside the feasible box
    r = ALLOC.allocate(tau)
    assert np.all(np.isfinite(r.f_n))
    assert np.all(r.f_n <= F_MAX + 1e-12) and np.all(r.f_n >= F_MIN - 1e-12)
    # each decoupled block keeps the direction of its own part of τ
    for axes, _ in ALLOC.blocks:
        ax = list(axes)
        want, got = tau[ax], r.tau_achieved[ax]
        if np.linalg.norm(want) < 1e-9:
            assert np.allclose(got, 0.0, atol=1e-9)
            continue
        cos = float(got @ want / (np.linalg.norm(got) * np.linalg.norm(want)))
        assert cos == pytest.approx(1.0, abs=1e-9)
        block_scale = np.linalg.norm(got) / np.linalg.norm(want)
        assert block_scale <= 1.0 + 1e-9 and block_scale >= r.scale - 1e-9
    if r.scale < 1.0:
        # the largest feasible scale: some thruster sits on its limit
        on_limit = np.isclose(r.f_n, F_MAX, atol=1e-9) | np.isclose(r.f_n, F_MIN, atol=1e-9)
        assert on_limit.any()
        assert not r.saturated[tau == 0.0].any()  # nothing asked, nothing missing


def test_blocks_are_independent() -> None:
    # Leonard: horizontal thrusters serve x and yaw, the lateral one y, the vertical ones z, roll, pitch
    assert sorted(ALLOC.blocks) == [((0, 5), (0, 1)), ((1,), (5,)), ((2, 3, 4), (2, 3, 4))]
    tau = np.array([0.0, 0.0, 20.0, 0.0, 0.0, 500.0])  # a huge yaw demand and a modest depth demand
    r = ALLOC.allocate(tau)
    assert r.tau_achieved[2] == pytest.approx(20.0)  # depth is delivered in full
    assert r.saturated[5] and not r.saturated[2]


def test_coupled_layout_is_one_block() -> None:
    v = load_vehicle("bluerov2_heavy")
    a = Allocator(v.thrusters.effectiveness_matrix(), -30.0, 40.0)
    assert len(a.blocks) == 1


def test_asymmetric_limits_by_hand() -> None:
    # pure heave: the three vertical thrusters share it equally (direction −z, so τ_z = −Σ f)
    up = ALLOC.allocate(np.array([0.0, 0.0, -100.0, 0.0, 0.0, 0.0]))
    assert up.scale == pytest.approx(F_MAX[0] / (100.0 / 3))  # forward side pushes up
    down = ALLOC.allocate(np.array([0.0, 0.0, 100.0, 0.0, 0.0, 0.0]))
    assert down.scale == pytest.approx(-F_MIN[0] / (100.0 / 3))  # weaker reverse side
    assert down.tau_achieved[2] == pytest.approx(3 * _V.thrusters.curve.max_reverse_n)
    assert list(down.saturated) == [False, False, True, False, False, False]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_tau_gives_neutral(bad: float) -> None:
    tau = np.array([1.0, 0.0, bad, 0.0, 0.0, 0.0])
    r = ALLOC.allocate(tau)
    assert np.array_equal(r.f_n, np.zeros(6))
    assert np.array_equal(r.tau_achieved, np.zeros(6))
    assert r.saturated.all()
    assert r.scale == 0.0


def test_rank_deficient_rejected() -> None:
    with pytest.raises(ValueError, match="rank 5"):
        Allocator(T[:, :5], F_MIN[:5], F_MAX[:5])
    dup = T.copy()
    dup[:, 5] = dup[:, 0]  # lateral thruster replaced by a second surge one: no sway
    with pytest.raises(ValueError, match="rank 5"):
        Allocator(dup, F_MIN, F_MAX)


def test_bad_shapes_and_limits_rejected() -> None:
    with pytest.raises(ValueError, match="6×N"):
        Allocator(T[:5], F_MIN, F_MAX)
    with pytest.raises(ValueError, match="f_min < 0 < f_max"):
        Allocator(T, -F_MIN, F_MAX)
    with pytest.raises(ValueError, match="shape"):
        ALLOC.allocate(np.zeros(5))


def test_more_thrusters_than_dof() -> None:
    # 8 thrusters (over-actuated): T⁺ is the minimum-norm right inverse
    rng = np.random.default_rng(1)
    T8 = rng.normal(size=(6, 8))
    a = Allocator(T8, np.full(8, -5.0), np.full(8, 10.0))
    tau = rng.normal(size=6) * 0.1
    r = a.allocate(tau)
    np.testing.assert_allclose(r.tau_achieved, tau, atol=1e-12)
    np.testing.assert_allclose(r.f_n, np.linalg.pinv(T8) @ tau, atol=1e-12)


# ------------------------------------------------------------------ axis priority


def _leonard_allocator(priority: tuple[int, ...] | None) -> Allocator:
    thr = load_vehicle("leonard").thrusters
    curve = thr.curve
    n = thr.count
    return Allocator(
        thr.effectiveness_matrix(),
        np.full(n, -curve.max_reverse_n),
        np.full(n, curve.max_forward_n),
        priority=priority,
    )


def test_a_pitch_demand_cannot_take_depth_authority_when_pitch_comes_last() -> None:
    """Finding: a pitch moment cancelling a shifted CG shares the vertical thrusters with depth."""
    tau = np.array([0.0, 0.0, 40.0, 0.0, 8.0, 0.0])  # 40 N down and 8 N·m of pitch: not both
    uniform = _leonard_allocator(None).allocate(tau)
    ordered = _leonard_allocator((0, 0, 0, 1, 1, 0)).allocate(tau)
    assert uniform.tau_achieved[2] < 30.0 and uniform.saturated[2]  # scaled with pitch
    assert ordered.tau_achieved[2] == pytest.approx(40.0) and not ordered.saturated[2]
    assert 0.0 < ordered.tau_achieved[4] < 8.0 and ordered.saturated[4]  # pitch gets what is left
    lo, hi = -16.6, 21.6
    assert np.all(ordered.f_n >= lo - 1e-9) and np.all(ordered.f_n <= hi + 1e-9)


def test_priority_changes_nothing_while_everything_fits() -> None:
    tau = np.array([5.0, 1.0, 10.0, 0.5, -1.0, 2.0])
    a = _leonard_allocator(None).allocate(tau)
    b = _leonard_allocator((0, 0, 0, 1, 1, 0)).allocate(tau)
    assert np.allclose(a.f_n, b.f_n) and not b.saturated.any() and b.scale == 1.0


def test_a_high_priority_demand_beyond_authority_is_scaled_and_the_low_level_gets_nothing() -> None:
    tau = np.array([0.0, 0.0, 80.0, 0.0, 3.0, 0.0])  # more depth than the thrusters give
    r = _leonard_allocator((0, 0, 0, 1, 1, 0)).allocate(tau)
    assert r.tau_achieved[2] == pytest.approx(49.8, abs=0.1) and r.saturated[2]
    assert abs(r.tau_achieved[4]) < 1e-6 and r.saturated[4]


def test_priority_must_be_one_level_per_axis() -> None:
    thr = load_vehicle("leonard").thrusters
    with pytest.raises(ValueError, match="priority"):
        Allocator(thr.effectiveness_matrix(), np.full(6, -16.6), np.full(6, 21.6), priority=(0, 1))
