"""Firmware-link quality, sans-IO: loss and CRC-error rates and the pilot's "Link: N % loss".

Fed one :class:`LinkCounters` (cumulative counts) at every firmware SYS_STATUS, i.e. at 1 Hz of
vehicle time, so the rates are windows of the vehicle's own clock (the same every lockstep run)
and a dead link, which sends no reports, freezes them rather than filling them with zeros (the
firmware-link failsafe reports a dead link; the samples it lost show in the first window after).

Over the last ``WINDOW_REPORTS`` reports (5 s):

- **sample loss**: IMU samples the topside did not get (gaps in their stamps) over those
  expected, ``Δgaps / (Δsamples + Δgaps)``. A sample missing its pressure but with its IMU
  still gets its control step, and is not counted (the estimator coasts).
- **command loss**: commands the topside sent that the firmware did not decode,
  ``1 − Δreceived / Δsent``, from the firmware's count in SYS_STATUS ``errors_count2``
  (modulo 65536). A firmware that does not count (the field stays 0) gives ``None``:
  not measured, and the loss is the sample loss alone.
- **CRC error rate** of each direction: frames rejected by their CRC over frames seen
  (downlink: the topside's framer; uplink: the firmware's ``errors_comm`` over commands sent).
- **loss**: control periods that lost their sample or their command,
  ``1 − (1 − sample loss)(1 − command loss)``: what the warning and ``drop_rate_comm`` say.

Warning thresholds, with hysteresis (``update`` returns the texts to send): "Link: N % loss"
when the loss reaches ``WARN_LEVELS_PCT`` (5 %, again at 20 % and at 50 %, never twice for the
same level), "Link: loss back to N %" once it stays below ``CLEAR_PCT`` (2 %) for a whole
window. A steady 47 % loss gives one message, not one a second.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

__all__ = [
    "CLEAR_PCT",
    "WARN_LEVELS_PCT",
    "WINDOW_REPORTS",
    "LinkCounters",
    "LinkQuality",
    "LinkQualityMonitor",
    "LinkText",
]

WINDOW_REPORTS = 5
"""Firmware reports (1 Hz) per window: 5 s of vehicle time, 100 samples at 20 Hz."""
WARN_LEVELS_PCT = (5.0, 20.0, 50.0)
"""Loss levels that each give one "Link: N % loss" warning (the last one critical)."""
CLEAR_PCT = 2.0
"""The warning clears when the loss stays below this for a window."""

_SEVERITY_CRITICAL = 2
_SEVERITY_WARNING = 4
_SEVERITY_INFO = 6
_WRAP = 1 << 16


@dataclass(frozen=True)
class LinkCounters:
    """Cumulative counts at one firmware report, topside view (``firmware_bridge.LinkHealth``)."""

    samples: int
    """IMU samples received."""
    gaps: int
    """IMU samples missed (from jumps in their stamps)."""
    frames: int
    """good frames from the firmware."""
    crc_errors: int
    """frames from the firmware rejected by their CRC."""
    commands_sent: int
    """commands (SERVO_OUTPUT_RAW) the topside wrote."""
    fw_commands_received: int | None = None
    """the firmware's count of commands decoded, modulo 65536 (None: not reported)."""
    fw_crc_errors: int | None = None
    """the firmware's CRC errors (saturating at 65535; None: not reported)."""


@dataclass(frozen=True)
class LinkQuality:
    """Rates over the last window, as fractions (0..1)."""

    sample_loss: float = 0.0
    command_loss: float | None = None
    """None: the firmware does not count the commands it receives."""
    down_crc_rate: float = 0.0
    up_crc_rate: float | None = None
    loss: float = 0.0

    @property
    def loss_pct(self) -> float:
        return 100.0 * self.loss


@dataclass(frozen=True)
class LinkText:
    """A STATUSTEXT to send."""

    text: str
    severity: int


def _rate(num: int, den: int) -> float:
    return min(max(num / den, 0.0), 1.0) if den > 0 else 0.0


class LinkQualityMonitor:
    """Windowed rates from cumulative counters, and the warning with hysteresis."""

    def __init__(self, window_reports: int = WINDOW_REPORTS) -> None:
        if window_reports < 1:
            raise ValueError(f"window_reports must be >= 1, got {window_reports}")
        self._history: deque[tuple[LinkCounters, int | None]] = deque(maxlen=window_reports + 1)
        self._received_total: int | None = None  # the firmware's wrapping count, unwrapped
        self._received_raw: int | None = None
        self._counts_commands = False
        self._level = -1  # index into WARN_LEVELS_PCT of the last warning (−1: none active)
        self._clear_reports = 0
        self.quality = LinkQuality()
        self.reports = 0

    def update(self, c: LinkCounters) -> list[LinkText]:
        """One firmware report: new rates, and the texts the pilot should see now."""
        self.reports += 1
        received = self._unwrap(c.fw_commands_received)
        self._history.append((c, received))
        if len(self._history) < self._history.maxlen:  # type: ignore[operator]
            return []  # a whole window first: a short one is all noise (one lost frame in 20)
        (a, ra), (b, rb) = self._history[0], self._history[-1]
        d_samples, d_gaps = b.samples - a.samples, b.gaps - a.gaps
        sample_loss = _rate(d_gaps, d_samples + d_gaps)
        d_sent = b.commands_sent - a.commands_sent
        command_loss = None
        if self._counts_commands and ra is not None and rb is not None:
            command_loss = _rate(d_sent - (rb - ra), d_sent)
        up_crc = None
        if a.fw_crc_errors is not None and b.fw_crc_errors is not None and self._counts_commands:
            d_up = b.fw_crc_errors - a.fw_crc_errors
            up_crc = _rate(d_up, d_sent + d_up)
        d_crc = b.crc_errors - a.crc_errors
        loss = 1.0 - (1.0 - sample_loss) * (1.0 - (command_loss or 0.0))
        self.quality = LinkQuality(
            sample_loss=sample_loss,
            command_loss=command_loss,
            down_crc_rate=_rate(d_crc, b.frames - a.frames + d_crc),
            up_crc_rate=up_crc,
            loss=loss,
        )
        return self._texts(100.0 * loss)

    def _unwrap(self, raw: int | None) -> int | None:
        if raw is None:
            return None
        raw &= _WRAP - 1
        if self._received_raw is None or self._received_total is None:
            self._received_total = raw
        else:
            self._received_total += (raw - self._received_raw) % _WRAP
        if raw != 0:
            self._counts_commands = True  # a firmware that never counts reports 0 forever
        self._received_raw = raw
        return self._received_total

    def _texts(self, loss_pct: float) -> list[LinkText]:
        n = round(loss_pct)
        level = max((i for i, t in enumerate(WARN_LEVELS_PCT) if loss_pct >= t), default=-1)
        if level > self._level:
            self._level = level
            self._clear_reports = 0
            severity = _SEVERITY_CRITICAL if level == len(WARN_LEVELS_PCT) - 1 else _SEVERITY_WARNING
            return [LinkText(f"Link: {n} % loss", severity)]
        if self._level >= 0 and loss_pct < CLEAR_PCT:
            self._clear_reports += 1
            if self._clear_reports >= self._history.maxlen - 1:  # type: ignore[operator]
                self._level = -1
                self._clear_reports = 0
                return [LinkText(f"Link: loss back to {n} %", _SEVERITY_INFO)]
        else:
            self._clear_reports = 0
        return []

    @property
    def warning_active(self) -> bool:
        return self._level >= 0
