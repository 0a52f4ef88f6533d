"""SMC (the RAC with Γ = 0): equal to the RAC step for step, the law by hand, bad input, a closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.config import AXES, RacAxisParams, SmcAxisParams, load_vehicle
from autopilot.control import Controller, RacController, SmcController, make_controller
from autopilot.flight import fly_scenario

Z = AXES.index("z")
YAW = AXES.index("yaw")
DT = 0.05
ONLY_Z = [a == "z" for a in AXES]
ALL = [True] * 6


def smc(**kw: float) -> SmcController:
    p = dict(K=50.0, beta=3.0, sigma0=3.0)
    p.update(kw)
    return SmcController({"z": SmcAxisParams(**p)}, ONLY_Z)


def step_z(c: Controller, e: float, e_dot: float, dt: float = DT, sat: bool = False) -> float:
    ev, edv = np.zeros(6), np.zeros(6)
    ev[Z], edv[Z] = e, e_dot
    s = np.zeros(6, dtype=bool)
    s[Z] = sat
    return float(c.update(ev, edv, np.zeros(6), dt, s)[Z])


# ----------------------------------------------------------------------------- the law


@pytest.mark.parametrize(
    ("K", "beta", "sigma0", "e", "e_dot"),
    [
        (50.0, 3.0, 3.0, 0.1, 0.02),  # σ = 0.32, τ = 50 tanh(0.96)
        (50.0, 3.0, 3.0, -0.1, 0.0),  # odd in σ
        (8.0, 3.0, 3.0, 0.35, 0.0),  # yaw-like: σ = 1.05, almost K
        (200.0, 1.0, 10.0, 0.0, 0.0),  # on the surface: 0
    ],
)
def test_law_by_hand(K: float, beta: float, sigma0: float, e: float, e_dot: float) -> None:
    c = smc(K=K, beta=beta, sigma0=sigma0)
    sigma = e_dot + beta * e
    assert step_z(c, e, e_dot) == pytest.approx(K * math.tanh(sigma0 * sigma), rel=1e-15, abs=1e-15)
    assert c.sigma[Z] == pytest.approx(sigma)


@pytest.mark.parametrize("seed", range(5))
def test_equals_rac_with_zero_gamma_step_for_step(seed: int) -> None:
    rng = np.random.default_rng(seed)
    K = rng.uniform(1.0, 300.0, 6)
    beta = rng.uniform(0.1, 5.0, 6)
    sigma0 = rng.uniform(0.5, 10.0, 6)
    s = SmcController({a: SmcAxisParams(K[i], beta[i], sigma0[i]) for i, a in enumerate(AXES)}, ALL)
    # Γ = 0 and Λ(0) = K strictly above the floor λ: eq. (14) gives Λ̇ = 0 on every step
    r = RacController(
        {
            a: RacAxisParams(
                Lambda0=K[i],
                Gamma=0.0,
                sigma0=sigma0[i],
                mu=0.01,
                gamma=0.15,
                lambda_min=K[i] / 2,
                beta=beta[i],
                Lambda_max=2 * K[i],
            )
            for i, a in enumerate(AXES)
        },
        ALL,
    )
    for _ in range(300):
        e = rng.normal(0.0, 0.3, 6)
        e_dot = rng.normal(0.0, 0.2, 6)
        sat = rng.random(6) < 0.2
        dt = float(rng.choice([DT, DT, DT, 0.0, 0.01]))
        np.testing.assert_array_equal(
            s.update(e, e_dot, np.zeros(6), dt, sat), r.update(e, e_dot, np.zeros(6), dt, sat)
        )
        np.testing.assert_array_equal(s.telemetry()["sigma"], r.telemetry()["sigma"])
    np.testing.assert_array_equal(r.telemetry()["Lambda"], K)


# ----------------------------------------------------------------------------- bad input, dt, flags


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_gives_zero_and_keeps_sigma(bad: float) -> None:
    c = SmcController(
        {"z": SmcAxisParams(50.0, 3.0, 3.0), "yaw": SmcAxisParams(8.0, 3.0, 3.0)},
        [a in ("z", "yaw") for a in AXES],
    )
    step_z(c, 0.1, 0.02)
    before = c.sigma[Z]
    for e, e_dot in ((bad, 0.0), (0.1, bad)):
        ev, edv = np.zeros(6), np.zeros(6)
        ev[Z], edv[Z] = e, e_dot
        ev[YAW] = 0.2
        tau = c.update(ev, edv, np.zeros(6), DT, np.zeros(6, dtype=bool))
        assert tau[Z] == 0.0
        assert tau[YAW] == pytest.approx(8.0 * math.tanh(3.0 * 0.6))  # the other axis still flies
        assert np.all(np.isfinite(tau))
        assert c.sigma[Z] == before


@pytest.mark.parametrize("dt", [math.nan, math.inf, -math.inf])
def test_non_finite_dt_gives_zero_everywhere(dt: float) -> None:
    c = smc()
    step_z(c, 0.1, 0.0)
    assert step_z(c, 0.2, 0.0, dt=dt) == 0.0
    assert c.sigma[Z] == pytest.approx(0.3)


@pytest.mark.parametrize("dt", [0.0, -0.05, 0.01, 1.0])
def test_static_law_ignores_dt(dt: float) -> None:
    assert step_z(smc(), 0.1, 0.02, dt=dt) == pytest.approx(50.0 * math.tanh(3.0 * 0.32))


def test_saturation_changes_nothing() -> None:
    assert step_z(smc(), 0.1, 0.02, sat=True) == step_z(smc(), 0.1, 0.02, sat=False)
    with pytest.raises(ValueError, match="saturation flags"):
        smc().update(np.zeros(6), np.zeros(6), np.zeros(6), DT, np.zeros(5, dtype=bool))


def test_inactive_axis_and_axis_without_params() -> None:
    c = smc()
    c.set_active([False] * 6)
    assert step_z(c, 1.0, 1.0) == 0.0
    c.set_active(ALL)
    assert c.active == tuple(ONLY_Z)
    tau = c.update(np.ones(6), np.ones(6), np.zeros(6), DT, np.zeros(6, dtype=bool))
    assert np.count_nonzero(tau) == 1


def test_live_gain_change_and_reset() -> None:
    c = smc()
    step_z(c, 0.1, 0.0)
    c.set_axis_params("z", SmcAxisParams(K=100.0, beta=3.0, sigma0=3.0))
    assert step_z(c, 0.1, 0.0) == pytest.approx(100.0 * math.tanh(0.9))
    c.reset()
    assert c.sigma[Z] == 0.0
    assert step_z(c, 0.1, 0.0) == pytest.approx(100.0 * math.tanh(0.9))  # K is a parameter, not state


@pytest.mark.parametrize("bad", [{"K": 0.0}, {"beta": math.nan}, {"sigma0": -1.0}, {"K": math.inf}])
def test_bad_params_rejected(bad: dict[str, float]) -> None:
    p = dict(K=50.0, beta=3.0, sigma0=3.0)
    p.update(bad)
    with pytest.raises(ValueError, match=f"axis z: {next(iter(bad))}"):
        smc().set_axis_params("z", SmcAxisParams(**p))
    with pytest.raises(ValueError, match="SmcAxisParams"):
        smc().set_axis_params("z", object())


# ----------------------------------------------------------------------------- config and factory


@pytest.mark.parametrize("vehicle", ["leonard", "bluerov2_heavy"])
def test_config_and_factory(vehicle: str) -> None:
    ap = load_vehicle(vehicle).autopilot
    assert set(ap.smc) == set(AXES)
    c = make_controller("smc", ap, [a in ("z", "yaw") for a in AXES])
    assert isinstance(c, SmcController) and c.name == "smc"
    assert c.telemetry()["sigma"].shape == (6,)


# ----------------------------------------------------------------------------- closed loop

# Measured on leonard with the gains `autopilot tune` wrote, paper-reference, seed 1 (in-process
# lockstep SITL): z 0.0079 m, yaw 0.0267 rad. Retuning the vehicle file means measuring again.
SMC_RMSE_Z_M = 0.0079
SMC_RMSE_YAW_RAD = 0.0267


def test_paper_reference_on_leonard() -> None:
    r = fly_scenario(load_vehicle("leonard"), "paper-reference", controller="smc", seed=1)
    assert r.completed and r.controller == "smc"
    assert r.axes["z"]["rmse"] <= 1.1 * SMC_RMSE_Z_M
    assert r.axes["yaw"]["rmse"] <= 1.1 * SMC_RMSE_YAW_RAD
