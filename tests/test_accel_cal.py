"""The simple accelerometer calibration, sans-IO (ArduPilot's simple_accel_cal, autopilot.gcs.accel_cal)."""

from __future__ import annotations

import random

from autopilot.gcs.accel_cal import (
    CONVERGENCE_M_S2,
    MAX_AVERAGES,
    SAMPLES_PER_AVERAGE,
    AccelCalibration,
)

G = 9.81
BIAS = (0.05, -0.04, 0.06)  # the Leonard vehicle file's accelerometer bias
NOISE = 0.078  # its noise per sample (MPU-9250, 8 mg rms)


def _run(cal: AccelCalibration, sample) -> tuple[int, object]:
    for n in range(1, SAMPLES_PER_AVERAGE * MAX_AVERAGES + 1):
        result = cal.feed(sample(n))
        if result is not None:
            return n, result
    raise AssertionError("no result")


def test_offsets_of_a_vehicle_at_rest_are_its_bias() -> None:
    worst = 0.0
    for seed in range(20):
        rng = random.Random(seed)
        cal = AccelCalibration(G)

        def sample(_n: int, rng: random.Random = rng) -> tuple[float, float, float]:
            return (
                BIAS[0] + rng.gauss(0, NOISE),
                BIAS[1] + rng.gauss(0, NOISE),
                -G + BIAS[2] + rng.gauss(0, NOISE),
            )

        n, result = _run(cal, sample)
        assert result.ok and result.offsets_m_s2 is not None, result
        assert n % SAMPLES_PER_AVERAGE == 0 and n >= 2 * SAMPLES_PER_AVERAGE
        worst = max(worst, *(abs(o - b) for o, b in zip(result.offsets_m_s2, BIAS, strict=True)))
        assert result.text.startswith("Accel offsets ")
    # the mean of 100 samples: σ = 0.078 / 10 per axis; 20 runs x 3 axes stay within 3.5 σ
    assert worst < 0.028


def test_a_moving_vehicle_fails_and_says_so() -> None:
    cal = AccelCalibration(G)
    # a slow roll: successive averages of 50 samples differ by more than 0.05 m/s²
    n, result = _run(cal, lambda n: (0.02 * n, 0.0, -G))
    assert not result.ok and result.offsets_m_s2 is None
    assert n == SAMPLES_PER_AVERAGE * MAX_AVERAGES
    assert result.text == "Accel calibration FAILED: vehicle moving"
    assert cal.feed((0.0, 0.0, -G)) is None  # over: nothing more


def test_converges_just_inside_the_limit() -> None:
    # each average 0.99 x the limit from the one before: the first two already converge
    cal = AccelCalibration(G)
    n, result = _run(cal, lambda n: (0.99 * CONVERGENCE_M_S2 * ((n - 1) // SAMPLES_PER_AVERAGE), 0.0, -G))
    assert result.ok and n == 2 * SAMPLES_PER_AVERAGE
    assert abs(result.offsets_m_s2[0] - 0.5 * 0.99 * CONVERGENCE_M_S2) < 1e-12


def test_non_finite_samples_are_skipped() -> None:
    cal = AccelCalibration(G)
    n, result = _run(cal, lambda n: (float("nan"),) * 3 if n % 3 == 0 else (0.1, 0.2, -G + 0.3))
    assert result.ok and n == 3 * SAMPLES_PER_AVERAGE - 1  # 100 good samples among 149
    assert all(abs(o - e) < 1e-9 for o, e in zip(result.offsets_m_s2, (0.1, 0.2, 0.3), strict=True))


def test_an_upside_down_or_broken_sensor_is_no_offset() -> None:
    cal = AccelCalibration(G)
    _n, result = _run(cal, lambda _n: (0.0, 0.0, +G))  # reads +g: upside down
    assert not result.ok and result.text == "Accel calibration FAILED: offset too large"


def test_the_estimator_subtracts_the_offsets() -> None:
    from autopilot.config import load_vehicle
    from autopilot.estimation import Estimator
    from firmware_bridge.messages import ImuSample

    def level_attitude(offsets: tuple[float, float, float]) -> tuple[float, float]:
        est = Estimator(load_vehicle("leonard").autopilot.estimation, water_density_kg_m3=1000.0)
        est.accel_offset_m_s2 = offsets
        out = None
        for k in range(200):
            imu = ImuSample(50 * k, (BIAS[0], BIAS[1], -G + BIAS[2]), (0.0, 0.0, 0.0), (0.2, 0.0, 0.4))
            out = est.update(imu, None, None, 0.05)
        assert out is not None
        return float(out.eta[3]), float(out.eta[4])

    roll, pitch = level_attitude((0.0, 0.0, 0.0))
    assert abs(pitch) > 0.004 and abs(roll) > 0.003  # the bias tilts a level vehicle by 0.2-0.3°
    roll, pitch = level_attitude(BIAS)
    assert abs(roll) < 1e-9 and abs(pitch) < 1e-9
