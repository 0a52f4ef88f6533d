"""ArduSub baseline: its pieces by hand, the cascade's feed-forward, filters and anti-windup, the
vehicle's authority, bad input, and a closed loop."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from autopilot.config import AXES, CONFIG_DIR, ArdusubAxisParams, ConfigError, load_vehicle
from autopilot.control import ArdusubController, Controller, make_controller
from autopilot.control.ardusub import (
    ARDUSUB_DEFAULTS,
    THROTTLE_HOVER,
    lowpass_alpha,
    pure_axis_authority,
    sqrt_controller,
    vehicle_authority,
)
from autopilot.flight import fly_scenario

X, Z, YAW = AXES.index("x"), AXES.index("z"), AXES.index("yaw")
DT = 0.05
A2 = DT / (DT + 1.0 / (2.0 * math.pi * 2.0))
"""α of the 2 Hz throttle filter at 20 Hz, ≈ 0.3859."""
LEONARD = load_vehicle("leonard")
A_Z = 3 * 16.6
"""Leonard's vertical authority: three vertical thrusters share a pure z force equally, and
pushing down runs them in reverse (16.6 N each)."""
A_YAW = 2 * 0.29 * 16.6
"""Leonard's yaw authority: T1/T2 at y = ∓0.29 m, one of them in reverse."""


def ads(axis: str, **kw: float) -> ArdusubAxisParams:
    base = dataclasses.replace(ARDUSUB_DEFAULTS[axis], authority=10.0)
    return dataclasses.replace(base, **kw)


def controller(**params: ArdusubAxisParams) -> ArdusubController:
    return ArdusubController(dict(params), [a in params for a in AXES])


def step(c: Controller, i: int, e: float, e_dot: float, dt: float = DT, sat: bool = False) -> float:
    ev, edv = np.zeros(6), np.zeros(6)
    ev[i], edv[i] = e, e_dot
    s = np.zeros(6, dtype=bool)
    s[i] = sat
    return float(c.update(ev, edv, np.zeros(6), dt, s)[i])


# z with every filter off and P-only stages: u = 2 · 0.5 · (e + ė + ë) = e + ė + ë
PLAIN_Z = dict(
    pos_p=1.0,
    accel_max=0.0,
    vel_p=1.0,
    vel_i=0.0,
    vel_d=0.0,
    vel_flt_t_hz=0.0,
    vel_flt_e_hz=0.0,
    vel_flt_d_hz=0.0,
    acc_p=0.5,
    acc_i=0.0,
    acc_d=0.0,
    acc_flt_e_hz=0.0,
    acc_flt_d_hz=0.0,
    authority=50.0,
)


# ----------------------------------------------------------------------------- ArduPilot's pieces


@pytest.mark.parametrize(
    ("error", "p", "a", "dt", "expected"),
    [
        (0.1, 3.0, 1.0, 0.0, 0.3),  # linear inside a/P² = 1/9
        (1 / 9, 3.0, 1.0, 0.0, 1 / 3),  # the boundary: P e = √(2a(e − a/(2P²)))
        (0.5, 3.0, 1.0, 0.0, math.sqrt(2 * (0.5 - 1 / 18))),  # square root beyond
        (-0.5, 3.0, 1.0, 0.0, -math.sqrt(2 * (0.5 - 1 / 18))),  # odd
        (0.2, 3.0, 0.0, 0.0, 0.6),  # no acceleration limit: plain P
        (0.5, 0.0, 2.0, 0.0, math.sqrt(2.0)),  # no P: pure square root √(2 a e)
        (0.1, 30.0, 0.0, DT, 2.0),  # clamped to |e|/dt = 2 (P e = 3 would overshoot in one step)
        (0.1, 3.0, 1.0, DT, 0.3),  # the clamp is inactive when P < 1/dt
    ],
)
def test_sqrt_controller(error: float, p: float, a: float, dt: float, expected: float) -> None:
    assert sqrt_controller(error, p, a, dt) == pytest.approx(expected, rel=1e-12)


def test_sqrt_controller_slope_is_continuous() -> None:
    p, a = 6.0, math.radians(120.0)
    edge = a / p**2
    h = 1e-7
    assert (sqrt_controller(edge + h, p, a, 0.0) - sqrt_controller(edge, p, a, 0.0)) / h == pytest.approx(
        p, rel=1e-5
    )


@pytest.mark.parametrize(
    ("dt", "hz", "expected"),
    [
        (0.05, 2.0, A2),
        (0.0025, 20.0, 0.0025 / (0.0025 + 1 / (40 * math.pi))),
        (0.05, 0.0, 1.0),  # 0 Hz: no filter
        (0.0, 5.0, 0.0),  # a repeated sample holds the filter
        (-0.05, 5.0, 0.0),
    ],
)
def test_lowpass_alpha(dt: float, hz: float, expected: float) -> None:
    assert lowpass_alpha(dt, hz) == pytest.approx(expected, rel=1e-12)


# ----------------------------------------------------------------------------- the cascade


def test_throttle_low_pass_on_z() -> None:
    c = controller(z=ads("z", **PLAIN_Z))
    for k in range(1, 11):
        assert step(c, Z, 0.1, 0.0) == pytest.approx(50.0 * 0.1 * (1.0 - (1.0 - A2) ** k), rel=1e-12)


def test_no_output_filter_on_x() -> None:
    c = controller(x=ads("x", **PLAIN_Z))
    assert step(c, X, 0.1, 0.0) == pytest.approx(50.0 * 0.1, rel=1e-12)


def test_reference_velocity_is_fed_forward() -> None:
    # v_target − v = P·e + ė: a moving reference (e = 0, ė = 0.1) asks what e = 0.1/P would
    z = dataclasses.replace(ARDUSUB_DEFAULTS["z"], authority=A_Z)
    assert step(controller(z=z), Z, 0.0, 0.1) == pytest.approx(
        step(controller(z=z), Z, 0.1 / 3.0, 0.0), rel=1e-12
    )
    # and by hand: PSC_VELZ_P 8 → 0.8 m/s²; ACCZ P 0.05 and I 0.01·0.8·dt; ×2 bidirectional; 2 Hz
    thr = 0.05 * 0.8 + 0.01 * 0.8 * DT
    assert step(controller(z=z), Z, 0.0, 0.1) == pytest.approx(A2 * 2.0 * thr * A_Z, rel=1e-12)
    # yaw: ATC_RAT_YAW P 0.18 and I 0.018 on a 0.1 rad/s rate error, no output filter
    yaw = dataclasses.replace(ARDUSUB_DEFAULTS["yaw"], authority=A_YAW)
    out = 0.18 * 0.1 + 0.018 * 0.1 * DT
    assert step(controller(yaw=yaw), YAW, 0.0, 0.1) == pytest.approx(out * A_YAW, rel=1e-12)


def test_rate_integrator_freezes_while_saturated_and_may_unwind() -> None:
    c = controller(yaw=ads("yaw"))
    for _ in range(20):
        step(c, YAW, 0.0, 0.1)
    I = c.vel_integrator[YAW]
    assert I == pytest.approx(20 * 0.018 * 0.1 * DT)
    step(c, YAW, 0.0, 0.1, sat=True)  # growing further is refused
    assert c.vel_integrator[YAW] == I
    step(c, YAW, 0.0, -0.1, sat=True)  # shrinking is allowed (AC_PID)
    assert c.vel_integrator[YAW] == pytest.approx(I - 0.018 * 0.1 * DT)


def test_output_at_its_limit_counts_as_saturated() -> None:
    c = controller(yaw=ads("yaw"))
    assert step(c, YAW, 0.0, 10.0) == 10.0  # 0.18 · 10 > 1: the output is clipped at 1
    I = c.vel_integrator[YAW]
    assert I == pytest.approx(0.018 * 10.0 * DT)
    step(c, YAW, 0.0, 10.0)
    assert c.vel_integrator[YAW] == I


def test_depth_integrators_freeze_while_saturated() -> None:
    c = controller(z=ads("z", vel_i=1.0))
    for _ in range(5):
        step(c, Z, 0.02, 0.0)
    vI, aI = c.vel_integrator[Z], c.acc_integrator[Z]
    assert vI > 0.0 and aI > 0.0 and c.output[Z] > 0.0
    step(c, Z, 0.02, 0.0, sat=True)
    assert (c.vel_integrator[Z], c.acc_integrator[Z]) == (vI, aI)
    step(c, Z, -0.02, 0.0, sat=True)  # an error against the limit may integrate (unwind)
    assert c.vel_integrator[Z] < vI


def test_depth_integrator_clamp_is_at_least_hover() -> None:
    # PSC_ACCZ_IMAX 0.1 throttle, but ArduSub lets the integrator reach the hover throttle
    c = controller(z=ads("z"), x=ads("x"))
    c.acc_integrator[Z] = c.acc_integrator[X] = 0.4
    c.set_axis_params("z", ads("z"))
    c.set_axis_params("x", ads("x"))
    assert c.acc_integrator[Z] == 0.4 and THROTTLE_HOVER == 0.5
    assert c.acc_integrator[X] == 0.1


def test_output_is_bounded_by_the_authority() -> None:
    ap = LEONARD.autopilot
    c = make_controller("ardusub", ap, [True] * 6)
    rng = np.random.default_rng(3)
    for _ in range(400):
        tau = c.update(rng.normal(0, 5, 6), rng.normal(0, 5, 6), np.zeros(6), DT, rng.random(6) < 0.3)
        for i, axis in enumerate(AXES):
            assert abs(tau[i]) <= ap.ardusub[axis].authority * (1 + 1e-12)


# ----------------------------------------------------------------------------- bad input, dt


def test_non_finite_dt_gives_zero_and_keeps_state() -> None:
    c = controller(z=ads("z"), yaw=ads("yaw"))
    step(c, Z, 0.1, 0.0)
    before = {k: v.copy() for k, v in c.telemetry().items()}
    tau = c.update(np.full(6, 0.1), np.zeros(6), np.zeros(6), math.nan, None)
    assert np.all(tau == 0.0)
    for k, v in c.telemetry().items():
        np.testing.assert_array_equal(v, before[k])


def test_zero_dt_holds_filters_and_integrators() -> None:
    cz, cy = controller(z=ads("z")), controller(yaw=ads("yaw"))
    for _ in range(5):
        tau_z = step(cz, Z, 0.1, 0.0)
        step(cy, YAW, 0.0, 0.1)
    vI, aI = cy.vel_integrator[YAW], cz.acc_integrator[Z]
    assert step(cz, Z, 0.3, 0.2, dt=0.0) == tau_z  # the 2 Hz filter holds
    assert cz.acc_integrator[Z] == aI
    # yaw has no output filter and FLTE 0: the current rate error goes straight through
    assert step(cy, YAW, 0.0, 0.2, dt=0.0) == pytest.approx((0.18 * 0.2 + vI) * 10.0, rel=1e-12)
    assert cy.vel_integrator[YAW] == vI


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_input_gives_zero_keeps_state_and_no_spike(bad: float) -> None:
    c = controller(z=ads("z"), yaw=ads("yaw"))
    for _ in range(3):
        step(c, Z, 0.1, 0.0)
    before = {k: v.copy() for k, v in c.telemetry().items()}
    e, e_dot = np.zeros(6), np.zeros(6)
    e[Z], e[YAW] = bad, 0.1
    tau = c.update(e, e_dot, np.zeros(6), DT, None)
    assert tau[Z] == 0.0 and tau[YAW] != 0.0 and np.all(np.isfinite(tau))
    np.testing.assert_array_equal(c.telemetry()["acc_integrator"][Z], before["acc_integrator"][Z])
    step(c, Z, 0.1, 0.5)  # ė jumped over the hole: no derivative is formed across it
    assert c.e_ddot[Z] == 0.0


def test_inactive_axis_and_reactivation_start_fresh() -> None:
    c = controller(z=ads("z", **PLAIN_Z))
    for _ in range(10):
        step(c, Z, 0.1, 0.0)
    c.set_active([False] * 6)
    assert step(c, Z, 1.0, 1.0) == 0.0
    c.set_active([a == "z" for a in AXES])
    # ArduSub resets its filters on re-engaging: the throttle filter starts from 0 again, ë = 0
    assert step(c, Z, 0.1, 0.3) == pytest.approx(50.0 * A2 * 0.4, rel=1e-12)


@pytest.mark.parametrize("bad", [{"authority": 0.0}, {"vel_p": -1.0}, {"acc_flt_e_hz": math.nan}])
def test_bad_params_rejected(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=f"axis z: {next(iter(bad))}"):
        controller(z=ads("z")).set_axis_params("z", ads("z", **bad))


# ----------------------------------------------------------------------------- defaults, authority


def test_defaults_are_ardusubs_in_si() -> None:
    z, yaw, roll = ARDUSUB_DEFAULTS["z"], ARDUSUB_DEFAULTS["yaw"], ARDUSUB_DEFAULTS["roll"]
    assert (z.pos_p, z.vel_p, z.vel_imax, z.accel_max) == (3.0, 8.0, 1000 / 100, 100 / 100)
    assert z.acc_p == pytest.approx(0.5 * 0.001 * 100)  # per cm/s², ×0.001 throttle → per m/s²
    assert z.acc_i == pytest.approx(0.1 * 0.001 * 100)
    assert z.acc_imax == pytest.approx(100 * 0.001)
    assert (z.vel_flt_e_hz, z.vel_flt_d_hz, z.acc_flt_e_hz) == (5.0, 5.0, 20.0)
    assert (yaw.pos_p, yaw.vel_p, yaw.vel_i, yaw.vel_imax) == (6.0, 0.18, 0.018, 0.222)
    assert yaw.accel_max == pytest.approx(math.radians(min(110000 / 100 / 2, 120)))
    assert (roll.vel_p, roll.vel_i, roll.vel_d, roll.vel_imax) == (0.135, 0.090, 0.0036, 0.444)


def test_leonard_authority_by_hand() -> None:
    assert vehicle_authority(LEONARD.thrusters, "z") == pytest.approx(A_Z, rel=1e-9)
    assert vehicle_authority(LEONARD.thrusters, "yaw") == pytest.approx(A_YAW, rel=1e-9)
    assert LEONARD.autopilot.ardusub["z"].authority == pytest.approx(49.8)
    assert LEONARD.autopilot.ardusub["yaw"].authority == pytest.approx(9.628)


@pytest.mark.parametrize(("axis", "expected"), [(0, 10.0), (2, 20.0), (5, 5.0)])
def test_pure_axis_authority_diagonal(axis: int, expected: float) -> None:
    # one thruster per axis, gains 1, 1, 2, 1, 1, 0.5; thrust −10 … +20 N: the weaker reverse binds
    T = np.diag([1.0, 1.0, 2.0, 1.0, 1.0, 0.5])
    assert pure_axis_authority(T, [-10.0] * 6, [20.0] * 6, axis) == pytest.approx(expected)


def _write(tmp_path: Path, ardusub: object) -> Path:
    data = yaml.safe_load((CONFIG_DIR / "leonard.yaml").read_text())
    data["autopilot"]["ardusub"] = ardusub
    path = tmp_path / "v.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_config_keys_are_optional_and_checked(tmp_path: Path) -> None:
    v = load_vehicle(_write(tmp_path, {"z": {"vel_p": 4.0}, "yaw": {"authority": 5.0}, "roll": None}))
    z, yaw = v.autopilot.ardusub["z"], v.autopilot.ardusub["yaw"]
    assert z == dataclasses.replace(ARDUSUB_DEFAULTS["z"], vel_p=4.0, authority=pytest.approx(A_Z))
    assert yaw == dataclasses.replace(ARDUSUB_DEFAULTS["yaw"], authority=5.0)
    assert set(v.autopilot.ardusub) == {"z", "yaw", "roll"}
    for bad, key, expected in (
        ({"z": {"vel_pp": 1.0}}, "autopilot.ardusub.z.vel_pp", "did you mean `vel_p`"),
        ({"z": {"vel_p": -1.0}}, "autopilot.ardusub.z.vel_p", ">= 0"),
        ({"heave": {}}, "autopilot.ardusub.heave", "one of the axes"),
    ):
        with pytest.raises(ConfigError) as info:
            load_vehicle(_write(tmp_path, bad))
        assert info.value.key == key and expected in info.value.expected


def test_factory_and_telemetry() -> None:
    c = make_controller("ardusub", LEONARD.autopilot, [a in ("z", "yaw") for a in AXES])
    assert isinstance(c, ArdusubController) and c.name == "ardusub"
    assert all(v.shape == (6,) for v in c.telemetry().values())


# ----------------------------------------------------------------------------- closed loop

# Measured on leonard with the gains `autopilot tune` wrote, paper-reference, seed 1 (in-process
# lockstep SITL): z 0.0031 m, yaw 0.0285 rad (ArduSub's defaults gave 0.0289 m and 0.0411 rad).
ARDUSUB_RMSE_Z_M = 0.0031
ARDUSUB_RMSE_YAW_RAD = 0.0285


def test_paper_reference_on_leonard() -> None:
    r = fly_scenario(LEONARD, "paper-reference", controller="ardusub", seed=1)
    assert r.completed and r.controller == "ardusub"
    assert r.axes["z"]["rmse"] <= 1.1 * ARDUSUB_RMSE_Z_M
    assert r.axes["yaw"]["rmse"] <= 1.1 * ARDUSUB_RMSE_YAW_RAD
