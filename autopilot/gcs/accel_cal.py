"""Accelerometer calibration at rest, sans-IO: ArduPilot's "simple" (one-position) calibration.

QGroundControl's Sensors page starts it with MAV_CMD_PREFLIGHT_CALIBRATION param5 = 4 (the
Accelerometer button with "Simple Accelerometer Calibration" ticked, ``CalibrationAPMAccelSimple``);
ArduSub answers it with ``AP_InertialSensor::simple_accel_cal``, which this follows:

- the vehicle rests level; offsets already applied are ignored (raw samples are averaged);
- averages of ``SAMPLES_PER_AVERAGE`` (50) samples; from the second one on, an average closer than
  ``CONVERGENCE_M_S2`` (0.05 m/s², the length of the difference) to the previous one converges,
  and the offset is the mean of the two minus the specific force a level vehicle reads,
  (0, 0, −g) in body axes (FRD);
- not converged within ``MAX_AVERAGES`` averages: failed (the vehicle moved), the old offsets stay.

Where this differs from ArduPilot: ArduPilot samples at 200 Hz for 0.25 s per average and gives up
after 41 averages ("up to 10 seconds"); the firmware here sends the IMU at 20 Hz, so one average
of the same 50 samples takes 2.5 s (a calibration at rest takes 5 s) and the limit is 8 averages
(20 s). ArduPilot accepts any result; here an offset beyond the INS_ACCOFFS range (±3.5 m/s²,
ArduPilot's @Range) on any axis fails the calibration: that is a broken or tilted sensor, not an
offset. ArduPilot also zeroes AHRS_TRIM (this vehicle has none) and needs no gyro calibration
first (neither does this: the estimator learns the gyro bias in flight).

Feed every raw IMU sample with :meth:`AccelCalibration.feed`; it returns None while measuring and
an :class:`AccelCalResult` once, at the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]

SAMPLES_PER_AVERAGE = 50
CONVERGENCE_M_S2 = 0.05
"""ArduPilot's ``accel_convergence_limit``."""
MAX_AVERAGES = 8
MAX_OFFSET_M_S2 = 3.5
"""The INS_ACCOFFS_* range (ArduPilot's @Range −3.5 … 3.5 m/s/s)."""


@dataclass(frozen=True)
class AccelCalResult:
    ok: bool
    offsets_m_s2: Vec3 | None
    """the new INS_ACCOFFS_X/Y/Z when ``ok``."""
    text: str
    """the STATUSTEXT that tells the pilot how it ended (≤ 50 characters)."""


class AccelCalibration:
    """One simple accelerometer calibration, from start to result."""

    def __init__(self, gravity_m_s2: float) -> None:
        self.gravity_m_s2 = float(gravity_m_s2)
        self._sum = [0.0, 0.0, 0.0]
        self._n = 0
        self._averages = 0
        self._last: Vec3 | None = None
        self.done = False

    def feed(self, accel_m_s2: Vec3) -> AccelCalResult | None:
        """One raw sample (specific force, m/s²); non-finite samples are skipped."""
        if self.done:
            return None
        if not all(math.isfinite(a) for a in accel_m_s2):
            return None
        for i in range(3):
            self._sum[i] += accel_m_s2[i]
        self._n += 1
        if self._n < SAMPLES_PER_AVERAGE:
            return None
        avg = (self._sum[0] / self._n, self._sum[1] / self._n, self._sum[2] / self._n)
        self._sum, self._n = [0.0, 0.0, 0.0], 0
        self._averages += 1
        last, self._last = self._last, avg
        if last is not None and math.dist(avg, last) < CONVERGENCE_M_S2:
            mean = tuple(0.5 * (a + b) for a, b in zip(avg, last, strict=True))
            offsets = (mean[0], mean[1], mean[2] + self.gravity_m_s2)  # minus (0, 0, −g)
            return self._finish(offsets)
        if self._averages >= MAX_AVERAGES:
            self.done = True
            return AccelCalResult(False, None, "Accel calibration FAILED: vehicle moving")
        return None

    def _finish(self, offsets: Vec3) -> AccelCalResult:
        self.done = True
        if any(abs(o) > MAX_OFFSET_M_S2 for o in offsets):
            return AccelCalResult(False, None, "Accel calibration FAILED: offset too large")
        x, y, z = offsets
        return AccelCalResult(True, offsets, f"Accel offsets {x:.3f} {y:.3f} {z:.3f} m/s/s")
