"""Failsafe decisions, sans-IO: ``update(now_s, inputs)`` returns what entered and what cleared.

Each condition yields one :class:`FailsafeEvent` when it becomes active and one when it clears,
never one per call. The event says what to do (:class:`FailsafeAction`); the composition root
does it (ArduSub applies a mode change or disarm only while armed; a forced mode change while
disarmed is harmless) and sends ``event.statustext()``. While any failsafe is active,
:meth:`FailsafeMonitor.system_status` is MAV_STATE_CRITICAL or MAV_STATE_EMERGENCY for the
HEARTBEAT.

- firmware link silent > FS_LINK_TOUT: report only. With the link gone the topside cannot
  drive anything; the firmware's own watchdog puts every output at neutral.
- GCS heartbeat silent > FS_GCS_TOUT, once a GCS was seen: FS_GCS_ENABLE 0 off, 1 warn,
  2 disarm, 3 DEPTH_HOLD, 4 SURFACE (ArduSub's numbering).
- leak: FS_LEAK_ENABLE 0 off, 1 warn, 2 SURFACE.
- battery below FS_BATT_VOLT for BATTERY_LOW_FOR_S: FS_BATT_ENABLE 0 off, 1 warn, 2 SURFACE.
- IMU or pressure older than ``fs_sensor_tout`` while the link still speaks: neutral + disarm.
- no pilot input (MANUAL_CONTROL or RC_CHANNELS_OVERRIDE) for FS_PILOT_TIMEOUT while armed, once
  one was heard since arming:
  FS_PILOT_INPUT 0 off, 1 warn, 2 disarm (ArduSub's numbering; the sticks themselves go neutral
  after at most 1 s whatever this says, autopilot.gcs.pilot).

FS_PRESS_*, FS_TEMP_* and FS_EKF_* exist under ArduSub's names for QGroundControl's pages and are
fixed to "disabled": this vehicle has no enclosure pressure or temperature sensor and no EKF
(docs/parameters.md).

Unknown ``*_ENABLE`` values act as the most protective action of that failsafe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum, IntEnum

from autopilot.gcs.base import MAVLinkMessage, statustext

MAV_SEVERITY_EMERGENCY = 0
MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_INFO = 6

MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
MAV_STATE_EMERGENCY = 6

BATTERY_LOW_FOR_S = 10.0
"""The voltage must stay below the floor this long before the failsafe fires (ArduPilot
BATT_LOW_TIMER), so a sag under a thrust burst does not trigger it."""
BATTERY_HYSTERESIS_V = 0.5
"""The voltage must recover this far above the floor to clear, so the failsafe does not flap."""


class FailsafeKind(IntEnum):
    FIRMWARE_LINK = 1
    GCS = 2
    LEAK = 3
    BATTERY = 4
    SENSORS = 5
    PILOT = 6


class FailsafeAction(Enum):
    REPORT = "report"
    """tell the pilot; nothing the topside can do (firmware link)."""
    WARN = "warn"
    DEPTH_HOLD = "depth_hold"
    SURFACE = "surface"
    DISARM = "disarm"
    """outputs neutral and disarm."""


_GCS_ACTIONS = {  # ArduSub's FS_GCS_ENABLE numbering
    1: FailsafeAction.WARN,
    2: FailsafeAction.DISARM,
    3: FailsafeAction.DEPTH_HOLD,
    4: FailsafeAction.SURFACE,
}
_LEAK_ACTIONS = {1: FailsafeAction.WARN, 2: FailsafeAction.SURFACE}
_BATT_ACTIONS = {1: FailsafeAction.WARN, 2: FailsafeAction.SURFACE}
_PILOT_ACTIONS = {1: FailsafeAction.WARN, 2: FailsafeAction.DISARM}  # ArduSub FS_PILOT_INPUT


@dataclass(frozen=True)
class FailsafeParams:
    """The FS_* parameters, lower case (FS_LINK_TOUT → ``fs_link_tout``)."""

    fs_link_tout: float = 1.0
    """s without any firmware message before the link counts as lost."""
    fs_gcs_enable: int = 3
    """0 off, 1 warn only, 2 disarm, 3 DEPTH_HOLD, 4 SURFACE (ArduSub FS_GCS_ENABLE)."""
    fs_gcs_tout: float = 5.0
    """s without a GCS HEARTBEAT (ArduSub FS_GCS_TIMEOUT default)."""
    fs_leak_enable: int = 1
    """0 off, 1 warn only, 2 SURFACE (ArduSub FS_LEAK_ENABLE)."""
    fs_batt_enable: int = 1
    """0 off, 1 warn only, 2 SURFACE."""
    fs_batt_volt: float = 0.0
    """battery floor in V; 0 or less disables the battery failsafe."""
    fs_sensor_tout: float = 0.5
    """s an IMU or pressure sample may be old before the sensor failsafe (not in FS_* table yet)."""
    fs_pilot_input: int = 1
    """0 off, 1 warn only, 2 disarm (ArduSub FS_PILOT_INPUT; ArduSub's default is 2)."""
    fs_pilot_timeout: float = 3.0
    """s without MANUAL_CONTROL while armed (ArduSub FS_PILOT_TIMEOUT, 0.1 … 3)."""
    fs_press_enable: int = 0
    """ArduSub's enclosure-pressure failsafe: fixed 0, no such sensor here."""
    fs_press_max: float = 105000.0
    fs_temp_enable: int = 0
    """ArduSub's enclosure-temperature failsafe: fixed 0, no such sensor here."""
    fs_temp_max: float = 62.0
    fs_ekf_action: int = 0
    """ArduSub's EKF failsafe: fixed 0, there is no EKF (a complementary filter, no variances)."""
    fs_ekf_thresh: float = 0.8


@dataclass(frozen=True)
class FailsafeInputs:
    """What the failsafes look at; ``*_last_s`` are monotonic times of the last sample (None = never)."""

    link_last_s: float | None
    gcs_last_s: float | None
    """last HEARTBEAT from any ground station."""
    imu_last_s: float | None
    pressure_last_s: float | None
    leak: bool
    battery_v: float | None
    """None (or NaN) when unknown: no battery failsafe."""
    pilot_last_s: float | None = None
    """last MANUAL_CONTROL while armed (None: disarmed, or none heard since arming)."""


@dataclass(frozen=True)
class FailsafeEvent:
    kind: FailsafeKind
    active: bool
    """True when the failsafe entered, False when it cleared."""
    action: FailsafeAction
    """what to do on entry (on clear: nothing is undone, the pilot takes over again)."""
    text: str
    severity: int
    """MAV_SEVERITY of the STATUSTEXT."""
    system_status: int
    """MAV_STATE for the HEARTBEAT while this failsafe is active."""

    def statustext(self) -> MAVLinkMessage:
        return statustext(self.text, self.severity)


@dataclass(frozen=True)
class _Spec:
    name: str
    entry_text: str
    clear_text: str
    severity: int
    system_status: int


_SPECS: dict[FailsafeKind, _Spec] = {
    FailsafeKind.FIRMWARE_LINK: _Spec(
        "firmware link",
        "Failsafe: firmware link lost",
        "Failsafe cleared: firmware link back",
        MAV_SEVERITY_CRITICAL,
        MAV_STATE_EMERGENCY,
    ),
    FailsafeKind.GCS: _Spec(
        "GCS",
        "Failsafe: GCS heartbeat lost",
        "Failsafe cleared: GCS heartbeat back",
        MAV_SEVERITY_CRITICAL,
        MAV_STATE_CRITICAL,
    ),
    FailsafeKind.LEAK: _Spec(
        "leak",
        "Failsafe: leak detected",
        "Failsafe cleared: no leak",
        MAV_SEVERITY_EMERGENCY,
        MAV_STATE_CRITICAL,
    ),
    FailsafeKind.BATTERY: _Spec(
        "battery",
        "Failsafe: battery low",
        "Failsafe cleared: battery ok",
        MAV_SEVERITY_CRITICAL,
        MAV_STATE_CRITICAL,
    ),
    FailsafeKind.SENSORS: _Spec(
        "sensors",
        "Failsafe: sensor data stale, disarming",
        "Failsafe cleared: sensor data fresh",
        MAV_SEVERITY_CRITICAL,
        MAV_STATE_EMERGENCY,
    ),
    FailsafeKind.PILOT: _Spec(
        "pilot input",
        "Failsafe: pilot input lost",
        "Failsafe cleared: pilot input back",
        MAV_SEVERITY_CRITICAL,
        MAV_STATE_CRITICAL,
    ),
}


def _finite_or_none(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


def _age_s(now_s: float, last_s: float | None, start_s: float) -> float:
    """Seconds since the last sample; never seen counts from the monitor's first update."""
    last = _finite_or_none(last_s)
    return now_s - (start_s if last is None else last)


class FailsafeMonitor:
    """Edge-triggered failsafes. Feed it ``update(now_s, inputs)`` on every tick or sample."""

    def __init__(self, params: FailsafeParams | None = None) -> None:
        self._params = params or FailsafeParams()
        self._active: dict[FailsafeKind, FailsafeEvent] = {}
        self._start_s: float | None = None
        self._batt_low_since_s: float | None = None
        self._last_inputs: FailsafeInputs | None = None

    @property
    def params(self) -> FailsafeParams:
        return self._params

    def set_params(self, params: FailsafeParams) -> None:
        """New parameters (PARAM_SET); the next ``update`` clears failsafes they disable."""
        self._params = params

    @property
    def active(self) -> dict[FailsafeKind, FailsafeEvent]:
        """The entry event of each failsafe active now."""
        return dict(self._active)

    def system_status(self, armed: bool) -> int:
        """MAV_STATE for the HEARTBEAT: the worst active failsafe's, else ACTIVE/STANDBY."""
        if self._active:
            return max(ev.system_status for ev in self._active.values())
        return MAV_STATE_ACTIVE if armed else MAV_STATE_STANDBY

    def update(self, now_s: float, inputs: FailsafeInputs) -> list[FailsafeEvent]:
        """Events that entered or cleared since the last call, in FailsafeKind order."""
        if self._start_s is None:
            self._start_s = now_s
        self._last_inputs = inputs
        wanted = self._conditions(now_s, inputs)
        events: list[FailsafeEvent] = []
        for kind in FailsafeKind:
            action = wanted.get(kind)
            if action is not None and kind not in self._active:
                spec = _SPECS[kind]
                ev = FailsafeEvent(
                    kind, True, action, self._entry_text(kind), spec.severity, spec.system_status
                )
                self._active[kind] = ev
                events.append(ev)
            elif action is None and kind in self._active:
                entered = self._active.pop(kind)
                spec = _SPECS[kind]
                events.append(
                    FailsafeEvent(
                        kind, False, entered.action, spec.clear_text, MAV_SEVERITY_INFO, spec.system_status
                    )
                )
        return events

    def _entry_text(self, kind: FailsafeKind) -> str:
        battery_v = None if self._last_inputs is None else _finite_or_none(self._last_inputs.battery_v)
        if kind == FailsafeKind.BATTERY and battery_v is not None:
            return f"Failsafe: battery {battery_v:.1f} V below {self._params.fs_batt_volt:.1f} V"
        return _SPECS[kind].entry_text

    def next_deadline(self) -> float | None:
        """The earliest time a timeout could fire with no new input (for the event loop's timer)."""
        inp, start = self._last_inputs, self._start_s
        if inp is None or start is None:
            return None
        p = self._params
        deadlines: list[float] = []
        link_last = _finite_or_none(inp.link_last_s)
        if FailsafeKind.FIRMWARE_LINK not in self._active:
            # (the sensor failsafe needs a new firmware message to fire, so it sets no deadline)
            deadlines.append((start if link_last is None else link_last) + p.fs_link_tout)
        gcs_last = _finite_or_none(inp.gcs_last_s)
        if p.fs_gcs_enable != 0 and gcs_last is not None and FailsafeKind.GCS not in self._active:
            deadlines.append(gcs_last + p.fs_gcs_tout)
        pilot_last = _finite_or_none(inp.pilot_last_s)
        if p.fs_pilot_input != 0 and pilot_last is not None and FailsafeKind.PILOT not in self._active:
            deadlines.append(pilot_last + p.fs_pilot_timeout)
        if self._batt_low_since_s is not None and FailsafeKind.BATTERY not in self._active:
            deadlines.append(self._batt_low_since_s + BATTERY_LOW_FOR_S)
        return min(deadlines) if deadlines else None

    def _sensors_stale(self, now_s: float, inp: FailsafeInputs) -> bool:
        """An IMU or pressure stream stopped while the link still speaks.

        When the whole link dies every sensor goes stale too, and sooner than the link timeout:
        that is the link failsafe's to report. So a sensor counts as failed only once the firmware
        sent something (``link_last_s``) after the sensor was already overdue; once active it
        stays until both streams are fresh again.
        """
        assert self._start_s is not None
        tout, start = self._params.fs_sensor_tout, self._start_s
        link_last = _finite_or_none(inp.link_last_s)
        was_active = FailsafeKind.SENSORS in self._active
        for last in (inp.imu_last_s, inp.pressure_last_s):
            sensor_last = _finite_or_none(last)
            sensor_last = start if sensor_last is None else sensor_last
            if now_s - sensor_last <= tout:
                continue
            if was_active or (link_last is not None and link_last - sensor_last > tout):
                return True
        return False

    def _conditions(self, now_s: float, inp: FailsafeInputs) -> dict[FailsafeKind, FailsafeAction]:
        """The failsafes that should be active now and their actions."""
        assert self._start_s is not None
        p, start = self._params, self._start_s
        out: dict[FailsafeKind, FailsafeAction] = {}

        link_lost = _age_s(now_s, inp.link_last_s, start) > p.fs_link_tout
        if link_lost:
            out[FailsafeKind.FIRMWARE_LINK] = FailsafeAction.REPORT
        if self._sensors_stale(now_s, inp):
            out[FailsafeKind.SENSORS] = FailsafeAction.DISARM

        gcs_last = _finite_or_none(inp.gcs_last_s)
        # a GCS that was never seen cannot be lost: a vehicle may run a mission with none
        if p.fs_gcs_enable != 0 and gcs_last is not None and now_s - gcs_last > p.fs_gcs_tout:
            out[FailsafeKind.GCS] = _GCS_ACTIONS.get(p.fs_gcs_enable, FailsafeAction.SURFACE)

        pilot_last = _finite_or_none(inp.pilot_last_s)
        if p.fs_pilot_input != 0 and pilot_last is not None and now_s - pilot_last > p.fs_pilot_timeout:
            out[FailsafeKind.PILOT] = _PILOT_ACTIONS.get(p.fs_pilot_input, FailsafeAction.DISARM)

        if p.fs_leak_enable != 0 and inp.leak:
            out[FailsafeKind.LEAK] = _LEAK_ACTIONS.get(p.fs_leak_enable, FailsafeAction.SURFACE)

        battery_v = _finite_or_none(inp.battery_v)
        if p.fs_batt_enable == 0 or p.fs_batt_volt <= 0.0 or battery_v is None:
            self._batt_low_since_s = None
        else:
            was_active = FailsafeKind.BATTERY in self._active
            low = battery_v < p.fs_batt_volt + (BATTERY_HYSTERESIS_V if was_active else 0.0)
            if not low:
                self._batt_low_since_s = None
            else:
                since = now_s if self._batt_low_since_s is None else self._batt_low_since_s
                self._batt_low_since_s = since
                if was_active or now_s - since >= BATTERY_LOW_FOR_S:
                    out[FailsafeKind.BATTERY] = _BATT_ACTIONS.get(p.fs_batt_enable, FailsafeAction.SURFACE)
        return out
