"""Fixed-gain sliding-mode controller (SMC): the RAC of rac.py with its adaptation switched off.

Read beside shared/docs/rac-law.md. Per axis i, in the earth frame:

    e   = η_d − η                                        (10)
    ė   = η̇_d − η̇                                        (11)
    σ   = ė + β e                                        (12)
    τ_i(η) = K_i · tanh(σ0_i · σ_i)                      (13) with Λ_i ≡ K_i

that is the RAC with Γ = 0 and Λ(0) = K above the floor λ: eq. (14) then gives Λ̇ = 0 for ever.
The gain K must cover the worst disturbance by itself, where the RAC grows Λ only as far as
the disturbance needs; flying both shows what the adaptation buys.

Implementation choices (the same as rac.py where they apply):

- the smooth sign tanh(σ0 σ) of the paper's experiments, not sgn(σ);
- nothing integrates, so there is nothing to wind up: the ``saturated`` flags are validated
  only (as in npdgb.py), and a saturated axis simply gets the same static command;
- dt is not used by the law: dt ≤ 0 (a repeated or reordered sample) commands from the
  current error like any other step; a non-finite dt gives 0 on every axis, as in rac.py;
- a non-finite e_i or ė_i gives τ_i = 0 and leaves σ_i as it was (NaN never propagates);
- K may be changed live (it is a parameter, not a state): the next step uses it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from autopilot.config import SmcAxisParams
from autopilot.control.base import N_AXES, PerAxisController, as_flags, as_floats, check_params

_isfinite = math.isfinite
_tanh = math.tanh


class SmcController(PerAxisController[SmcAxisParams]):
    """Eqs. (12)–(13) with a fixed gain per axis."""

    name = "smc"

    def __init__(self, params: dict[str, SmcAxisParams], active: Sequence[bool]) -> None:
        self.sigma: list[float] = [0.0] * N_AXES
        """σ_i of the last valid update (eq. 12)."""
        self._coef: list[tuple[float, float, float] | None] = [None] * N_AXES
        super().__init__(params, active)
        self.reset()

    # ------------------------------------------------------------------ parameters

    def _validate(self, axis: str, params: object) -> None:
        check_params(axis, params, SmcAxisParams, positive=("K", "beta", "sigma0"), nonneg=())

    def _on_params(self, i: int, params: SmcAxisParams) -> None:
        self._coef[i] = (params.K, params.beta, params.sigma0)

    # ------------------------------------------------------------------ Controller

    def reset(self) -> None:
        for i in range(N_AXES):
            p = self._params[i]
            self._coef[i] = None if p is None else (p.K, p.beta, p.sigma0)
            self.sigma[i] = 0.0

    def update(
        self,
        e: np.ndarray,
        e_dot: np.ndarray,
        eta: np.ndarray,
        dt_s: float,
        saturated: np.ndarray | None = None,
    ) -> np.ndarray:
        """τ(η) by eq. (13) with the fixed gain K."""
        ev = as_floats(e)
        edv = as_floats(e_dot)
        as_flags(saturated)  # validated only: a static law has no state to wind up
        dt_ok = _isfinite(float(dt_s))
        tau = [0.0] * N_AXES
        sigma, coef = self.sigma, self._coef
        for i in range(N_AXES):
            if not self._active[i]:
                continue
            ei, edi = ev[i], edv[i]
            if not (dt_ok and _isfinite(ei) and _isfinite(edi)):
                continue  # never propagate NaN: this axis gets 0 and σ is left as it was
            K, beta, sigma0 = coef[i]  # type: ignore[misc]
            s = edi + beta * ei  # (12)
            tau[i] = K * _tanh(sigma0 * s)  # (13)
            sigma[i] = s
        return np.array(tau)

    def telemetry(self) -> dict[str, np.ndarray]:
        return {"sigma": np.array(self.sigma)}
