"""The SITL plant (sitl.plant): Fossen's eq. (2) integrated with RK4, thrusters with a lag."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from autopilot.config import CONFIG_DIR, PlantConfig, load_vehicle
from autopilot.kinematics import rotation_nb
from autopilot.thrusters import ThrustCurve
from sitl.plant import NU_DIVERGED, Plant, PlantDiverged, _make_derivative, plant_params, state_derivative

VEHICLES = ("leonard", "bluerov2_heavy")
PLANTS = {v: load_vehicle(v).plant for v in VEHICLES}
LEONARD = PLANTS["leonard"]
REFERENCE_RATE_HZ = 2000.0
"""RK4 rate of the reference trajectories the default integration is checked against."""
OFF_GRID_ATOL = {20.0: 3e-6, 30.0: 5e-7, 40.0: 2e-7}
"""rate → allowed |η − η_ref| (m, rad) after 40 samples of 0.0513 s (measured 2.3e-6, 3.5e-7, 1.4e-7)."""


def neutral_variant(cfg: PlantConfig) -> PlantConfig:
    """The same vehicle trimmed neutrally buoyant (B = W)."""
    return dataclasses.replace(cfg, buoyancy_n=cfg.weight_n)


def with_thrusters(cfg: PlantConfig, **changes: object) -> PlantConfig:
    """The plant with its ThrusterConfig replaced field by field (how perturbed plants are built)."""
    return dataclasses.replace(cfg, thrusters=dataclasses.replace(cfg.thrusters, **changes))


def run(plant: Plant, pwm: np.ndarray | None, seconds: float, dt_s: float = 0.05) -> list[np.ndarray]:
    """Advance in samples of dt_s; return [η; ν] after each."""
    out = []
    for _ in range(round(seconds / dt_s)):
        plant.step(pwm, dt_s)
        out.append(np.concatenate([plant.state.eta, plant.state.nu]))
    return out


def relative_kinetic_energy(plant: Plant) -> float:
    """½ ν_rᵀ M ν_r with ν_r = ν − [Rᵀ v_c; 0] (the current constant in the earth frame)."""
    eta, nu = plant.state.eta, plant.state.nu
    R = rotation_nb(eta[3], eta[4], eta[5])
    nu_r = nu - np.concatenate([R.T @ np.asarray(plant.cfg.current_m_s), np.zeros(3)])
    return 0.5 * nu_r @ plant.params.M @ nu_r


def attitude_error_rad(eta_a: np.ndarray, eta_b: np.ndarray) -> float:
    """Angle of the rotation R_bᵀ R_a between two attitudes (robust for small angles)."""
    Rd = rotation_nb(*eta_b[3:6]).T @ rotation_nb(*eta_a[3:6])
    axis_sin = 0.5 * np.array([Rd[2, 1] - Rd[1, 2], Rd[0, 2] - Rd[2, 0], Rd[1, 0] - Rd[0, 1]])
    return math.atan2(float(np.linalg.norm(axis_sin)), 0.5 * (np.trace(Rd) - 1.0))


def energy(cfg: PlantConfig, plant: Plant) -> float:
    """½ νᵀ M ν + U(η) for B = W, r_b = 0, r_g = (0, 0, z_g): U = z_g W (1 − cos φ cos θ)."""
    nu, eta = plant.state.nu, plant.state.eta
    zg = cfg.r_g_m[2]
    return 0.5 * nu @ plant.params.M @ nu + zg * cfg.weight_n * (1 - math.cos(eta[3]) * math.cos(eta[4]))


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_fast_derivative_matches_the_matrix_form(vehicle: str) -> None:
    """The float transcription equals eq. (2) written with M, C(ν), D(ν), g(η) matrices."""
    cfg = dataclasses.replace(
        PLANTS[vehicle], r_g_m=(0.01, -0.02, 0.05), r_b_m=(0.003, 0.004, -0.01), current_m_s=(0.2, -0.1, 0.05)
    )
    params = dataclasses.replace(plant_params(cfg), wrench_earth=np.array([3.0, -2.0, 5.0, 0.5, -0.3, 0.7]))
    fast = _make_derivative(params)
    rng = np.random.default_rng(4)
    for _ in range(50):
        x = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-0.6, 0.6, 3), rng.uniform(-1, 1, 6)])
        x[2] = rng.uniform(-0.15, 0.5)  # across the surface band
        tau = rng.uniform(-30, 30, 6)
        ref = state_derivative(0.0, x, tau, params)
        got = fast(x.tolist(), tau.tolist(), [0.0] * 6, 0.0)
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10)


ENERGY_DRIFT_MAX = 1e-6
"""Relative drift of ½ ν_rᵀ M ν_r over 20 s at the default 40 Hz RK4 (measured ≤ 8.4e-7; the
plant without the M_A ν̇_c term drifts by several times the initial energy)."""


@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("r_g_m", [(0.0, 0.0, 0.0), (0.01, -0.02, 0.05)])
def test_passive_in_a_uniform_current(vehicle: str, r_g_m: tuple[float, float, float]) -> None:
    """D = 0, no restoring (W = B, r_b = r_g), τ = 0, a constant 0.2 m/s current: spinning and
    translating freely, ½ ν_rᵀ M ν_r is conserved (Fossen's Property 8.1: the equation
    reduces to M ν̇_r + C(ν_r) ν_r = 0 with C skew-symmetric, given the M_A ν̇_c term)."""
    base = PLANTS[vehicle]
    cfg = dataclasses.replace(
        base,
        linear_damping=(0.0,) * 6,
        quadratic_damping=(0.0,) * 6,
        buoyancy_n=base.weight_n,
        r_g_m=r_g_m,
        r_b_m=r_g_m,
        current_m_s=(0.16, -0.1, 0.06),
    )
    assert np.linalg.norm(cfg.current_m_s) == pytest.approx(0.2, abs=0.005)
    plant = Plant(cfg, eta0=[0, 0, 5.0, 0.1, -0.05, 0.5], nu0=[0.2, -0.1, 0.05, 0.1, -0.05, 2.0])
    nu0 = plant.state.nu.copy()
    E0 = relative_kinetic_energy(plant)
    drift, max_pitch, max_dnu = 0.0, 0.0, 0.0
    for _ in range(400):  # 20 s
        plant.step(None, 0.05)
        drift = max(drift, abs(relative_kinetic_energy(plant) - E0) / E0)
        max_pitch = max(max_pitch, abs(plant.state.eta[4]))
        max_dnu = max(max_dnu, float(np.max(np.abs(plant.state.nu - nu0))))
    assert drift < ENERGY_DRIFT_MAX, f"½ ν_rᵀ M ν_r drifted by {drift:.2e} of its initial value"
    assert max_dnu > 0.1  # the motion is not trivial: the current and the spin reshape ν
    assert max_pitch < math.radians(60.0)  # away from the Euler-angle singularity


def test_leonard_floats_at_the_surface() -> None:
    """B > W: released at the surface it settles where B·(1 + z/band) = W."""
    cfg = LEONARD
    plant = Plant(cfg)
    run(plant, None, 30.0)
    z_eq = -(1.0 - cfg.weight_n / cfg.buoyancy_n) * cfg.surface_band_m
    assert z_eq == pytest.approx(-0.0032, abs=2e-4)
    assert plant.state.eta[2] == pytest.approx(z_eq, abs=5e-4)
    assert abs(plant.state.nu[2]) < 2e-3
    np.testing.assert_allclose(plant.state.eta[3:], 0.0, atol=1e-9)


def test_leonard_rises_from_depth() -> None:
    plant = Plant(LEONARD, eta0=[0, 0, 2.0, 0, 0, 0])
    traj = run(plant, None, 2.0)
    assert traj[-1][2] < 2.0 - 0.2  # 9 N of floatability lifts it by tens of cm per second
    assert traj[-1][8] < 0.0  # heave speed upward


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_neutral_vehicle_stays_put_at_depth(vehicle: str) -> None:
    eta0 = [1.0, -2.0, 3.0, 0.0, 0.0, 0.4]
    plant = Plant(neutral_variant(PLANTS[vehicle]), eta0=eta0)
    run(plant, None, 5.0)
    np.testing.assert_allclose(plant.state.eta, eta0, atol=1e-12)
    np.testing.assert_allclose(plant.state.nu, 0.0, atol=1e-12)


@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("axis", [3, 4])
def test_passively_stable_in_roll_and_pitch(vehicle: str, axis: int) -> None:
    """Released at 20° it swings back towards level (CB above CG)."""
    eta0 = np.array([0, 0, 3.0, 0, 0, 0])
    eta0[axis] = math.radians(20.0)
    plant = Plant(neutral_variant(PLANTS[vehicle]), eta0=eta0)
    traj = np.array(run(plant, None, 20.0))
    angle = traj[:, axis]
    assert np.max(np.abs(angle)) <= math.radians(20.0) + 1e-9
    assert np.max(np.abs(angle[-40:])) < math.radians(6.0)
    assert abs(angle[-1]) < math.radians(20.0) / 4


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_free_surge_decay(vehicle: str) -> None:
    """Thrusters neutral, no current: surge decays monotonically and energy never increases."""
    cfg = dataclasses.replace(neutral_variant(PLANTS[vehicle]), r_b_m=(0.0, 0.0, 0.0))
    if cfg.r_g_m[2] == 0.0:  # keep a restoring moment so U(η) is the only potential
        cfg = dataclasses.replace(cfg, r_g_m=(0.0, 0.0, 0.01))
    plant = Plant(cfg, eta0=[0, 0, 3.0, 0, 0, 0], nu0=[0.8, 0, 0, 0, 0, 0])
    u, E = [], [energy(cfg, plant)]
    for _ in range(200):
        plant.step(None, 0.05)
        u.append(plant.state.nu[0])
        E.append(energy(cfg, plant))
    assert np.all(np.diff(u) < 0.0)
    assert 0.0 < u[-1] < 0.2
    assert np.all(np.diff(E) <= 1e-9 * E[0])
    assert E[-1] < 0.1 * E[0]


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_constant_vertical_thrust_reaches_the_damping_balance(vehicle: str) -> None:
    """Steady heave speed w solves Z_w w + Z_|w|w w|w| = net force (neutral buoyancy)."""
    cfg = neutral_variant(PLANTS[vehicle])
    curve = ThrustCurve(cfg.thrusters.curve, cfg.thrusters.pwm)
    T = cfg.thrusters.effectiveness_matrix()
    vertical = np.abs(T[2]) > 0.5
    f_each = 0.6 * curve.f_max_n
    # each vertical pushes up (−z) with the same force, whichever way it is mounted
    thrust = np.where(vertical, -f_each * T[2], 0.0)
    pwm = curve.pwm_us(thrust)
    tau = T @ curve.thrust_n(pwm)
    np.testing.assert_allclose(tau[[0, 1, 3, 4, 5]], 0.0, atol=1e-9)
    Z = tau[2]
    assert Z < 0.0
    plant = Plant(cfg, eta0=[0, 0, 20.0, 0, 0, 0])
    run(plant, pwm, 10.0)
    w = plant.state.nu[2]
    lin, quad = cfg.linear_damping[2], cfg.quadratic_damping[2]
    w_expected = -(-lin + math.sqrt(lin**2 + 4 * quad * abs(Z))) / (2 * quad)
    assert w == pytest.approx(w_expected, rel=0.02)
    np.testing.assert_allclose(plant.state.eta[3:], 0.0, atol=1e-6)


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_thrust_lag_is_first_order(vehicle: str) -> None:
    cfg = PLANTS[vehicle]
    plant = Plant(cfg)
    curve = ThrustCurve(cfg.thrusters.curve, cfg.thrusters.pwm)
    pwm = np.full(cfg.thrusters.count, 1700.0)
    f_c = curve.thrust_n(pwm)
    tc = cfg.thrusters.time_constant_s
    plant.step(pwm, tc)
    np.testing.assert_allclose(plant.state.thrust_n, f_c * (1 - math.exp(-1.0)), rtol=1e-12)
    plant.step(pwm, 2 * tc)
    np.testing.assert_allclose(plant.state.thrust_n, f_c * (1 - math.exp(-3.0)), rtol=1e-12)
    plant.step(None, tc)  # back to neutral: decays from there
    np.testing.assert_allclose(plant.state.thrust_n, f_c * (1 - math.exp(-3.0)) * math.exp(-1.0), rtol=1e-12)


def test_steps_that_are_not_a_multiple_of_the_integrator_step() -> None:
    """0.0513 s in one call ≈ 0.05 s + 0.0013 s (the last sub-step is shorter)."""
    pwm = np.array([1700, 1400, 1600, 1650, 1450, 1550.0])
    a = Plant(LEONARD, eta0=[0, 0, 1, 0.1, 0, 0])
    b = Plant(LEONARD, eta0=[0, 0, 1, 0.1, 0, 0])
    for _ in range(20):
        a.step(pwm, 0.0513)
        b.step(pwm, 0.05)
        b.step(pwm, 0.0013)
    np.testing.assert_allclose(a.state.eta, b.state.eta, atol=1e-9)
    np.testing.assert_allclose(a.state.nu, b.state.nu, atol=1e-9)
    np.testing.assert_allclose(a.state.thrust_n, b.state.thrust_n, rtol=1e-12)


@pytest.mark.parametrize("rate_hz", [20.0, 30.0, 40.0])
def test_sample_periods_off_the_integrator_grid(rate_hz: float) -> None:
    """Samples of 0.0513 s (not a multiple of the RK4 step; at 30 Hz not even 50 ms is) stay
    within micrometres of a 2 kHz reference: the shorter last sub-step costs no accuracy."""
    pwm = np.array([1700, 1400, 1600, 1650, 1450, 1550.0])
    cfg = dataclasses.replace(LEONARD, integrator_rate_hz=rate_hz)
    a = Plant(cfg, eta0=[0, 0, 1, 0.1, 0, 0])
    ref = Plant(dataclasses.replace(cfg, integrator_rate_hz=REFERENCE_RATE_HZ), eta0=[0, 0, 1, 0.1, 0, 0])
    for _ in range(40):
        a.step(pwm, 0.0513)
        ref.step(pwm, 0.0513)
    assert np.linalg.norm(ref.state.eta[:3]) > 0.5  # it moved
    np.testing.assert_allclose(a.state.eta, ref.state.eta, atol=OFF_GRID_ATOL[rate_hz])
    np.testing.assert_allclose(a.state.thrust_n, ref.state.thrust_n, rtol=1e-12)


def test_nan_short_or_missing_pwm_is_neutral() -> None:
    ref = Plant(LEONARD, eta0=[0, 0, 1, 0, 0, 0])
    ref.step(np.full(6, 1500.0), 0.5)
    for pwm in (None, np.full(6, math.nan), [1500.0, math.nan], [], np.full(9, math.nan)):
        p = Plant(LEONARD, eta0=[0, 0, 1, 0, 0, 0])
        p.step(pwm, 0.5)
        np.testing.assert_array_equal(p.state.eta, ref.state.eta)
        np.testing.assert_array_equal(p.state.thrust_n, 0.0)


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_thruster_efficiency_scales_the_delivered_thrust(vehicle: str) -> None:
    """ε per thruster: each delivers ε × the curve's thrust (through the lag), so the vehicle
    feels τ = T diag(ε) f_curve; the geometric T (the allocator's belief) is unchanged."""
    cfg = neutral_variant(PLANTS[vehicle])
    thr = cfg.thrusters
    eff = np.ones(thr.count)
    eff[3], eff[0] = 0.7, 1.2
    layout = tuple(dataclasses.replace(t, efficiency=float(e)) for t, e in zip(thr.layout, eff, strict=True))
    pwm = np.linspace(1700.0, 1300.0, thr.count)  # every one outside the dead band
    f_curve = ThrustCurve(thr.curve, thr.pwm).thrust_n(pwm)
    T = thr.effectiveness_matrix()
    # with the lag: the thrust state is what each thruster delivers
    lagged = Plant(with_thrusters(cfg, layout=layout), eta0=[0, 0, 5, 0, 0, 0])
    tc = thr.time_constant_s
    lagged.step(pwm, tc)
    np.testing.assert_allclose(lagged.state.thrust_n, eff * f_curve * (1 - math.exp(-1.0)), rtol=1e-12)
    # without the lag, at rest: ν̇ = M⁻¹ T diag(ε) f_curve
    weak_cfg = with_thrusters(cfg, layout=layout, time_constant_s=0.0)
    weak = Plant(weak_cfg, eta0=[0, 0, 5, 0, 0, 0])
    nominal = Plant(with_thrusters(cfg, time_constant_s=0.0), eta0=[0, 0, 5, 0, 0, 0])
    weak.step(pwm, 1e-6)
    nominal.step(pwm, 1e-6)
    np.testing.assert_allclose(weak.state.thrust_n, eff * f_curve, rtol=1e-12)
    np.testing.assert_allclose(nominal.state.thrust_n, f_curve, rtol=1e-12)
    expected = np.linalg.solve(weak.params.M, T @ np.diag(eff) @ f_curve)
    np.testing.assert_allclose(weak.nu_dot, expected, rtol=1e-4, atol=1e-6)
    assert np.max(np.abs(weak.nu_dot - nominal.nu_dot)) > 0.01
    np.testing.assert_array_equal(weak_cfg.thrusters.effectiveness_matrix(), T)
    for bad in (0.0, -0.5, math.nan):
        broken = tuple(dataclasses.replace(t, efficiency=bad) if i == 1 else t for i, t in enumerate(layout))
        with pytest.raises(ValueError, match="efficiency"):
            Plant(with_thrusters(cfg, layout=broken))


def test_a_plant_file_with_its_own_thrusters_is_honoured(tmp_path: Path) -> None:
    """--plant FILE with a ``thrusters:`` section: its dead band, lag and efficiencies drive the
    plant (the autopilot keeps the vehicle file's thrusters); a dataclasses.replace'd
    PlantConfig with the same changes behaves identically."""
    data = yaml.safe_load((CONFIG_DIR / "leonard.yaml").read_text())
    data["thrusters"]["curve"]["deadband_us"] = 60
    data["thrusters"]["time_constant_s"] = 0.3
    data["thrusters"]["layout"][3]["efficiency"] = 0.5
    path = tmp_path / "fouled_leonard.yaml"
    path.write_text(yaml.safe_dump(data))
    v = load_vehicle("leonard", path)
    assert v.thrusters == load_vehicle("leonard").thrusters
    thr = v.plant.thrusters
    assert (thr.curve.deadband_us, thr.time_constant_s) == (60.0, 0.3)
    assert [t.efficiency for t in thr.layout] == [1.0, 1.0, 1.0, 0.5, 1.0, 1.0]
    base = LEONARD.thrusters
    layout = list(base.layout)
    layout[3] = dataclasses.replace(layout[3], efficiency=0.5)
    replaced = with_thrusters(
        LEONARD,
        curve=dataclasses.replace(base.curve, deadband_us=60.0),
        time_constant_s=0.3,
        layout=tuple(layout),
    )
    assert replaced == v.plant
    in_new_band = np.full(6, 1500.0 + 40.0)  # outside Leonard's 25 µs dead band, inside 60 µs
    pwm = np.full(6, 1700.0)
    f_c = ThrustCurve(thr.curve, thr.pwm).thrust_n(pwm) * [1, 1, 1, 0.5, 1, 1]
    assert np.all(ThrustCurve(base.curve, base.pwm).thrust_n(in_new_band) > 0.0)
    for cfg in (v.plant, replaced):
        plant = Plant(cfg, eta0=[0, 0, 5, 0, 0, 0])
        plant.step(in_new_band, 1.0)
        np.testing.assert_array_equal(plant.state.thrust_n, 0.0)
        plant.step(pwm, 0.3)
        np.testing.assert_allclose(plant.state.thrust_n, f_c * (1 - math.exp(-1.0)), rtol=1e-12)


def test_wrench_is_in_the_earth_frame() -> None:
    """A north force on a vehicle heading east moves it north (sway in the body frame)."""
    plant = Plant(neutral_variant(LEONARD), eta0=[0, 0, 2, 0, 0, math.pi / 2])
    plant.set_wrench([20.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    run(plant, None, 1.0)
    eta, nu = plant.state.eta, plant.state.nu
    assert eta[0] > 0.05 and abs(eta[1]) < 1e-3
    assert nu[1] < -0.05 and abs(nu[0]) < 1e-3  # heading east, north is to port (−y)
    plant.set_wrench([0, 0, 0], [0, 0, 5.0])  # torque about the down axis: yaw rate grows
    run(plant, None, 0.5)
    assert plant.state.nu[5] > 0.05


def test_accelerations_are_consistent_with_forces() -> None:
    """nu_dot after a step is M⁻¹ times the net force (here: a 30 N push down at rest)."""
    cfg = neutral_variant(LEONARD)
    plant = Plant(cfg, eta0=[0, 0, 2, 0, 0, 0])
    plant.set_wrench([0, 0, 30.0], [0, 0, 0])
    plant.step(None, 1e-6)
    expected = np.linalg.solve(plant.params.M, [0, 0, 30.0, 0, 0, 0])
    np.testing.assert_allclose(plant.nu_dot, expected, rtol=1e-4, atol=1e-6)


def test_parameter_setters() -> None:
    plant = Plant(LEONARD)
    plant.scale_damping([1, 1, 1, 1, 1, 1.9])
    plant.scale_damping([1, 1, 2, 1, 1, 1.9])  # replaces, does not compound
    np.testing.assert_allclose(plant.params.D_lin, np.array(LEONARD.linear_damping) * [1, 1, 2, 1, 1, 1.9])
    np.testing.assert_allclose(
        plant.params.D_quad, np.array(LEONARD.quadratic_damping) * [1, 1, 2, 1, 1, 1.9]
    )
    plant.set_buoyancy(3.0 * LEONARD.buoyancy_n)
    assert plant.params.B_n == pytest.approx(3.0 * LEONARD.buoyancy_n)
    for bad in (
        lambda: plant.set_buoyancy(math.nan),
        lambda: plant.set_buoyancy(-1.0),
        lambda: plant.scale_damping([1, 1, 1]),
        lambda: plant.scale_damping([1, 1, 1, 1, 1, -1]),
        lambda: plant.set_wrench([0, 0, math.nan], [0, 0, 0]),
        lambda: plant.set_wrench([0, 0], [0, 0, 0]),
        lambda: plant.step(None, -0.1),
        lambda: plant.step(None, math.nan),
        lambda: Plant(LEONARD, eta0=[0, 0, math.nan, 0, 0, 0]),
    ):
        with pytest.raises(ValueError):
            bad()


# Accuracy of the default integration against a 2 kHz RK4 reference (60 s, aggressive).
# Measured at the shipped 40 Hz: leonard 0.0034 mm / 0.0016 mrad, bluerov2_heavy 0.011 mm /
# 0.014 mrad (at 20 Hz: 0.015 mm / 0.029 mrad and 0.43 mm / 0.32 mrad). The plant must keep
# 1 mm and 0.1 mrad; the thresholds sit just above the measured errors so a regression fails.
ACCURACY_MAX = {"leonard": (5e-6, 2.5e-6), "bluerov2_heavy": (1.5e-5, 2e-5)}
"""vehicle → (position error m, attitude error rad) allowed over the whole run."""


def aggressive_pwm(cfg: PlantConfig, seconds: float = 60.0, dt_s: float = 0.05, seed: int = 3) -> np.ndarray:
    """PWM per sample for a 6-DOF manoeuvre: a wrench of slow sines plus a new random part every
    sample, mapped to thrust with T⁺ (so every thruster changes every sample).

    Forces and yaw torque of tens of N and N·m (a good part of the thrusters' authority),
    roll/pitch torques up to ~0.5 of the restoring moment W·BG (large attitude excursions
    without capsizing), and the net buoyancy trimmed out so the vehicle stays submerged.
    """
    thr = cfg.thrusters
    curve = ThrustCurve(thr.curve, thr.pwm)
    T = thr.effectiveness_matrix()
    rng = np.random.default_rng(seed)
    t = dt_s * np.arange(round(seconds / dt_s))
    f_max = curve.f_max_n
    restoring_nm = cfg.weight_n * abs(cfg.r_g_m[2] - cfg.r_b_m[2])
    amp = np.array([0.8, 0.4, 0.8, 0.0, 0.0, 0.12]) * f_max + np.array([0, 0, 0, 0.4, 0.4, 0]) * restoring_nm
    freq_hz = rng.uniform(0.1, 0.5, 6)
    phase = rng.uniform(0.0, 2.0 * math.pi, 6)
    tau = amp * (np.sin(2.0 * math.pi * freq_hz * t[:, None] + phase) + rng.uniform(-0.3, 0.3, (t.size, 6)))
    tau[:, 2] += cfg.buoyancy_n - cfg.weight_n
    pwm = curve.pwm_us(tau @ np.linalg.pinv(T).T)
    return np.clip(pwm, thr.pwm.min_us, thr.pwm.max_us)


def run_pwm(cfg: PlantConfig, pwm: np.ndarray, dt_s: float = 0.05) -> np.ndarray:
    """η after each sample, from a moving, tilted start."""
    plant = Plant(cfg, eta0=[0, 0, 20.0, 0.3, -0.2, 1.0], nu0=[0.3, -0.2, 0.1, 0.5, -0.4, 0.8])
    out = []
    for row in pwm:
        plant.step(row, dt_s)
        out.append(plant.state.eta.copy())
    return np.array(out)


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_default_integration_matches_a_fine_reference(vehicle: str) -> None:
    """Shipped integrator rate vs 2 kHz RK4, 60 s, PWM changing every sample, in a current."""
    cfg = dataclasses.replace(PLANTS[vehicle], current_m_s=(0.2, -0.1, 0.03))
    assert cfg.integrator_rate_hz == PlantConfig.integrator_rate_hz  # the shipped default
    pwm = aggressive_pwm(cfg)
    changed = np.diff(pwm, axis=0) != 0.0  # per sample and thruster (equal only when saturated)
    assert np.mean(changed) > 0.9 and np.all(np.sum(changed, axis=1) >= cfg.thrusters.count // 2)
    ref = run_pwm(dataclasses.replace(cfg, integrator_rate_hz=REFERENCE_RATE_HZ), pwm)
    got = run_pwm(cfg, pwm)
    # the manoeuvre is aggressive (large attitude excursions, yaw swept over more than 90°,
    # metres travelled) and stays submerged and away from the Euler-angle singularity
    assert np.max(np.abs(ref[:, 3])) > math.radians(20.0)
    assert math.radians(20.0) < np.max(np.abs(ref[:, 4])) < math.radians(80.0)
    assert np.ptp(np.unwrap(ref[:, 5])) > math.radians(90.0)
    assert np.ptp(ref[:, 0]) > 5.0 and np.min(ref[:, 2]) > 1.0
    pos_err_m = float(np.max(np.linalg.norm(got[:, :3] - ref[:, :3], axis=1)))
    att_err_rad = max(attitude_error_rad(a, b) for a, b in zip(got, ref, strict=True))
    pos_max, att_max = ACCURACY_MAX[vehicle]
    assert pos_max <= 1e-3 and att_max <= 1e-4  # the required bounds
    assert pos_err_m < pos_max
    assert att_err_rad < att_max


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_a_payload_off_centre_starts_at_rest_not_level(vehicle: str) -> None:
    """η(0) of the SITL (sitl.plant.initial_eta, what `autopilot scenario` and the lockstep runner
    both start from) is where the plant rests: left alone, thrusters neutral, it stays there,
    where the level start it had until 2026-12-21 swings it through tens of degrees."""
    from sitl.plant import initial_eta
    from sitl.simulator import Simulator

    shifted = dataclasses.replace(
        neutral_variant(PLANTS[vehicle]), r_g_m=tuple(np.add(PLANTS[vehicle].r_g_m, (0.02, -0.025, 0.0)))
    )
    eta0 = initial_eta(shifted, 1.0, 0.3)
    assert eta0[2] == 1.0 and eta0[5] == 0.3 and abs(eta0[3]) > 0.2 and abs(eta0[4]) > 0.1

    def swing_deg(start: list[float]) -> float:
        sim = Simulator(shifted, seed=1, eta0=start)
        worst = 0.0
        for _ in range(100):  # 5 s, neutral
            sim.advance(None, 0.05)
            worst = max(worst, float(np.abs(sim.truth.eta[3:5] - np.asarray(eta0[3:5])).max()))
        return math.degrees(worst)

    assert swing_deg(eta0) < 1e-9  # measured 3e-15 (leonard) and 1e-14 (bluerov2_heavy)
    # from level it swings through at least its rest tilt (measured: 26.3° of 26.6°, 67.7° of 68.2°)
    rest_deg = math.degrees(max(abs(eta0[3]), abs(eta0[4])))
    assert swing_deg([0.0, 0.0, 1.0, 0.0, 0.0, 0.3]) > 0.95 * rest_deg
    # the nominal vehicle has its CG under its centre of buoyancy: it rests level
    assert initial_eta(PLANTS[vehicle]) == [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]


def test_a_diverging_integration_stops_with_plant_diverged_not_a_nan() -> None:
    # a surge damping no vehicle has: the fixed-step RK4 at 40 Hz is unstable (h·d/m ≫ 2.8)
    stiff = dataclasses.replace(LEONARD, linear_damping=(1e9, *LEONARD.linear_damping[1:]))
    plant = Plant(stiff)
    with pytest.raises(PlantDiverged, match=r"integration diverged .*integrator_rate_hz = 40 Hz"):
        for _ in range(40):
            plant.step(np.full(6, 1600.0), 0.05)
    # Leonard itself at full thrust for 10 s stays far from the bound
    plant = Plant(LEONARD)
    for _ in range(200):
        plant.step(np.full(6, 1900.0), 0.05)
    assert np.max(np.abs(plant.state.nu)) < 0.01 * NU_DIVERGED


def test_a_diverging_plant_ends_a_lockstep_flight_incomplete_with_the_reason() -> None:
    from autopilot.flight import fly_scenario

    config = load_vehicle("leonard")
    stiff = dataclasses.replace(config.plant, linear_damping=(1e9, *config.plant.linear_damping[1:]))
    r = fly_scenario(config, "paper-reference", plant=stiff)
    assert not r.completed and r.sim_s < 1.0
    assert r.diverged is not None and "integration diverged" in r.diverged
    assert fly_scenario(config, "paper-reference").diverged is None
