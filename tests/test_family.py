"""Plant families (sitl/family.py) and the scenarios' relative disturbances (sitl/scenarios.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from autopilot.allocation import axis_authority
from autopilot.config import CONFIG_DIR, ConfigError, load_vehicle
from sitl.disturbances import ForcePulse, ParameterChange
from sitl.family import load_spec, parse_spec, perturb, plant_to_yaml, sample_family
from sitl.scenarios import get_scenario

LEONARD = load_vehicle("leonard")
STANDARD = load_spec(CONFIG_DIR / "families" / "standard.yaml")


def test_a_family_is_reproducible_from_spec_n_and_seed() -> None:
    a = sample_family(STANDARD, LEONARD.plant, 20, 7)
    b = sample_family(STANDARD, LEONARD.plant, 20, 7)
    c = sample_family(STANDARD, LEONARD.plant, 20, 8)
    assert [m.values for m in a] == [m.values for m in b]
    assert [m.plant for m in a] == [m.plant for m in b]
    assert [m.values for m in a] != [m.values for m in c]


def test_every_draw_lies_in_its_range_and_the_hypercube_is_stratified() -> None:
    n = 50
    members = sample_family(STANDARD, LEONARD.plant, n, 3)
    for name, rng in STANDARD.dimensions.items():
        keys = [k for k in members[0].values if k == name or k.startswith(name + "_")]
        assert keys, name
        for key in keys:
            vals = np.array([m.values[key] for m in members])
            assert np.all(vals >= rng.low - 1e-12) and np.all(vals <= rng.high + 1e-12), key
            # Latin hypercube: exactly one draw in each of the n equal strata (log space if log)
            lo, hi = (math.log(rng.low), math.log(rng.high)) if rng.log else (rng.low, rng.high)
            u = ((np.log(vals) if rng.log else vals) - lo) / (hi - lo)
            assert sorted(np.minimum((u * n).astype(int), n - 1).tolist()) == list(range(n)), key
    # one efficiency per thruster, drawn independently
    effs = [k for k in members[0].values if k.startswith("thruster_efficiency_")]
    assert len(effs) == LEONARD.thrusters.count


def test_perturb_applies_each_quantity_as_documented() -> None:
    base = LEONARD.plant
    values = {
        "mass_scale": 1.2,
        "inertia_scale": 0.8,
        "added_mass_scale": 2.0,
        "linear_damping_scale": 0.5,
        "quadratic_damping_scale": 1.5,
        "floatability_scale": 3.0,
        "cg_x_m": 0.02,
        "cg_y_m": -0.01,
        "cg_z_m": 0.015,
        "thruster_efficiency_3": 0.7,
        "deadband_scale": 2.0,
        "time_constant_scale": 0.5,
        "current_speed_m_s": 0.2,
        "current_direction_rad": math.pi / 2,
        "sensor_noise_scale": 3.0,
    }
    p = perturb(base, values)
    assert p.mass_kg == pytest.approx(33.6)
    assert p.buoyancy_n - p.weight_n == pytest.approx(3.0 * (base.buoyancy_n - base.weight_n))
    assert p.inertia_kg_m2 == pytest.approx([v * 0.8 for v in base.inertia_kg_m2])
    assert p.added_mass == pytest.approx([v * 2.0 for v in base.added_mass])
    assert p.linear_damping == pytest.approx([v * 0.5 for v in base.linear_damping])
    assert p.quadratic_damping == pytest.approx([v * 1.5 for v in base.quadratic_damping])
    assert p.r_g_m == pytest.approx([0.02, -0.01, 0.065])
    assert [t.efficiency for t in p.thrusters.layout] == [1.0, 1.0, 0.7, 1.0, 1.0, 1.0]
    assert p.thrusters.curve.deadband_us == 50.0
    assert p.thrusters.time_constant_s == pytest.approx(0.05)
    assert p.current_m_s == pytest.approx([0.0, 0.2, 0.0], abs=1e-12)
    assert p.sensors.pressure.noise_pa == pytest.approx(60.0)
    assert p.sensors.imu.gyro_noise_rad_s == pytest.approx(3 * base.sensors.imu.gyro_noise_rad_s)
    # the autopilot's own beliefs are never touched
    assert LEONARD.autopilot.model.mass_kg == 28.0
    # a sinking vehicle (negative scale) stays physical: B >= 0
    assert perturb(base, {"floatability_scale": -5000.0}).buoyancy_n == 0.0


def test_a_member_round_trips_through_a_plant_file(tmp_path) -> None:
    member = sample_family(STANDARD, LEONARD.plant, 3, 11)[2]
    path = tmp_path / "member.yaml"
    path.write_text(yaml.safe_dump(plant_to_yaml(member.plant)), encoding="utf-8")
    loaded = load_vehicle("leonard", path)
    assert loaded.plant == member.plant
    assert loaded.thrusters == LEONARD.thrusters  # the autopilot keeps its own thruster table


@pytest.mark.parametrize(
    ("data", "key", "hint"),
    [
        ({"dimensions": {"mass_scal": [0.7, 1.3]}}, "dimensions.mass_scal", "mass_scale"),
        ({"dimensions": {"mass_scale": [1.3, 0.7]}}, "dimensions.mass_scale", "low <= high"),
        ({"dimensions": {"mass_scale": [0.7]}}, "dimensions.mass_scale", "[low, high]"),
        ({"dimensions": {"mass_scale": [0.7, float("nan")]}}, "dimensions.mass_scale", "finite"),
        ({"dimensions": {"deadband_scale": {"range": [0.0, 2.0], "log": True}}}, "deadband_scale", "low > 0"),
        ({"dimensions": {"mass_scale": {"rang": [0.7, 1.3]}}}, "mass_scale.rang", "only 'range'"),
        ({"dimension": {}}, "dimension", "dimensions"),
        ({"sampler": "grid", "dimensions": {"mass_scale": [0.7, 1.3]}}, "sampler", "lhs, sobol"),
        ({"dimensions": {}}, "dimensions", "non-empty"),
    ],
)
def test_a_bad_spec_names_the_key_and_what_was_expected(data: dict, key: str, hint: str) -> None:
    with pytest.raises(ConfigError) as exc:
        parse_spec(data, "fam.yaml")
    assert key in str(exc.value) and hint in str(exc.value) and "fam.yaml" in str(exc.value)


def test_sobol_sampler_is_seeded_too() -> None:
    spec = parse_spec({"sampler": "sobol", "dimensions": {"mass_scale": [0.7, 1.3]}})
    a = [m.values for m in sample_family(spec, LEONARD.plant, 8, 1)]
    assert a == [m.values for m in sample_family(spec, LEONARD.plant, 8, 1)]
    assert a != [m.values for m in sample_family(spec, LEONARD.plant, 8, 2)]


# ------------------------------------------------------------------ relative disturbances


def test_on_nominal_leonard_the_disturbances_are_the_papers_figures() -> None:
    (p1, *_) = get_scenario("S1-C1").events_for(LEONARD.plant)
    assert isinstance(p1, ForcePulse) and p1.force_n[2] == pytest.approx(0.25 * 28.0 * 9.81)
    (y1, *_) = get_scenario("S1-C2").events_for(LEONARD.plant)
    assert isinstance(y1, ForcePulse) and y1.torque_nm[2] == pytest.approx(6.0, abs=0.01)
    (s2,) = get_scenario("S2").events_for(LEONARD.plant)
    assert isinstance(s2, ParameterChange)
    assert s2.buoyancy_n - LEONARD.plant.weight_n == pytest.approx(36.0)  # 9 N raised by 300 %
    assert s2.damping_scale == (1.0, 1.0, 1.0, 1.0, 1.0, 1.9)


def test_disturbances_follow_the_plant_they_act_on() -> None:
    heavy = perturb(LEONARD.plant, {"mass_scale": 1.3, "thruster_efficiency_1": 0.5})
    (p1, *_) = get_scenario("S1-C1").events_for(heavy)
    assert p1.force_n[2] == pytest.approx(0.25 * heavy.weight_n)
    (s2,) = get_scenario("S2").events_for(heavy)
    assert s2.buoyancy_n - heavy.buoyancy_n == pytest.approx(27.0 * 1.3)
    (y1, *_) = get_scenario("S1-C2").events_for(heavy)
    # a weakened yaw thruster means less yaw authority, so a smaller push of the same meaning
    assert y1.torque_nm[2] == pytest.approx(0.623 * axis_authority(heavy.thrusters, 5))
    assert y1.torque_nm[2] < 6.0
