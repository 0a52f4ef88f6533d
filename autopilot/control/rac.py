"""Robust adaptive controller (RAC) of Tijjani, Chemori & Creuze, IEEE/ASME Trans. Mechatronics 2020.

Read beside the paper (equations restated in shared/docs/rac-law.md). Per axis i, in the earth
frame:

    e   = η_d − η                                        (10)
    ė   = η̇_d − η̇                                        (11)
    σ   = ė + β e                                        (12)
    τ_i(η) = Λ_i · tanh(σ0_i · σ_i)                      (13, smooth form flown on the vehicle)

    Λ̇_i = Γ_i |σ_i| sgn(|σ_i| − μ_i)   if Λ_i > λ_i      (14)
    Λ̇_i = γ_i                          if Λ_i = λ_i
    Λ̇_i = λ_i                          if Λ_i < λ_i

Implementation choices the paper leaves open (each documented in docs/control.md):

- the sgn in (14) is smoothed, sgn(x) ≈ tanh(x / ε), ε = ``epsilon`` or μ/4 when it is 0
  (the paper's "continuous function-based adaptation law");
- explicit Euler with the step's dt; τ at step k uses Λ_k, the gain *before* the update, so the
  command depends only on the state at the sample (causal, and the unit tests are hand-checkable);
- on the decreasing branch Λ comes down to the floor λ, not through it; from below it rises at
  rate λ and stops at λ;
- Λ ≤ Λ* (``Lambda_max``, Remark 2) and no growth while the thrusters are saturated on that
  axis (anti-windup), without which Λ grows without bound against a demand it cannot meet.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from autopilot.config import RacAxisParams
from autopilot.control.base import N_AXES, PerAxisController, as_flags, as_floats, check_params

_FLOOR_TOL = 1e-9
"""|Λ − λ| below this counts as Λ = λ (the middle branch of eq. 14)."""

_isfinite = math.isfinite
_tanh = math.tanh


class RacController(PerAxisController[RacAxisParams]):
    """Eqs. (12)–(14), one independent sliding surface and adaptive gain per axis."""

    name = "rac"

    def __init__(self, params: dict[str, RacAxisParams], active: Sequence[bool]) -> None:
        self.Lambda: list[float] = [0.0] * N_AXES
        """Λ_i, the adaptive gain (same unit as τ_i)."""
        self.sigma: list[float] = [0.0] * N_AXES
        """σ_i of the last valid update (eq. 12)."""
        self.in_delta_s: list[float] = [0.0] * N_AXES
        """time |σ_i| has stayed within δ_i since it last left it (Table II's reporting threshold)."""
        self._coef: list[tuple[float, ...] | None] = [None] * N_AXES
        super().__init__(params, active)
        self.reset()

    # ------------------------------------------------------------------ parameters

    def _validate(self, axis: str, params: object) -> None:
        check_params(
            axis,
            params,
            RacAxisParams,
            positive=("Lambda0", "sigma0", "lambda_min", "beta", "Lambda_max"),
            nonneg=("Gamma", "mu", "gamma", "delta", "epsilon"),
        )
        assert isinstance(params, RacAxisParams)
        if params.Lambda_max < params.lambda_min:
            raise ValueError(
                f"axis {axis}: Lambda_max (Λ* = {params.Lambda_max}) must be >= lambda_min "
                f"(λ = {params.lambda_min})"
            )

    def _on_params(self, i: int, params: RacAxisParams) -> None:
        if self._coef[i] is None:
            self.Lambda[i] = min(params.Lambda0, params.Lambda_max)  # an axis configured for the first time
        self._coef[i] = self._pack(params)
        # Keep Λ (live tuning must not restart the adaptation), but never above a lowered Λ*.
        if self.Lambda[i] > params.Lambda_max:
            self.Lambda[i] = params.Lambda_max

    @staticmethod
    def _pack(p: RacAxisParams) -> tuple[float, ...]:
        eps = p.epsilon if p.epsilon > 0 else p.mu / 4.0
        return (p.beta, p.sigma0, p.Gamma, p.mu, p.gamma, p.lambda_min, p.Lambda_max, eps, p.delta)

    # ------------------------------------------------------------------ Controller

    def reset(self) -> None:
        for i in range(N_AXES):
            p = self._params[i]
            self._coef[i] = None if p is None else self._pack(p)
            self.Lambda[i] = 0.0 if p is None else min(p.Lambda0, p.Lambda_max)
            self.sigma[i] = 0.0
            self.in_delta_s[i] = 0.0

    def update(
        self,
        e: np.ndarray,
        e_dot: np.ndarray,
        eta: np.ndarray,
        dt_s: float,
        saturated: np.ndarray | None = None,
    ) -> np.ndarray:
        """τ(η) by eq. (13) with Λ_k, then Λ_{k+1} by eq. (14) (explicit Euler)."""
        return np.array(self.update_lists(as_floats(e), as_floats(e_dot), eta, dt_s, as_flags(saturated)))

    def update_lists(
        self, ev: list[float], edv: list[float], eta: Sequence[float], dt_s: float, sat: list[bool]
    ) -> list[float]:
        """:meth:`update` on plain lists of six floats (and six flags), returning τ(η) as a list:
        the control step's path, without the conversions."""
        dt = float(dt_s)
        dt_ok = _isfinite(dt)
        # dt ≤ 0 (a repeated or reordered sample): command from the current state, no integration.
        integrate = dt_ok and dt > 0.0
        tau = [0.0] * N_AXES
        Lambda, sigma, in_delta, coef = self.Lambda, self.sigma, self.in_delta_s, self._coef
        for i in range(N_AXES):
            if not self._active[i]:
                continue
            ei, edi = ev[i], edv[i]
            if not (dt_ok and _isfinite(ei) and _isfinite(edi)):
                continue  # never propagate NaN: this axis gets 0 and its state is left as it was
            beta, sigma0, Gamma, mu, gamma, lam, Lam_max, eps, delta = coef[i]  # type: ignore[misc]
            s = edi + beta * ei  # (12)
            L = Lambda[i]
            tau[i] = L * _tanh(sigma0 * s)  # (13), gain before the update
            sigma[i] = s
            if not integrate:
                continue
            a = abs(s)
            in_delta[i] = in_delta[i] + dt if a <= delta else 0.0
            # (14), three branches
            if abs(L - lam) <= _FLOOR_TOL:
                L_dot = gamma
                if sat[i] and L_dot > 0.0:
                    L_dot = 0.0  # anti-windup: no growth while saturated
                L_next = L + L_dot * dt
            elif L > lam:
                x = a - mu
                sgn = _tanh(x / eps) if eps > 0.0 else (1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0))
                L_dot = Gamma * a * sgn
                if sat[i] and L_dot > 0.0:
                    L_dot = 0.0
                L_next = L + L_dot * dt
                if L_next < lam:
                    L_next = lam  # down to the floor, not through it
            else:
                L_dot = lam  # the paper's rate below the floor is λ itself
                if sat[i]:
                    L_dot = 0.0
                L_next = L + L_dot * dt
                if L_next > lam:
                    L_next = lam
            if L_next > Lam_max:
                L_next = Lam_max  # Λ ≤ Λ* (Remark 2)
            Lambda[i] = L_next
        return tau

    def telemetry(self) -> dict[str, np.ndarray]:
        return {
            "sigma": np.array(self.sigma),
            "Lambda": np.array(self.Lambda),
            "in_delta_s": np.array(self.in_delta_s),
        }
