"""A scenario flown in lockstep with a ground station attached, for the fault tests.

The same pieces as ``autopilot.flight.fly_scenario`` (the emulated firmware's sans-IO core, the
firmware-link codec both ways, the vehicle), plus the service's ``GroundStation`` fed real
MAVLink 2 frames: ``actions`` are PARAM_SETs sent at given mission times, and every STATUSTEXT
the vehicle says is decoded from its frame with its mission time. Also records the true depth
error (the plant's η against the reference) and every PWM sent, so a test can check that no
output ever left the range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mav

from autopilot.config import VehicleConfig
from autopilot.flight import SPARE_S, TOPSIDE_HEARTBEAT_S, scenario_mission
from autopilot.gcs.params import ParamStore, build_param_table
from autopilot.groundstation import GroundStation
from autopilot.kinematics import wrap_pi
from autopilot.vehicle import Vehicle
from firmware_bridge.link import TopsideLink
from firmware_bridge.messages import ThrusterCommand, TopsideHeartbeat
from sitl.firmware import FirmwareEmulator
from sitl.scenarios import Scenario
from sitl.simulator import Simulator

GCS = (255, 190)


@dataclass
class FaultFlight:
    t_s: list[float] = field(default_factory=list)
    """mission time of each control step."""
    z_err_true_m: list[float] = field(default_factory=list)
    yaw_err_true_rad: list[float] = field(default_factory=list)
    pitch_true_rad: list[float] = field(default_factory=list)
    pwm_us: list[tuple[int, ...]] = field(default_factory=list)
    neutral: list[bool] = field(default_factory=list)
    """every output neutral at that step."""
    texts: list[tuple[float, str]] = field(default_factory=list)
    axes: dict[str, dict[str, float | None]] = field(default_factory=dict)
    lost_axes: tuple[str, ...] = ()

    def rmse(self, values: list[float], t0: float = 0.0, t1: float = math.inf) -> float:
        e = [v for t, v in zip(self.t_s, values, strict=True) if t0 <= t < t1]
        return math.sqrt(sum(x * x for x in e) / len(e))

    def first(self, pred: str, after_s: float = 0.0) -> float | None:
        """Mission time of the first STATUSTEXT containing ``pred`` at or after ``after_s``."""
        return next((t for t, s in self.texts if pred in s and t >= after_s), None)

    def first_neutral(self, after_s: float) -> float | None:
        return next((t for t, n in zip(self.t_s, self.neutral, strict=True) if n and t >= after_s), None)


def fly_with_gcs(
    config: VehicleConfig,
    sc: Scenario,
    *,
    seed: int = 1,
    param_sets: tuple[tuple[float, str, float], ...] = (),
) -> FaultFlight:
    """Fly ``sc`` (its faults included) with ``(mission time, name, value)`` PARAM_SETs."""
    truth = config.plant
    eta0 = [0.0, 0.0, sc.initial_depth_m, 0.0, 0.0, math.radians(sc.initial_yaw_deg)]
    sim = Simulator(truth, seed=seed, eta0=eta0, events=sc.events_for(truth))
    ref_yaw = None if sc.reference_yaw_deg is None else math.radians(sc.reference_yaw_deg)
    vehicle = Vehicle(
        config, mission=scenario_mission(sc), reference_yaw_rad=ref_yaw, settle_band=sc.settle_band
    )
    store = ParamStore(build_param_table(config.autopilot, config.thrusters), None)
    gs = GroundStation(vehicle, store, mission_path=None)
    up = mav.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])  # the ground station's encoder
    down = mav.MAVLink(None, srcSystem=1, srcComponent=1)  # the vehicle's encoder
    reader = mav.MAVLink(None)
    reader.robust_parsing = True
    ap = config.autopilot
    emu = FirmwareEmulator(sim, rate_hz=truth.sensors.rate_hz, pwm=truth.thrusters.pwm, watchdog_s=5.0,
                           system_id=ap.system_id)  # fmt: skip
    top = TopsideLink(system_id=ap.system_id, pwm=config.thrusters.pwm)
    out = FaultFlight()
    pending = sorted(param_sets)
    sent_armed = False
    emu.receive(top.encode_heartbeat(TopsideHeartbeat(armed=False)), sim.time_s)
    next_heartbeat_s = sim.time_s + TOPSIDE_HEARTBEAT_S
    neutral_us = round(config.thrusters.pwm.neutral_us)

    def say(sends: list, t_s: float) -> None:
        for s in sends:
            for m in reader.parse_buffer(s.msg.pack(down)) or []:
                if m.get_type() == "STATUSTEXT":
                    out.texts.append((t_s, m.text))

    done = False
    for _ in range(round((sc.duration_s + SPARE_S) * truth.sensors.rate_hz)):
        now = sim.time_s
        for msg in top.receive(emu.sample(), now):
            gs.note_firmware(msg, now)
            result = vehicle.on_firmware_message(msg)
            if result is None:
                continue
            if not vehicle.armed and vehicle.core.estimator.calibrated:
                vehicle.arm()
                vehicle.start_mission()
            t = vehicle.mission_time_s if vehicle.mission_started_s is not None else -1.0
            while pending and t >= pending[0][0] - 1e-9:
                _, name, value = pending.pop(0)
                frame = mav.MAVLink_param_set_message(1, 1, name.encode(), value, mav.MAV_PARAM_TYPE_REAL32)
                for m in reader.parse_buffer(frame.pack(up)) or []:
                    say(gs.handle(m, GCS, now), t)
            say(gs.after_step(result), t)
            data = b""
            if vehicle.outputs_enabled != sent_armed:
                sent_armed = vehicle.outputs_enabled
                data += top.encode_heartbeat(TopsideHeartbeat(armed=sent_armed))
            data += top.encode_command(ThrusterCommand(round(result.time_s * 1000.0), result.pwm_us))
            emu.receive(data, now)
            if vehicle.mission_started_s is not None and result.reference is not None:
                eta = sim.truth.eta
                eta_d = result.reference.eta_d
                out.t_s.append(t)
                out.z_err_true_m.append(float(eta_d[2] - eta[2]))
                out.yaw_err_true_rad.append(wrap_pi(float(eta_d[5] - eta[5])))
                out.pitch_true_rad.append(float(eta[4]))
                out.pwm_us.append(tuple(result.pwm_us))
                out.neutral.append(all(p == neutral_us for p in result.pwm_us))
            elif vehicle.mission_started_s is not None:
                out.t_s.append(t)
                out.z_err_true_m.append(math.nan)
                out.yaw_err_true_rad.append(math.nan)
                out.pitch_true_rad.append(float(sim.truth.eta[4]))
                out.pwm_us.append(tuple(result.pwm_us))
                out.neutral.append(all(p == neutral_us for p in result.pwm_us))
            if vehicle.mission_started_s is not None and vehicle.mission_time_s >= sc.duration_s - 1e-9:
                done = True
        if done:
            break
        if now >= next_heartbeat_s:
            emu.receive(top.encode_heartbeat(TopsideHeartbeat(armed=sent_armed)), now)
            next_heartbeat_s += TOPSIDE_HEARTBEAT_S
        emu.update_outputs(now, lockstep=True)
        emu.step()
    out.axes = vehicle.recorder.result()
    out.lost_axes = vehicle.lost_axes
    assert np.all(np.isfinite(np.array(out.pwm_us, dtype=float)))
    return out
