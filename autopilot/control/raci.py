"""RACI: the paper's RAC with an adaptive bias and leakage on Λ — this project's extension.

Why an extension is needed (docs/control.md, "Why Λ pins at Λ*"). Under a constant disturbance
d (floatability, a shifted centre of gravity, a current), the paper's law (13) can only hold the
vehicle with σ ≠ 0: at equilibrium Λ tanh(σ0 σ) = d, so σ_ss = atanh(d/Λ)/σ0 and the error sits
at e_ss = σ_ss/β. Eq. (14) keeps raising Λ while |σ| > μ, i.e. until Λ = d / tanh(σ0 μ): for
Leonard's 9 N of floatability, σ0 = 3 and μ = 0.01, that is 300 N, six times what its vertical
thrusters deliver. Λ therefore climbs to Λ* and stays there (the decreasing branch needs
|σ| < μ, which the offset never allows), and the law flown is a fixed high-gain tanh. On a
heavier or more buoyant vehicle Λ* is reached before the offset closes, and the error stays.

RACI adds, per axis i, an adaptive estimate d̂_i of the slowly varying part of the disturbance,
and a leakage that returns Λ to its floor once the transient is over::

    σ   = ė + β e                                             (12)
    τ_i = Λ_i tanh(σ0_i σ_i) + d̂_i                            (13) + bias
    Λ̇_i = [eq. (14)] − ρ_i (Λ_i − λ_i)                        (14) + leakage, Λ_i > λ_i
        + Γf_i (|σ_i| − σf_i)   while |σ_i| > σf_i            two-rate adaptation, Λ_i ≤ Λ*_i
    d̂̇_i = Γb_i σ_i,   |d̂_i| ≤ d_max,i                        bias adaptation

At equilibrium d̂ = d and σ = 0, so e → 0 and Λ leaves its bound: it rises under a push (|σ| > μ)
and decays back towards λ after it (σ inside μ, and the leakage ρ when σ is near 0, where the
paper's decreasing branch, proportional to |σ|, stops). d̂ is the integral action of a PI on σ,
i.e. Γb (e + β∫e): the classical way to remove the steady error of a sliding-mode law without a
large switching gain (Slotine & Li, Applied Nonlinear Control, §7.3, "integral control").

Implementation choices, beyond RAC's (autopilot.control.rac):

- τ at step k uses Λ_k and d̂_k, both before the update (explicit Euler, causal);
- anti-windup on d̂ is its clamp |d̂| ≤ d_max (``bias_max``, the axis' authority), not a freeze
  while the allocator reports the axis saturated (Λ keeps that freeze). Under sensor noise the
  flag flickers on the steps where σ is largest, so freezing just those steps biases d̂ low:
  a steady offset that grows with the noise. Measured on Leonard, S2 with every sensor's noise
  × 3: 18 mm mean offset with the freeze, 50 % of the steps saturated; p90 depth RMSE over 24
  holdable plants of the *training* family 0.0150 → 0.0096 m (paper reference), 0.0145 →
  0.0094 m (S2), 0.1425 → 0.1291 m (S1-C1) with the same gains (docs/control.md);
- the leakage acts only above the floor and never takes Λ below λ;
- the two-rate adaptation (``sigma_fast`` σf, ``Gamma_fast`` Γf; off while either is 0): a
  sliding variable far outside the surface (|σ| > σf, a push, well beyond the noise the slow
  rate Γ is chosen for) raises Λ at the fast rate too, and (14)'s saturation freeze does not
  apply there: against a push the thrusters are saturated by the push, not by a Λ that winds
  up, and Λ* bounds it. The slow rate can then stay low for the noise of a quiet hold, which is
  what kept Λ low under S1-C1's pushes (docs/results.md, "Where RACI loses S1-C1"); the leakage
  brings Λ back once the push is over;
- ``Gamma_b = 0``, ``leak = 0`` and ``Gamma_fast = 0`` give back the paper's law exactly (tested).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from autopilot.config import RaciAxisParams
from autopilot.control.base import N_AXES, check_params
from autopilot.control.rac import RacController


class RaciController(RacController):
    """RAC (eqs. 12–14) plus an adaptive bias d̂ and leakage on Λ, per axis."""

    name = "raci"

    def __init__(self, params: dict[str, RaciAxisParams], active: Sequence[bool]) -> None:
        self.bias: list[float] = [0.0] * N_AXES
        """d̂_i, the adaptive bias (same unit as τ_i)."""
        self._fast_params: dict[int, RaciAxisParams] = {}
        """the axes with a fast growth (Γf > 0 and σf > 0), and their parameters."""
        super().__init__(params, active)  # type: ignore[arg-type]
        for i, p in enumerate(self._params):
            if p is not None:
                self._index_fast(i, p)  # type: ignore[arg-type]

    def _validate(self, axis: str, params: object) -> None:
        super()._validate(axis, params)
        nonneg = ("Gamma_b", "bias_max", "leak", "sigma_fast", "Gamma_fast")
        check_params(axis, params, RaciAxisParams, positive=(), nonneg=nonneg)

    def _on_params(self, i: int, params: RaciAxisParams) -> None:  # type: ignore[override]
        super()._on_params(i, params)
        self._index_fast(i, params)
        lim = params.bias_max
        self.bias[i] = max(-lim, min(lim, self.bias[i]))

    def reset(self) -> None:
        super().reset()
        self.bias = [0.0] * N_AXES

    def update_lists(
        self, ev: list[float], edv: list[float], eta: Sequence[float], dt_s: float, sat: list[bool]
    ) -> list[float]:
        """RAC's τ and Λ update, then the bias, the fast growth and the leakage (explicit Euler,
        gains before)."""
        fast = self._fast_axes(ev, edv)
        if fast:
            # far outside the surface the saturation is the push, not windup: (14) grows as well
            sat = [s and i not in fast for i, s in enumerate(sat)]
        out = super().update_lists(ev, edv, eta, dt_s, sat)
        dt = float(dt_s)
        dt_ok = math.isfinite(dt)
        integrate = dt_ok and dt > 0.0
        bias, Lambda = self.bias, self.Lambda
        for i in range(N_AXES):
            if not self._active[i]:
                continue
            if not (dt_ok and math.isfinite(ev[i]) and math.isfinite(edv[i])):
                continue  # RAC left this axis at 0 (a non-finite input): no bias either
            p = self._params[i]
            assert isinstance(p, RaciAxisParams)
            d_hat = bias[i]
            out[i] = out[i] + d_hat  # (13) + d̂_k
            if not integrate:
                continue
            s = self.sigma[i]
            # no conditional freeze while saturated: the clamp |d̂| ≤ d_max bounds the windup
            bias[i] = max(-p.bias_max, min(p.bias_max, d_hat + p.Gamma_b * s * dt))
            if i in fast:
                # two-rate adaptation: Λ̇ += Γf (|σ| − σf) beyond σf, up to Λ*
                Lambda[i] = min(p.Lambda_max, Lambda[i] + p.Gamma_fast * (abs(s) - p.sigma_fast) * dt)
            if p.leak > 0.0 and Lambda[i] > p.lambda_min:
                # leakage towards λ (σ-modification), never through the floor
                Lambda[i] = max(p.lambda_min, Lambda[i] - p.leak * (Lambda[i] - p.lambda_min) * dt)
        return out

    def _index_fast(self, i: int, params: RaciAxisParams) -> None:
        if params.Gamma_fast > 0.0 and params.sigma_fast > 0.0:
            self._fast_params[i] = params
        else:
            self._fast_params.pop(i, None)

    def _fast_axes(self, ev: list[float], edv: list[float]) -> tuple[int, ...]:
        """The axes whose |σ| (eq. 12, from this step's errors) is beyond their σf."""
        fast: tuple[int, ...] = ()
        for i, p in self._fast_params.items():
            if self._active[i] and abs(edv[i] + p.beta * ev[i]) > p.sigma_fast:  # NaN: not fast
                fast += (i,)
        return fast

    def telemetry(self) -> dict[str, np.ndarray]:
        out = super().telemetry()
        out["bias"] = np.array(self.bias)
        return out
