"""The allocator's plain-float fast path (sparse T⁺ rows, one min/max feasibility test) gives the
same bits as the dense code it replaced, kept here as the reference: f, T f, s and the flags,
zeros' signs included, feasible and saturated, healthy and degraded, with and without priority."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from autopilot.allocation import AllocationResult, Allocator, _sparse_pinv, health_scaled
from autopilot.config import load_vehicle


def reference_allocate(a: Allocator, tau: list[float]) -> AllocationResult:
    """``Allocator.allocate`` as it was before the fast path (every T⁺ row summed in full)."""
    t = np.asarray(tau, dtype=float)
    tl = t.tolist()
    if not all(math.isfinite(x) for x in tl):
        return AllocationResult(np.zeros(a.n), np.zeros(6), 0.0, np.ones(6, dtype=bool))
    high = list(tl)
    for i in a._low:
        high[i] = 0.0
    f = a._pinv(high)
    lo_lim, hi_lim, block_of = a._lo, a._hi, a._block_of_thruster
    scales = [1.0] * len(a.blocks)
    for fi, lo, hi, b in zip(f, lo_lim, hi_lim, block_of, strict=True):
        if fi > hi:
            scales[b] = min(scales[b], hi / fi)
        elif fi < lo:
            scales[b] = min(scales[b], lo / fi)
    s = min(scales)
    redistributed: list[int] = []
    if s < 1.0:
        f = [fi * scales[b] for fi, b in zip(f, block_of, strict=True)]
        for b, sb in enumerate(scales):
            if sb < 1.0:
                s_new = a._redistribute(b, f, high, sb)
                if s_new is not None:
                    scales[b] = s_new
                    redistributed.append(b)
        s = min(scales)
    if a._low and (redistributed or any(tl[i] != 0.0 for i in a._low)):
        low = [0.0] * 6
        for i in a._low:
            low[i] = tl[i]
        for b in redistributed:
            for j in a._rows1[b]:
                low[j] -= sum(tj * fi for tj, fi in zip(a._T_rows[j], f, strict=True))
        g = a._pinv(low)
        s_low = [1.0] * len(a.blocks)
        for fi, gi, lo, hi, b in zip(f, g, lo_lim, hi_lim, block_of, strict=True):
            if gi > 0.0 and fi + gi > hi:
                s_low[b] = min(s_low[b], max(hi - fi, 0.0) / gi)
            elif gi < 0.0 and fi + gi < lo:
                s_low[b] = min(s_low[b], min(lo - fi, 0.0) / gi)
        f = [fi + gi * s_low[b] for fi, gi, b in zip(f, g, block_of, strict=True)]
        s = min(s, *s_low)
    if s < 1.0 or redistributed:
        f_arr = np.array([min(hi, max(lo, fi)) for fi, lo, hi in zip(f, lo_lim, hi_lim, strict=True)])
        achieved = a.T @ f_arr
        tol = 1e-9 * max(1.0, max(abs(x) for x in tl))
        return AllocationResult(f_arr, achieved, s, np.abs(t - achieved) > tol)
    f_arr = np.array(f)
    saturated = np.zeros(6, dtype=bool)
    for i in a._lost:
        saturated[i] = tl[i] != 0.0
    return AllocationResult(f_arr, a.T @ f_arr, 1.0, saturated)


def _allocators() -> list[tuple[str, Allocator]]:
    out = []
    for name in ("leonard", "bluerov2_heavy"):
        thr = load_vehicle(name).thrusters
        T = thr.effectiveness_matrix()
        n = T.shape[1]
        f_min = np.full(n, -float(thr.curve.max_reverse_n))
        f_max = np.full(n, float(thr.curve.max_forward_n))
        uneven = np.linspace(0.6, 1.0, n)
        for prio in (None, (0, 0, 0, 1, 1, 0)):
            out.append((f"{name} prio={prio}", Allocator(T, f_min, f_max, prio)))
            out.append((f"{name} uneven limits prio={prio}", Allocator(T, f_min * uneven, f_max, prio)))
            for health in ([1.0] * (n - 2) + [0.5, 1.0], [1.0] * (n - 2) + [0.0, 1.0]):
                a = Allocator(health_scaled(T, health), f_min, f_max, prio, allow_lost_axes=True)
                out.append((f"{name} health={health} prio={prio}", a))
    return out


ALLOCATORS = _allocators()


def _demands(seed: int, count: int) -> list[list[float]]:
    rng = random.Random(seed)
    out = []
    for _ in range(count):
        scale = rng.choice((0.1, 1.0, 10.0, 50.0, 200.0))
        tau = [rng.gauss(0.0, scale) for _ in range(6)]
        for j in range(6):  # zeros of both signs: where the sign of a zero sum comes from
            r = rng.random()
            if r < 0.25:
                tau[j] = 0.0
            elif r < 0.35:
                tau[j] = -0.0
        out.append(tau)
    return out


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


@pytest.mark.parametrize(("label", "alloc"), ALLOCATORS, ids=[lbl for lbl, _ in ALLOCATORS])
def test_fast_path_is_the_dense_code_bit_for_bit(label: str, alloc: Allocator) -> None:
    feasible = saturated = 0
    for tau in _demands(7, 1500):
        want = reference_allocate(alloc, tau)
        got = alloc.allocate_list(list(tau))
        assert _bits(got.f_n) == _bits(want.f_n), (label, tau)
        assert _bits(got.tau_achieved) == _bits(want.tau_achieved), (label, tau)
        assert _bits(got.saturated) == _bits(want.saturated), (label, tau)
        assert math.copysign(1.0, got.scale) == math.copysign(1.0, want.scale) and got.scale == want.scale
        assert _bits(alloc.allocate(np.array(tau)).f_n) == _bits(want.f_n)
        feasible += want.scale == 1.0
        saturated += want.scale < 1.0
    assert feasible > 100 and saturated > 100  # both paths exercised


def _signs(xs: list[float]) -> list[float]:
    return [math.copysign(1.0, x) for x in xs]


def test_sparse_rows_keep_the_sign_of_a_zero_sum() -> None:
    a = Allocator(
        load_vehicle("leonard").thrusters.effectiveness_matrix(),
        np.full(6, -16.6),
        np.full(6, 20.0),
        (0, 0, 0, 1, 1, 0),
    )
    for tau in ([-0.0] * 6, [0.0] * 6, [-0.0, 0.0, -0.0, 0.0, -0.0, 0.0], [1.0, -0.0, -0.0, -0.0, -0.0, 0.0]):
        high = [0.0 if a.priority[j] else x for j, x in enumerate(tau)]
        low = [x if a.priority[j] else 0.0 for j, x in enumerate(tau)]
        assert _signs(a._pinv_high(tau)) == _signs(a._pinv(high))
        assert _signs(a._pinv_low(tau)) == _signs(a._pinv(low))


def test_generated_rows_equal_the_full_sums_on_random_rows_with_zeros() -> None:
    rng = random.Random(3)
    for _ in range(1000):
        rows = [
            [rng.choice([0.0, -0.0, rng.gauss(0.0, 1.0), -abs(rng.gauss(0.0, 1.0))]) for _ in range(6)]
            for _ in range(rng.randint(1, 8))
        ]
        axes = sorted(rng.sample(range(6), rng.randint(0, 6)))
        fn = _sparse_pinv(rows, axes)
        for _ in range(10):
            t = [rng.choice([0.0, -0.0, rng.gauss(0.0, 1.0)]) for _ in range(6)]
            x0, x1, x2, x3, x4, x5 = (t[j] if j in axes else 0.0 for j in range(6))
            want = [r[0] * x0 + r[1] * x1 + r[2] * x2 + r[3] * x3 + r[4] * x4 + r[5] * x5 for r in rows]
            got = fn(t)
            assert _bits(np.array(got)) == _bits(np.array(want)), (rows, axes, t)
