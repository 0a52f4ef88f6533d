"""The thruster check: each thruster spun in turn, disarmed, judged by its current rise.

Flown in lockstep (``autopilot.flight.LockstepLoop`` with the service's ``GroundStation``
attached) on leonard at the surface, seed 1: the ground station's COMMAND_LONG MAV_CMD_USER_1
goes in as a real MAVLink 2 frame once the depth is calibrated and the firmware has reported a
current; every STATUSTEXT, COMMAND_ACK and PARAM_VALUE comes back decoded from its frame.
Measured (docs/reliability.md): 1.28 A of rise over the 0.30 A idle per healthy thruster at
1700 µs, every healthy share 100 %, a dead thruster 0 %, one at half thrust 50 %; the check
takes 36 s and answers ACCEPTED 36.0 s after its IN_PROGRESS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.config import load_vehicle
from autopilot.core import StepResult
from autopilot.flight import Lockstep, LockstepLoop
from autopilot.gcs.base import Send
from autopilot.thruster_check import CheckSettings, ThrusterCheck
from autopilot.vehicle import Vehicle
from sitl.faults import ThrusterFault
from sitl.simulator import Simulator

LEONARD = load_vehicle("leonard")
GCS = (255, 190)
CHECK = mav.MAV_CMD_USER_1


@dataclass
class CheckFlight:
    acks: list[tuple[float, int]] = field(default_factory=list)
    """(plant time, MAV_RESULT) of every COMMAND_ACK for the check."""
    texts: list[tuple[float, str]] = field(default_factory=list)
    params: dict[str, float] = field(default_factory=dict)
    """PARAM_VALUEs sent."""
    pwm_us: list[tuple[int, ...]] = field(default_factory=list)
    applied_at_end: bool = True
    """the firmware still applying commands at the end."""
    outputs_at_end: tuple[float, ...] = ()
    health: tuple[float, ...] = ()
    lost_axes: tuple[str, ...] = ()
    sent_s: float | None = None

    def flagged(self) -> dict[int, str]:
        out = {}
        for _, t in self.texts:
            if t.startswith("Thruster ") and t.endswith("?"):
                out[int(t.split()[1].rstrip(":"))] = t.rsplit(": ", 1)[1]
        return out


def fly_check(
    faults: tuple[ThrusterFault, ...] = (),
    *,
    params: tuple[float, ...] = (0, 0, 0, 0, 0, 0, 0),
    armed: bool = False,
    seed: int = 1,
    after_s: float = 2.0,
    disarm_after_s: float | None = None,
) -> CheckFlight:
    """Float leonard at the surface and send the check once calibrated (and a disarm command
    ``disarm_after_s`` later); fly until ``after_s`` after its final ACK (or 60 s)."""
    up = mav.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
    down = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    reader = mav.MAVLink(None)
    reader.robust_parsing = True
    out = CheckFlight()
    end_s: list[float] = []

    def decode(_: Lockstep | None, sends: list[Send], now: float) -> None:
        for s in sends:
            for m in reader.parse_buffer(s.msg.pack(down)) or []:
                kind = m.get_type()
                if kind == "STATUSTEXT":
                    out.texts.append((now, m.text))
                elif kind == "COMMAND_ACK" and m.command == CHECK:
                    out.acks.append((now, m.result))
                    if m.result != mav.MAV_RESULT_IN_PROGRESS:
                        end_s.append(now)
                elif kind == "PARAM_VALUE":
                    out.params[m.param_id] = m.param_value

    def start(vehicle: Vehicle, now: float) -> None:
        if armed:
            vehicle.arm()

    def send(flight: Lockstep, command: int, args: tuple[float, ...], now: float) -> None:
        assert flight.ground is not None
        frame = mav.MAVLink_command_long_message(1, 1, command, 0, *args).pack(up)
        for m in reader.parse_buffer(frame) or []:
            decode(flight, flight.ground.handle(m, GCS, now), now)

    def step(flight: Lockstep, result: StepResult, now: float) -> None:
        nonlocal disarm_after_s
        if out.sent_s is not None:
            out.pwm_us.append(tuple(result.pwm_us))
            if disarm_after_s is not None and now >= out.sent_s + disarm_after_s - 1e-9:
                disarm_after_s = None
                send(flight, mav.MAV_CMD_COMPONENT_ARM_DISARM, (0, 0, 0, 0, 0, 0, 0), now)
            return
        v = flight.vehicle
        if not v.core.estimator.calibrated or v.sensors.status is None:
            return
        out.sent_s = now
        send(flight, CHECK, params, now)

    def period(flight: Lockstep, now: float) -> bool:
        return bool(end_s) and now >= end_s[0] + after_s

    sim = Simulator(LEONARD.plant, seed=seed, eta0=[0.0] * 6, events=faults)
    flight = LockstepLoop(
        Vehicle(LEONARD),
        sim,
        watchdog_s=LEONARD.autopilot.firmware_watchdog_s,
        start=start,
        ground=decode,
        on_step=(step,),
        on_period=period,
    ).run(round(60.0 * LEONARD.plant.sensors.rate_hz))
    out.applied_at_end = flight.emulator.applying
    out.outputs_at_end = tuple(float(x) for x in flight.emulator.outputs_us)
    out.health = tuple(float(x) for x in flight.vehicle.core.health)
    out.lost_axes = flight.vehicle.lost_axes
    return out


def _shares(texts: list[tuple[float, str]]) -> dict[int, int]:
    return {
        int(t.split()[1].rstrip(":")): int(t.split()[2])
        for _, t in texts
        if t.startswith("Thruster ") and "of the median current" in t
    }


def _assert_ends_neutral(f: CheckFlight) -> None:
    assert not f.applied_at_end and f.outputs_at_end == (1500.0,) * 6
    assert f.pwm_us[-1] == (1500,) * 6
    assert all(1100 <= p <= 1900 for row in f.pwm_us for p in row)
    # one thruster at a time, never two
    assert all(sum(p != 1500 for p in row) <= 1 for row in f.pwm_us)


@pytest.fixture(scope="module")
def faulty() -> CheckFlight:
    return fly_check((ThrusterFault(0.0, 5, 0.0), ThrusterFault(0.0, 3, 0.5)))


def test_dead_and_weak_thrusters_are_named_and_only_they(faulty: CheckFlight) -> None:
    print(faulty.texts)
    assert faulty.flagged() == {5: "dead?", 3: "weak?"}
    shares = _shares(faulty.texts)
    assert shares[5] == 0 and shares[3] == 50
    assert all(shares[n] == 100 for n in (1, 2, 4, 6))
    assert ("Thruster 5: 0 % of the median current: dead?") in [t for _, t in faulty.texts]
    assert any("suspect thr 3,5" in t for _, t in faulty.texts)
    # IN_PROGRESS at once, ACCEPTED (the check ran) at its end: 6 × (2.5 s + 3.5 s)
    (t0, r0), (t1, r1) = faulty.acks
    assert (r0, r1) == (mav.MAV_RESULT_IN_PROGRESS, mav.MAV_RESULT_ACCEPTED)
    assert t1 - t0 == pytest.approx(36.0, abs=0.1)
    # told, not applied: the allocation still believes every thruster healthy
    assert faulty.health == (1.0,) * 6 and faulty.params == {} and faulty.lost_axes == ()
    _assert_ends_neutral(faulty)


def test_all_healthy_flags_none() -> None:
    f = fly_check()
    assert f.flagged() == {}
    assert _shares(f.texts) == {n: 100 for n in range(1, 7)}
    assert any("Thruster check: all 6 within 70 % of median" in t for _, t in f.texts)
    assert [r for _, r in f.acks] == [mav.MAV_RESULT_IN_PROGRESS, mav.MAV_RESULT_ACCEPTED]
    _assert_ends_neutral(f)


def test_apply_sets_mot_health_of_the_flagged_only() -> None:
    f = fly_check((ThrusterFault(0.0, 5, 0.0), ThrusterFault(0.0, 3, 0.5)), params=(0, 0, 1, 0, 0, 0, 0))
    assert f.params == {"MOT_5_HEALTH": 0.0, "MOT_3_HEALTH": 0.5}
    assert f.health == (1.0, 1.0, 0.5, 1.0, 0.0, 1.0) and f.lost_axes == ("pitch",)
    assert any(t.startswith("Lost axes: pitch") for _, t in f.texts)
    assert [r for _, r in f.acks] == [mav.MAV_RESULT_IN_PROGRESS, mav.MAV_RESULT_ACCEPTED]
    _assert_ends_neutral(f)


def test_refused_while_armed() -> None:
    f = fly_check(armed=True, after_s=0.0)
    assert [r for _, r in f.acks] == [mav.MAV_RESULT_TEMPORARILY_REJECTED]
    assert any(t == "Thruster check: disarm first" for _, t in f.texts)
    assert not any(t.startswith("Thruster 1:") for _, t in f.texts)


def test_disarm_stops_the_check_neutral_and_failed() -> None:
    """Disarm is the operator's stop: 10 s in (thruster 2 spinning) → neutral at that step, FAILED."""
    f = fly_check(disarm_after_s=10.0)
    assert f.sent_s is not None
    assert [r for _, r in f.acks] == [mav.MAV_RESULT_IN_PROGRESS, mav.MAV_RESULT_FAILED]
    assert f.acks[1][0] == pytest.approx(f.sent_s + 10.0, abs=0.06)
    assert ("Thruster check aborted: disarm") in [t for _, t in f.texts]
    spun = [i for i, row in enumerate(f.pwm_us) if row != (1500,) * 6]
    assert spun and spun[-1] < round(10.0 / 0.05)  # nothing spins after the disarm
    _assert_ends_neutral(f)


@pytest.mark.parametrize(
    ("params", "text"),
    [
        ((1550, 0, 0), "Thruster check: param1 1550 us too near neutral"),
        ((2000, 0, 0), "Thruster check: param1 2000 us not in 1100..1900"),
        ((math.inf, 0, 0), "USER_1: param1 is not a number"),
        ((0, 1, 0), "Thruster check: param2 1 s not in 3..10"),
        ((0, 0, 2), "USER_1: param3 2 not in 0..1"),
    ],
)
def test_bad_parameters_are_denied_with_the_reason(params: tuple[float, ...], text: str) -> None:
    f = fly_check(params=(*params, 0, 0, 0, 0), after_s=0.0)
    assert [r for _, r in f.acks] == [mav.MAV_RESULT_DENIED]
    assert (f.sent_s, text) in f.texts


# --------------------------------------------------------------------------- the sans-IO check


def _run(check: ThrusterCheck, current: list[float], t_end: float) -> list[int | None]:
    """Tick every 50 ms; a report every 1 s gives ``current[thruster spun]`` (idle 0.3 A)."""
    spun: list[int | None] = []
    t, next_report = 0.0, 0.0
    while not check.done and t <= t_end:
        step = check.tick(t)
        spun.append(step.spin)
        if t + 1e-9 >= next_report:
            next_report += 1.0
            check.feed_current(0.3 + (current[step.spin] if step.spin is not None else 0.0))
        t = round(t + 0.05, 2)
    return spun


def test_schedule_and_a_missing_current_fail_rather_than_pass() -> None:
    check = ThrusterCheck(3, CheckSettings(pwm_us=1700, spin_s=3.5))
    spun = _run(check, [1.0, 1.0, 1.0], 100.0)
    assert check.result is not None and check.result.ok and not check.result.flagged
    # 2.5 s neutral then 3.5 s on each thruster, in turn
    assert spun[:50].count(None) == 50 and spun[50:120] == [0] * 70 and spun[120:170] == [None] * 50
    flat = ThrusterCheck(3)
    _run(flat, [0.0, 0.0, 0.0], 100.0)  # a current that never moves: not measured
    assert flat.result is not None and not flat.result.ok and "no current" in flat.result.text
    silent = ThrusterCheck(3)
    t = 0.0
    while not silent.done:
        silent.tick(t)
        t += 0.05
    assert silent.result is not None and not silent.result.ok and "few current reports" in silent.result.text


def test_thresholds_keep_their_margins_under_current_noise() -> None:
    """σ = 50 mA on every report (the SITL's current is noiseless), the SITL's 1.28 A rises, one
    thruster dead and one at 50 %: over 300 seeded checks no healthy thruster is flagged and the
    dead and weak ones always are (the 20 % and 70 % thresholds). Measured shares: healthy
    ≥ 94.3 %, half thrust 40.4–63.6 %, dead ≤ 12.2 %."""
    rng = np.random.default_rng(7)
    healthy_min, weak_lo, weak_hi, dead_max = math.inf, math.inf, -math.inf, -math.inf
    for _ in range(300):
        check = ThrusterCheck(6)
        rises = [1.28, 1.28, 0.64, 1.28, 0.0, 1.28]
        t, next_report = 0.0, 0.0
        while not check.done:
            step = check.tick(t)
            if t + 1e-9 >= next_report:
                next_report += 1.0
                rise = rises[step.spin] if step.spin is not None else 0.0
                check.feed_current(0.3 + rise + rng.normal(0.0, 0.05))
            t = round(t + 0.05, 2)
        r = check.result
        assert r is not None and r.ok
        shares = [v.share for v in r.verdicts]
        assert {v.thruster: v.verdict for v in r.flagged} == {3: "weak", 5: "dead"}
        healthy_min = min(healthy_min, *(shares[i] for i in (0, 1, 3, 5)))
        weak_lo, weak_hi = min(weak_lo, shares[2]), max(weak_hi, shares[2])
        dead_max = max(dead_max, shares[4])
    print(f"healthy >= {healthy_min:.3f}, weak {weak_lo:.3f}..{weak_hi:.3f}, dead <= {dead_max:.3f}")
    assert healthy_min > 0.93 and 0.39 < weak_lo and weak_hi < 0.65 and dead_max < 0.13
