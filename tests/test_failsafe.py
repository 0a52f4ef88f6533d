"""Failsafes: each enters once and clears once, with its action, text and system status."""

from __future__ import annotations

from dataclasses import replace

import pytest

from autopilot.gcs.failsafe import (
    BATTERY_LOW_FOR_S,
    MAV_STATE_ACTIVE,
    MAV_STATE_CRITICAL,
    MAV_STATE_EMERGENCY,
    MAV_STATE_STANDBY,
    FailsafeAction,
    FailsafeEvent,
    FailsafeInputs,
    FailsafeKind,
    FailsafeMonitor,
    FailsafeParams,
)

PARAMS = FailsafeParams(
    fs_link_tout=1.0,
    fs_gcs_enable=3,  # depth hold (ArduSub numbering)
    fs_gcs_tout=5.0,
    fs_leak_enable=2,
    fs_batt_enable=2,
    fs_batt_volt=14.0,
    fs_sensor_tout=0.5,
)


def healthy(now_s: float) -> FailsafeInputs:
    return FailsafeInputs(
        link_last_s=now_s,
        gcs_last_s=now_s,
        imu_last_s=now_s,
        pressure_last_s=now_s,
        leak=False,
        battery_v=48.0,
    )


def run(monitor: FailsafeMonitor, t0: float, t1: float, inputs, dt: float = 0.05) -> list[FailsafeEvent]:
    """Feed ``inputs(t)`` from t0 to t1 and collect every event."""
    events: list[FailsafeEvent] = []
    n = round((t1 - t0) / dt)
    for i in range(n + 1):
        t = t0 + i * dt
        events += monitor.update(t, inputs(t))
    return events


def test_healthy_vehicle_has_no_events() -> None:
    monitor = FailsafeMonitor(PARAMS)
    assert run(monitor, 0.0, 30.0, healthy) == []
    assert monitor.system_status(armed=True) == MAV_STATE_ACTIVE
    assert monitor.system_status(armed=False) == MAV_STATE_STANDBY


# (kind, a fault from t = 10 s to t = 30 s, expected action, entry text, system status while active)
FAULTS = [
    (
        FailsafeKind.FIRMWARE_LINK,
        lambda t: replace(healthy(t), link_last_s=10.0, imu_last_s=10.0, pressure_last_s=10.0),
        FailsafeAction.REPORT,
        "Failsafe: firmware link lost",
        MAV_STATE_EMERGENCY,
    ),
    (
        FailsafeKind.GCS,
        lambda t: replace(healthy(t), gcs_last_s=10.0),
        FailsafeAction.DEPTH_HOLD,
        "Failsafe: GCS heartbeat lost",
        MAV_STATE_CRITICAL,
    ),
    (
        FailsafeKind.LEAK,
        lambda t: replace(healthy(t), leak=True),
        FailsafeAction.SURFACE,
        "Failsafe: leak detected",
        MAV_STATE_CRITICAL,
    ),
    (
        FailsafeKind.BATTERY,
        lambda t: replace(healthy(t), battery_v=12.0),
        FailsafeAction.SURFACE,
        "Failsafe: battery 12.0 V below 14.0 V",
        MAV_STATE_CRITICAL,
    ),
    (
        FailsafeKind.SENSORS,
        lambda t: replace(healthy(t), pressure_last_s=10.0),
        FailsafeAction.DISARM,
        "Failsafe: sensor data stale, disarming",
        MAV_STATE_EMERGENCY,
    ),
    (
        FailsafeKind.SENSORS,
        lambda t: replace(healthy(t), imu_last_s=10.0),
        FailsafeAction.DISARM,
        "Failsafe: sensor data stale, disarming",
        MAV_STATE_EMERGENCY,
    ),
]


@pytest.mark.parametrize(("kind", "fault", "action", "text", "status"), FAULTS)
def test_each_failsafe_enters_once_and_clears_once(kind, fault, action, text, status) -> None:
    monitor = FailsafeMonitor(PARAMS)
    assert run(monitor, 0.0, 9.95, healthy) == []

    entered = run(monitor, 10.0, 30.0, fault)
    assert [(e.kind, e.active) for e in entered] == [(kind, True)]
    ev = entered[0]
    assert ev.action == action and ev.text == text and ev.system_status == status
    assert len(ev.text) <= 50
    assert ev.statustext().get_type() == "STATUSTEXT"
    assert monitor.system_status(armed=True) == status
    assert kind in monitor.active

    cleared = run(monitor, 30.05, 45.0, healthy)
    assert [(e.kind, e.active) for e in cleared] == [(kind, False)]
    assert cleared[0].text.startswith("Failsafe cleared")
    assert monitor.system_status(armed=True) == MAV_STATE_ACTIVE
    assert monitor.active == {}


@pytest.mark.parametrize(
    ("enable", "action"),
    [
        (1, FailsafeAction.WARN),
        (2, FailsafeAction.DISARM),
        (3, FailsafeAction.DEPTH_HOLD),
        (4, FailsafeAction.SURFACE),
        (9, FailsafeAction.SURFACE),
    ],
)
def test_gcs_actions(enable: int, action: FailsafeAction) -> None:
    monitor = FailsafeMonitor(replace(PARAMS, fs_gcs_enable=enable))
    run(monitor, 0.0, 1.0, healthy)
    events = run(monitor, 1.05, 10.0, lambda t: replace(healthy(t), gcs_last_s=1.0))
    assert [(e.kind, e.action) for e in events] == [(FailsafeKind.GCS, action)]


@pytest.mark.parametrize(("enable", "action"), [(1, FailsafeAction.WARN), (2, FailsafeAction.SURFACE)])
def test_leak_and_battery_actions(enable: int, action: FailsafeAction) -> None:
    monitor = FailsafeMonitor(replace(PARAMS, fs_leak_enable=enable, fs_batt_enable=enable))
    events = run(monitor, 0.0, 20.0, lambda t: replace(healthy(t), leak=True, battery_v=10.0))
    assert [(e.kind, e.action) for e in events] == [
        (FailsafeKind.LEAK, action),
        (FailsafeKind.BATTERY, action),
    ]


def test_gcs_timing_and_never_seen() -> None:
    monitor = FailsafeMonitor(PARAMS)
    never = lambda t: replace(healthy(t), gcs_last_s=None)  # noqa: E731
    assert run(monitor, 0.0, 60.0, never) == []  # no GCS ever seen: nothing to lose
    monitor = FailsafeMonitor(PARAMS)
    lost = lambda t: replace(healthy(t), gcs_last_s=0.0)  # noqa: E731
    assert monitor.update(0.0, lost(0.0)) == []
    assert monitor.update(5.0, lost(5.0)) == []  # exactly at the timeout: not yet
    assert [e.kind for e in monitor.update(5.01, lost(5.01))] == [FailsafeKind.GCS]


@pytest.mark.parametrize(
    ("params", "fault"),
    [
        (replace(PARAMS, fs_gcs_enable=0), lambda t: replace(healthy(t), gcs_last_s=0.0)),
        (replace(PARAMS, fs_leak_enable=0), lambda t: replace(healthy(t), leak=True)),
        (replace(PARAMS, fs_batt_enable=0), lambda t: replace(healthy(t), battery_v=1.0)),
        (replace(PARAMS, fs_batt_volt=0.0), lambda t: replace(healthy(t), battery_v=1.0)),
        (PARAMS, lambda t: replace(healthy(t), battery_v=None)),
        (PARAMS, lambda t: replace(healthy(t), battery_v=float("nan"))),
    ],
)
def test_disabled_or_unknown_gives_nothing(params: FailsafeParams, fault) -> None:
    assert run(FailsafeMonitor(params), 0.0, 30.0, fault) == []


def test_disabling_an_active_failsafe_clears_it() -> None:
    monitor = FailsafeMonitor(PARAMS)
    leak = lambda t: replace(healthy(t), leak=True)  # noqa: E731
    assert [e.active for e in monitor.update(0.0, leak(0.0))] == [True]
    monitor.set_params(replace(PARAMS, fs_leak_enable=0))
    assert [(e.kind, e.active) for e in monitor.update(0.1, leak(0.1))] == [(FailsafeKind.LEAK, False)]


def test_link_loss_is_reported_once_not_as_stale_sensors() -> None:
    monitor = FailsafeMonitor(PARAMS)
    run(monitor, 0.0, 1.0, healthy)
    dead = lambda t: replace(healthy(t), link_last_s=1.0, imu_last_s=1.0, pressure_last_s=1.0)  # noqa: E731
    events = run(monitor, 1.05, 20.0, dead)
    assert [e.kind for e in events] == [FailsafeKind.FIRMWARE_LINK]


def test_no_firmware_at_start_is_a_lost_link() -> None:
    monitor = FailsafeMonitor(PARAMS)
    nothing = lambda t: FailsafeInputs(None, None, None, None, False, None)  # noqa: E731
    events = run(monitor, 100.0, 102.0, nothing)
    assert [(e.kind, e.active) for e in events] == [(FailsafeKind.FIRMWARE_LINK, True)]


def test_battery_needs_to_stay_low_and_recover_with_hysteresis() -> None:
    monitor = FailsafeMonitor(PARAMS)
    sag = lambda t: replace(healthy(t), battery_v=13.0 if t < 5.0 else 48.0)  # noqa: E731
    assert run(monitor, 0.0, 20.0, sag) == []  # a 5 s sag is shorter than BATTERY_LOW_FOR_S

    monitor = FailsafeMonitor(PARAMS)
    low = lambda t: replace(healthy(t), battery_v=13.0)  # noqa: E731
    events = run(monitor, 0.0, BATTERY_LOW_FOR_S + 1.0, low)
    assert [e.kind for e in events] == [FailsafeKind.BATTERY]
    assert events[0].text == "Failsafe: battery 13.0 V below 14.0 V"
    # just above the floor is not enough to clear: it would flap
    assert run(monitor, 12.0, 20.0, lambda t: replace(healthy(t), battery_v=14.2)) == []
    cleared = run(monitor, 20.05, 21.0, lambda t: replace(healthy(t), battery_v=14.6))
    assert [(e.kind, e.active) for e in cleared] == [(FailsafeKind.BATTERY, False)]


def test_worst_status_wins() -> None:
    monitor = FailsafeMonitor(PARAMS)
    both = lambda t: replace(healthy(t), leak=True, pressure_last_s=0.0)  # noqa: E731
    run(monitor, 0.0, 2.0, both)
    assert set(monitor.active) == {FailsafeKind.LEAK, FailsafeKind.SENSORS}
    assert monitor.system_status(armed=False) == MAV_STATE_EMERGENCY


def test_next_deadline() -> None:
    monitor = FailsafeMonitor(PARAMS)
    assert monitor.next_deadline() is None
    monitor.update(10.0, healthy(10.0))
    assert monitor.next_deadline() == pytest.approx(11.0)  # the link timeout comes first
    monitor.update(10.6, replace(healthy(10.6), link_last_s=10.0))
    assert monitor.next_deadline() == pytest.approx(11.0)
    events = monitor.update(11.0 + 1e-6, replace(healthy(11.0), link_last_s=10.0))
    assert [e.kind for e in events] == [FailsafeKind.FIRMWARE_LINK]
    # the link is active now; the GCS (last heard at 11.0) is next
    assert monitor.next_deadline() == pytest.approx(16.0)


def test_sensor_stream_stopping_while_the_link_speaks() -> None:
    monitor = FailsafeMonitor(PARAMS)
    run(monitor, 0.0, 1.0, healthy)
    # only the 1 Hz firmware heartbeat still arrives: the IMU stream stopped at t = 1
    heartbeat_only = lambda t: replace(healthy(t), link_last_s=float(int(t)), imu_last_s=1.0)  # noqa: E731
    events = run(monitor, 1.05, 3.0, heartbeat_only)
    assert [(e.kind, e.action) for e in events] == [(FailsafeKind.SENSORS, FailsafeAction.DISARM)]
    assert events[0].system_status == MAV_STATE_EMERGENCY


@pytest.mark.parametrize(
    ("enable", "action"), [(1, FailsafeAction.WARN), (2, FailsafeAction.DISARM), (7, FailsafeAction.DISARM)]
)
def test_pilot_input_lost_after_fs_pilot_timeout(enable: int, action: FailsafeAction) -> None:
    from dataclasses import replace

    m = FailsafeMonitor(replace(PARAMS, fs_pilot_input=enable, fs_pilot_timeout=3.0))
    # sticks heard until t = 10 s (while armed), then silence
    events = run(m, 0.0, 20.0, lambda t: replace(healthy(t), pilot_last_s=min(t, 10.0)))
    entered = [e for e in events if e.active]
    assert [e.kind for e in entered] == [FailsafeKind.PILOT] and entered[0].action == action
    assert entered[0].text == "Failsafe: pilot input lost"
    assert m.next_deadline() is not None


def test_pilot_input_failsafe_off_or_never_heard() -> None:
    from dataclasses import replace

    off = FailsafeMonitor(replace(PARAMS, fs_pilot_input=0))
    assert run(off, 0.0, 20.0, lambda t: replace(healthy(t), pilot_last_s=0.0)) == []
    never = FailsafeMonitor(replace(PARAMS, fs_pilot_input=2))  # no joystick: a mission flies on
    assert run(never, 0.0, 20.0, healthy) == []
