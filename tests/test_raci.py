"""RACI (autopilot/control/raci.py): the paper's RAC plus an adaptive bias and leakage on Λ."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.config import AXES, RacAxisParams, RaciAxisParams
from autopilot.control import RacController, RaciController

Z = AXES.index("z")
DT = 0.05
ONLY_Z = [a == "z" for a in AXES]
BASE = dict(
    Lambda0=3.0, Gamma=200.0, sigma0=3.0, mu=0.01, gamma=0.15, lambda_min=3.0, beta=2.0, Lambda_max=50.0
)


def raci(**kw: float) -> RaciController:
    return RaciController({"z": RaciAxisParams(**{**BASE, **kw})}, ONLY_Z)  # type: ignore[arg-type]


def step(c: RacController, e: float, e_dot: float, dt: float = DT, sat: bool = False) -> float:
    ev, edv, s = np.zeros(6), np.zeros(6), np.zeros(6, dtype=bool)
    ev[Z], edv[Z], s[Z] = e, e_dot, sat
    return float(c.update(ev, edv, np.zeros(6), dt, s)[Z])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.booleans()), min_size=1, max_size=40)
)
def test_without_bias_and_leakage_it_is_the_papers_law(steps: list[tuple[float, float, bool]]) -> None:
    a = RacController({"z": RacAxisParams(**BASE)}, ONLY_Z)  # type: ignore[arg-type]
    b = raci(Gamma_b=0.0, bias_max=0.0, leak=0.0)
    for e, ed, sat in steps:
        assert step(a, e, ed, sat=sat) == step(b, e, ed, sat=sat)
        assert a.Lambda == b.Lambda and a.sigma == b.sigma


def test_the_bias_integrates_sigma_and_is_added_to_the_command() -> None:
    c = raci(Gamma_b=10.0, bias_max=20.0)
    e, ed = 0.1, 0.0  # σ = β e = 0.2
    tau0 = step(c, e, ed)
    assert tau0 == pytest.approx(3.0 * math.tanh(3.0 * 0.2))  # d̂_0 = 0
    assert c.bias[Z] == pytest.approx(10.0 * 0.2 * DT)
    lam1 = c.Lambda[Z]
    tau1 = step(c, e, ed)
    assert tau1 == pytest.approx(lam1 * math.tanh(0.6) + 0.1)  # Λ_1 tanh(σ0 σ) + d̂_1


def test_the_bias_is_bounded_and_its_clamp_is_the_anti_windup() -> None:
    c = raci(Gamma_b=1000.0, bias_max=5.0)
    for _ in range(20):
        step(c, 0.1, 0.0)
    assert c.bias[Z] == 5.0
    for _ in range(20):
        step(c, 0.1, 0.0, sat=True)
    assert c.bias[Z] == 5.0  # saturated or not, never past d_max
    # a saturated step integrates like any other: freezing exactly the steps where the noisy
    # flag is up (where σ is largest) biased d̂ low and left an offset (autopilot/control/raci.py)
    c2 = raci(Gamma_b=10.0, bias_max=20.0)
    step(c2, 0.1, 0.0)
    held = c2.bias[Z]
    step(c2, 0.1, 0.0, sat=True)
    assert c2.bias[Z] == pytest.approx(2.0 * held)
    step(c2, -0.2, 0.0, sat=True)
    assert c2.bias[Z] == pytest.approx(0.0, abs=1e-12)


def test_leakage_brings_lambda_back_to_its_floor_once_sigma_is_small() -> None:
    c = raci(Gamma=2000.0, leak=1.0)
    for _ in range(20):
        step(c, 0.2, 0.0)  # a push: |σ| > μ, Λ grows
    high = c.Lambda[Z]
    assert high > 20.0
    for _ in range(100):
        step(c, 0.0, 0.0)  # σ = 0: the paper's decreasing branch stops here, the leakage does not
    assert c.Lambda[Z] < 3.0 + 0.01 * (high - 3.0)
    assert c.Lambda[Z] >= 3.0
    rac = RacController({"z": RacAxisParams(**{**BASE, "Gamma": 2000.0})}, ONLY_Z)  # type: ignore[arg-type]
    for _ in range(20):
        step(rac, 0.2, 0.0)
    rac_high = rac.Lambda[Z]
    for _ in range(100):
        step(rac, 0.0, 0.0)
    assert rac.Lambda[Z] == rac_high  # the paper's law keeps it for ever: the finding this fixes


def test_far_outside_the_surface_lambda_grows_fast_even_saturated() -> None:
    """The two-rate adaptation: beyond σf, Λ̇ gains Γf (|σ| − σf) and (14) is not frozen by the
    saturation flag (a push, not windup), up to Λ*; inside σf it is RAC's (14) exactly."""
    c = raci(Gamma=200.0, sigma_fast=0.5, Gamma_fast=1000.0, Lambda_max=100.0)
    step(c, 0.5, 0.0, sat=True)  # σ = 1.0, Λ at its floor: (14)'s γ would be frozen; both grow
    assert c.Lambda[Z] == pytest.approx(3.0 + (0.15 + 1000.0 * (1.0 - 0.5)) * DT)
    lam = c.Lambda[Z]
    step(c, 0.5, 0.0, sat=True)  # above the floor: Γ|σ| sgn(|σ| − μ), not frozen, plus Γf
    slow = 200.0 * 1.0 * math.tanh((1.0 - 0.01) / 0.0025)
    assert c.Lambda[Z] == pytest.approx(lam + (slow + 1000.0 * (1.0 - 0.5)) * DT)
    for _ in range(10):
        step(c, 0.5, 0.0, sat=True)
    assert c.Lambda[Z] == 100.0  # never past Λ*
    # inside σf, saturated: frozen as RAC's anti-windup, and the same as without the branch
    a, b = raci(Gamma=200.0), raci(Gamma=200.0, sigma_fast=0.5, Gamma_fast=1000.0)
    for e, sat in ((0.2, True), (0.2, False), (-0.1, True), (0.0, False)):  # |σ| ≤ 0.4 < σf
        assert step(a, e, 0.0, sat=sat) == step(b, e, 0.0, sat=sat)
        assert a.Lambda == b.Lambda
    # off unless both are set; live tuning turns it on and off
    off = raci(Gamma=200.0, sigma_fast=0.5)
    step(off, 0.5, 0.0, sat=True)
    assert off.Lambda[Z] == 3.0
    off.set_axis_params(
        "z", RaciAxisParams(**{**BASE, "Gamma": 200.0, "sigma_fast": 0.5, "Gamma_fast": 100.0})
    )
    step(off, 0.5, 0.0, sat=True)
    assert off.Lambda[Z] > 3.0
    step(off, 0.5, 0.0, sat=False)
    step(off, float("nan"), 0.0, sat=True)  # NaN: not fast, and nothing moves
    held = off.Lambda[Z]
    step(off, float("nan"), 0.0, sat=True)
    assert off.Lambda[Z] == held


def test_against_a_constant_disturbance_the_error_vanishes_and_lambda_leaves_its_bound() -> None:
    """A unit mass on a line with a constant push d: RAC keeps a steady offset with Λ at Λ*;
    RACI's bias takes d and σ → 0 (the 1-DOF version of 'Λ sits at its bound')."""

    def fly(c: RacController) -> tuple[float, float]:
        x, v, m, d = 0.0, 0.0, 30.0, 20.0  # reference 0; d pushes towards +x
        late = []
        for k in range(2400):
            tau = step(c, -x, -v)
            a = (tau + d - 30.0 * v) / m
            v += a * DT
            x += v * DT
            if k >= 2000:
                late.append(abs(x))
        return max(late), c.Lambda[Z]

    x_rac, lam_rac = fly(RacController({"z": RacAxisParams(**BASE)}, ONLY_Z))  # type: ignore[arg-type]
    x_raci, lam_raci = fly(raci(Lambda0=20.0, lambda_min=20.0, Gamma_b=20.0, bias_max=50.0, leak=0.5))
    assert lam_rac == 50.0 and x_rac > 0.05  # pinned at Λ*, steady offset atanh(20/50)/(σ0 β)
    assert x_rac == pytest.approx(math.atanh(20.0 / 50.0) / (3.0 * 2.0), rel=0.02)
    assert x_raci < 1e-12 and lam_raci < 20.0 + 1e-6  # back at the floor λ


def test_nan_input_leaves_the_state_alone_and_commands_zero() -> None:
    c = raci(Gamma_b=10.0, bias_max=20.0)
    step(c, 0.1, 0.0)
    before = (list(c.Lambda), list(c.bias))
    assert step(c, math.nan, 0.0) == 0.0
    assert (c.Lambda, c.bias) == before
    assert step(c, 0.1, 0.0, dt=math.inf) == 0.0
    assert step(c, 0.1, 0.0, dt=0.0) == pytest.approx(c.Lambda[Z] * math.tanh(0.6) + c.bias[Z])


def test_reset_and_live_tuning() -> None:
    c = raci(Gamma_b=100.0, bias_max=20.0)
    for _ in range(10):
        step(c, 0.1, 0.0)
    assert c.bias[Z] > 1.0
    c.set_axis_params("z", RaciAxisParams(**{**BASE, "Gamma_b": 100.0, "bias_max": 0.5}))
    assert c.bias[Z] == 0.5  # a lowered bound clamps the bias at once
    c.reset()
    assert c.bias[Z] == 0.0 and c.Lambda[Z] == 3.0
    with pytest.raises(ValueError, match="leak"):
        c.set_axis_params("z", dataclasses.replace(RaciAxisParams(**BASE), leak=-1.0))  # type: ignore[arg-type]
    assert c.telemetry()["bias"].shape == (6,)
