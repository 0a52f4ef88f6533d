"""Thruster PWM↔thrust curve, shared by the SITL plant and the autopilot's allocator.

One curve per vehicle (every thruster of a vehicle is the same model): a dead band around
neutral, a power law beyond it, asymmetric forward/reverse maxima (propellers push harder
forwards), and saturation at the PWM limits. The shape fits the Blue Robotics T200 data
(see shared/docs/plant-facts.md and configs/bluerov2_heavy.yaml).
"""

from __future__ import annotations

import numpy as np

from autopilot.config import PwmRange, ThrustCurveConfig

_SMALL = 32
"""Arrays up to this size go through the plain-float path (faster than numpy there)."""


class ThrustCurve:
    """PWM→thrust of one thruster: dead band around neutral, forward/reverse asymmetric,
    power-law shape, saturation at the PWM limits.

    With n = neutral, b = dead band, p the PWM and e the exponent::

        f = f_max · ((p − n − b) / (p_max − n − b)) ** e      p > n + b
        f = f_min · ((n − b − p) / (n − b − p_min)) ** e      p < n − b
        f = 0                                                   otherwise

    ``pwm_us`` is its exact inverse on [f_min, f_max] (zero thrust maps to neutral).
    """

    def __init__(self, curve: ThrustCurveConfig, pwm: PwmRange) -> None:
        self.f_max_n: float = float(curve.max_forward_n)
        self.f_min_n: float = -float(curve.max_reverse_n)
        if not (self.f_max_n > 0.0 and self.f_min_n < 0.0):
            raise ValueError(f"thrust curve needs max_forward_n > 0 and max_reverse_n > 0, got {curve}")
        self.min_us = float(pwm.min_us)
        self.max_us = float(pwm.max_us)
        self.neutral_us = float(pwm.neutral_us)
        self.deadband_us = float(curve.deadband_us)
        self.exponent = float(curve.exponent)
        self._inv_exponent = 1.0 / self.exponent
        # PWM travel beyond the dead band on each side; the config loader keeps both positive.
        self._span_fwd_us = self.max_us - self.neutral_us - self.deadband_us
        self._span_rev_us = self.neutral_us - self.deadband_us - self.min_us
        if not (self._span_fwd_us > 0.0 and self._span_rev_us > 0.0):
            raise ValueError(f"dead band {self.deadband_us} us leaves no PWM travel in {pwm}")

    def thrust_n(self, pwm_us: np.ndarray | float) -> np.ndarray:
        """Thrust (N) for each PWM (µs); PWM clamped to [min_us, max_us], NaN PWM → 0 N."""
        p = np.asarray(pwm_us, dtype=float)
        if p.size <= _SMALL:
            # A Python loop beats a dozen numpy calls on the 6- or 8-vectors of a control step.
            return np.array([self._thrust_one(v) for v in p.ravel().tolist()]).reshape(p.shape)
        # NaN compares false everywhere below, so it lands in the dead band: 0 N.
        d = np.clip(p, self.min_us, self.max_us) - self.neutral_us
        fwd = d > self.deadband_us
        rev = d < -self.deadband_us
        x = np.where(fwd, (d - self.deadband_us) / self._span_fwd_us, 0.0)
        x = np.where(rev, (-d - self.deadband_us) / self._span_rev_us, x)
        return np.where(fwd, self.f_max_n, np.where(rev, self.f_min_n, 0.0)) * x**self.exponent

    def pwm_us(self, thrust_n: np.ndarray | float) -> np.ndarray:
        """PWM (µs) that gives each thrust (N): the inverse of :meth:`thrust_n`.

        Thrust is clamped to [f_min, f_max]; exactly 0 N and NaN give neutral; the result is
        always within [min_us, max_us].
        """
        f = np.asarray(thrust_n, dtype=float)
        if f.size <= _SMALL:
            return np.array([self.pwm_one(v) for v in f.ravel().tolist()]).reshape(f.shape)
        fwd = f > 0.0  # NaN is neither forward nor reverse → neutral
        rev = f < 0.0
        x = np.where(fwd, np.minimum(f, self.f_max_n) / self.f_max_n, 0.0)
        x = np.where(rev, np.minimum(f / self.f_min_n, 1.0), x) ** self._inv_exponent
        offset = np.where(
            fwd,
            self.deadband_us + x * self._span_fwd_us,
            np.where(rev, -self.deadband_us - x * self._span_rev_us, 0.0),
        )
        return np.clip(self.neutral_us + offset, self.min_us, self.max_us)

    def _thrust_one(self, pwm_us: float) -> float:
        """:meth:`thrust_n` of one PWM value, in plain floats."""
        # max/min keep a NaN (it is their first argument), and NaN then falls through to 0 N.
        d = min(max(pwm_us, self.min_us), self.max_us) - self.neutral_us
        if d > self.deadband_us:
            return self.f_max_n * ((d - self.deadband_us) / self._span_fwd_us) ** self.exponent
        if d < -self.deadband_us:
            return self.f_min_n * ((-d - self.deadband_us) / self._span_rev_us) ** self.exponent
        return 0.0

    def pwm_one(self, thrust_n: float) -> float:
        """:meth:`pwm_us` of one thrust value, in plain floats.

        ``ControlCore.thrust_to_pwm`` (the control step) has this written out in its loop, the
        same operations in the same order: a change here is a change there.
        """
        if thrust_n > 0.0:
            x = min(thrust_n / self.f_max_n, 1.0) ** self._inv_exponent
            return min(self.neutral_us + self.deadband_us + x * self._span_fwd_us, self.max_us)
        if thrust_n < 0.0:
            x = min(thrust_n / self.f_min_n, 1.0) ** self._inv_exponent
            return max(self.neutral_us - self.deadband_us - x * self._span_rev_us, self.min_us)
        return self.neutral_us  # exactly zero, or NaN
