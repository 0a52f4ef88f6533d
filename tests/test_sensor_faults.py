"""Sensor faults injected mid-mission (paper reference on leonard, seed 1, fault at t = 20 s):
detected where they can be, reacted to, never NaN to the thrusters. One test per row of
docs/reliability.md's sensor table; thresholds near the figures measured there."""

from __future__ import annotations

import dataclasses
import math

import pytest

from autopilot.config import load_vehicle
from sitl.faults import parse_fault
from sitl.scenarios import get_scenario
from tests.fault_helpers import FaultFlight, fly_with_gcs

LEONARD = load_vehicle("leonard")
T_FAULT_S = 20.0


def _fly(spec: str, seed: int = 1) -> FaultFlight:
    sc = get_scenario("paper-reference")
    return fly_with_gcs(LEONARD, dataclasses.replace(sc, disturbances=(parse_fault(spec),)), seed=seed)


def _after(f: FaultFlight, values: list[float]) -> list[float]:
    return [v for t, v in zip(f.t_s, values, strict=True) if t >= T_FAULT_S and not math.isnan(v)]


def _rms(v: list[float]) -> float:
    return math.sqrt(sum(x * x for x in v) / len(v))


def _outputs_sane(f: FaultFlight) -> None:
    assert all(1100 <= p <= 1900 for row in f.pwm_us for p in row)


# (spec, STATUSTEXT or None, reaction time bound s (measured), neutral from then on)
DETECTED = [
    ("pressure:freeze@20", "Depth sensor frozen: depth modes neutral", 0.95, True),
    ("gyro:nan@20", "Gyro dead (zeros): attitude invalid, neutral", 0.05, True),
    ("gyro:freeze@20", "Gyro frozen: attitude invalid, neutral", 0.95, True),
    ("accel:nan@20", "Accel dead (zeros): level assumed", 0.05, False),
    ("accel:freeze@20", "Accel frozen: level assumed", 0.95, False),
    ("mag:nan@20", "Compass dead (zeros): heading on gyro only", 0.05, False),
    ("mag:freeze@20", "Compass frozen: heading on gyro only", 0.95, False),
]


@pytest.mark.parametrize(("spec", "text", "reaction_s", "neutral"), DETECTED, ids=[d[0] for d in DETECTED])
def test_detected_sensor_fault(spec: str, text: str, reaction_s: float, neutral: bool) -> None:
    f = _fly(spec)
    _outputs_sane(f)
    t = f.first(text)
    assert t is not None, f.texts
    assert T_FAULT_S <= t <= T_FAULT_S + reaction_s + 1e-6  # measured: exactly the bound
    if neutral:
        # the depth/attitude-invalid path: every output neutral from the notice to the end
        assert all(n for tt, n in zip(f.t_s, f.neutral, strict=True) if tt >= t)
    else:
        assert not any(n for tt, n in zip(f.t_s, f.neutral, strict=True) if tt >= T_FAULT_S)
        z, yaw = _after(f, f.z_err_true_m), _after(f, f.yaw_err_true_rad)
        if spec.startswith("accel"):
            # measured: depth RMSE 0.108 / 0.105 m (the vertical filter loses its accelerometer
            # and its bias estimate no longer matches), yaw 0.0055 / 0.0049 rad
            assert _rms(z) < 0.12 and _rms(yaw) < 0.01
        else:
            # measured: depth RMSE 5.6 mm, yaw 0.046 rad (dead) / 0.019 rad (frozen): gyro only
            assert _rms(z) < 0.0065 and _rms(yaw) < 0.05


def test_nan_pressure_is_refused_and_depth_goes_neutral() -> None:
    # the decoder refuses the NaN frames; depth invalid after the estimator's 0.5 s: measured 0.45 s
    f = _fly("pressure:nan@20")
    _outputs_sane(f)
    t = f.first_neutral(T_FAULT_S)
    assert t is not None and t - T_FAULT_S <= 0.5
    assert all(n for tt, n in zip(f.t_s, f.neutral, strict=True) if tt >= t)


@pytest.mark.parametrize(
    ("spec", "z_rms_max_m", "yaw_rms_max_rad"),
    [
        ("pressure:bias=100@20", 0.0165, 0.013),  # measured 0.0153 m (1.0 cm of bias), 0.0117 rad
        ("pressure:drift=10@20", 0.031, 0.013),  # measured 0.0283 m (4 cm at the end), 0.0117 rad
        ("gyro:bias=0.02@20", 0.0065, 0.066),  # measured 5.7 mm, 0.0604 rad while ki learns it
        ("accel:bias=0.3@20", 0.008, 0.055),  # measured 7.3 mm, 0.0500 rad (tilt error)
        ("mag:bias=0.05,0,0@20", 0.0065, 0.013),  # measured 5.7 mm, 0.0120 rad
    ],
)
def test_undetected_bias_or_drift_is_bounded(spec: str, z_rms_max_m: float, yaw_rms_max_rad: float) -> None:
    f = _fly(spec)
    _outputs_sane(f)
    assert not [s for _, s in f.texts if "Reached" not in s]  # not detected, nothing claimed
    assert not any(f.neutral)
    z, yaw = _after(f, f.z_err_true_m), _after(f, f.yaw_err_true_rad)
    assert _rms(z) < z_rms_max_m and _rms(yaw) < yaw_rms_max_rad


def test_a_seeded_run_with_faults_repeats_bit_for_bit() -> None:
    a, b = _fly("pressure:drift=10@20"), _fly("pressure:drift=10@20")
    assert a.pwm_us == b.pwm_us and a.z_err_true_m == b.z_err_true_m
    assert _fly("pressure:drift=10@20", seed=2).pwm_us != a.pwm_us
