"""Link faults of the SITL tether, seeded and sans-IO: what the wire does to the bytes.

Sits between the emulated firmware (``sitl.firmware.FirmwareEmulator``) and the stream, in both
directions, and does to the bytes what a noisy tether does (docs/reliability.md, "Link faults"):

- **corruption**: each byte gets one random bit flipped with probability ``down_rate``
  (vehicle → topside) or ``up_rate`` (topside → vehicle). A *byte* error rate: 0.01 means 1 %
  of bytes damaged (a bit error rate of ≈ 0.01 / 8); at 0.01 a 35-byte SCALED_IMU is lost
  30 % of the time and a 28-byte SERVO_OUTPUT_RAW 25 %. (A bit error rate of 1 % would lose
  94 % of the frames, which is a broken cable rather than a noisy one.)
- **cut**: every byte that enters the wire during the cut is lost, both ways.
- **latency and jitter**: each write is delivered ``latency_s`` ± ``jitter_s`` (uniform) of plant
  time later, in order (a serial line never reorders). Delivery happens at the firmware's sample
  ticks, so the delay is quantised to the sample period.
- **dropped samples**: with probability ``drop_rate`` the firmware sends no sample this period
  (a sensor overrun: nothing on the wire, no CRC error).

Faults come from an ``always`` condition (the ``autopilot-sitl`` options, from boot) and timed
events (scenario events, counting from the event clock: the first armed command, like
``sitl.disturbances``). Active conditions combine: corruption and drop probabilities as
independent causes, latencies add, any cut cuts. Time is plant time, passed in; one
``numpy`` generator per instance, so a seed gives the same damage every run.

For the lockstep pace the wire also says what got through, since the firmware must not wait
for an answer to a sample the topside never decoded, nor for a command that the wire ate: a
shadow framer reads the delivered downlink bytes exactly as the topside's does (the framer's
output does not depend on how the bytes are chunked), and another reads the clean uplink bytes
as they enter the wire.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from firmware_bridge.link import LinkHealth, MavlinkFramer

__all__ = [
    "LinkCondition",
    "LinkCorruption",
    "LinkCut",
    "LinkDelay",
    "LinkEvent",
    "LinkFaults",
    "SampleDrop",
]

_ID_SCALED_IMU = mavlink.MAVLINK_MSG_ID_SCALED_IMU
_ID_SERVO_OUTPUT_RAW = mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW
_SEED_STREAM = 0x7E7E  # the link's own random stream, apart from the sensor noise of the same seed


def _check_rate(kind: str, name: str, value: float) -> float:
    if not (isinstance(value, int | float) and math.isfinite(value) and 0.0 <= value <= 1.0):
        raise ValueError(f"{kind}.{name}: expected a probability in [0, 1], got {value!r}")
    return float(value)


def _check_s(kind: str, name: str, value: float, *, inf_ok: bool = False) -> float:
    ok = isinstance(value, int | float) and value >= 0.0 and (math.isfinite(value) or inf_ok)
    if not ok or math.isnan(value):
        raise ValueError(f"{kind}.{name}: expected a number of seconds >= 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class LinkCondition:
    """What the wire does now; the neutral element is a clean link."""

    down_rate: float = 0.0
    """probability that a vehicle → topside byte has a bit flipped."""
    up_rate: float = 0.0
    """probability that a topside → vehicle byte has a bit flipped."""
    latency_s: float = 0.0
    jitter_s: float = 0.0
    drop_rate: float = 0.0
    """probability that the firmware sends no sample in a period."""
    cut: bool = False

    def __post_init__(self) -> None:
        for name in ("down_rate", "up_rate", "drop_rate"):
            _check_rate("LinkCondition", name, getattr(self, name))
        for name in ("latency_s", "jitter_s"):
            _check_s("LinkCondition", name, getattr(self, name))

    def combine(self, other: LinkCondition) -> LinkCondition:
        def either(a: float, b: float) -> float:
            return 1.0 - (1.0 - a) * (1.0 - b)

        return LinkCondition(
            down_rate=either(self.down_rate, other.down_rate),
            up_rate=either(self.up_rate, other.up_rate),
            latency_s=self.latency_s + other.latency_s,
            jitter_s=self.jitter_s + other.jitter_s,
            drop_rate=either(self.drop_rate, other.drop_rate),
            cut=self.cut or other.cut,
        )

    @property
    def clean(self) -> bool:
        return self == LinkCondition()


@dataclass(frozen=True)
class _Timed:
    t_s: float
    duration_s: float

    def __post_init__(self) -> None:
        kind = type(self).__name__
        _check_s(kind, "t_s", self.t_s)
        _check_s(kind, "duration_s", self.duration_s, inf_ok=True)

    def active(self, t_s: float) -> bool:
        return self.t_s <= t_s < self.t_s + self.duration_s

    def condition(self) -> LinkCondition:
        raise NotImplementedError


@dataclass(frozen=True)
class LinkCut(_Timed):
    """The tether carries nothing, either way, on [t_s, t_s + duration_s)."""

    def condition(self) -> LinkCondition:
        return LinkCondition(cut=True)


@dataclass(frozen=True)
class LinkCorruption(_Timed):
    """Byte corruption at ``down_rate`` (vehicle → topside) and ``up_rate`` (topside → vehicle)."""

    down_rate: float = 0.0
    up_rate: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_rate("LinkCorruption", "down_rate", self.down_rate)
        _check_rate("LinkCorruption", "up_rate", self.up_rate)

    def condition(self) -> LinkCondition:
        return LinkCondition(down_rate=self.down_rate, up_rate=self.up_rate)


@dataclass(frozen=True)
class LinkDelay(_Timed):
    """Every write delivered ``latency_s`` ± ``jitter_s`` later, both ways."""

    latency_s: float = 0.0
    jitter_s: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_s("LinkDelay", "latency_s", self.latency_s)
        _check_s("LinkDelay", "jitter_s", self.jitter_s)

    def condition(self) -> LinkCondition:
        return LinkCondition(latency_s=self.latency_s, jitter_s=self.jitter_s)


@dataclass(frozen=True)
class SampleDrop(_Timed):
    """The firmware skips a sample with probability ``rate``."""

    rate: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_rate("SampleDrop", "rate", self.rate)

    def condition(self) -> LinkCondition:
        return LinkCondition(drop_rate=self.rate)


LinkEvent = LinkCut | LinkCorruption | LinkDelay | SampleDrop


class _Direction:
    """One direction of the wire: corruption, cut, delay queue."""

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._queue: deque[tuple[float, bytes]] = deque()
        self._last_release_s = -math.inf
        self.bytes_in = 0
        self.bytes_corrupted = 0
        self.bytes_cut = 0

    def enter(self, data: bytes, t_s: float, rate: float, cond: LinkCondition) -> None:
        if not data:
            return
        self.bytes_in += len(data)
        if cond.cut:
            self.bytes_cut += len(data)
            return
        if rate > 0.0:
            buf = np.frombuffer(data, dtype=np.uint8).copy()
            hit = np.flatnonzero(self._rng.random(buf.size) < rate)
            if hit.size:
                bits = self._rng.integers(0, 8, hit.size, dtype=np.uint8)
                buf[hit] ^= np.left_shift(np.uint8(1), bits).astype(np.uint8)
                self.bytes_corrupted += int(hit.size)
                data = buf.tobytes()
        delay = cond.latency_s
        if cond.jitter_s > 0.0:
            delay = max(0.0, delay + float(self._rng.uniform(-cond.jitter_s, cond.jitter_s)))
        release = max(t_s + delay, self._last_release_s)  # in order, as a serial line
        self._last_release_s = release
        self._queue.append((release, data))

    def due(self, t_s: float) -> bytes:
        out: list[bytes] = []
        q = self._queue
        while q and q[0][0] <= t_s + 1e-9:
            out.append(q.popleft()[1])
        return b"".join(out)


class LinkFaults:
    """The tether between the emulated firmware and the topside; see the module docstring."""

    def __init__(
        self,
        *,
        seed: int,
        always: LinkCondition | None = None,
        events: Sequence[LinkEvent] = (),
        system_id: int = 1,
    ) -> None:
        for i, ev in enumerate(events):
            if not isinstance(ev, LinkCut | LinkCorruption | LinkDelay | SampleDrop):
                raise ValueError(f"link events[{i}]: expected a link fault event, got {ev!r}")
        self.always = always if always is not None else LinkCondition()
        self.events: tuple[LinkEvent, ...] = tuple(events)
        self._rng = np.random.default_rng([seed, _SEED_STREAM])
        self._down = _Direction(self._rng)
        self._up = _Direction(self._rng)
        self._start_s: float | None = None
        self.system_id = system_id
        # shadow framers: what the topside decodes (downlink), what the topside sent (uplink)
        self._down_shadow = MavlinkFramer(LinkHealth())
        self._up_shadow = MavlinkFramer(LinkHealth())
        self.delivered_imu_ms: int | None = None
        """stamp of the last SCALED_IMU the topside decodes from the latest downlink delivery."""
        self._sent_command_ms: int | None = None
        self.samples_dropped = 0

    @classmethod
    def from_options(
        cls,
        *,
        seed: int,
        corrupt_down: float = 0.0,
        corrupt_up: float = 0.0,
        latency_ms: float = 0.0,
        jitter_ms: float = 0.0,
        drop_samples: float = 0.0,
        cut: tuple[float, float] | None = None,
        events: Sequence[LinkEvent] = (),
        system_id: int = 1,
    ) -> LinkFaults | None:
        """The ``autopilot-sitl`` options (and a scenario's link events); None for a clean link."""
        always = LinkCondition(
            down_rate=corrupt_down,
            up_rate=corrupt_up,
            latency_s=latency_ms / 1000.0,
            jitter_s=jitter_ms / 1000.0,
            drop_rate=drop_samples,
        )
        evs = list(events)
        if cut is not None:
            evs.append(LinkCut(cut[0], cut[1]))
        if always.clean and not evs:
            return None
        return cls(seed=seed, always=always, events=evs, system_id=system_id)

    # -- the clock ---------------------------------------------------------------------------

    def start(self, t_s: float) -> None:
        """Start the event clock (the first armed command); later calls do nothing."""
        if self._start_s is None:
            self._start_s = t_s

    def condition(self, t_s: float) -> LinkCondition:
        """The wire's condition at plant time ``t_s``."""
        cond = self.always
        if self._start_s is not None:
            rel = t_s - self._start_s
            for ev in self.events:
                if ev.active(rel):
                    cond = cond.combine(ev.condition())
        return cond

    # -- the two directions -------------------------------------------------------------------

    def drop_sample(self, t_s: float) -> bool:
        """Whether the firmware skips the sample due at ``t_s``."""
        rate = self.condition(t_s).drop_rate
        if rate > 0.0 and float(self._rng.random()) < rate:
            self.samples_dropped += 1
            return True
        return False

    def downlink(self, data: bytes, t_s: float) -> bytes:
        """Firmware bytes written at ``t_s`` in; what reaches the topside now out."""
        cond = self.condition(t_s)
        self._down.enter(data, t_s, cond.down_rate, cond)
        out = self._down.due(t_s)
        self.delivered_imu_ms = None
        for m in self._down_shadow.feed(out):
            if m.get_msgId() == _ID_SCALED_IMU:
                self.delivered_imu_ms = int(m.time_boot_ms)
        return out

    def uplink(self, data: bytes, t_s: float) -> None:
        """Topside bytes entering the wire at ``t_s`` (take them out with :meth:`uplink_due`)."""
        for m in self._up_shadow.feed(data):
            if m.get_msgId() == _ID_SERVO_OUTPUT_RAW:
                self._sent_command_ms = int(m.time_usec // 1000)
        cond = self.condition(t_s)
        self._up.enter(data, t_s, cond.up_rate, cond)

    def uplink_due(self, t_s: float) -> bytes:
        """What reaches the firmware by ``t_s``."""
        return self._up.due(t_s)

    def command_sent_for(self, stamp_ms: int) -> bool:
        """Whether the topside's command answering ``stamp_ms`` has entered the wire (whatever
        the wire then did to it)."""
        return self._sent_command_ms is not None and self._sent_command_ms >= stamp_ms

    # -- counts ------------------------------------------------------------------------------

    def summary(self) -> dict[str, int]:
        d, u = self._down, self._up
        return {
            "down_bytes": d.bytes_in,
            "down_corrupted": d.bytes_corrupted,
            "down_cut": d.bytes_cut,
            "up_bytes": u.bytes_in,
            "up_corrupted": u.bytes_corrupted,
            "up_cut": u.bytes_cut,
            "samples_dropped": self.samples_dropped,
        }
