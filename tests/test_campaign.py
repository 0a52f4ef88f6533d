"""Campaigns (autopilot/campaign.py): the local pool, a Dask cluster, resuming, the summary, the CLI."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from autopilot.campaign import (
    KEY_COLUMNS,
    NOMINAL,
    CampaignError,
    attitude,
    attitude_markdown,
    drivers,
    drivers_markdown,
    format_summary,
    level_load_share,
    levels,
    parse_campaign,
    plant_levels,
    read_rows,
    run_campaign,
    static_attitude_moments_nm,
    static_depth_force_n,
    summarise,
    vehicle_digest,
    with_gains,
)
from autopilot.config import CONFIG_DIR, ConfigError, load_vehicle
from sitl.family import load_spec, perturb, sample_family

SMALL = {
    "vehicle": "leonard",
    "family": "standard",
    "n": 3,
    "seed": 5,
    "scenarios": ["paper-reference", "S1-C2"],
    "controllers": ["rac", "pid"],
    "seeds": [1],
}


def _by_key(rows: list[dict[str, str]]) -> dict[tuple[str, ...], dict[str, str]]:
    return {tuple(r[k] for k in KEY_COLUMNS): r for r in rows}


def test_a_campaign_writes_one_row_per_run_with_the_plant_beside_it(tmp_path: Path) -> None:
    rows = run_campaign(parse_campaign(SMALL), tmp_path, workers=2, progress=False)
    assert len(rows) == (3 + 1) * 2 * 2  # (family + nominal) × scenarios × controllers
    on_disk = read_rows(tmp_path / "runs.csv")
    assert _by_key(on_disk) == _by_key(rows)
    member = next(r for r in on_disk if int(r["plant"]) == 0)
    assert 0.7 <= float(member["p_mass_scale"]) <= 1.3 and "p_thruster_efficiency_6" in member
    nominal = next(r for r in on_disk if int(r["plant"]) == NOMINAL)
    assert nominal["p_mass_scale"] == ""  # the vehicle file's own plant
    assert all(r["completed"] == "1" for r in on_disk)


def test_dask_local_cluster_gives_the_local_pools_results(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    local = run_campaign(parse_campaign(SMALL), tmp_path / "local", workers=2, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = run_campaign(
            parse_campaign(SMALL), tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False
        )
    assert _by_key(remote) == _by_key(local)


def test_an_interrupted_campaign_resumes_without_flying_finished_runs(tmp_path: Path) -> None:
    spec = parse_campaign(SMALL)
    full = run_campaign(spec, tmp_path / "a", workers=2, progress=False)
    # an interrupted run: the header and the first five rows made it to disk
    out = tmp_path / "b"
    out.mkdir()
    with (tmp_path / "a" / "runs.csv").open(encoding="utf-8") as f:
        lines = f.readlines()
    (out / "runs.csv").write_text("".join(lines[:6]), encoding="utf-8")
    flown: list[dict] = []
    resumed = run_campaign(spec, out, workers=2, progress=False, on_row=flown.append)
    assert len(flown) == len(full) - 5
    assert _by_key(resumed) == _by_key(full)
    assert run_campaign(spec, out, workers=1, progress=False, on_row=flown.append) == resumed
    assert len(flown) == len(full) - 5  # nothing left to fly


def test_results_of_another_campaign_are_not_mixed_in(tmp_path: Path) -> None:
    run_campaign(
        parse_campaign({**SMALL, "n": 1, "scenarios": ["paper-reference"]}),
        tmp_path,
        workers=1,
        progress=False,
    )
    with pytest.raises(CampaignError, match="different campaign"):
        run_campaign(parse_campaign({**SMALL, "n": 2}), tmp_path, workers=1, progress=False)
    # the same spec, but the vehicle retuned since: its rows would be another vehicle's
    retuned = load_vehicle("leonard")
    retuned = with_gains(retuned, "pid", {"z": {"kp": retuned.autopilot.pid["z"].kp * 1.01}})
    spec = parse_campaign({**SMALL, "n": 1, "scenarios": ["paper-reference"]})
    with pytest.raises(CampaignError, match="gains, model or plant changed"):
        run_campaign(spec, tmp_path, workers=1, progress=False, config=retuned)
    assert vehicle_digest(load_vehicle("leonard")) == vehicle_digest(load_vehicle("leonard"))
    assert vehicle_digest(retuned) != vehicle_digest(load_vehicle("leonard"))


def test_results_written_with_other_columns_are_not_appended_to(tmp_path: Path) -> None:
    """A runs.csv from a version without the attitude columns: resuming would append rows whose
    cells do not line up with its header, so the campaign refuses it and leaves it as it was."""
    spec = parse_campaign({**SMALL, "n": 1, "scenarios": ["paper-reference"], "controllers": ["pid"]})
    run_campaign(spec, tmp_path, workers=1, progress=False)
    runs = tmp_path / "runs.csv"
    rows = read_rows(runs)
    old_cols = [c for c in rows[0] if c not in ("roll_rmse", "pitch_rmse", "tilt_max_deg")]
    with runs.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=old_cols, extrasaction="ignore")
        writer.writeheader()
        writer.writerow(rows[0])
    before = runs.read_bytes()
    with pytest.raises(CampaignError, match=r"missing roll_rmse, pitch_rmse, tilt_max_deg.*another --out"):
        run_campaign(spec, tmp_path, workers=1, progress=False)
    assert runs.read_bytes() == before


def test_every_run_records_how_level_the_plant_stayed(tmp_path: Path) -> None:
    """Roll and pitch are held at 0 by every scenario; each row carries their true RMSE and the
    largest true tilt, and the attitude summary gives their spread over the family."""
    rows = run_campaign(
        parse_campaign({**SMALL, "scenarios": ["S1-C2"], "controllers": ["pid"]}),
        tmp_path,
        workers=2,
        progress=False,
    )
    leonard = load_vehicle("leonard")
    spec = load_spec(CONFIG_DIR / "families" / "standard.yaml")
    members = {m.index: m for m in sample_family(spec, leonard.plant, 3, SMALL["seed"])}
    for r in rows:
        tilt, roll, pitch = (float(r[k]) for k in ("tilt_max_deg", "roll_rmse", "pitch_rmse"))
        assert tilt > 0.0 and roll > 0.0 and pitch > 0.0
        assert float(r["roll_energy"]) > 0.0 and float(r["pitch_energy"]) > 0.0
        # the moment that holds the plant level: its weight and buoyancy about their arms
        p = leonard.plant if int(r["plant"]) == NOMINAL else members[int(r["plant"])].plant
        (xg, yg, _), (xb, yb, _) = p.r_g_m, p.r_b_m
        W, B = p.weight_n, p.buoyancy_n
        assert float(r["static_roll_nm"]) == pytest.approx(abs(yg * W - yb * B), abs=1e-12)
        assert float(r["static_pitch_nm"]) == pytest.approx(abs(xg * W - xb * B), abs=1e-12)
        assert levels(r) is plant_levels(p, r["scenario"])
    nominal = next(float(r["tilt_max_deg"]) for r in rows if int(r["plant"]) == NOMINAL)
    family = [float(r["tilt_max_deg"]) for r in rows if int(r["plant"]) != NOMINAL]
    # measured 2026-12-21 (after the first 10 s), the PID's roll gains searched under the depth
    # and yaw constraint and its hand-set pitch gains (ki at the bottom of its range, 0.37):
    # nominal 0.72° (0.58° with the first searched attitude, 0.31° with the hand-set one, 0.26°
    # on paper-reference); the family's worst (CG +2.5 cm x, −2.8 cm y, raised 1.8 cm: at rest
    # 50° off level) 45.0°, which Leonard's thrusters cannot bring level (its busiest would need
    # 146 %); plant 0, which they can (84 %), 10.2° (5.2° with the first searched pitch gains)
    assert nominal < 0.8 and max(family) > 40.0
    assert next(float(r["tilt_max_deg"]) for r in rows if r["plant"] == "0") < 11.0
    (level,) = attitude(rows)
    assert level["n"] == 3 and level["nominal_tilt_max_deg"] == pytest.approx(nominal)
    assert level["tilt_max_deg_max"] == pytest.approx(max(family))
    able = [float(r["tilt_max_deg"]) for r in rows if int(r["plant"]) != NOMINAL and levels(r)]
    # one of these three can be held at depth and level: plant 0 (its busiest thruster at 84 %
    # of its limit); plants 1 and 2 would need 146 % and 228 %
    assert level["levelable"] == len(able) == 1
    assert level["tilt_max_deg_p90_levelable"] == pytest.approx(able[0])
    assert f"| 1/3 | {able[0]:.1f} |" in attitude_markdown([level])
    # with more that can, their p90 is apart from the family's
    fake = [
        {**r, "plant": str(10 + k), "level_load_share": "0.5"}
        for k, r in enumerate(rows)
        if int(r["plant"]) > 0
    ]
    (some,) = attitude([*rows, *fake])
    assert some["levelable"] == 3 and some["n"] == 5
    expected = np.percentile(able + [float(r["tilt_max_deg"]) for r in fake], 90)
    assert some["tilt_max_deg_p90_levelable"] == pytest.approx(float(expected))
    assert "| 3/5 |" in attitude_markdown([some])
    # a runs.csv from before the share was recorded: how many could be levelled is unknown
    old = [{k: v for k, v in r.items() if k != "level_load_share"} for r in rows]
    (unknown,) = attitude(old)
    assert unknown["levelable"] is None and math.isnan(unknown["tilt_max_deg_p90_levelable"])
    assert "| —/3 | — |" in attitude_markdown([unknown])
    assert "| S1-C2 | pid |" in attitude_markdown([level])


def test_a_plant_levels_when_its_thrusters_can_hold_its_depth_load_and_cg_shift_together() -> None:
    """On Leonard depth, roll and pitch share three vertical thrusters (16.6 N reverse each, roll
    arms ±0.2 m): holding 9 N of floatability and a CG shifted to starboard takes, of the busiest
    one, 3 N + W·Δy ÷ 0.4 m. With the 15 % margin of depth's rule 1.5 cm can be held level on
    paper-reference (80 %) and 2 cm cannot (101 %); in S2, with 27 N more to hold, 5 mm cannot."""
    leonard = load_vehicle("leonard")
    W = leonard.plant.weight_n
    assert level_load_share(leonard.plant, "paper-reference") == pytest.approx(3.0 / 16.6)
    for shift_m, scenario, expected in (
        (0.015, "paper-reference", True),
        (0.020, "paper-reference", False),
        (0.005, "S2", False),
    ):
        shifted = perturb(leonard.plant, {"cg_y_m": shift_m})
        roll_nm, pitch_nm = static_attitude_moments_nm(shifted, scenario)
        assert roll_nm == pytest.approx(W * shift_m) and pitch_nm == pytest.approx(0.0, abs=1e-12)
        busiest_n = static_depth_force_n(shifted, scenario) / 3.0 + roll_nm / 0.4
        assert level_load_share(shifted, scenario) == pytest.approx(busiest_n / 16.6)
        assert plant_levels(shifted, scenario) is expected


def test_the_summary_gives_percentiles_over_the_family_and_ratios_to_nominal() -> None:
    def row(plant: int, rmse: float) -> dict[str, str]:
        return {
            "plant": str(plant),
            "scenario": "S2",
            "controller": "rac",
            "seed": "1",
            "z_rmse": repr(rmse),
            "yaw_rmse": "0.1",
            "z_lambda_at_max": "0.5",
            "yaw_lambda_at_max": "",
            "static_z_n": "10",
            "authority_z_n": "50",
        }

    rows = [row(NOMINAL, 0.01)] + [row(i, 0.01 * (i + 1)) for i in range(10)]
    (z,) = [s for s in summarise(rows) if s["axis"] == "z"]
    assert z["n"] == 10 and z["nominal"] == 0.01
    assert (
        z["p50"] == pytest.approx(0.055)
        and z["p90"] == pytest.approx(0.091)
        and z["max"] == pytest.approx(0.1)
    )
    assert z["p90_ratio"] == pytest.approx(9.1) and z["lambda_at_max"] == 0.5 and z["n_holdable"] == 10
    assert "rac" in format_summary(summarise(rows))


def test_a_plant_that_cannot_hold_its_depth_load_is_counted_apart() -> None:
    base = {
        "scenario": "S2",
        "controller": "pid",
        "seed": "1",
        "yaw_rmse": "0.1",
        "z_lambda_at_max": "",
        "yaw_lambda_at_max": "",
        "authority_z_n": "50",
    }
    rows = [
        {**base, "plant": "-1", "z_rmse": "0.01", "static_z_n": "36"},
        {**base, "plant": "0", "z_rmse": "0.02", "static_z_n": "40"},
        {**base, "plant": "1", "z_rmse": "0.3", "static_z_n": "63"},
    ]
    (z,) = [s for s in summarise(rows) if s["axis"] == "z"]
    assert z["n"] == 2 and z["n_holdable"] == 1 and z["p90_holdable"] == pytest.approx(0.02)
    assert math.isclose(z["max"], 0.3)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({**SMALL, "controler": ["rac"]}, "did you mean 'controllers'"),
        ({**SMALL, "controllers": ["rac", "lqr"]}, "controllers: expected a non-empty list among"),
        ({**SMALL, "n": 0}, "n: expected an integer >= 1"),
        ({**SMALL, "scenarios": ["S3"]}, "scenarios: expected"),
        (
            {**SMALL, "family": "no-such-family"},
            "no-such-family.yaml: (file): expected an existing family spec",
        ),
    ],
)
def test_a_bad_spec_is_refused_with_the_key(data: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=None) as exc:
        parse_campaign(data, "spec.yaml")
    assert message in str(exc.value)


def test_the_cli_refuses_a_bad_spec_before_flying(tmp_path: Path) -> None:
    spec = tmp_path / "c.yaml"
    spec.write_text("vehicle: leonard\nn: 2\ncontrolers: [rac]\n", encoding="utf-8")
    r = subprocess.run(
        [sys.executable, "-m", "autopilot.cli", "campaign", str(spec), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "controlers" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o" / "runs.csv").exists()


def test_the_cli_flies_a_campaign_and_prints_the_summary(tmp_path: Path) -> None:
    spec = tmp_path / "c.yaml"
    spec.write_text(
        "vehicle: leonard\nfamily: standard\nn: 1\nseed: 5\n"
        "scenarios: [paper-reference]\ncontrollers: [smc]\n",
        encoding="utf-8",
    )
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "autopilot.cli",
            "campaign",
            str(spec),
            "--out",
            str(tmp_path / "o"),
            "--workers",
            "1",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "smc" in r.stdout and "p90" in r.stdout
    with (tmp_path / "o" / "runs.csv").open(encoding="utf-8") as f:
        assert len(list(csv.DictReader(f))) == 2
    summary = json.loads((tmp_path / "o" / "summary.json").read_text(encoding="utf-8"))
    assert {"summary", "drivers"} <= set(summary)
    assert "What drives the spread" in (tmp_path / "o" / "summary.md").read_text(encoding="utf-8")


def test_drivers_rank_the_dimension_the_rmse_follows_first() -> None:
    # RMSE rises with p_a (exactly monotone), falls weakly with p_b, ignores p_c (constant)
    rows = [
        {
            "plant": str(i),
            "scenario": "S1-C1",
            "controller": "pid",
            "z_rmse": repr(0.01 + 0.001 * i),
            "yaw_rmse": "",
            "p_a": repr(float(i)),
            "p_b": repr(float((7 * i) % 5) - 0.2 * i),
            "p_c": "1.0",
        }
        for i in range(12)
    ] + [
        {
            "plant": str(NOMINAL),
            "scenario": "S1-C1",
            "controller": "pid",
            "z_rmse": "0.5",
            "yaw_rmse": "",
            "p_a": "",
            "p_b": "",
            "p_c": "",
        }
    ]
    (z,) = [d for d in drivers(rows) if d["axis"] == "z"]
    assert z["n"] == 12  # the nominal plant is not a family member
    names = [name for name, _ in z["drivers"]]
    assert names[0] == "a" and z["drivers"][0][1] == pytest.approx(1.0)
    assert "c" not in names  # a dimension that does not vary ranks nothing
    assert z["drivers"][1][1] < 0.0
    assert "a +1.00" in drivers_markdown(drivers(rows))
