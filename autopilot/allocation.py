"""Thruster allocation: body-frame τ (6,) → thrust per thruster f (N,), paper eq. (7) τ = T f.

Pure math, as PX4's control_allocator: the effectiveness matrix comes in once, ``allocate`` is a
matrix-vector product and a scale. Minimum-norm solution f = T⁺ τ with T⁺ = Tᵀ (T Tᵀ)⁻¹; when
that violates a thruster limit the demand is scaled down by the largest s ∈ (0, 1] that makes
every thruster feasible, so the direction of τ is kept (a yaw demand never turns into a
spurious surge). Limits may be asymmetric (reverse thrust weaker than forward): f_min < 0 < f_max.

The scaling is done per *decoupled block*: the axes and thrusters that T⁺ connects. On a
layout whose vertical thrusters serve only z, roll and pitch and whose horizontal ones only x,
y and yaw (Leonard, BlueROV1), a saturated yaw no longer steals depth authority, and each
block's own τ keeps its direction. On a fully coupled layout there is one block, and this is
the plain uniform scaling of the whole demand.

Within a block, axes may have priorities (PX4's allocator desaturates in a fixed axis order
too). τ is split by level, τ = τ₀ + τ₁ (level 0 first). Level 0 goes first along T⁺τ₀, scaled by
the largest s₀ in (0, 1] that keeps it feasible; while s₀ < 1 it is then *redistributed*: the
thrusters that reached a limit are frozen there and the rest of τ₀, (1 − s₀) τ₀, is sent through
the pseudo-inverse of the block's level-0 rows over the thrusters still free, T₀,F⁺, until it is
delivered or no free thruster can add to it without turning its direction. That pseudo-inverse
no longer demands zero roll and pitch: a saturated depth demand uses every vertical thruster's
capacity even at the cost of a pitch moment. Level 1 is then the level-1 demand minus what level
0 left on those axes, r₁ = τ₁ − (T f₀)₁, sent through T⁺ (which leaves the level-0 axes alone) and
scaled by the largest s₁ that fits the headroom left. The default (``DEFAULT_PRIORITY``) puts roll
and pitch last: on a passively stable ROV a few degrees of pitch matter less than depth, and a
pitch demand that cancels a shifted centre of gravity (or a weak thruster's pitch balance) must
not take the vertical thrusters away from depth (or freeze depth's adaptation through its
saturation flag). Where nothing saturates, f = T⁺τ exactly as without priorities; where T⁺τ₀
saturates with its thrusters reaching their limits together (Leonard's healthy heave), there is
nothing to redistribute and f is the plain scaling. With every axis on one level the level-0 rows
of a square block leave no freedom once a thruster saturates, and this is the uniform scaling
above.

A degraded layout (a dead or weak thruster, ``health_scaled``), or a reduced frame that never
drove them all (SimpleROV-3/4/5: ``frame_axes``), may leave fewer than 6 independent axes. With
``allow_lost_axes`` the allocator then serves the axes that ``controllable_axes`` keeps, taken
greedily in priority order (level 0 before level 1; z, yaw, x, y, roll, pitch within a level),
with the pseudo-inverse of those rows of T alone; the other axes are *lost*: their demand is
dropped (reported ``saturated`` whenever it is not zero) and they get whatever the kept axes'
thrust happens to give them. On Leonard without a vertical thruster, z and roll are kept and
pitch is lost (the two vertical thrusters left cannot pitch without heaving).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from autopilot.config import ThrusterConfig

_RANK_TOL = 1e-6
_TIE = 1e-9
"""Relative distance to a limit at which a thruster counts as on it (ties of rounding)."""
DEFAULT_PRIORITY: tuple[int, ...] = (0, 0, 0, 1, 1, 0)
"""Level per axis (x y z roll pitch yaw), 0 served first: roll and pitch yield to the rest."""


@dataclass
class AllocationResult:
    f_n: np.ndarray
    """(N,) thrust per thruster, always within [f_min, f_max], never NaN."""
    tau_achieved: np.ndarray
    """(6,) T f, what the thrusters deliver."""
    scale: float
    """1.0 when τ was feasible, s < 1 when it had to be scaled, 0.0 for a non-finite τ."""
    saturated: np.ndarray
    """(6,) bool: axes whose demanded component could not be delivered in full."""


_RedistributionMap = tuple[list[list[float]], list[list[float]] | None]


KEEP_ORDER: tuple[int, ...] = (2, 5, 0, 1, 3, 4)
"""Within a priority level, the axes a degraded layout keeps first: depth and heading (what a
tethered ROV without a position fix holds), then surge, sway, roll, pitch."""
AXIS_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")


def health_scaled(T: np.ndarray, health: np.ndarray | list[float] | tuple[float, ...]) -> np.ndarray:
    """T · diag(h): the effectiveness of thrusters that deliver h_i (0..1) of their nominal thrust.

    The allocator's variable stays the *nominal* thrust g_i that the thrust curve is inverted
    for (a thruster at health h gives h · g_i), so its limits stay the curve's and the minimum
    of Σ g_i² weights each thruster by its health: f = H² Tᵀ (T H² Tᵀ)⁻¹ τ in delivered thrust.
    A dead thruster (h = 0) is a zero column and always gets g = 0 (neutral PWM). Non-finite
    health counts as 0; health is clipped to [0, 1].
    """
    T = np.asarray(T, dtype=float)
    h = np.asarray(health, dtype=float).reshape(-1)
    if h.shape != (T.shape[1],):
        raise ValueError(f"health must have one value per thruster ({T.shape[1]}), got {h.shape}")
    h = np.clip(np.where(np.isfinite(h), h, 0.0), 0.0, 1.0)
    return T * h[np.newaxis, :]


def controllable_axes(T: np.ndarray, priority: tuple[int, ...] | None = None) -> tuple[bool, ...]:
    """Which of the 6 axes (x y z roll pitch yaw) the thrusters of T can drive independently.

    Greedy in priority order (level 0 first, ``KEEP_ORDER`` within a level): an axis is kept
    when its row of T is independent of the rows kept before it. The number kept is rank(T);
    with a full rank T every axis is kept.
    """
    T = np.asarray(T, dtype=float)
    levels = (0,) * 6 if priority is None else tuple(priority)
    order = sorted(range(6), key=lambda i: (levels[i], KEEP_ORDER.index(i)))
    kept: list[int] = []
    scale = max(1.0, float(np.max(np.abs(T)))) if T.size else 1.0
    for i in order:
        trial = [*kept, i]
        if int(np.linalg.matrix_rank(T[trial, :], tol=_RANK_TOL * scale)) == len(trial):
            kept.append(i)
    return tuple(i in kept for i in range(6))


def frame_axes(thrusters: ThrusterConfig, low_priority: Sequence[str]) -> tuple[bool, ...]:
    """The axes a healthy layout drives, as the allocator keeps them with the vehicle file's
    ``low_priority`` axes on level 1: all six, or fewer on a reduced frame (SimpleROV-3/4/5)."""
    levels = tuple(int(a in low_priority) for a in AXIS_NAMES)
    return controllable_axes(thrusters.effectiveness_matrix(), levels)


def frame_axis_names(
    thrusters: ThrusterConfig, low_priority: Sequence[str]
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """:func:`frame_axes` by name: (the axes driven, the passive ones), each in η order."""
    driven = frame_axes(thrusters, low_priority)
    return (
        tuple(a for a, d in zip(AXIS_NAMES, driven, strict=True) if d),
        tuple(a for a, d in zip(AXIS_NAMES, driven, strict=True) if not d),
    )


class Allocator:
    """Pseudo-inverse allocation with direction-preserving scaling and level-0 redistribution."""

    def __init__(
        self,
        T: np.ndarray,
        f_min_n: np.ndarray,
        f_max_n: np.ndarray,
        priority: tuple[int, ...] | None = None,
        *,
        allow_lost_axes: bool = False,
    ) -> None:
        T = np.array(T, dtype=float)
        if T.ndim != 2 or T.shape[0] != 6:
            raise ValueError(f"effectiveness matrix must be 6×N, got shape {T.shape}")
        n = T.shape[1]
        if not np.all(np.isfinite(T)):
            raise ValueError("effectiveness matrix has non-finite entries")
        rank = int(np.linalg.matrix_rank(T, tol=_RANK_TOL))
        if rank < 6 and not allow_lost_axes:
            raise ValueError(
                f"effectiveness matrix (6×{n}) has rank {rank}: the thrusters cannot act on all 6 DOF"
            )
        f_min = np.broadcast_to(np.asarray(f_min_n, dtype=float), (n,)).copy()
        f_max = np.broadcast_to(np.asarray(f_max_n, dtype=float), (n,)).copy()
        if not (np.all(np.isfinite(f_min)) and np.all(np.isfinite(f_max))):
            raise ValueError("thrust limits must be finite")
        if not (np.all(f_min < 0.0) and np.all(f_max > 0.0)):
            raise ValueError("thrust limits must satisfy f_min < 0 < f_max for every thruster")
        levels = (0,) * 6 if priority is None else tuple(int(p) for p in priority)
        if len(levels) != 6 or any(p not in (0, 1) for p in levels):
            raise ValueError(f"priority must give level 0 or 1 for each of the 6 axes, got {priority!r}")
        self.T = T
        self.controllable: tuple[bool, ...] = (True,) * 6 if rank == 6 else controllable_axes(T, levels)
        """axes the thrusters drive independently; the others are lost (their demand dropped)."""
        kept = [i for i in range(6) if self.controllable[i]]
        self.T_pinv = np.zeros((n, 6))
        if kept:
            T_k = T[kept, :]
            self.T_pinv[:, kept] = T_k.T @ np.linalg.inv(T_k @ T_k.T)
        self.f_min_n = f_min
        self.f_max_n = f_max
        self.n = n
        # Plain lists for the hot loop: for N ≈ 6–8 they beat numpy's per-call overhead.
        self._Tp_rows = self.T_pinv.tolist()
        self._lo = f_min.tolist()
        self._hi = f_max.tolist()
        self._lost = [i for i in range(6) if not self.controllable[i]]
        self.priority = levels
        self._low = [i for i in range(6) if levels[i] == 1]
        self.blocks = decoupled_blocks(self.T_pinv)
        self._block_of_thruster = [0] * n
        for b, (_, thrusters) in enumerate(self.blocks):
            for i in thrusters:
                self._block_of_thruster[i] = b
        self._T_rows = T.tolist()
        self._block_thrusters = [list(thr) for _, thr in self.blocks]
        self._rows0 = [[j for j in axes if levels[j] == 0] for axes, _ in self.blocks]
        """each block's level-0 (kept) axes: the rows its redistribution keeps exact."""
        self._rows1 = [[j for j in axes if levels[j] == 1] for axes, _ in self.blocks]
        self._pinv_high = _sparse_pinv(self._Tp_rows, [j for j in range(6) if levels[j] == 0])
        """``_pinv`` of τ with the level-1 axes zeroed, bit for bit, skipping T⁺'s zeros."""
        self._pinv_low = _sparse_pinv(self._Tp_rows, self._low)
        """``_pinv`` of τ with the level-0 axes zeroed, bit for bit, skipping T⁺'s zeros."""
        uniform = len(set(self._lo)) == 1 and len(set(self._hi)) == 1
        self._uniform_limits: tuple[float, float] | None = (self._lo[0], self._hi[0]) if uniform else None
        """(f_min, f_max) when every thruster has the same limits: one min/max tells feasibility."""
        self._redistribution: dict[tuple[int, tuple[int, ...]], _RedistributionMap] = {}
        """(block, free thrusters) → (T₀,F⁺ rows, T₀,F T₀,F⁺ when not the identity); built on first use."""

    def allocate(self, tau: np.ndarray) -> AllocationResult:
        """Per block: f₀ = s₀ T⁺τ₀, redistributed over the free thrusters while s₀ < 1, then
        f = f₀ + s₁ T⁺(τ₁ − (T f₀)₁), each s the largest in (0, 1] that stays feasible."""
        t = np.asarray(tau, dtype=float)
        if t.shape != (6,):
            raise ValueError(f"tau must have shape (6,), got {t.shape}")
        return self.allocate_list(t.tolist())

    def allocate_list(self, tl: list[float]) -> AllocationResult:
        """:meth:`allocate` of τ given as a list of six Python floats (the control step's path)."""
        if not math.isfinite(sum(tl)) and not all(math.isfinite(x) for x in tl):
            # (a finite sum is proof enough; an overflowing one is checked element by element)
            # Never let NaN reach a thruster: neutral, and every axis undelivered.
            return AllocationResult(np.zeros(self.n), np.zeros(6), 0.0, np.ones(6, dtype=bool))
        low_axes = self._low
        has_low = False
        for i in low_axes:
            if tl[i] != 0.0:
                has_low = True
                break
        f = self._pinv_high(tl)  # T⁺τ₀: τ with the level-1 axes zeroed
        lo_lim, hi_lim, block_of = self._lo, self._hi, self._block_of_thruster
        uniform = self._uniform_limits
        s = 1.0
        scales = [1.0] * len(self.blocks)
        if uniform is None or min(f) < uniform[0] or max(f) > uniform[1]:
            for fi, lo, hi, b in zip(f, lo_lim, hi_lim, block_of, strict=True):
                if fi > hi:
                    scales[b] = min(scales[b], hi / fi)
                elif fi < lo:
                    scales[b] = min(scales[b], lo / fi)
            s = min(scales)
        redistributed: list[int] = []
        if s < 1.0:
            high = list(tl)
            for i in low_axes:
                high[i] = 0.0
            f = [fi * scales[b] for fi, b in zip(f, block_of, strict=True)]
            for b, sb in enumerate(scales):
                if sb < 1.0:
                    s_new = self._redistribute(b, f, high, sb)
                    if s_new is not None:
                        scales[b] = s_new
                        redistributed.append(b)
            s = min(scales)
        if low_axes and (redistributed or has_low):
            if redistributed:
                low = [0.0] * 6
                for i in low_axes:
                    low[i] = tl[i]
                T_rows = self._T_rows
                for b in redistributed:
                    # what level 0 left on this block's level-1 axes (its pitch moment, say)
                    for j in self._rows1[b]:
                        low[j] -= sum(tj * fi for tj, fi in zip(T_rows[j], f, strict=True))
                g = self._pinv(low)
            else:
                g = self._pinv_low(tl)  # T⁺τ₁: τ with the level-0 axes zeroed
            fg = [fi + gi for fi, gi in zip(f, g, strict=True)]
            if uniform is not None and min(fg) >= uniform[0] and max(fg) <= uniform[1]:
                f = fg  # every s₁ is 1 (and gᵢ · 1 is gᵢ): level 1 fits as it is
            else:
                s_low = [1.0] * len(self.blocks)
                for fi, gi, lo, hi, b in zip(f, g, lo_lim, hi_lim, block_of, strict=True):
                    # headroom left by level 0 (≥ 0: level 0 alone is feasible)
                    if gi > 0.0 and fi + gi > hi:
                        s_low[b] = min(s_low[b], max(hi - fi, 0.0) / gi)
                    elif gi < 0.0 and fi + gi < lo:
                        s_low[b] = min(s_low[b], min(lo - fi, 0.0) / gi)
                f = [fi + gi * s_low[b] for fi, gi, b in zip(f, g, block_of, strict=True)]
                s = min(s, *s_low)
        if s < 1.0 or redistributed:
            # Clip only guards the last ulp of rounding; the scales already make f feasible.
            f_arr = np.array([min(hi, max(lo, fi)) for fi, lo, hi in zip(f, lo_lim, hi_lim, strict=True)])
            achieved = self.T @ f_arr
            tol = 1e-9 * max(1.0, max(abs(x) for x in tl))
            return AllocationResult(f_arr, achieved, s, np.abs(np.array(tl) - achieved) > tol)
        f_arr = np.array(f)
        saturated = np.zeros(6, dtype=bool)
        for i in self._lost:
            saturated[i] = tl[i] != 0.0
        return AllocationResult(f_arr, self.T @ f_arr, 1.0, saturated)

    def _redistribute(self, b: int, f: list[float], high: list[float], s: float) -> float | None:
        """Deliver more of block ``b``'s level-0 demand than T⁺ could (it stopped at s < 1).

        Thrusters on a limit are frozen there; the rest, (1 − s) τ₀, goes through the
        pseudo-inverse of the level-0 rows over the free thrusters (exact on those rows, so
        level 0 keeps its direction; free on level 1) as far as the next thruster's limit,
        which is then frozen too, until τ₀ is delivered or the free thrusters cannot go on.
        Updates ``f`` in place; returns the new s, or None when no thrust changed.
        """
        rows = self._rows0[b]
        if not rows:
            return None
        lo_lim, hi_lim = self._lo, self._hi
        thrusters = self._block_thrusters[b]
        frozen = {i for i in thrusters if not lo_lim[i] * (1.0 - _TIE) < f[i] < hi_lim[i] * (1.0 - _TIE)}
        t0 = [high[j] for j in rows]
        tol = 1e-9 * max(1.0, max(abs(x) for x in t0))
        changed = False
        for _ in thrusters:
            free = tuple(i for i in thrusters if i not in frozen)
            if not free:
                break
            pinv_rows, range_map = self._redistribution_map(b, free)
            rest = 1.0 - s
            delta = [rest * x for x in t0]
            if range_map is not None and any(
                abs(dj - sum(m * dk for m, dk in zip(mrow, delta, strict=True))) > tol
                for dj, mrow in zip(delta, range_map, strict=True)
            ):
                break  # the free thrusters cannot give this direction: stop, direction kept
            d = [sum(p * dk for p, dk in zip(prow, delta, strict=True)) for prow in pinv_rows]
            u = 1.0
            reach: list[tuple[float, int]] = []
            for i, di in zip(free, d, strict=True):
                if di > 0.0:
                    r = (hi_lim[i] - f[i]) / di
                elif di < 0.0:
                    r = (lo_lim[i] - f[i]) / di
                else:
                    continue
                reach.append((r, i))
                u = min(u, r)
            u = max(u, 0.0)
            if u > 0.0:
                changed = True
                for i, di in zip(free, d, strict=True):
                    f[i] += u * di
            if u >= 1.0:
                s = 1.0
                break
            s += u * rest
            for r, i in reach:
                if r <= u * (1.0 + _TIE) + 1e-15:
                    frozen.add(i)
        return s if changed else None

    def _redistribution_map(self, b: int, free: tuple[int, ...]) -> _RedistributionMap:
        """T₀,F⁺ for block ``b``'s level-0 rows over the ``free`` thrusters (cached), and
        T₀,F T₀,F⁺ when that is not the identity (the free thrusters do not span the rows)."""
        key = (b, free)
        m = self._redistribution.get(key)
        if m is None:
            A = self.T[np.ix_(self._rows0[b], free)]
            P = np.linalg.pinv(A, rcond=_RANK_TOL)
            AP = A @ P
            exact = bool(np.allclose(AP, np.eye(len(self._rows0[b])), rtol=0.0, atol=1e-9))
            m = (P.tolist(), None if exact else AP.tolist())
            self._redistribution[key] = m
        return m

    @property
    def lost_axes(self) -> tuple[str, ...]:
        """Names of the axes the thrusters cannot drive independently (empty when fully actuated)."""
        return tuple(AXIS_NAMES[i] for i in self._lost)

    def _pinv(self, t: list[float]) -> list[float]:
        t0, t1, t2, t3, t4, t5 = t
        return [r[0] * t0 + r[1] * t1 + r[2] * t2 + r[3] * t3 + r[4] * t4 + r[5] * t5 for r in self._Tp_rows]


def _sparse_pinv(rows: list[list[float]], axes: list[int]) -> Callable[[list[float]], list[float]]:
    """f = T⁺x, x being τ on ``axes`` and 0.0 elsewhere, as ``Allocator._pinv`` computes it bit for
    bit, but summing only the terms whose T⁺ entry and axis are not zero.

    The skipped terms are all ±0.0 (finite τ), and adding ±0.0 changes a partial sum only in the
    sign of a zero; so a non-zero sum is exactly the full one, and a zero sum is recomputed in
    full to get its sign (or is +0.0 outright when one of the skipped terms is +0.0). Generated
    once per allocator (the constants written as literals: ``repr`` of a float reads back
    exactly).
    """
    body = ["def _pinv_sparse(t):", "    t0, t1, t2, t3, t4, t5 = t"]
    for i, r in enumerate(rows):
        terms = [f"({r[j]!r}) * t{j}" for j in range(6) if j in axes and r[j] != 0.0]
        # A zero sum (round to nearest) is −0.0 only when every term is −0.0: with a +0.0 term
        # (a T⁺ entry ≥ +0 times an axis' 0.0) a zero row is +0.0, known now.
        plus_zero = any(j not in axes and math.copysign(1.0, r[j] * 0.0) > 0.0 for j in range(6))
        full = (
            "0.0"
            if plus_zero
            else " + ".join(f"({r[j]!r}) * {f't{j}' if j in axes else '0.0'}" for j in range(6))
        )
        if not terms and plus_zero:
            body.append(f"    f{i} = 0.0")
            continue
        body.append(f"    f{i} = {' + '.join(terms) if terms else '0.0'}")
        body.append(f"    if not f{i}:")
        body.append(f"        f{i} = {full}")
    body.append(f"    return [{', '.join(f'f{i}' for i in range(len(rows)))}]")
    namespace: dict[str, object] = {}
    exec("\n".join(body), namespace)  # our own source, from floats
    fn = namespace["_pinv_sparse"]
    assert callable(fn)
    return fn  # type: ignore[return-value]


def decoupled_blocks(T_pinv: np.ndarray, tol: float = 1e-9) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Groups of (axes, thrusters) that T⁺ couples: connected components of its sparsity graph.

    Thruster i and axis j are linked when |T⁺[i, j]| is not negligible; scaling one block's
    axes then changes only that block's thrusters.
    """
    n = T_pinv.shape[0]
    parent = list(range(6 + n))  # nodes 0..5 are axes, 6.. thrusters

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    cutoff = tol * max(1.0, float(np.max(np.abs(T_pinv))))
    for i in range(n):
        for j in range(6):
            if abs(T_pinv[i, j]) > cutoff:
                parent[find(6 + i)] = find(j)
    groups: dict[int, tuple[list[int], list[int]]] = {}
    for node in range(6 + n):
        axes, thrusters = groups.setdefault(find(node), ([], []))
        (axes if node < 6 else thrusters).append(node if node < 6 else node - 6)
    return [(tuple(a), tuple(t)) for a, t in groups.values() if t]


def axis_authority(thrusters: ThrusterConfig, axis: int) -> float:
    """The largest pure force (N) or torque (N·m) along body ``axis`` (0..5, η order) that
    f = T⁺τ delivers within the thrust limits, in the weaker of the two directions (0 for an
    axis a reduced frame does not drive).

    This is what the allocator can give one axis alone: with c = T⁺ e_axis, the scale s at which
    the first thruster reaches its forward or reverse limit (in either direction of τ).
    Geometry, curve and each thruster's efficiency (1 in the autopilot's own thruster table;
    a plant file may say less); used to scale disturbances and baselines to a vehicle and to
    tell a campaign which plants can hold a scenario at all.
    """
    if not 0 <= axis < 6:
        raise ValueError(f"axis must be in 0..5 (x y z roll pitch yaw), got {axis!r}")
    pinv, limits = _pinv_and_limits(thrusters)
    best = math.inf
    for ci, (f_min, f_max) in zip(pinv[:, axis].tolist(), limits, strict=True):
        if abs(ci) < 1e-12:
            continue
        # +τ: ci·s within [f_min, f_max]; −τ: −ci·s within it
        up = f_max / ci if ci > 0 else f_min / ci
        down = -f_min / ci if ci > 0 else -f_max / ci
        best = min(best, up, down)
    return best if math.isfinite(best) else 0.0  # an axis no thruster drives (a reduced frame)


def load_share(thrusters: ThrusterConfig, tau: np.ndarray | Sequence[float]) -> float:
    """How much of its thrusters a steady wrench ``tau`` (η order, body frame) takes: the
    largest f_i ÷ its limit (forward or reverse, with each thruster's efficiency) for
    f = T⁺τ. Above 1 the allocator cannot deliver it; a campaign asks whether a plant can hold
    its static load, depth and level together, with a margin."""
    pinv, limits = _pinv_and_limits(thrusters)
    f = pinv @ np.asarray(tau, dtype=float)
    share = 0.0
    for fi, (f_min, f_max) in zip(f.tolist(), limits, strict=True):
        share = max(share, fi / f_max if fi > 0 else fi / f_min)
    return share


def _pinv_and_limits(thrusters: ThrusterConfig) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """T⁺ = Tᵀ(T Tᵀ)⁻¹ of the layout and each thruster's (f_min, f_max) in N: a plant's weakened
    thruster (efficiency < 1) reaches its limit sooner."""
    T = thrusters.effectiveness_matrix()
    limits = [
        (
            -float(thrusters.curve.max_reverse_n) * t.efficiency,
            float(thrusters.curve.max_forward_n) * t.efficiency,
        )
        for t in thrusters.layout
    ]
    return layout_pinv(T), limits


def layout_pinv(T: np.ndarray) -> np.ndarray:
    """T⁺ = Tᵀ(T Tᵀ)⁻¹ (N×6) of a healthy layout; on a reduced frame, over the rows it drives
    (``controllable_axes``, default priority), with zero columns for its passive axes, as the
    allocator builds it."""
    T = np.asarray(T, dtype=float)
    driven = controllable_axes(T, DEFAULT_PRIORITY)
    if all(driven):
        return T.T @ np.linalg.inv(T @ T.T)
    kept = [i for i in range(6) if driven[i]]
    pinv = np.zeros((T.shape[1], 6))
    T_k = T[kept, :]
    pinv[:, kept] = T_k.T @ np.linalg.inv(T_k @ T_k.T)
    return pinv
