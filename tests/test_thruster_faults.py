"""Dead and weak thrusters: allocation over the rest, lost axes named, depth and yaw still held.

Figures measured on leonard, S1-C1 (three 2 s pushes of 25 % of the weight), seed 1, thruster 5
(aft vertical) dying at t = 10 s; docs/reliability.md has the table.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from autopilot.allocation import Allocator, health_scaled
from autopilot.config import load_vehicle
from autopilot.core import ControlCore
from sitl.faults import SensorFault, ThrusterFault, parse_fault
from sitl.scenarios import get_scenario
from tests.fault_helpers import fly_with_gcs

LEONARD = load_vehicle("leonard")
HOLDS = ((10.0, 15.0), (20.0, 31.5), (38.0, 45.0), (50.0, 60.0))
"""S1-C1's holds away from the pushes (15, 31.5, 45 s, 2 s each) and their recovery."""


def _dead(sc_name: str = "S1-C1", efficiency: float = 0.0):
    sc = get_scenario(sc_name)
    return dataclasses.replace(sc, disturbances=(*sc.disturbances, ThrusterFault(10.0, 5, efficiency)))


@pytest.mark.parametrize(
    ("thruster", "lost"),
    [(1, ("x",)), (2, ("x",)), (3, ("pitch",)), (4, ("pitch",)), (5, ("pitch",)), (6, ("y",))],
)
def test_each_dead_thruster_on_leonard_loses_one_axis(thruster: int, lost: tuple[str, ...]) -> None:
    core = ControlCore(LEONARD)
    h = np.ones(6)
    h[thruster - 1] = 0.0
    assert core.set_thruster_health(h) == lost
    rng = np.random.default_rng(3)
    for _ in range(200):
        tau = rng.normal(0.0, 40.0, 6)
        r = core.allocator.allocate(tau)
        assert r.f_n[thruster - 1] == 0.0 and np.all(np.isfinite(r.f_n))
        assert np.all(r.f_n <= core.allocator.f_max_n + 1e-9) and np.all(
            r.f_n >= core.allocator.f_min_n - 1e-9
        )
        pwm = core.thrust_to_pwm(r.f_n)
        assert pwm[thruster - 1] == 1500 and all(1100 <= p <= 1900 for p in pwm)


def test_kept_axes_are_delivered_exactly_within_the_limits() -> None:
    T = health_scaled(LEONARD.thrusters.effectiveness_matrix(), [1, 1, 1, 1, 0, 1])
    a = Allocator(T, np.full(6, -16.6), np.full(6, 21.6), allow_lost_axes=True)
    r = a.allocate(np.array([5.0, 2.0, -20.0, 0.5, 3.0, 1.0]))  # pitch demand 3 N·m: lost
    assert r.tau_achieved[[0, 1, 2, 3, 5]] == pytest.approx([5.0, 2.0, -20.0, 0.5, 1.0])
    assert r.saturated.tolist() == [False, False, False, False, True, False]
    with pytest.raises(ValueError, match="rank 5"):
        Allocator(T, np.full(6, -16.6), np.full(6, 21.6))  # a healthy layout must still be full rank


def test_a_weak_thruster_shares_by_health_and_keeps_every_axis() -> None:
    core = ControlCore(LEONARD)
    assert core.set_thruster_health([1, 1, 1, 1, 0.5, 1]) == ()
    r = core.allocator.allocate(np.array([0, 0, -30.0, 0, 0, 0]))
    delivered = r.f_n * core.health
    assert delivered[2:5].sum() == pytest.approx(30.0) and r.scale == 1.0


def test_all_thrusters_dead_is_neutral_never_nan() -> None:
    core = ControlCore(LEONARD)
    assert core.set_thruster_health([0.0, np.nan, 0, 0, 0, 0]) == ("x", "y", "z", "roll", "pitch", "yaw")
    r = core.allocator.allocate(np.ones(6))
    assert core.thrust_to_pwm(r.f_n) == (1500,) * 6


def test_dead_vertical_thruster_on_leonard_holds_depth_and_yaw_and_names_the_lost_axis() -> None:
    healthy = fly_with_gcs(LEONARD, get_scenario("S1-C1"))
    unaware = fly_with_gcs(LEONARD, _dead())
    told = fly_with_gcs(LEONARD, _dead(), param_sets=((10.0, "MOT_5_HEALTH", 0.0),))
    # the STATUSTEXT names the lost axis at the step the parameter arrives
    assert told.first("Lost axes: pitch (thr 5 dead)") == pytest.approx(10.0)
    assert told.lost_axes == ("pitch",) and unaware.lost_axes == ()
    # depth RMSE over the run from 10 s: measured 0.028 m healthy, 0.108 m unaware, 0.113 m told
    # (the pushes need 60 N up; two thrusters give 43 N: the vehicle sinks 35-46 cm in each)
    assert healthy.rmse(healthy.z_err_true_m, 10.0) < 0.030
    assert 0.105 < told.rmse(told.z_err_true_m, 10.0) < 0.122
    # between the pushes depth is held as well as healthy once reallocated: measured 3.5-4.2 mm
    # (healthy 3.4-3.6 mm), unaware 7.1-7.8 mm (7.9-8.8 mm with RAC's hand-set roll gains)
    for a, b in HOLDS:
        assert told.rmse(told.z_err_true_m, a, b) < 0.0049
        assert unaware.rmse(unaware.z_err_true_m, a, b) > 0.0066
        assert told.rmse(told.z_err_true_m, a, b) < 1.3 * healthy.rmse(healthy.z_err_true_m, a, b)
    # yaw held: RMSE from 10 s 0.0123-0.0125 rad in all three runs
    assert told.rmse(told.yaw_err_true_rad, 10.0) < 0.0135
    # outputs always in range
    assert all(1100 <= p <= 1900 for row in told.pwm_us for p in row)
    # from the step after the PARAM_SET (it arrives once the 10 s step has been computed)
    assert all(row[4] == 1500 for t, row in zip(told.t_s, told.pwm_us, strict=True) if t >= 10.04)


def test_weak_vertical_thruster_keeps_every_axis() -> None:
    # paper reference (no pushes), thruster 5 at half thrust from 10 s and told so: depth RMSE
    # from 10 s measured 5.8 mm (healthy 5.6 mm, untold 6.2 mm), yaw 0.0124 rad
    weak = fly_with_gcs(
        LEONARD, _dead("paper-reference", efficiency=0.5), param_sets=((10.0, "MOT_5_HEALTH", 0.5),)
    )
    assert weak.first("No axis lost (thr 5@50%)") == pytest.approx(10.0) and weak.lost_axes == ()
    assert weak.rmse(weak.z_err_true_m, 10.0) < 0.0065
    assert weak.rmse(weak.yaw_err_true_rad, 10.0) < 0.014


def test_told_weak_vertical_thruster_flies_s1c1_pushes_as_untold_and_holds_better() -> None:
    # S1-C1 with T5 at half thrust from 10 s, seed 1. Depth RMSE from 10 s measured: untold
    # 0.0642 m, told 0.0630 m since RAC's roll gains were searched (2026-12-21; 0.0659 and
    # 0.0685 m with the hand-set ones; 0.296 m when level 0 also had to keep pitch balanced: 32 N of depth
    # authority instead of 54 N). Both put every vertical thruster at full thrust through each
    # push; the told RAC meets the push with a lower Λ_z (it held better before), so it sinks a
    # little more in pushes 1 and 3 (0.249 and 0.303 m, untold 0.244 and 0.276 m) and less in
    # push 2 (0.197 m, untold 0.202 m) (with the hand-set roll gains). Between the pushes told
    # holds 3.4-3.8 mm, untold 4.1-4.3 (5.1-5.8 and 6.0-6.7 with the hand-set roll gains).
    untold = fly_with_gcs(LEONARD, _dead(efficiency=0.5))
    told = fly_with_gcs(LEONARD, _dead(efficiency=0.5), param_sets=((10.0, "MOT_5_HEALTH", 0.5),))
    assert told.first("No axis lost (thr 5@50%)") == pytest.approx(10.0)
    told_rmse, untold_rmse = told.rmse(told.z_err_true_m, 10.0), untold.rmse(untold.z_err_true_m, 10.0)
    assert 0.062 < untold_rmse < 0.070
    assert told_rmse < 0.071 and told_rmse < 1.06 * untold_rmse
    for a, b in HOLDS:
        assert told.rmse(told.z_err_true_m, a, b) < 0.0042
        assert told.rmse(told.z_err_true_m, a, b) < 0.93 * untold.rmse(untold.z_err_true_m, a, b)
    # pitch in the last hold: told −0.0092 rad, untold −0.0111 rad (the told allocation balances
    # it; told −0.005 rad with RAC's hand-set roll gains)
    last = [p for t, p in zip(told.t_s, told.pitch_true_rad, strict=True) if 50.0 <= t < 60.0]
    assert abs(sum(last) / len(last)) < 0.0098
    assert told.rmse(told.yaw_err_true_rad, 10.0) < 0.014
    assert all(1100 <= p <= 1900 for row in told.pwm_us for p in row)


def test_told_weak_thruster_gives_depth_its_full_authority_at_the_cost_of_pitch() -> None:
    core = ControlCore(LEONARD)
    core.set_thruster_health([1, 1, 1, 1, 0.5, 1])
    a = core.allocator
    up = a.allocate(np.array([0, 0, -100.0, 0, 0, 0]))  # more than any layout gives
    # every vertical thruster at its forward limit: 21.6 + 21.6 + 0.5 × 21.6 (T⁺ alone: 32.4 N)
    assert up.tau_achieved[2] == pytest.approx(-54.0) and up.saturated[2]
    assert up.tau_achieved[4] == pytest.approx(0.15 * 43.2 - 0.30 * 10.8) and up.saturated[4]
    down = a.allocate(np.array([0, 0, 100.0, 0, 0, 0]))
    assert down.tau_achieved[2] == pytest.approx(2.5 * 16.6) and down.saturated[2]  # T⁺ alone: 24.9 N
    # 45 N up fits with pitch given up, not with it balanced: depth exact, pitch flagged
    r = a.allocate(np.array([0, 0, -45.0, 0, 0, 0]))
    assert r.tau_achieved[2] == pytest.approx(-45.0) and not r.saturated[2]
    assert r.saturated.tolist() == [False, False, False, False, True, False]
    assert r.tau_achieved[4] > 0.5  # nose-up moment of the strong fore thrusters
    # what fits with pitch balanced is allocated exactly as T⁺ does
    tau = np.array([0, 0, -30.0, 0, 0.5, 0])
    assert np.array_equal(a.allocate(tau).f_n, a.T_pinv @ tau)


@pytest.mark.parametrize(
    ("vehicle", "health"),
    [("leonard", (1, 1, 1, 1, 0.5, 1)), ("leonard", (1, 1, 0, 1, 1, 1)), ("bluerov2_heavy", (1,) * 8)],
)
def test_redistribution_delivers_at_least_the_scaled_level0_in_its_direction(
    vehicle: str, health: tuple[float, ...]
) -> None:
    v = load_vehicle(vehicle)
    core = ControlCore(v)
    core.set_thruster_health(health)
    a = core.allocator
    level0 = [i for i in range(6) if a.priority[i] == 0 and a.controllable[i]]
    rng = np.random.default_rng(5)
    gained = 0
    for _ in range(300):
        tau = rng.normal(0.0, 1.0, 6) * np.array([1, 1, 1, 0.2, 0.2, 0.2]) * rng.uniform(5.0, 150.0)
        r = a.allocate(tau)
        assert np.all(np.isfinite(r.f_n)) and np.all(r.f_n <= a.f_max_n) and np.all(r.f_n >= a.f_min_n)
        assert np.array_equal(r.tau_achieved, a.T @ r.f_n)
        tol = 1e-9 * max(1.0, float(np.max(np.abs(tau))))
        if r.scale < 1.0:  # the flags are the truth
            assert np.array_equal(r.saturated, np.abs(tau - r.tau_achieved) > tol)
        # per block, level 0 keeps its direction, and at least T⁺'s uniform scale of it is delivered
        t0 = np.where([a.priority[i] == 0 for i in range(6)], tau, 0.0)
        f0 = a.T_pinv @ t0
        for axes, thrusters in a.blocks:
            rows = [i for i in axes if i in level0]
            want, got = t0[rows], r.tau_achieved[rows]
            if not rows or not want.any():
                continue
            s_pinv = 1.0
            for i in thrusters:
                if f0[i] > a.f_max_n[i]:
                    s_pinv = min(s_pinv, a.f_max_n[i] / f0[i])
                elif f0[i] < a.f_min_n[i]:
                    s_pinv = min(s_pinv, a.f_min_n[i] / f0[i])
            s = float(got @ want / (want @ want))
            np.testing.assert_allclose(got, s * want, atol=1e-7 * np.linalg.norm(want))
            assert s_pinv - 1e-9 <= s <= 1.0 + 1e-9
            gained += s > s_pinv + 1e-6
    assert gained > 150  # blocks that got more than T⁺ scaling: measured 171, 203, 174


def test_restored_health_says_so() -> None:
    f = fly_with_gcs(
        LEONARD,
        get_scenario("paper-reference"),
        param_sets=((5.0, "MOT_3_HEALTH", 0.0), (8.0, "MOT_3_HEALTH", 1.0)),
    )
    assert f.first("Lost axes: pitch (thr 3 dead)") == pytest.approx(5.0)
    assert f.first("Thrusters healthy: all 6 axes") == pytest.approx(8.0)


def test_fault_specs_parse_and_refuse() -> None:
    assert parse_fault("thruster5:dead@20") == ThrusterFault(20.0, 5, 0.0)
    assert parse_fault("thruster3:weak=0.5@10+30") == ThrusterFault(10.0, 3, 0.5, 30.0)
    assert parse_fault("mag:drift=0.001,0,0@5") == SensorFault(5.0, "mag", "drift", (0.001, 0.0, 0.0))
    for bad in (
        "thruster0:dead@1",
        "thruster2:weak=2@1",
        "sonar:nan@1",
        "gyro:nan=3@1",
        "gyro:nan",
        "gyro:bias@x",
    ):
        with pytest.raises(ValueError):
            parse_fault(bad)


def test_sitl_cli_refuses_a_bad_fault_with_exit_2() -> None:
    for spec, what in (("bogus", "expected WHAT:KIND"), ("thruster9:dead@3", "the plant has 6 thrusters")):
        p = subprocess.run(
            [sys.executable, "-m", "sitl.cli", "--link", "pty:/nonexistent/x", "--fault", spec],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert p.returncode == 2 and what in p.stderr and "Traceback" not in p.stderr
    h = subprocess.run(
        [sys.executable, "-m", "sitl.cli", "--help"], capture_output=True, text=True, timeout=60
    )
    assert "--fault" in h.stdout and "thruster5:dead@20" in h.stdout
