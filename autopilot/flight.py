"""One scenario flown in lockstep, in one process: the runner campaigns, tuning and reports use.

    plant (Simulator) ─ FirmwareEmulator ─ MAVLink 2 bytes ─ TopsideLink ─ Vehicle ─ PWM ─┐
         ▲────────────────────────────────── MAVLink 2 bytes ◀───────────────────────────┘

Every piece is the one `autopilot scenario` runs across a pty (the emulated firmware's sans-IO
core, the link codec both ways, the vehicle with its estimator, controller and allocation); only
the pty and the two event loops are left out, so a run costs the plant and the control step and
nothing else. The order of events is the pty path's: the topside's disarmed HEARTBEAT opens the
link, each sample is answered by the command stamped with it, the vehicle arms (HEARTBEAT armed
before the command) and starts the mission once depth is calibrated, and the firmware starts the
disturbance clock at the first armed command. `tests/test_flight.py` checks that both paths give
the same performance indices bit for bit.

``plant`` replaces the vehicle file's plant truth (a member of a plant family); the autopilot
keeps believing its own configuration.

The loop is :class:`LockstepLoop` (``run`` flies it to the end), the only one:
whatever else flies in lockstep in one process (the fault tests with a ground station, the tether
tests behind link faults, the link fuzzer) extends it through its keyword-only options — the
tether's faults (``sitl.linkfaults``) inside the emulated firmware, the service's
``GroundStation`` attached as the service attaches it, a hook after every step and one every
sample period, both seeing the plant's truth, a tap on the link's bytes — and never copies it.
With none of them it flies exactly as before.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from autopilot.config import PlantConfig, VehicleConfig
from autopilot.core import StepResult
from autopilot.gcs.base import Send
from autopilot.gcs.identity import GcsGate
from autopilot.gcs.modes import Mode
from autopilot.gcs.params import ParamStore, build_param_table
from autopilot.groundstation import GroundStation
from autopilot.kinematics import wrap_pi
from autopilot.metrics import PerformanceRecorder
from autopilot.mission_runner import MissionItem
from autopilot.vehicle import Vehicle, waypoints_to_items
from firmware_bridge.link import TopsideLink
from firmware_bridge.messages import ThrusterCommand, TopsideHeartbeat
from sitl.firmware import FirmwareEmulator
from sitl.linkfaults import LinkFaults
from sitl.plant import PlantDiverged, initial_eta
from sitl.scenarios import Scenario, get_scenario
from sitl.simulator import Simulator

log = logging.getLogger("autopilot.flight")

TOPSIDE_HEARTBEAT_S = 1.0
"""The service's HEARTBEAT period on the firmware link (autopilot.service), in plant time here."""
SPARE_S = 5.0
"""Plant time allowed beyond the scenario's duration for calibration before arming."""
TILT_FROM_S = 10.0
"""Mission time after which a flight's largest tilt is taken: the plant starts at its rest
attitude (tilted when its CG is off centre) and a law is given this long to right it."""
TRACE_AXES = (2, 5)
"""z and yaw: what the paper's scenarios control and the report plots."""


def scenario_mission(scenario: Scenario) -> list[MissionItem]:
    """The scenario's reference as mission items (depth/yaw waypoints with holds)."""
    return waypoints_to_items([(w.depth_m, w.yaw_deg, w.hold_s) for w in scenario.waypoints])


@dataclass
class Trace:
    """Time series of one flight, one row per control step after arming (for plots and JSON).

    Angles in radians; ``Lambda`` and ``sigma`` are the adaptive controllers' Λ and σ (NaN for a
    law that has none). Columns per axis follow ``TRACE_AXES`` (z, yaw).
    """

    t_s: list[float] = field(default_factory=list)
    eta: list[tuple[float, ...]] = field(default_factory=list)
    eta_d: list[tuple[float, ...]] = field(default_factory=list)
    tau_eta: list[tuple[float, ...]] = field(default_factory=list)
    Lambda: list[tuple[float, ...]] = field(default_factory=list)
    sigma: list[tuple[float, ...]] = field(default_factory=list)
    saturated: list[tuple[bool, ...]] = field(default_factory=list)
    pwm_us: list[tuple[int, ...]] = field(default_factory=list)

    def add(self, r: StepResult, telemetry: dict[str, np.ndarray]) -> None:
        if r.reference is None or not r.controlling:
            return
        lam = telemetry.get("Lambda")
        sig = telemetry.get("sigma")
        self.t_s.append(r.time_s)
        self.eta.append(tuple(float(r.estimate.eta[i]) for i in TRACE_AXES))
        self.eta_d.append(tuple(float(r.reference.eta_d[i]) for i in TRACE_AXES))
        self.tau_eta.append(tuple(float(r.tau_eta[i]) for i in TRACE_AXES))
        self.Lambda.append(tuple(math.nan if lam is None else float(lam[i]) for i in TRACE_AXES))
        self.sigma.append(tuple(math.nan if sig is None else float(sig[i]) for i in TRACE_AXES))
        self.saturated.append(tuple(bool(r.saturated[i]) for i in TRACE_AXES))
        self.pwm_us.append(tuple(r.pwm_us))

    def as_dict(self) -> dict[str, object]:
        """Plain lists per signal and axis, for JSON (t_s relative to the first row)."""
        t0 = self.t_s[0] if self.t_s else 0.0
        out: dict[str, object] = {"t_s": [round(t - t0, 4) for t in self.t_s]}
        for name in ("eta", "eta_d", "tau_eta", "Lambda", "sigma", "saturated"):
            rows = getattr(self, name)
            for j, axis in enumerate(("z", "yaw")):
                out[f"{name}_{axis}"] = [row[j] for row in rows]
        out["pwm_us"] = [list(p) for p in self.pwm_us]
        return out

    def fraction_at(self, axis: int, level: float, rel_tol: float = 0.01) -> float:
        """Share of the steps in which Λ of ``axis`` (index into TRACE_AXES) sat at its bound
        ``level``: within ``rel_tol`` (1 %) below it. The band matters for RACI, whose leakage
        takes Λ a fraction of a percent below Λ* on the step after the clamp."""
        vals = [row[axis] for row in self.Lambda]
        if not vals:
            return math.nan
        return sum(1 for v in vals if v >= level * (1.0 - rel_tol)) / len(vals)


@dataclass
class FlightResult:
    scenario: str
    controller: str
    seed: int
    axes: dict[str, dict[str, float | None]]
    """Table III indices per axis (rmse, iae, ise, energy, settle_s, max_abs_e, n)."""
    completed: bool
    sim_s: float
    trace: Trace | None = None
    true_axes: dict[str, dict[str, float | None]] = field(default_factory=dict)
    """The same indices against the plant's true η, at the same steps (the SITL's privilege:
    ``axes`` is what the vehicle itself measures, as the paper's Table III is, sensor noise
    included; this is how far the vehicle really was from its reference). Also roll and pitch,
    which the paper's scenarios hold level but Table III does not report."""
    max_tilt_rad: float | None = None
    """The plant's largest true tilt from level (arccos(cos φ cos θ)) over the recorded steps
    from ``TILT_FROM_S`` of mission time on (None for a shorter flight)."""
    diverged: str | None = None
    """Why the plant stopped, when its integration diverged (``sitl.plant.PlantDiverged``): the
    flight is then incomplete, its indices those of the part flown."""


class TraceRecorder:
    """An ``on_step`` callback that fills a :class:`Trace` from a vehicle's steps."""

    def __init__(self, vehicle_getter: Callable[[], Vehicle | None]) -> None:
        self.trace = Trace()
        self._vehicle = vehicle_getter

    def __call__(self, r: StepResult) -> None:
        v = self._vehicle()
        self.trace.add(r, v.core.controller.telemetry() if v is not None else {})


@dataclass
class Lockstep:
    """The pieces of one lockstep flight, as the hooks see them (the loop drives them; hooks read
    them, and may talk to the ground station as a GCS would)."""

    sim: Simulator
    """the plant; ``sim.truth`` is its true state."""
    emulator: FirmwareEmulator
    topside: TopsideLink
    vehicle: Vehicle
    ground: GroundStation | None = None
    """the service's ground-station side, when attached."""
    lockstep_timeouts: int = 0
    """periods whose sample was still awaiting its answer when the outputs were chosen: with a
    faulty tether the pty path would wait ``watchdog_s`` there (``run_firmware``)."""


StepHook = Callable[[Lockstep, StepResult, float], None]
"""Called after every control step, once its command has been sent: (flight, step, plant time)."""
PeriodHook = Callable[[Lockstep, float], bool]
"""Called every sample period once the firmware has chosen its outputs, before the plant moves:
(flight, plant time); True ends the flight there."""
GroundSink = Callable[[Lockstep, list[Send], float], None]
"""Where the ground station's messages go (the service's GCS hub): (flight, sends, plant time)."""


def arm_and_start_mission(vehicle: Vehicle, now_s: float) -> None:
    """What the service does once depth is calibrated (``--auto-arm``): arm, fly the mission."""
    vehicle.arm()
    vehicle.start_mission()


LinkTap = Callable[[str, bytes], None]
"""Sees every byte crossing the firmware link: ("up", what the firmware sent) and ("down", what
the topside sent), before the other side reads it."""


def _stay_disarmed(_vehicle: Vehicle, _now_s: float) -> None:
    """A ``start`` that leaves arming to whoever drives the flight (a ground station, a test)."""


class LockstepLoop:
    """The lockstep loop itself, one sample period per :meth:`period`: :meth:`run` flies it to
    the end; a driver that acts between periods (the link fuzzer, a stateful test) calls it.

    ``start`` is called after a step while the vehicle is disarmed and its depth calibrated
    (``None``: never, whoever drives the flight arms it); the flight ends once the mission time
    reaches ``until_mission_s``, or when ``on_period`` says so. ``link_faults`` is the tether
    (``sitl.linkfaults``) between the emulated firmware and its stream. ``ground`` attaches the
    service's :class:`GroundStation` as the service composes it (behind ``gate``, every firmware
    frame noted, ``after_step`` after every command, polled every period) and receives what it
    sends. ``tap`` sees the link's bytes both ways.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        sim: Simulator,
        *,
        watchdog_s: float,
        start: Callable[[Vehicle, float], None] | None = arm_and_start_mission,
        until_mission_s: float | None = None,
        link_faults: LinkFaults | None = None,
        ground: GroundSink | None = None,
        gate: GcsGate | None = None,
        on_step: Sequence[StepHook] = (),
        on_period: PeriodHook | None = None,
        tap: LinkTap | None = None,
    ) -> None:
        config = vehicle.config
        plant = sim.cfg
        ap = config.autopilot
        emu = FirmwareEmulator(
            sim,
            rate_hz=plant.sensors.rate_hz,
            pwm=plant.thrusters.pwm,
            watchdog_s=watchdog_s,
            system_id=ap.system_id,
            link_faults=link_faults,
            sample_copies=ap.firmware_copies,
        )
        top = TopsideLink(system_id=ap.system_id, pwm=config.thrusters.pwm, copies=ap.firmware_copies)
        self.flight = Lockstep(sim, emu, top, vehicle)
        self._gs: GroundStation | None = None
        if ground is not None:
            self._gs = self.flight.ground = GroundStation(
                vehicle,
                ParamStore(build_param_table(ap, config.thrusters), None),
                mission_path=None,
                gate=gate,
            )
            self._gs.firmware_health = top.health
        self._start = start or _stay_disarmed
        self._until_mission_s = until_mission_s
        self._ground = ground
        self._on_step = tuple(on_step)
        self._on_period = on_period
        self._tap = tap
        self._sent_armed = False
        self._send(top.encode_heartbeat(TopsideHeartbeat(armed=False)), sim.time_s)
        self._next_heartbeat_s = sim.time_s + TOPSIDE_HEARTBEAT_S

    def _send(self, data: bytes, now: float) -> None:
        if self._tap is not None:
            self._tap("down", data)
        self.flight.emulator.receive(data, now)

    def period(self) -> bool:
        """One sample period: the sample to the topside, each step's command back, the ground
        station polled, the firmware's outputs chosen, the plant moved. True: the flight is over
        (the plant did not move then)."""
        flight, gs, ground = self.flight, self._gs, self._ground
        sim, emu, top, vehicle = flight.sim, flight.emulator, flight.topside, flight.vehicle
        now = sim.time_s
        data = emu.sample()
        if self._tap is not None:
            self._tap("up", data)
        done = False
        for msg in top.receive(data, now):
            if gs is not None:
                gs.note_firmware(msg, now)
            result = vehicle.on_firmware_message(msg)
            if result is None:
                continue
            # what the service's FirmwarePump does after each step
            if not vehicle.armed and vehicle.core.estimator.calibrated:
                self._start(vehicle, now)
            out = b""
            if vehicle.outputs_enabled != self._sent_armed:
                self._sent_armed = vehicle.outputs_enabled
                out += top.encode_heartbeat(TopsideHeartbeat(armed=self._sent_armed))
            out += top.encode_command(ThrusterCommand(round(result.time_s * 1000.0), result.pwm_us))
            self._send(out, now)
            for hook in self._on_step:
                hook(flight, result, now)
            if gs is not None and ground is not None:
                ground(flight, gs.after_step(result), now)
            if (
                self._until_mission_s is not None
                and vehicle.mission_started_s is not None
                and vehicle.mission_time_s >= self._until_mission_s - 1e-9
            ):
                done = True
        if done:
            return True
        if gs is not None and ground is not None:
            ground(flight, gs.poll(now), now)
        if now >= self._next_heartbeat_s:
            self._send(top.encode_heartbeat(TopsideHeartbeat(armed=self._sent_armed)), now)
            self._next_heartbeat_s += TOPSIDE_HEARTBEAT_S
        if emu.awaiting_answer():
            flight.lockstep_timeouts += 1
        emu.update_outputs(now, lockstep=True)
        if self._on_period is not None and self._on_period(flight, now):
            return True
        emu.step()
        return False

    def run(self, periods: int) -> Lockstep:
        """At most ``periods`` sample periods, until the flight is over; the flight's pieces."""
        for _ in range(periods):
            if self.period():
                break
        return self.flight


def fly_scenario(
    config: VehicleConfig,
    scenario: Scenario | str,
    *,
    controller: str | None = None,
    plant: PlantConfig | None = None,
    seed: int = 1,
    trace: bool = False,
    link_faults: LinkFaults | None = None,
    ground: GroundSink | None = None,
    on_step: Sequence[StepHook] = (),
    on_period: PeriodHook | None = None,
) -> FlightResult:
    """Fly ``scenario`` in lockstep: ``config`` is what the autopilot believes, ``plant`` the
    truth (default: the vehicle file's own plant section).

    ``link_faults``: the tether (default: the scenario's ``link_faults`` events seeded with
    ``seed``, as ``autopilot-sitl --scenario`` builds it; none for a clean one); ``ground``,
    ``on_step`` and ``on_period`` as in :class:`LockstepLoop`.
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    truth = plant if plant is not None else config.plant
    eta0 = initial_eta(truth, sc.initial_depth_m, math.radians(sc.initial_yaw_deg))
    sim = Simulator(truth, seed=seed, eta0=eta0, events=sc.events_for(truth))
    ref_yaw = None if sc.reference_yaw_deg is None else math.radians(sc.reference_yaw_deg)
    vehicle = Vehicle(
        config,
        controller=controller,
        mission=scenario_mission(sc),
        reference_yaw_rad=ref_yaw,
        settle_band=sc.settle_band,
    )
    if link_faults is None:
        link_faults = LinkFaults.from_options(
            seed=seed, events=sc.link_faults, system_id=config.autopilot.system_id
        )
    truth_rec = TruthRecorder(vehicle, sc.settle_band)
    hooks: list[StepHook] = [truth_rec, *on_step]
    rec = TraceRecorder(lambda: vehicle) if trace else None
    if rec is not None:
        hooks.insert(0, lambda _flight, r, _now: rec(r))
    diverged = None
    try:
        LockstepLoop(
            vehicle,
            sim,
            watchdog_s=5.0,
            until_mission_s=sc.duration_s,
            link_faults=link_faults,
            ground=ground,
            on_step=hooks,
            on_period=on_period,
        ).run(round((sc.duration_s + SPARE_S) * truth.sensors.rate_hz))
    except PlantDiverged as exc:
        diverged = f"at {sim.time_s:.2f} s of plant time {exc}"
        log.warning("%s: %s", sc.name, diverged)
    flown = vehicle.mode == Mode.AUTO and vehicle.mission_time_s >= sc.duration_s - 1e-6
    completed = diverged is None and (flown or vehicle.mission_finished)
    return FlightResult(
        scenario=sc.name,
        controller=vehicle.core.controller_name,
        seed=seed,
        axes=vehicle.recorder.result(),
        completed=completed,
        sim_s=vehicle.mission_time_s,
        trace=None if rec is None else rec.trace,
        true_axes=truth_rec.recorder.result(),
        max_tilt_rad=truth_rec.max_tilt_rad,
        diverged=diverged,
    )


class TruthRecorder:
    """A step hook: the vehicle's own indices, against the plant's true η instead of its
    estimate, at the steps the vehicle's recorder records (depth e_z = z_d − z, yaw wrapped),
    and how level the vehicle really stayed: roll and pitch against their reference, and the
    largest tilt of its z axis from the vertical, arccos(cos φ cos θ), once ``TILT_FROM_S`` of
    the mission have passed."""

    AXES: ClassVar[dict[str, int]] = {"z": 2, "roll": 3, "pitch": 4, "yaw": 5}

    def __init__(self, vehicle: Vehicle, settle_band: dict[str, float]) -> None:
        self.recorder = PerformanceRecorder(tuple(self.AXES), settle_band)
        self.max_tilt_rad: float | None = None
        self._vehicle = vehicle
        self._seen_s: float | None = None

    def __call__(self, flight: Lockstep, r: StepResult, _now: float) -> None:
        t_s = self._vehicle.recorder.t_last_s
        if t_s is None or t_s == self._seen_s or r.reference is None:
            return
        self._seen_s = t_s
        eta, eta_d = flight.sim.truth.eta, r.reference.eta_d
        # the angles (η indices 3–5) wrapped, depth as it is
        e = {
            a: wrap_pi(float(eta_d[i] - eta[i])) if i >= 3 else float(eta_d[i] - eta[i])
            for a, i in self.AXES.items()
        }
        self.recorder.add(t_s, e, {a: float(r.tau_eta[i]) for a, i in self.AXES.items()})
        if t_s < TILT_FROM_S:
            return
        tilt = math.acos(max(-1.0, min(1.0, math.cos(float(eta[3])) * math.cos(float(eta[4])))))
        if self.max_tilt_rad is None or tilt > self.max_tilt_rad:
            self.max_tilt_rad = tilt
