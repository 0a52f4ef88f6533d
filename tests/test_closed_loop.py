"""The SITL closed loop in lockstep, through the pty and MAVLink framing: the paper's figures.

Each scenario runs `autopilot scenario … --json -` as a real process, which spawns
`autopilot-sitl` on a pseudo-terminal, so these are end-to-end runs of the whole stack.
"""

from __future__ import annotations

import math

import pytest

from tests.helpers import scenario_json

# Table III, S1-C1 on the real vehicle: the acceptance thresholds for the reference run
PAPER_DEPTH_RMSE_M = 0.0319
PAPER_YAW_RMSE_RAD = 0.0384


@pytest.fixture(scope="module")
def reference_runs() -> tuple[dict, dict]:
    return scenario_json("paper-reference"), scenario_json("paper-reference")


def test_paper_reference_meets_the_papers_figures(reference_runs: tuple[dict, dict]) -> None:
    out, _ = reference_runs
    assert out["scenario"] == "paper-reference" and out["controller"] == "rac"
    assert out["completed"] and out["items_reached"] == [0, 1]
    assert out["sim_s"] == pytest.approx(60.0, abs=0.06)
    assert 0 < out["stepping_s"] < out["wall_s"]  # the stepping alone: without the SITL's start-up
    z, yaw = out["axes"]["z"], out["axes"]["yaw"]
    assert z["rmse"] <= PAPER_DEPTH_RMSE_M
    assert yaw["rmse"] <= PAPER_YAW_RMSE_RAD
    for axis in (z, yaw):
        assert set(axis) >= {"rmse", "iae", "ise", "energy", "settle_s"}
        assert all(math.isfinite(axis[k]) for k in ("rmse", "iae", "ise", "energy"))
    # yaw starts 20° off and must converge within about 2 s, as the paper reports
    assert yaw["settle_s"] is not None and yaw["settle_s"] < 2.5


def test_same_seed_same_numbers(reference_runs: tuple[dict, dict]) -> None:
    a, b = reference_runs
    assert a["axes"] == b["axes"]
    assert a["sim_s"] == b["sim_s"]


def test_another_seed_other_noise() -> None:
    a = scenario_json("paper-reference", "rac", "--seed", "7")
    assert a["axes"]["z"]["rmse"] <= PAPER_DEPTH_RMSE_M
    assert a["axes"]["yaw"]["rmse"] <= PAPER_YAW_RMSE_RAD


def test_s1_c1_pushes_are_rejected() -> None:
    out = scenario_json("S1-C1")
    assert out["completed"]
    z = out["axes"]["z"]
    # three 2 s pushes of 25 % of the weight: tracking suffers but the vehicle comes back
    assert z["rmse"] < 0.15
    assert out["paper_table_iii"]["z"]["rmse"] == pytest.approx(0.0319)


@pytest.mark.parametrize("controller", ["npdgb", "pid"])
def test_baselines_fly_the_same_plant(controller: str) -> None:
    out = scenario_json("paper-reference", controller)
    assert out["controller"] == controller and out["completed"]
    assert out["axes"]["z"]["rmse"] < 0.05
