"""The simulated vehicle the emulated firmware drives: plant + sensors + timed events.

Pure logic: time only moves when :meth:`Simulator.advance` is called, so the firmware can run
it in real time or in lockstep. Same seed and same PWM sequence → bit-identical readings.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from autopilot.config import PlantConfig
from sitl.disturbances import Event, ForcePulse, ParameterChange, validate_events
from sitl.faults import Fault, FaultInjector, is_fault
from sitl.plant import Plant, PlantState
from sitl.sensors import SensorModel, SensorReading

_SAME_TIME_S = 1e-9
"""Boundaries this close to the current time are applied now (float sums of sample periods)."""


@dataclass(frozen=True)
class _Boundary:
    t_s: float  # since start_events()
    order: int  # stable tie-break: list order of the events
    event_index: int
    starts: bool  # pulse start (or a parameter change) vs pulse end


class Simulator:
    """Plant, sensors and disturbance events, advanced by the caller."""

    def __init__(
        self,
        cfg: PlantConfig,
        *,
        seed: int,
        eta0: Sequence[float] | None = None,
        events: Sequence[Event | Fault] = (),
    ) -> None:
        self.cfg = cfg
        self.plant = Plant(cfg, eta0=eta0)
        self.sensors = SensorModel(
            cfg.sensors,
            water_density_kg_m3=cfg.water_density_kg_m3,
            gravity_m_s2=cfg.gravity_m_s2,
            rng=np.random.default_rng(seed),
        )
        self.faults = FaultInjector(
            [e for e in events if is_fault(e)],  # type: ignore[misc]
            self.plant.efficiency,
        )
        """sensor and thruster faults (sitl.faults), on the same clock as the events."""
        self.events: tuple[Event, ...] = validate_events([e for e in events if not is_fault(e)])
        self.time_s: float = 0.0
        self.events_start_s: float | None = None
        boundaries: list[_Boundary] = []
        for i, ev in enumerate(self.events):
            boundaries.append(_Boundary(ev.t_s, len(boundaries), i, True))
            if isinstance(ev, ForcePulse):
                boundaries.append(_Boundary(ev.end_s, len(boundaries), i, False))
        self._boundaries = sorted(boundaries, key=lambda b: (b.t_s, b.order))
        self._next = 0
        self._active_pulses: set[int] = set()

    @property
    def thruster_count(self) -> int:
        return self.plant.n_thrusters

    @property
    def truth(self) -> PlantState:
        """The plant's true state (a copy)."""
        s = self.plant.state
        return PlantState(eta=s.eta.copy(), nu=s.nu.copy(), thrust_n=s.thrust_n.copy())

    def start_events(self) -> None:
        """Start the event clock now (event ``t_s`` count from here); later calls do nothing."""
        if self.events_start_s is None:
            self.events_start_s = self.time_s
            self._apply_due()

    def _next_boundary_s(self) -> float:
        """Plant time of the next pending event boundary (∞ if none or not started)."""
        if self.events_start_s is None or self._next >= len(self._boundaries):
            return math.inf
        return self.events_start_s + self._boundaries[self._next].t_s

    def _apply_due(self) -> None:
        """Apply every boundary at or before now, then set the sum of the active pulses."""
        changed = False
        while self._next_boundary_s() <= self.time_s + _SAME_TIME_S:
            b = self._boundaries[self._next]
            self._next += 1
            ev = self.events[b.event_index]
            if isinstance(ev, ParameterChange):
                if ev.buoyancy_n is not None:
                    self.plant.set_buoyancy(ev.buoyancy_n)
                if ev.damping_scale is not None:
                    self.plant.scale_damping(ev.damping_scale)
            elif b.starts:
                self._active_pulses.add(b.event_index)
                changed = True
            else:
                self._active_pulses.discard(b.event_index)
                changed = True
        if changed:
            force = np.zeros(3)
            torque = np.zeros(3)
            for i in sorted(self._active_pulses):  # fixed order: the same sum every run
                pulse = self.events[i]
                assert isinstance(pulse, ForcePulse)
                force += pulse.force_n
                torque += pulse.torque_nm
            self.plant.set_wrench(force, torque)

    def advance(self, pwm_us: np.ndarray | Sequence[float] | None, duration_s: float) -> None:
        """Hold ``pwm_us`` for ``duration_s`` of plant time, splitting the integration at the
        exact start and end of every event inside the interval."""
        D = float(duration_s)
        if not (math.isfinite(D) and D >= 0.0):
            raise ValueError(f"duration_s: expected a finite number >= 0, got {duration_s!r}")
        t_end = self.time_s + D
        if self.faults.faults:
            self.plant.efficiency = self.faults.efficiency(self._since_start_s())
        while True:
            self._apply_due()
            seg_end = min(t_end, self._next_boundary_s())
            if seg_end > self.time_s:
                self.plant.step(pwm_us, seg_end - self.time_s)
                self.time_s = seg_end
            if seg_end >= t_end:
                break
        self.time_s = t_end

    def _since_start_s(self) -> float | None:
        return None if self.events_start_s is None else self.time_s - self.events_start_s

    def read_sensors(self) -> SensorReading:
        """Every sensor, sampled now (through the faults active now)."""
        r = self.sensors.read(self.time_s, self.plant.state, self.plant.nu_dot)
        return self.faults.corrupt(r, self._since_start_s()) if self.faults.faults else r
