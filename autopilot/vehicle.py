"""The vehicle's flight logic, sans-IO: samples in, PWM and events out.

It owns the control core (estimation → controller → allocation → PWM), the flight mode, the
trajectory generator and the mission runner, and decides each step what the reference is and
which axes the controller holds (``autopilot.gcs.modes.HELD_AXES``). Every held axis is flown
by the selected controller, RAC by default. Time is the firmware's sample time (vehicle time):
holds, trajectories and motor tests follow the plant, whatever the pace.

Reference per mode:

- MANUAL: none; the pilot's sticks are a body wrench (fraction of the vehicle's authority).
- STABILIZE: roll and pitch level, heading held (the ``r`` stick turns it); heave from the stick.
- DEPTH_HOLD: depth and heading held at entry; the throttle stick climbs or descends.
- POSHOLD: all six axes held at entry (needs a position source).
- AUTO: the mission runner feeds setpoints to the trajectory generator.
- GUIDED: targets from the ground station go to the trajectory generator.
- SURFACE: the trajectory generator takes the vehicle to depth 0 and holds it there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from autopilot.config import AXES, VehicleConfig
from autopilot.core import ControlCore, StepResult
from autopilot.estimation import StateEstimate
from autopilot.gcs.modes import Mode, held_axes
from autopilot.gcs.pilot import PilotDemand, PilotParams, neutral_demand, pilot_demand
from autopilot.guidance import Reference, Setpoint, TrajectoryGenerator
from autopilot.kinematics import wrap_pi
from autopilot.metrics import PerformanceRecorder
from autopilot.mission_runner import (
    CurrentChanged,
    ItemReached,
    MissionFinished,
    MissionItem,
    MissionRunner,
    NewSetpoint,
    RunnerEvent,
)
from autopilot.sensor_health import SensorMonitor
from firmware_bridge.messages import (
    FirmwareStatus,
    ImuSample,
    PositionSample,
    PressureSample,
)

SEVERITY_WARNING = 4
"""MAV_SEVERITY_WARNING, for :meth:`Vehicle.take_notices` (this module stays free of pymavlink)."""
SEVERITY_INFO = 6
ATTITUDE_TARGET_TIMEOUT_S = 5.0
"""An attitude target older than this lets roll and pitch return to level (ArduSub: 5 s)."""
ATTITUDE_TARGET_MAX_TILT_RAD = math.radians(45.0)
"""Largest roll or pitch an attitude target may ask for."""
NAN3 = (math.nan, math.nan, math.nan)

TRAJECTORY_MODES = (Mode.AUTO, Mode.GUIDED, Mode.SURFACE)
HOLD_MODES = (Mode.STABILIZE, Mode.DEPTH_HOLD, Mode.POSHOLD)


@dataclass
class SensorState:
    """The latest of each firmware stream (the IMU closes a sample and triggers the step)."""

    pressure: PressureSample | None = None
    """the sample not yet used by a step (each is used once)."""
    position: PositionSample | None = None
    last_pressure: PressureSample | None = None
    """the latest pressure sample, for telemetry and pre-arm checks."""
    status: FirmwareStatus | None = None


@dataclass(frozen=True)
class MotorTestRun:
    first: int  # 0-based
    count: int
    pwm_us: int
    until_s: float  # vehicle time


class Vehicle:
    """Arming, the mode, the mission, the reference and the control step for one vehicle."""

    def __init__(
        self,
        vehicle: VehicleConfig,
        *,
        controller: str | None = None,
        mission: Sequence[MissionItem] = (),
        reference_yaw_rad: float | None = None,
        record_axes: Sequence[str] = ("z", "yaw"),
        settle_band: dict[str, float] | None = None,
        mode: Mode = Mode.MANUAL,
    ) -> None:
        ap = vehicle.autopilot
        self.config = vehicle
        self.core = ControlCore(vehicle, controller)
        self.sensors = SensorState()
        self.mission: tuple[MissionItem, ...] = tuple(mission)
        self.armed = False
        self.mode = mode
        self.reference_yaw_rad = reference_yaw_rad
        self.trajectory_limits = ap.trajectory
        self.max_depth_m = ap.max_depth_m
        self.pilot_params = PilotParams()
        self.trajectory: TrajectoryGenerator | None = None
        self.runner: MissionRunner | None = None
        self.mission_started_s: float | None = None
        self.mission_finished = False
        self.events: list[RunnerEvent] = []
        self.last: StepResult | None = None
        self.last_estimate: StateEstimate | None = None
        self._record_axes = tuple(record_axes)
        self._record_index = tuple((a, AXES.index(a)) for a in self._record_axes)
        self.recorder = PerformanceRecorder(self._record_axes, settle_band or {"z": 0.02, "yaw": 0.035})
        self._entry_pending = True
        self._start_seq: int | None = None
        self._hold: np.ndarray | None = None
        self._hold_depth_target_m: float | None = None
        """a depth the ground station gave in DEPTH_HOLD, approached at PILOT_SPEED_Z."""
        self._attitude_target: tuple[float, float, float, float] | None = None
        """(φ, θ, ψ, time s) the ground station gave in DEPTH_HOLD (SET_ATTITUDE_TARGET)."""
        self._pilot: PilotDemand = neutral_demand(mode)
        self._motor_test: MotorTestRun | None = None
        self._max_wrench = _max_wrench(self.core)
        self._max_wrench_of = self.core.allocator  # the allocator (thrust limits) it was computed for
        self._speed_m_s: float | None = None
        self._reached: list[int] = []
        self._queued_guided: Setpoint | None = None
        self.sensor_monitor = SensorMonitor(gravity_m_s2=self.core.estimator.gravity_m_s2)
        """frozen, dead or implausible sensors (autopilot.sensor_health), judged each sample."""
        self._level_accel = (0.0, 0.0, -self.core.estimator.gravity_m_s2)
        self.notices: list[tuple[str, int]] = []
        """(text ≤ 50 characters, MAV_SEVERITY) for the ground station's STATUSTEXT."""
        self.lost_axes: tuple[str, ...] = ()
        """axes the thrusters can no longer drive independently (MOT_n_HEALTH), empty: every
        axis the frame drives (``core.passive_axes`` are never driven, so never lost)."""

    # -- firmware input --------------------------------------------------------------------

    def on_firmware_message(self, msg: object) -> StepResult | None:
        """Feed one decoded firmware message; an IMU sample returns the step's result."""
        if isinstance(msg, ImuSample):
            return self.step(msg)
        if isinstance(msg, PressureSample):
            self.sensors.pressure = self.sensors.last_pressure = msg
        elif isinstance(msg, PositionSample):
            self.sensors.position = msg
        elif isinstance(msg, FirmwareStatus):
            self.sensors.status = msg
        return None

    # -- commands (already checked by the command handler / mode table) --------------------

    @property
    def outputs_enabled(self) -> bool:
        """Whether the firmware should apply our commands (armed, or a motor test running)."""
        return self.armed or self._motor_test is not None

    def arm(self) -> None:
        if not self.armed:
            self.armed = True
            self._motor_test = None  # armed, the controller flies: a running motor test ends
            self._entry_pending = True  # start every mode from where the vehicle is
            # ... and every flight from the controller's initial state with today's parameters
            # (RAC: Λ(0) = RAC_*_L0, eq. 14's initial condition; PID: empty integrators), not from
            # the last flight's adaptation. Mode changes while armed keep the state (bumpless).
            self.core.controller.reset()

    def disarm(self) -> None:
        self.armed = False
        self._hold_depth_target_m = None
        self._attitude_target = None
        self._motor_test = None
        self.core.set_held_axes((False,) * 6, False)

    def set_mode(self, mode: Mode) -> None:
        if mode != self.mode or mode == Mode.AUTO:
            self.mode = mode
            self._entry_pending = True
            self._pilot = neutral_demand(mode)
            self._queued_guided = None  # a target queued for a GUIDED entry that never happened
            self._hold_depth_target_m = None  # a DEPTH_HOLD target belongs to that mode's visit
            self._attitude_target = None

    def start_mission(self, first: int = 0) -> None:
        """AUTO from item ``first`` at the next step (needs a mission)."""
        self._start_seq = first
        self.set_mode(Mode.AUTO)

    def set_mission(self, items: Sequence[MissionItem]) -> None:
        """A newly accepted mission; one being flown restarts from its first item."""
        self.mission = tuple(items)
        if self.mode == Mode.AUTO and self.runner is not None:
            self.start_mission(0)
        elif not self.mission:
            self.runner = None

    def set_current(self, seq: int) -> list[RunnerEvent]:
        if self.runner is not None and self.mode == Mode.AUTO and self.last is not None:
            events = self.runner.set_current(seq, self.last.time_s)
            self._handle(events, self.last.time_s)
            return events
        self._start_seq = seq
        return [CurrentChanged(seq)]

    def guided_target(self, sp: Setpoint) -> bool:
        """A GUIDED target (position/depth/yaw); False when not in GUIDED or not armed.

        Right after the switch to GUIDED the trajectory starts at the next step; a target
        given before that waits for it.
        """
        if self.mode != Mode.GUIDED or not self.armed:
            return False
        if self.trajectory is None or self.last is None or self._entry_pending:
            self._queued_guided = sp
            return True
        try:
            self.trajectory.set_target(self._speed_limited(sp), self.last.time_s)
        except ValueError:
            return False
        return True

    def depth_hold_target(self, depth_m: float) -> str | None:
        """A new depth to hold in DEPTH_HOLD (ArduSub: SET_POSITION_TARGET_GLOBAL_INT's altitude
        in ALT_HOLD), reached at PILOT_SPEED_Z like a held throttle stick. None when taken, else
        why not (≤ 50 characters, for a STATUSTEXT): not in DEPTH_HOLD, not armed, or outside
        0 … max depth."""
        if self.mode != Mode.DEPTH_HOLD:
            return "Depth target: only in DEPTH_HOLD"
        if not self.armed:
            return "Depth target: arm first"
        if not (math.isfinite(depth_m) and 0.0 <= depth_m <= self.max_depth_m):
            return f"Depth target {depth_m:.1f} m outside 0..{self.max_depth_m:g}"
        self._hold_depth_target_m = float(depth_m)
        return None

    def attitude_hold_target(self, phi: float, theta: float, psi: float) -> str | None:
        """Roll, pitch and heading to hold in DEPTH_HOLD (ArduSub: SET_ATTITUDE_TARGET in
        ALT_HOLD), turned to at the trajectory's yaw rate. It wins over the yaw stick while it
        is fresh; :data:`ATTITUDE_TARGET_TIMEOUT_S` after the last one, roll and pitch return
        to level and the heading stays. None when taken, else why not: not in DEPTH_HOLD, not
        armed, an angle not finite or a tilt beyond :data:`ATTITUDE_TARGET_MAX_TILT_RAD`."""
        if self.mode != Mode.DEPTH_HOLD:
            return "SET_ATTITUDE_TARGET: only in DEPTH_HOLD"
        if not self.armed or self.last is None:
            return "Attitude target: arm first"
        if not all(math.isfinite(a) for a in (phi, theta, psi)):
            return "Attitude target: quaternion not a rotation"
        if max(abs(phi), abs(theta)) > ATTITUDE_TARGET_MAX_TILT_RAD:
            return "Attitude target: roll or pitch beyond 45 deg"
        self._attitude_target = (float(phi), float(theta), wrap_pi(float(psi)), self.last.time_s)
        return None

    def set_speed(self, speed_m_s: float | None) -> None:
        self._speed_m_s = speed_m_s

    def set_pilot_input(self, x: float, y: float, z: float, r: float, *, full_gain: bool = False) -> None:
        """Sticks in MANUAL_CONTROL units; ``full_gain``: not scaled by the pilot gain (an RC
        channel override, which ArduSub applies as it comes)."""
        params = replace(self.pilot_params, gain=1.0) if full_gain else self.pilot_params
        self._pilot = pilot_demand(x, y, z, r, self.mode, params)

    @property
    def pilot(self) -> PilotDemand:
        """The pilot demand flown at the next step."""
        return self._pilot

    def clear_pilot_input(self) -> None:
        self._pilot = neutral_demand(self.mode)

    def motor_test(self, first: int, count: int, pwm_us: float, duration_s: float) -> None:
        now = self.last.time_s if self.last is not None else 0.0
        self._motor_test = MotorTestRun(first, count, round(pwm_us), now + duration_s)

    def stop_motor_test(self) -> None:
        """End a running motor test now: every output neutral, the firmware told to stop applying."""
        self._motor_test = None

    def set_thruster_health(self, health: Sequence[float]) -> tuple[str, ...]:
        """Rebuild the allocation over the thrusters weighted by ``health`` (0 dead … 1 healthy)
        and say, when it changed, which thrusters are degraded and which axes are lost; the
        controller keeps flying the axes that are left. Returns the lost axes."""
        before = self.core.health.copy()
        lost = self.core.set_thruster_health(health)
        h = self.core.health
        if not np.array_equal(before, h):
            degraded = [(i + 1, float(x)) for i, x in enumerate(h.tolist()) if x < 1.0]
            dead = ",".join(str(n) for n, x in degraded if x == 0.0)
            weak = ",".join(f"{n}@{round(100 * x)}%" for n, x in degraded if x > 0.0)
            parts = (f"thr {dead} dead" if dead else "", f"thr {weak}" if weak else "")
            what = "; ".join(p for p in parts if p)
            if lost:
                self._notice(f"Lost axes: {' '.join(lost)} ({what})", SEVERITY_WARNING)
            elif degraded:
                self._notice(f"No axis lost ({what})", SEVERITY_WARNING)
            else:
                self._notice(f"Thrusters healthy: {self.frame_text()}", SEVERITY_INFO)
        self.lost_axes = lost
        return lost

    def frame_text(self) -> str:
        """What the healthy frame drives: "all 6 axes", or the axes of a reduced frame."""
        driven = [a for a, d in zip(AXES, self.core.frame_axes, strict=True) if d]
        return "all 6 axes" if len(driven) == 6 else f"axes {' '.join(driven)}"

    def _notice(self, text: str, severity: int) -> None:
        self.notices.append((text[:50], severity))

    def take_notices(self) -> list[tuple[str, int]]:
        out, self.notices = self.notices, []
        return out

    def calibrate_pressure(self) -> None:
        self.core.estimator.calibrate_surface()

    # -- the step ----------------------------------------------------------------------------

    def step(self, imu: ImuSample) -> StepResult:
        s = self.sensors
        # each pressure or position sample is used once: a stream that stops must look stale
        pressure, s.pressure = s.pressure, None
        position, s.position = s.position, None
        for n in self.sensor_monitor.update(imu, pressure):
            self._notice(n.text(), SEVERITY_WARNING if n.fault else SEVERITY_INFO)
        faults = self.sensor_monitor.faults
        if faults:
            # a faulty vector is left out of the estimator (it skips non-finite ones); a faulty
            # accelerometer is replaced by "level, unaccelerated" (a passively stable ROV's roll and
            # pitch stay near 0, and the depth filter then predicts no acceleration)
            imu = ImuSample(
                imu.time_boot_ms,
                self._level_accel if "accel" in faults else imu.accel_m_s2,
                NAN3 if "gyro" in faults else imu.gyro_rad_s,
                NAN3 if "mag" in faults else imu.mag_gauss,
            )
            if "pressure" in faults:
                pressure = None
        est, dt_s = self.core.estimate(imu, pressure, position)
        if "gyro" in faults or "pressure" in faults:
            # no rates, no attitude; a frozen depth is no depth: the neutral paths below
            est = replace(
                est,
                attitude_valid=est.attitude_valid and "gyro" not in faults,
                depth_valid=est.depth_valid and "pressure" not in faults,
            )
        self.last_estimate = est
        if self._motor_test is not None:
            self.last = self._motor_test_step(est, dt_s)
            return self.last
        if not self.armed or not est.attitude_valid:
            self.last = self.core.neutral(est, dt_s)
            return self.last
        if self.mode in TRAJECTORY_MODES or self.mode in (Mode.DEPTH_HOLD, Mode.POSHOLD):
            if not est.depth_valid:
                # no depth, no depth control: neutral rather than flying on a stale estimate
                # (and the mode starts only once depth is known, from the true depth)
                self.last = self.core.neutral(est, dt_s)
                return self.last
        if self._entry_pending:
            self._enter_mode(est)
        ref = self._reference(est, dt_s)
        result = self.core.control(est, dt_s, ref, self._pilot_wrench())
        flying_mission = self.mode == Mode.AUTO and self.runner is not None and not self.mission_finished
        if flying_mission and ref is not None:
            e, tau = result.e.tolist(), result.tau_eta.tolist()
            self.recorder.add(
                est.time_s - (self.mission_started_s or 0.0),
                {a: e[i] for a, i in self._record_index},
                {a: tau[i] for a, i in self._record_index},
            )
        self.last = result
        return result

    def _motor_test_step(self, est: StateEstimate, dt_s: float) -> StepResult:
        test = self._motor_test
        assert test is not None
        result = self.core.neutral(est, dt_s)
        if est.time_s >= test.until_s:
            self._motor_test = None
            return result
        pwm = list(result.pwm_us)
        lo, hi = self.core.pwm_min_us, self.core.pwm_max_us
        for i in range(test.first, min(test.first + test.count, len(pwm))):
            pwm[i] = round(min(max(test.pwm_us, lo), hi))
        return replace(result, pwm_us=tuple(pwm))

    def _enter_mode(self, est: StateEstimate) -> None:
        """Start the mode from the vehicle's present state (continuous reference)."""
        self._entry_pending = False
        t_s = est.time_s
        start = np.array(est.eta, dtype=float)
        start[3] = start[4] = 0.0
        start[2] = min(max(0.0, float(start[2])), self.max_depth_m)
        self.core.set_held_axes(held_axes(self.mode, est.position_valid), est.position_valid)
        self.trajectory = None
        self._hold = None
        if self.mode in HOLD_MODES:
            self._hold = start
        elif self.mode in TRAJECTORY_MODES:
            first_mission = self.mode == Mode.AUTO and self.mission_started_s is None
            if first_mission and self.reference_yaw_rad is not None:
                start[5] = self.reference_yaw_rad  # a scenario's reference heading from t = 0
            self.trajectory = TrajectoryGenerator(self.trajectory_limits, start, t_s)
            if self.mode == Mode.SURFACE:
                self.trajectory.set_target(Setpoint(depth_m=0.0), t_s)
            elif self.mode == Mode.GUIDED and self._queued_guided is not None:
                self.trajectory.set_target(self._speed_limited(self._queued_guided), t_s)
                self._queued_guided = None
            elif self.mode == Mode.AUTO:
                self._begin_mission(t_s, est.eta)

    def _begin_mission(self, t_s: float, eta: np.ndarray) -> None:
        ap = self.config.autopilot
        self.runner = MissionRunner(
            self.mission,
            default_speed_m_s=self._speed_m_s or self.trajectory_limits.max_speed_m_s,
            origin=ap.origin_lat_lon_deg,
            position_source=ap.position_source,
        )
        self.mission_finished = False
        if self.mission_started_s is None:
            self.mission_started_s = t_s
        events = self.runner.start(t_s, eta)
        first = self._start_seq or 0
        self._start_seq = None
        if first:
            events += self.runner.set_current(first, t_s)
        self._handle(events, t_s)

    def _reference(self, est: StateEstimate, dt_s: float) -> Reference | None:
        t_s = est.time_s
        if self.trajectory is not None:
            if self.mode == Mode.AUTO and self.runner is not None and not self.mission_finished:
                self._handle(self.runner.update(t_s, est.eta, self.trajectory.arrived(t_s)), t_s)
            return self.trajectory.sample(t_s)
        if self._hold is not None:
            return self._hold_reference(est, dt_s)
        return None

    def _hold_reference(self, est: StateEstimate, dt_s: float) -> Reference:
        """Hold modes: the sticks move the held heading and depth at the demanded rates."""
        hold = self._hold
        assert hold is not None
        p = self._pilot
        rate = np.zeros(6)
        if self.mode == Mode.STABILIZE:
            hold[2] = est.eta[2]  # depth is the pilot's in STABILIZE (not held)
        elif not p.hold_depth and p.climb_rate_m_s != 0.0:
            self._hold_depth_target_m = None  # the stick moves the depth from where it is
            rate[2] = -p.climb_rate_m_s  # climb is up, z is down
            hold[2] = min(max(hold[2] + rate[2] * dt_s, 0.0), self.max_depth_m)
        elif self._hold_depth_target_m is not None:
            rate[2] = _approach(hold, 2, self._hold_depth_target_m, self.pilot_params.speed_z_m_s, dt_s)
            if rate[2] == 0.0:
                self._hold_depth_target_m = None
        target = self._attitude_target
        fresh = target is not None and est.time_s - target[3] < ATTITUDE_TARGET_TIMEOUT_S
        turn_rate = self.trajectory_limits.max_yaw_rate_rad_s
        if target is not None:
            for i, goal in ((3, target[0] if fresh else 0.0), (4, target[1] if fresh else 0.0)):
                rate[i] = _approach(hold, i, goal, turn_rate, dt_s)
            if fresh:
                rate[5] = _approach(hold, 5, target[2], turn_rate, dt_s, wrap=True)
            elif rate[3] == rate[4] == 0.0:
                self._attitude_target = None  # level again: the sticks have the heading back
        if not fresh and p.yaw_rate_rad_s != 0.0:
            rate[5] = p.yaw_rate_rad_s
            hold[5] = wrap_pi(hold[5] + rate[5] * dt_s)
        return Reference(hold.copy(), rate, np.zeros(6))

    def _pilot_wrench(self) -> np.ndarray | None:
        w = self._pilot.wrench
        if not any(w):
            return None
        if self._max_wrench_of is not self.core.allocator:
            # new thrust limits (MOT_PWM_MIN/MAX): full stick stays the authority there is
            self._max_wrench = _max_wrench(self.core)
            self._max_wrench_of = self.core.allocator
        held = self.core.held_axes
        # the pilot drives only the axes the controller does not hold (x, y override POSHOLD)
        mask = [not held[i] or (i < 2 and self.mode == Mode.POSHOLD) for i in range(6)]
        return np.array([w[i] * self._max_wrench[i] if mask[i] else 0.0 for i in range(6)])

    def _speed_limited(self, sp: Setpoint) -> Setpoint:
        if self._speed_m_s is not None and sp.max_speed_m_s is None:
            return replace(sp, max_speed_m_s=self._speed_m_s)
        return sp

    def _handle(self, events: list[RunnerEvent], t_s: float) -> None:
        for ev in events:
            self.events.append(ev)
            if isinstance(ev, NewSetpoint) and self.trajectory is not None:
                self.trajectory.set_target(self._speed_limited(ev.setpoint), t_s)
            elif isinstance(ev, MissionFinished):
                self.mission_finished = True
                if ev.surface and self.trajectory is not None:
                    self.trajectory.set_target(Setpoint(depth_m=0.0), t_s)

    def take_events(self) -> list[RunnerEvent]:
        out, self.events = self.events, []
        self._reached.extend(ev.seq for ev in out if isinstance(ev, ItemReached))
        return out

    # -- reporting ---------------------------------------------------------------------------

    @property
    def mission_time_s(self) -> float:
        if self.mission_started_s is None or self.last is None:
            return 0.0
        return self.last.time_s - self.mission_started_s

    def reached(self) -> list[int]:
        """Every mission item reached so far, in order."""
        return [*self._reached, *(ev.seq for ev in self.events if isinstance(ev, ItemReached))]

    def current_seq(self) -> int:
        return self.runner.current_seq if self.runner is not None else 0


def _max_wrench(core: ControlCore) -> list[float]:
    """The largest wrench the thrusters give on each body axis alone (for pilot scaling)."""
    out = []
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1.0
        f = core.allocator.T_pinv @ e
        lim = []
        for fi, lo, hi in zip(f, core.allocator.f_min_n, core.allocator.f_max_n, strict=True):
            if fi > 1e-12:
                lim.append(hi / fi)
            elif fi < -1e-12:
                lim.append(lo / fi)
        out.append(min(lim) if lim else 0.0)
    return out


def _approach(
    hold: np.ndarray, i: int, goal: float, speed: float, dt_s: float, *, wrap: bool = False
) -> float:
    """Move ``hold[i]`` towards ``goal`` by at most ``speed``·dt (the short way round for an
    angle with ``wrap``); the reference rate of that move (0 once there)."""
    gap = wrap_pi(goal - hold[i]) if wrap else goal - hold[i]
    step = max(speed, 0.0) * dt_s
    if abs(gap) <= step or step == 0.0:
        hold[i] = goal
        return 0.0
    hold[i] = wrap_pi(hold[i] + math.copysign(step, gap)) if wrap else hold[i] + math.copysign(step, gap)
    return math.copysign(speed, gap)


def waypoints_to_items(waypoints: Sequence[tuple[float, float, float]]) -> list[MissionItem]:
    """(depth m, yaw deg, hold s) → NAV_WAYPOINT items in the local NED frame (z = depth)."""
    from pymavlink.dialects.v20 import common as mav

    return [
        MissionItem(
            seq=i,
            frame=mav.MAV_FRAME_LOCAL_NED,
            command=mav.MAV_CMD_NAV_WAYPOINT,
            param1=float(hold),
            param4=float(yaw) if math.isfinite(yaw) else math.nan,
            z=float(depth),
        )
        for i, (depth, yaw, hold) in enumerate(waypoints)
    ]
