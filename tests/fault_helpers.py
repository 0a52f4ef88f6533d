"""A scenario flown in lockstep with a ground station attached, for the fault tests.

``autopilot.flight.fly_scenario`` itself, with the service's ``GroundStation`` attached and fed
real MAVLink 2 frames: ``actions`` are PARAM_SETs sent at given mission times, and every STATUSTEXT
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
from autopilot.core import StepResult
from autopilot.flight import Lockstep, fly_scenario
from autopilot.gcs.base import Send
from autopilot.kinematics import wrap_pi
from autopilot.vehicle import Vehicle
from sitl.scenarios import Scenario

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
    up = mav.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])  # the ground station's encoder
    down = mav.MAVLink(None, srcSystem=1, srcComponent=1)  # the vehicle's encoder
    reader = mav.MAVLink(None)
    reader.robust_parsing = True
    out = FaultFlight()
    pending = sorted(param_sets)
    neutral_us = round(config.thrusters.pwm.neutral_us)
    flown: list[Lockstep] = []

    def mission_time(v: Vehicle) -> float:
        return v.mission_time_s if v.mission_started_s is not None else -1.0

    def say(flight: Lockstep, sends: list[Send], now: float) -> None:
        for s in sends:
            for m in reader.parse_buffer(s.msg.pack(down)) or []:
                if m.get_type() == "STATUSTEXT":
                    out.texts.append((mission_time(flight.vehicle), m.text))

    def step(flight: Lockstep, result: StepResult, now: float) -> None:
        if not flown:
            flown.append(flight)
        t = mission_time(flight.vehicle)
        while pending and t >= pending[0][0] - 1e-9:
            _, name, value = pending.pop(0)
            frame = mav.MAVLink_param_set_message(1, 1, name.encode(), value, mav.MAV_PARAM_TYPE_REAL32)
            for m in reader.parse_buffer(frame.pack(up)) or []:
                assert flight.ground is not None
                say(flight, flight.ground.handle(m, GCS, now), now)
        if flight.vehicle.mission_started_s is None:
            return
        eta = flight.sim.truth.eta
        ref = result.reference
        out.t_s.append(t)
        out.z_err_true_m.append(math.nan if ref is None else float(ref.eta_d[2] - eta[2]))
        out.yaw_err_true_rad.append(math.nan if ref is None else wrap_pi(float(ref.eta_d[5] - eta[5])))
        out.pitch_true_rad.append(float(eta[4]))
        out.pwm_us.append(tuple(result.pwm_us))
        out.neutral.append(all(p == neutral_us for p in result.pwm_us))

    r = fly_scenario(config, sc, seed=seed, ground=say, on_step=(step,))
    out.axes = r.axes
    out.lost_axes = flown[0].vehicle.lost_axes
    assert np.all(np.isfinite(np.array(out.pwm_us, dtype=float)))
    return out
