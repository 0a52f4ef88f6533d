"""The thruster check, sans-IO: each thruster spun in turn, disarmed, judged by its current draw.

A thruster that is dead (a cut wire, a seized or unseated propeller) or weak (a fouled or
chipped propeller, a failing ESC) draws less current than its healthy twins at the same PWM.
The firmware reports the battery current about once a second (SYS_STATUS ``current_battery``);
this spins thruster 1, 2, … n one at a time at one fixed PWM, with every other output neutral,
and compares each one's current *rise over idle* with the median rise of all of them:

- ``pause_s`` (2.5 s) neutral, then ``spin_s`` (3.5 s) at ``pwm_us`` (1700 µs), per thruster;
- readings in the first ``settle_s`` (1.0 s) of either phase are left out (the thrust lag, an
  ESC's ramp, a firmware's current filter); with reports at 1 Hz each spin keeps 2–3 readings
  and each pause 1–2, and fewer than :data:`MIN_SPIN_READINGS` / :data:`MIN_IDLE_READINGS`
  fail the check rather than judge on one sample;
- a thruster's rise is the mean of its spin readings minus the mean of the idle readings of
  the pause just before it (a local baseline: lights or a slowly changing load cancel out);
- its share is its rise over the median rise: below :data:`DEAD_BELOW` (20 %) "dead?", below
  :data:`WEAK_BELOW` (70 %) "weak?", otherwise healthy. The median needs most thrusters
  healthy: with 6 it stands up to 2 bad ones. A median rise under :data:`MIN_MEDIAN_RISE_A`
  (0.2 A) means the current is not measured: the check fails instead of calling every
  thruster healthy.

The thresholds come from measurements (docs/reliability.md). The SITL's current is noiseless:
healthy thrusters 100 %, a dead one 0 %, one at half thrust 50 % (1.28 A of rise per healthy
thruster at 1700 µs on leonard). With σ = 50 mA of noise on every report (1000 seeded checks)
a share's s.d. is 3.6 points healthy and 4.1 at half thrust: healthy ≥ 92.6 %, half thrust
38.8–63.7 %, dead ≤ 12.2 %. 70 % is then 9 σ below a healthy thruster and 4.6 σ above a
half-thrust one, 20 % 7.6 σ below a half-thrust one and 5 σ above a dead one (60 % would miss
a half-thrust thruster once in about a hundred checks).

It assumes identical thrusters spun forward (raw PWM, MOT_n_DIRECTION not applied); the check
tells, it never changes anything itself: the result carries the ``MOT_n_HEALTH`` a caller may
set (dead 0, weak its share rounded to 0.05).

Drive it with :meth:`ThrusterCheck.tick` on every IMU sample (vehicle time) and
:meth:`ThrusterCheck.feed_current` on every firmware status; :meth:`tick` says which thruster
to spin and, once, the :class:`CheckResult`.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field
from typing import Literal

DEFAULT_PWM_US = 1700.0
DEFAULT_SPIN_S = 3.5
PAUSE_S = 2.5
SETTLE_S = 1.0
DEAD_BELOW = 0.20
WEAK_BELOW = 0.70
MIN_MEDIAN_RISE_A = 0.2
MIN_SPIN_READINGS = 2
MIN_IDLE_READINGS = 1
HEALTH_STEP = 0.05

Verdict = Literal["ok", "weak", "dead"]


@dataclass(frozen=True)
class ThrusterVerdict:
    thruster: int
    """1-based, as MOT_n_*."""
    rise_a: float
    share: float
    """rise over the median rise."""
    verdict: Verdict

    @property
    def health(self) -> float | None:
        """The MOT_n_HEALTH this suggests; None for a healthy thruster (nothing to tell)."""
        if self.verdict == "dead":
            return 0.0
        if self.verdict == "weak":
            return round(round(self.share / HEALTH_STEP) * HEALTH_STEP, 2)
        return None

    def text(self) -> str:
        pct = round(100.0 * self.share)
        tail = {"dead": ": dead?", "weak": ": weak?", "ok": ""}[self.verdict]
        return f"Thruster {self.thruster}: {pct} % of the median current{tail}"


@dataclass(frozen=True)
class CheckResult:
    ok: bool
    """the check ran to its end and could judge (verdicts may still name bad thrusters)."""
    verdicts: tuple[ThrusterVerdict, ...]
    text: str
    """the summary STATUSTEXT (≤ 50 characters)."""
    median_rise_a: float = math.nan

    @property
    def flagged(self) -> tuple[ThrusterVerdict, ...]:
        return tuple(v for v in self.verdicts if v.verdict != "ok")


@dataclass(frozen=True)
class CheckSettings:
    pwm_us: float = DEFAULT_PWM_US
    spin_s: float = DEFAULT_SPIN_S
    pause_s: float = PAUSE_S
    settle_s: float = SETTLE_S

    @property
    def per_thruster_s(self) -> float:
        return self.pause_s + self.spin_s


@dataclass(frozen=True)
class CheckStep:
    spin: int | None
    """0-based thruster to drive at ``pwm_us`` now; None: every output neutral."""
    pwm_us: float
    result: CheckResult | None = None
    """set once, when the check ends (outputs neutral from then on)."""


@dataclass
class _Phase:
    idle: list[float] = field(default_factory=list)
    spin: list[float] = field(default_factory=list)


class ThrusterCheck:
    """One thruster check of ``count`` thrusters, from the first tick to its result."""

    def __init__(self, count: int, settings: CheckSettings | None = None) -> None:
        if count < 1:
            raise ValueError(f"count: expected at least 1 thruster, got {count}")
        self.count = count
        self.settings = settings or CheckSettings()
        self._t0: float | None = None
        self._t: float | None = None
        self._phases = [_Phase() for _ in range(count)]
        self.result: CheckResult | None = None

    @property
    def duration_s(self) -> float:
        return self.count * self.settings.per_thruster_s

    @property
    def done(self) -> bool:
        return self.result is not None

    def _where(self, t_s: float) -> tuple[int, bool, float]:
        """(thruster, spinning, seconds into that phase) at ``t_s``; thruster == count: ended."""
        assert self._t0 is not None
        s = self.settings
        elapsed = max(t_s - self._t0, 0.0)
        k = int((elapsed + 1e-9) // s.per_thruster_s)
        into = elapsed - k * s.per_thruster_s
        if k >= self.count:
            return self.count, False, 0.0
        if into + 1e-9 >= s.pause_s:
            return k, True, into - s.pause_s
        return k, False, into

    def feed_current(self, current_a: float) -> None:
        """One battery-current report, at the time of the last tick (non-finite: not measured)."""
        if self.done or self._t is None or not math.isfinite(current_a):
            return
        k, spinning, into = self._where(self._t)
        if k >= self.count or into + 1e-9 < self.settings.settle_s:
            return
        (self._phases[k].spin if spinning else self._phases[k].idle).append(float(current_a))

    def tick(self, t_s: float) -> CheckStep:
        """The outputs for vehicle time ``t_s`` (the first tick starts the check)."""
        pwm = self.settings.pwm_us
        if self.done:
            return CheckStep(None, pwm)
        if self._t0 is None:
            self._t0 = t_s
        self._t = t_s
        k, spinning, _ = self._where(t_s)
        if k >= self.count:
            self.result = self._judge()
            return CheckStep(None, pwm, self.result)
        return CheckStep(k if spinning else None, pwm)

    def abort(self, reason: str) -> CheckResult:
        """End now, unjudged (armed, disarmed by the operator, link lost…)."""
        if self.result is None:
            self.result = CheckResult(False, (), f"Thruster check aborted: {reason}"[:50])
        return self.result

    def _judge(self) -> CheckResult:
        rises: list[float] = []
        for i, ph in enumerate(self._phases):
            if len(ph.spin) < MIN_SPIN_READINGS or len(ph.idle) < MIN_IDLE_READINGS:
                return CheckResult(False, (), f"Thruster check FAILED: thr {i + 1} few current reports")
            rises.append(statistics.fmean(ph.spin) - statistics.fmean(ph.idle))
        median = statistics.median(rises)
        if not median >= MIN_MEDIAN_RISE_A:
            return CheckResult(False, (), f"Thruster check FAILED: rise {median:.2f} A: no current?", median)
        verdicts = []
        for i, rise in enumerate(rises):
            share = max(rise / median, 0.0)
            verdict: Verdict = "dead" if share < DEAD_BELOW else "weak" if share < WEAK_BELOW else "ok"
            verdicts.append(ThrusterVerdict(i + 1, rise, share, verdict))
        flagged = [v for v in verdicts if v.verdict != "ok"]
        if flagged:
            names = ",".join(str(v.thruster) for v in flagged)
            text = f"Thruster check: suspect thr {names} (MOT_n_HEALTH)"
        else:
            text = f"Thruster check: all {self.count} within {round(100 * WEAK_BELOW)} % of median"
        return CheckResult(True, tuple(verdicts), text[:50], median)
