"""Sensor fault detection, sans-IO: each IMU vector and the pressure stream judged per sample.

A sensor that has failed rarely goes silent on this link. What the topside sees instead:

- **NaN.** The firmware-link codec never puts NaN in a frame: a non-finite pressure frame is
  refused by the decoder (the stream goes stale: the estimator's ``max_dt_s`` and the
  ``FS_SENSOR_TOUT`` failsafe handle it), and a non-finite IMU value goes out as 0 (SCALED_IMU
  is int16). A vector that reads exactly (0, 0, 0) for ``ZERO_SAMPLES`` samples in a row is
  therefore taken as dead: with the MPU-9250's noise (≈ 1.7 counts per gyro axis) the odds of
  a healthy gyro doing it are ≈ 10⁻⁶, and a healthy accelerometer (‖f‖ ≈ g) or magnetometer
  (the earth's field) cannot.
- **Frozen.** A stuck sensor repeats its last value. A value unchanged (bit for bit, after the
  wire's quantisation) for ``FROZEN_S`` of sample time, over at least ``FROZEN_MIN_SAMPLES``
  samples, is frozen; the noise of every sensor here moves the reading by several counts per
  sample, so 20 equal samples in a row do not happen to a live one.
- Both rules apply only to a stream seen *live* first: its value changed on at least
  ``LIVE_CHANGES`` samples (a real sensor's noise does that within a fraction of a second). A
  stream that has never moved, such as the constant samples of a synthetic test, is not judged.
- **Implausible accelerometer.** An ROV's specific force stays near g: ‖f‖ outside
  [0.5 g, 1.5 g] for ``IMPLAUSIBLE_SAMPLES`` samples is a fault.

A bias or a slow drift is not detectable from one sensor alone and is not claimed here
(docs/reliability.md gives what each does to the flight). The vehicle (``autopilot.vehicle``)
reacts: no depth → the depth modes' neutral path; a dead gyro → attitude invalid → neutral;
a dead magnetometer is left out of the attitude filter (the gyro carries the heading), a dead
accelerometer is replaced by "level and unaccelerated" (a passively stable ROV's roll and pitch
stay near 0; the depth filter then predicts no acceleration), and the vehicle keeps flying.
Recovery is automatic when the values move again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_bridge.messages import ImuSample, PressureSample

FROZEN_S = 1.0
"""A reading unchanged this long (sample time) is frozen."""
FROZEN_MIN_SAMPLES = 10
"""... and over at least this many samples (a sparse stream is not judged frozen early)."""
ZERO_SAMPLES = 3
"""Exactly (0, 0, 0) this many samples in a row: the codec's image of a NaN vector."""
LIVE_CHANGES = 5
"""A stream is judged for zeros and freezing once its value has changed on this many samples."""
IMPLAUSIBLE_SAMPLES = 5
"""Accelerometer norm outside [0.5 g, 1.5 g] this many samples in a row."""
G0_M_S2 = 9.80665
SENSORS = ("pressure", "gyro", "accel", "mag")


@dataclass
class _Stream:
    last: tuple[float, ...] | None = None
    changed_s: float = 0.0
    same_count: int = 0
    zero_count: int = 0
    bad_count: int = 0
    changes: int = 0
    fault: str | None = None


@dataclass(frozen=True)
class SensorNotice:
    """A change of one sensor's state, for a STATUSTEXT."""

    sensor: str
    fault: str | None  # None: recovered
    time_s: float

    def text(self) -> str:
        what = {"pressure": "Depth sensor", "gyro": "Gyro", "accel": "Accel", "mag": "Compass"}[self.sensor]
        if self.fault is None:
            return f"{what} OK again"
        reaction = {
            "pressure": "depth modes neutral",
            "gyro": "attitude invalid, neutral",
            "accel": "level assumed",
            "mag": "heading on gyro only",
        }[self.sensor]
        return f"{what} {self.fault}: {reaction}"[:50]


class SensorMonitor:
    """Judges each sample; ``faults`` names the sensor and why, for those at fault now."""

    def __init__(self, *, frozen_s: float = FROZEN_S, gravity_m_s2: float = G0_M_S2) -> None:
        self.frozen_s = float(frozen_s)
        self.gravity_m_s2 = float(gravity_m_s2)
        self._streams = {name: _Stream() for name in SENSORS}
        self._faults: dict[str, str] = {}
        """``faults``, rebuilt when a stream's state changes (it runs every step)."""

    @property
    def faults(self) -> dict[str, str]:
        return dict(self._faults)

    def ok(self, sensor: str) -> bool:
        return self._streams[sensor].fault is None

    def update(self, imu: ImuSample, pressure: PressureSample | None) -> list[SensorNotice]:
        """Fold one sample in (the IMU closes it); the state changes it caused."""
        t_s = imu.time_boot_ms * 1e-3
        out: list[SensorNotice] = []
        judge = self._judge
        for name, v in (("gyro", imu.gyro_rad_s), ("accel", imu.accel_m_s2), ("mag", imu.mag_gauss)):
            notice = judge(name, tuple(map(float, v)), t_s, True)
            if notice is not None:
                out.append(notice)
        if pressure is not None:
            notice = judge("pressure", (float(pressure.pressure_pa),), pressure.time_boot_ms * 1e-3, False)
            if notice is not None:
                out.append(notice)
        if out:
            self._faults = {n: s.fault for n, s in self._streams.items() if s.fault is not None}
        return out

    def _judge(self, name: str, value: tuple[float, ...], t_s: float, vector: bool) -> SensorNotice | None:
        s = self._streams[name]
        # a finite sum proves every value finite; an overflowing one is checked value by value
        finite = math.isfinite(sum(value)) or all(math.isfinite(x) for x in value)
        last = s.last
        if last is None or value != last or not finite:
            if last is not None and finite:
                s.changes += 1
            s.last, s.changed_s, s.same_count = value, t_s, 0
        else:
            s.same_count += 1
        s.zero_count = s.zero_count + 1 if vector and not any(value) else 0  # every value == 0.0
        if name == "accel" and finite:
            if len(value) == 3:
                fx, fy, fz = value
                n = math.sqrt(fx * fx + fy * fy + fz * fz) / self.gravity_m_s2
            else:
                n = math.sqrt(sum(x * x for x in value)) / self.gravity_m_s2
            s.bad_count = s.bad_count + 1 if not 0.5 <= n <= 1.5 else 0
        live = s.changes >= LIVE_CHANGES
        fault: str | None = None
        if not finite:
            fault = "not finite"
        elif live and s.zero_count >= ZERO_SAMPLES:
            fault = "dead (zeros)"
        elif live and s.same_count >= FROZEN_MIN_SAMPLES and t_s - s.changed_s >= self.frozen_s - 1e-9:
            fault = "frozen"
        elif s.bad_count >= IMPLAUSIBLE_SAMPLES:
            fault = "implausible"
        if fault == s.fault:
            return None
        s.fault = fault
        return SensorNotice(name, fault, t_s)
