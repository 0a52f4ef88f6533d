"""A noisy tether (issue 7, parts 4 and 5): link faults of the SITL in lockstep, in one process.

Every byte goes through the real codecs both ways (``FirmwareLink`` / ``TopsideLink``, pymavlink
underneath) and through the seeded wire of ``sitl.linkfaults``; the topside is the vehicle with
its ground-station side (failsafes, link quality, STATUSTEXT, SYS_STATUS), clocked by plant
time: ``autopilot.flight.LockstepLoop``, the loop ``fly_scenario`` flies a scenario with. Each test is one
row of the fault matrix in docs/reliability.md ("Link faults").

The vehicle is calibrated where it starts, 0.3 m down, arms and holds depth (DEPTH_HOLD) there;
after the start transient the true depth's s.d. is the depth error's s.d. (the target does not
move). Thresholds sit near the values measured with seed 1 (in the comments).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from autopilot.config import load_vehicle
from autopilot.flight import Lockstep, LockstepLoop
from autopilot.gcs.base import Send
from autopilot.gcs.failsafe import FailsafeKind
from autopilot.gcs.modes import Mode
from autopilot.vehicle import Vehicle
from sitl.firmware import FirmwareEmulator
from sitl.linkfaults import (
    LinkCondition,
    LinkCorruption,
    LinkCut,
    LinkDelay,
    LinkEvent,
    LinkFaults,
    SampleDrop,
)
from sitl.simulator import Simulator

VEHICLE = load_vehicle("leonard")
START_DEPTH_M = 0.3
SETTLE_S = 10.0
"""The start transient (the vehicle floats up while the depth is calibrated) is left out."""


@dataclass
class Flight:
    t_s: list[float] = field(default_factory=list)
    """plant time since the hold began, per sample period."""
    z_m: list[float] = field(default_factory=list)
    """true depth."""
    applying: list[bool] = field(default_factory=list)
    """whether the firmware applied commands over the period."""
    texts: list[tuple[float, str]] = field(default_factory=list)
    sys_status: list[tuple[float, int, int]] = field(default_factory=list)
    """(t, errors_comm, drop_rate_comm) of every SYS_STATUS to the ground station."""
    radio: list[tuple[float, int, int]] = field(default_factory=list)
    """(t, rssi, remrssi) of every RADIO_STATUS."""
    failsafes: list[tuple[float, FailsafeKind, bool]] = field(default_factory=list)
    armed_at_end: bool = False
    lockstep_timeouts: int = 0
    faults: LinkFaults | None = None
    emulator: FirmwareEmulator | None = None

    def depth_sd_m(self, t0_s: float = SETTLE_S) -> float:
        z = [z for t, z in zip(self.t_s, self.z_m, strict=True) if t >= t0_s]
        return float(np.std(z))

    def first_text(self, prefix: str, after_s: float = -math.inf) -> float | None:
        return next((t for t, text in self.texts if text.startswith(prefix) and t >= after_s), None)


def fly_depth_hold(
    *,
    hold_s: float = 60.0,
    seed: int = 1,
    always: LinkCondition | None = None,
    events: tuple[LinkEvent, ...] = (),
) -> Flight:
    """DEPTH_HOLD for ``hold_s`` behind a faulty tether (``always`` from boot, ``events`` from
    arming); lockstep in plant time, the clock of the firmware, the vehicle and its failsafes."""
    plant = VEHICLE.plant
    ap = VEHICLE.autopilot
    sim = Simulator(plant, seed=seed, eta0=[0.0, 0.0, START_DEPTH_M, 0.0, 0.0, 0.0])
    faults = LinkFaults(seed=seed, always=always, events=events, system_id=ap.system_id)
    flight = Flight(faults=faults)
    hold_start: float | None = None
    active: set[FailsafeKind] = set()

    def rel(now: float) -> float:
        return now - hold_start if hold_start is not None else -math.inf

    def start(vehicle: Vehicle, now: float) -> None:
        nonlocal hold_start
        if hold_start is None:
            vehicle.arm()
            vehicle.set_mode(Mode.DEPTH_HOLD)
            hold_start = now

    def sent(_: Lockstep, sends: list[Send], now: float) -> None:
        for s in sends:
            m = s.msg
            kind = m.get_type()
            if kind == "STATUSTEXT":
                flight.texts.append((rel(now), m.text))
            elif kind == "SYS_STATUS":
                flight.sys_status.append((rel(now), m.errors_comm, m.drop_rate_comm))
            elif kind == "RADIO_STATUS":
                flight.radio.append((rel(now), m.rssi, m.remrssi))

    def period(f: Lockstep, now: float) -> bool:
        nonlocal active
        assert f.ground is not None
        now_active = set(f.ground.failsafe.active)
        for kind in now_active ^ active:
            flight.failsafes.append((rel(now), kind, kind in now_active))
        active = now_active
        if hold_start is None:
            return False
        flight.t_s.append(now - hold_start)
        flight.z_m.append(float(f.sim.truth.eta[2]))
        flight.applying.append(f.emulator.applying)
        return now - hold_start >= hold_s

    done = LockstepLoop(
        Vehicle(VEHICLE),
        sim,
        watchdog_s=ap.firmware_watchdog_s,
        start=start,
        link_faults=faults,
        ground=sent,
        on_period=period,
    ).run(round((hold_s + 5.0) * plant.sensors.rate_hz))
    flight.emulator = done.emulator
    flight.lockstep_timeouts = done.lockstep_timeouts  # the pty path would wait watchdog_s in each
    flight.armed_at_end = done.vehicle.armed and done.vehicle.mode == Mode.DEPTH_HOLD
    return flight


@pytest.fixture(scope="module")
def clean() -> Flight:
    return fly_depth_hold()


# --------------------------------------------------------------------------- corruption


def test_one_percent_corruption_both_ways_holds_depth(clean: Flight) -> None:
    """1 % of the bytes damaged each way, every sample frame and every command sent twice (the
    link's default, docs/firmware-link.md): seed 1 loses 8.8 % of the IMU samples (30 % with
    single frames) and ≈ 6 % of the commands (25 %), 14 % of the control periods get no fresh
    command (47 %). No failsafe, the firmware never neutral, the pilot warned within 9 s,
    errors_comm counting. Depth s.d. 2.35 mm clean, 3.28 mm at 1 % (1.40×, within the issue's
    1.5×), 2.38 mm at 0.5 % (1.01×). (With the gains before the 48-trial retune: 1.26× and 1.00×;
    2.79× and 1.23× with single frames.)"""
    noisy = fly_depth_hold(always=LinkCondition(down_rate=0.01, up_rate=0.01))
    half = fly_depth_hold(always=LinkCondition(down_rate=0.005, up_rate=0.005))
    sd_clean, sd_noisy, sd_half = clean.depth_sd_m(), noisy.depth_sd_m(), half.depth_sd_m()
    print(f"depth s.d. clean {sd_clean * 1e3:.2f}, 1 %: {sd_noisy * 1e3:.2f}, 0.5 %: {sd_half * 1e3:.2f} mm")
    print(f"texts {noisy.texts}, last SYS_STATUS {noisy.sys_status[-1]}")
    assert not clean.failsafes and not noisy.failsafes and not half.failsafes  # no "sensor data stale"
    assert noisy.armed_at_end and all(noisy.applying)  # the firmware never went neutral
    assert noisy.lockstep_timeouts == 0  # the wire says what it ate: lockstep never waits on it
    assert sd_noisy <= 1.45 * sd_clean  # measured 1.40× (the bar: 1.5×)
    assert sd_half <= 1.1 * sd_clean  # measured 1.01×
    assert noisy.emulator is not None and noisy.emulator.link.health.repeats > 0  # copies ignored
    warn = noisy.first_text("Link: ")
    # a whole window of 5 firmware reports from the link's start, and 40 % of those are lost too
    assert warn is not None and warn <= 9.0  # measured 8.55 s
    link_texts = [t for _, t in noisy.texts if t.startswith("Link: ")]
    assert 1 <= len(link_texts) <= 3 and all(t.endswith("% loss") for t in link_texts)  # no spam
    assert noisy.sys_status[-1][1] > 0  # errors_comm counts
    assert 1000 <= noisy.sys_status[-1][2] <= 2000  # drop_rate_comm, c%: measured 1360
    assert clean.sys_status[-1][1:] == (0, 0) and not clean.texts


@pytest.mark.parametrize("seed", [2, 3, 4])
def test_one_percent_corruption_meets_the_bar_with_other_seeds(seed: int) -> None:
    """Not one lucky seed: 1 % both ways, depth s.d. against the clean run of the same seed.
    Measured 1.21×, 1.07×, 1.34× (1.11×, 1.12×, 1.10× with the gains before the 48-trial retune)."""
    clean = fly_depth_hold(seed=seed)
    noisy = fly_depth_hold(seed=seed, always=LinkCondition(down_rate=0.01, up_rate=0.01))
    ratio = noisy.depth_sd_m() / clean.depth_sd_m()
    print(f"seed {seed}: {ratio:.2f}× clean")
    assert not noisy.failsafes and noisy.armed_at_end
    assert ratio <= 1.4  # measured ≤ 1.34× (the bar: 1.5×)


# --------------------------------------------------------------------------- cut


def test_link_cut_goes_neutral_reports_and_recovers(clean: Flight) -> None:
    """A 2 s cut 20 s into the hold: the firmware's watchdog puts the thrusters neutral after
    watchdog_s (0.5 s), the topside reports the firmware link lost after FS_LINK_TOUT (1 s),
    and both clear when the tether is back; the vehicle stays armed in DEPTH_HOLD."""
    f = fly_depth_hold(hold_s=40.0, events=(LinkCut(20.0, 2.0),))
    neutral_at = next(t for t, a in zip(f.t_s, f.applying, strict=True) if t >= 20.0 and not a)
    back_at = next(t for t, a in zip(f.t_s, f.applying, strict=True) if t > neutral_at and a)
    lost = [(t, on) for t, k, on in f.failsafes if k == FailsafeKind.FIRMWARE_LINK]
    print(f"neutral after {neutral_at - 20.0:.2f} s, failsafe {lost}, commands again at {back_at:.2f} s")
    assert 0.5 <= neutral_at - 20.0 <= 0.55  # measured 0.50 s (watchdog_s, on the sample grid)
    assert len(lost) == 2 and lost[0][1] and not lost[1][1]
    assert 1.0 <= lost[0][0] - 20.0 <= 1.05  # measured 1.00 s
    assert 22.0 <= lost[1][0] <= 22.1 and 22.0 <= back_at <= 22.1
    assert {k for _, k, _ in f.failsafes} == {FailsafeKind.FIRMWARE_LINK}  # no "sensor data stale"
    assert f.armed_at_end
    assert f.first_text("Failsafe: firmware link lost") is not None


# --------------------------------------------------------------------------- latency and jitter


def test_latency_and_jitter_hold_depth_without_failsafe(clean: Flight) -> None:
    """10 ± 5 ms each way from the start of the hold, i.e. one 50 ms sample period each way once
    quantised: no failsafe, no loss warning (nothing is lost), depth held, but with 6.0× the
    clean s.d.: the tuned vertical loop has less than a sample period of delay margin."""
    f = fly_depth_hold(events=(LinkDelay(0.0, math.inf, latency_s=0.01, jitter_s=0.005),))
    ratio = f.depth_sd_m() / clean.depth_sd_m()
    print(f"depth s.d. {f.depth_sd_m() * 1e3:.2f} mm ({ratio:.2f}× clean)")
    assert not f.failsafes and f.armed_at_end and all(f.applying[40:])
    assert f.first_text("Link: ") is None
    assert ratio <= 6.4  # measured 6.04× (5.41× before RACI's third depth search, 2026-12-21)


# --------------------------------------------------------------------------- dropped samples


def test_dropped_samples_are_coasted_and_reported(clean: Flight) -> None:
    """10 % of the samples never sent, from 10 s into the hold: the pilot is told within a few
    seconds, drop_rate_comm says ≈ 10 %, no failsafe, depth held."""
    f = fly_depth_hold(events=(SampleDrop(10.0, math.inf, rate=0.1),))
    warn = f.first_text("Link: ")
    ratio = f.depth_sd_m(20.0) / clean.depth_sd_m(20.0)
    print(f"warned at {warn}, {f.texts}, depth s.d. ratio {ratio:.2f}, last SYS_STATUS {f.sys_status[-1]}")
    assert not f.failsafes and f.armed_at_end and all(f.applying)
    assert warn is not None and 10.0 < warn <= 15.0  # measured 13.55 s
    assert 500 <= f.sys_status[-1][2] <= 1500  # drop_rate_comm, c%
    assert f.sys_status[-1][1] == 0  # nothing damaged: no CRC error
    assert ratio <= 1.2  # measured 1.04×


# --------------------------------------------------------------------------- the options


def test_sitl_options_and_scenario_events_build_the_wire() -> None:
    from sitl.cli import build_parser, link_faults_from_args

    args = build_parser().parse_args(
        ["--link", "pty:./x", "--corrupt-down", "0.01", "--corrupt-up", "0.02", "--latency-ms", "20",
         "--jitter-ms", "5", "--drop-samples", "0.1", "--link-cut", "30:2.5"]
    )  # fmt: skip
    faults = link_faults_from_args(args, (LinkCorruption(5.0, 1.0, down_rate=0.5),))
    assert faults is not None
    assert faults.condition(0.0) == LinkCondition(0.01, 0.02, 0.02, 0.005, 0.1)
    faults.start(100.0)  # the event clock: arming
    assert faults.condition(105.5).down_rate == pytest.approx(1 - 0.99 * 0.5)
    assert faults.condition(131.0).cut and not faults.condition(132.5).cut
    clean_args = build_parser().parse_args(["--link", "pty:./x"])
    assert LinkFaults.from_options(seed=1, cut=clean_args.link_cut) is None  # a clean tether: no wire
    with pytest.raises(ValueError):
        LinkCorruption(0.0, 1.0, down_rate=1.5)


def test_the_wire_is_seeded() -> None:
    data = bytes(range(256)) * 40

    def damage(seed: int) -> bytes:
        f = LinkFaults(seed=seed, always=LinkCondition(down_rate=0.01))
        return f.downlink(data, 0.0)

    assert damage(1) == damage(1) != damage(2)
    hit = sum(bin(a ^ b).count("1") for a, b in zip(damage(1), data, strict=True))
    assert 0.008 * len(data) <= hit <= 0.012 * len(data)  # one bit per damaged byte, 1 % of them
