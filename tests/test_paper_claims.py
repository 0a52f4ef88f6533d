"""Regression tests on the paper's Section V claims, on nominal Leonard with the tuned gains.

Thresholds sit just above what was measured (seed 1; the figures in the comments), so that a
regression fails: they are not the paper's loose "~2 s". The robustness claims over plant
families are measured by `autopilot campaign` (docs/results.md); these are their nominal anchors.
"""

from __future__ import annotations

import math

import pytest

from autopilot.config import load_vehicle
from autopilot.flight import FlightResult, fly_scenario
from autopilot.report import convergence_time_s, recovery_times_s
from sitl.scenarios import get_scenario

LEONARD = load_vehicle("leonard")
BASELINES = ("smc", "npdgb", "pid", "ardusub")
_cache: dict[tuple[str, str], FlightResult] = {}


def flight(controller: str, scenario: str) -> FlightResult:
    key = (controller, scenario)
    if key not in _cache:
        _cache[key] = fly_scenario(LEONARD, scenario, controller=controller, seed=1, trace=True)
    return _cache[key]


def rmse(controller: str, scenario: str, axis: str) -> float:
    v = flight(controller, scenario).axes[axis]["rmse"]
    assert v is not None
    return v


@pytest.mark.parametrize(("law", "limit_s"), [("rac", 0.65), ("raci", 1.4)])  # measured 0.60, 1.35 s
def test_s1c1_each_push_is_rejected_and_the_vehicle_back_on_its_trajectory(law: str, limit_s: float) -> None:
    """Paper: the push is rejected and the vehicle back on its trajectory within ~2 s: within
    2 cm again 0.40/0.05/0.60 s after each push's end (``rac``), 1.35/0.10/0.95 s (``raci``, whose
    depth gains, searched again with the tuned attitude gains on 2026-12-21, trade the nominal
    recovery for the family's p90: 0.65/0.20/0.65 s before)."""
    r = flight(law, "S1-C1")
    assert r.trace is not None
    times = recovery_times_s(r.trace, get_scenario("S1-C1").disturbance_times_s, 0.02)
    assert len(times) == 3 and max(times) <= limit_s, times


@pytest.mark.parametrize(("law", "limit_s"), [("rac", 0.1), ("raci", 0.1)])  # measured 0, 0 s
def test_s1c2_each_yaw_push_is_rejected(law: str, limit_s: float) -> None:
    r = flight(law, "S1-C2")
    assert r.trace is not None
    times = recovery_times_s(
        r.trace, get_scenario("S1-C2").disturbance_times_s, math.radians(2), axis_index=1
    )
    assert max(times) <= limit_s, times


@pytest.mark.parametrize(("law", "limit_s"), [("rac", 1.7), ("raci", 1.55)])  # measured 1.55, 1.40 s
def test_s2_yaw_converges_from_minus_40_degrees(law: str, limit_s: float) -> None:
    """Paper: yaw converges from −40° within ~2 s (into ±2°, and stays)."""
    r = flight(law, "S2")
    assert r.trace is not None
    assert convergence_time_s(r.trace, 1, math.radians(2)) <= limit_s


def test_s2_raci_holds_the_raised_floatability_and_lambda_leaves_its_bound() -> None:
    """The finding this project fixes: in S2 the paper's law sits at Λ* (within 1 %: measured
    98 % of the flight) and never closes the depth error; RACI's bias takes the floatability, its
    depth error enters ±2 cm within 1.6 s and stays, and Λ_z is never at Λ* (the bar is < 20 %
    of the time; the tuner refuses gains that keep it there, autopilot/tune.py: measured 0 %)."""
    rac, raci = flight("rac", "S2"), flight("raci", "S2")
    assert rac.trace is not None and raci.trace is not None
    lam_rac = LEONARD.autopilot.rac["z"].Lambda_max
    lam_raci = LEONARD.autopilot.raci["z"].Lambda_max
    assert rac.trace.fraction_at(0, lam_rac) >= 0.96
    assert raci.trace.fraction_at(0, lam_raci) <= 0.05
    assert convergence_time_s(raci.trace, 0, 0.02) <= 1.7  # measured 1.6 s
    assert rmse("raci", "S2", "z") <= 0.0042  # measured 0.0039 m; RAC 0.0132 m


def test_s2_against_npdgb_beside_the_papers_ratios() -> None:
    """Paper: RAC cuts S2 depth RMSE to 0.35 of NPDGB's with 0.74 of its depth energy. Here
    RACI's ratio is 0.353 (RAC's 1.21: the paper's law loses to NPDGB here; 0.42 and 1.43
    before NPDGB's fourth z search, which raised its nominal S2 RMSE 9.3 → 10.9 mm while its
    family p90 fell); the energy is not cut (0.997): holding 36 N of floatability for 60 s is
    most of it whatever the law (docs/results.md)."""
    assert rmse("raci", "S2", "z") / rmse("npdgb", "S2", "z") <= 0.37
    assert rmse("rac", "S2", "z") / rmse("npdgb", "S2", "z") <= 1.25
    e = {c: flight(c, "S2").axes["z"]["energy"] for c in ("raci", "npdgb")}
    assert e["raci"] is not None and e["npdgb"] is not None
    assert e["raci"] / e["npdgb"] <= 1.0


@pytest.mark.parametrize(
    ("law", "scenario", "axis", "ratio"),
    [
        # measured 0.940 of the best baseline (SMC) since roll and pitch were searched again
        # with depth and yaw as a constraint (2026-12-21 afternoon; 0.986 with the first tuned
        # attitude, 0.955 with the hand-set one)
        ("rac", "S1-C1", "z", 0.96),
        ("raci", "S2", "z", 0.96),  # 0.937 of ArduSub's cascade (a loss, 1.498, before)
        # 0.986 of ArduSub's cascade since its yaw was searched a fourth time (1.008, a loss,
        # before; 0.981 with the first tuned attitude)
        ("raci", "S1-C2", "yaw", 0.995),
    ],
)
def test_where_the_adaptive_law_beats_every_tuned_baseline(
    law: str, scenario: str, axis: str, ratio: float
) -> None:
    best = min(rmse(b, scenario, axis) for b in BASELINES)
    assert rmse(law, scenario, axis) <= ratio * best


@pytest.mark.parametrize(
    ("scenario", "axis", "ratio"),
    [
        ("paper-reference", "z", 1.15),  # measured 1.116: NPDGB 2.6 mm against RACI 2.9 mm
        ("S1-C1", "z", 1.21),  # 1.176: SMC 0.0266 m against 0.0312 m
        ("S1-C2", "z", 1.16),  # 1.126: NPDGB 2.6 mm against 2.9 mm
        ("paper-reference", "yaw", 1.02),  # 1.009: NPDGB (its yaw searched a fourth time)
        ("S1-C1", "yaw", 1.02),  # 1.009: NPDGB
        ("S2", "yaw", 1.02),  # 1.003: NPDGB
    ],
)
def test_the_comparisons_raci_loses_on_the_nominal_vehicle(scenario: str, axis: str, ratio: float) -> None:
    """Reported, not hidden: with every law searched by the same `autopilot tune` (48 trials and
    its widening rounds, then 48 more started from that winner; roll and pitch 32 more, then z
    and yaw 48 more with them, then roll and pitch 32 more with depth and yaw as a constraint,
    then z and yaw 48 more) and RACI's Λ_z kept off its bound, RACI loses every nominal
    comparison to the best baseline but S2 depth and S1-C2 yaw, by the measured ratios in the
    comments (docs/results.md). Pinned so that a
    change that widens a loss fails."""
    best = min(rmse(b, scenario, axis) for b in BASELINES)
    assert rmse("raci", scenario, axis) <= ratio * best
