"""The in-process lockstep runner (autopilot/flight.py) against `autopilot scenario` over a pty.

Campaigns, tuning and the report fly :func:`fly_scenario`; it is only acceptable because it
gives the pty path's numbers bit for bit, which these tests check on the nominal plant and on a
perturbed one handed to the SITL as a plant file.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
import yaml

from autopilot.config import CONFIG_DIR, load_vehicle
from autopilot.flight import fly_scenario
from sitl.family import load_spec, plant_to_yaml, sample_family

LEONARD = load_vehicle("leonard")


def _pty_scenario(name: str, controller: str, *extra: str) -> dict:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "autopilot.cli",
            "scenario",
            name,
            "--controller",
            controller,
            "--json",
            "-",
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return json.loads(out.stdout)


def _same(in_process: dict, pty: dict) -> None:
    for axis in ("z", "yaw"):
        for key, value in in_process[axis].items():
            assert pty[axis][key] == value, (axis, key)  # exact: same floats, not approx


def test_in_process_equals_the_pty_path_bit_for_bit() -> None:
    r = fly_scenario(LEONARD, "S1-C1", controller="rac", seed=1, trace=True)
    pty = _pty_scenario("S1-C1", "rac")
    _same(r.axes, pty["axes"])
    assert r.trace is not None and pty["trace"]["Lambda_z"] == [row[0] for row in r.trace.Lambda]


def test_in_process_equals_the_pty_path_on_a_perturbed_plant(tmp_path) -> None:
    member = sample_family(load_spec(CONFIG_DIR / "families" / "standard.yaml"), LEONARD.plant, 4, 9)[3]
    plant_file = tmp_path / "member.yaml"
    plant_file.write_text(yaml.safe_dump(plant_to_yaml(member.plant)), encoding="utf-8")
    r = fly_scenario(LEONARD, "S2", controller="raci", plant=member.plant, seed=3)
    pty = _pty_scenario("S2", "raci", "--plant", str(plant_file), "--seed", "3")
    _same(r.axes, pty["axes"])


def test_the_trace_holds_lambda_and_sigma_for_adaptive_laws_only() -> None:
    rac = fly_scenario(LEONARD, "paper-reference", controller="rac", trace=True).trace
    pid = fly_scenario(LEONARD, "paper-reference", controller="pid", trace=True).trace
    assert rac is not None and pid is not None
    assert len(rac.t_s) == 1201  # 60 s at 20 Hz, both ends
    lam = LEONARD.autopilot.rac["z"]
    floor = min(lam.Lambda0, lam.lambda_min)  # Λ(0) may sit below λ (Table II); Λ rises to λ
    assert all(floor - 1e-9 <= row[0] <= lam.Lambda_max + 1e-9 for row in rac.Lambda)
    assert all(math.isnan(row[0]) for row in pid.Lambda)
    d = rac.as_dict()
    assert d["t_s"][0] == 0.0 and len(d["Lambda_z"]) == len(d["sigma_yaw"]) == 1201


def test_a_scenario_is_repeatable_and_the_seed_matters() -> None:
    a = fly_scenario(LEONARD, "S1-C1", controller="pid", seed=4).axes
    b = fly_scenario(LEONARD, "S1-C1", controller="pid", seed=4).axes
    c = fly_scenario(LEONARD, "S1-C1", controller="pid", seed=5).axes
    assert a == b and a != c


@pytest.mark.parametrize("name", ["paper-reference", "S1-C1", "S1-C2", "S2"])
def test_every_scenario_completes(name: str) -> None:
    r = fly_scenario(LEONARD, name, controller="raci")
    assert r.completed and r.sim_s == pytest.approx(60.0, abs=0.06)


def test_the_true_error_is_what_the_vehicle_measures_and_noise_moves_the_vehicle() -> None:
    # the estimate is unbiased: against the plant's true depth the RMSE is within a few % of the
    # vehicle's own (0.00288 against 0.00291 m measured); tripled sensor noise is not only seen,
    # it moves the vehicle (true RMSE 0.0077 m, 2.69 ×: docs/robustness.md)
    from sitl.family import perturb

    clean = fly_scenario(LEONARD, "paper-reference", controller="raci", seed=1)
    z, z_true = clean.axes["z"]["rmse"], clean.true_axes["z"]["rmse"]
    assert z is not None and z_true is not None
    assert 0.9 < z_true / z < 1.02
    noisy = fly_scenario(
        LEONARD,
        "paper-reference",
        controller="raci",
        seed=1,
        plant=perturb(LEONARD.plant, {"sensor_noise_scale": 3.0}),
    )
    noisy_true = noisy.true_axes["z"]["rmse"]
    assert noisy_true is not None and 2.5 < noisy_true / z_true < 2.85
    assert clean.true_axes["yaw"]["n"] == clean.axes["yaw"]["n"]
