"""The paper's experiments (Section V; rac-law.md) as data the SITL and the autopilot both read.

A scenario is: the vehicle's initial state, the reference mission (depth/yaw waypoints with
hold times), and the disturbances the plant applies. Event times count from the moment the
vehicle is armed (the firmware's first armed command), which is also when the mission starts.
The initial state is the depth and heading given here, at rest: roll and pitch are the plant's
own hydrostatic rest (``sitl.plant.initial_eta``), level for a vehicle whose centre of gravity
is under its centre of buoyancy, tilted towards a payload off centre.

The reference (paper, Section V): surface → 0.3 m, hold, → 0.2 m, hold; yaw held at 0° from an
initial offset. The pushes of S1 are 25 % of the vehicle's weight (on Leonard 28 kg · 9.81 m/s² ·
0.25 = 68.7 N) for 2 s, applied three times: at the 0.3 m hold, during the 0.3 → 0.2 m transit
and at the 0.2 m hold. The push times below were placed from the reference's own timing: the
descent ends at ≈ 6 s, the transit runs from ≈ 31 s to ≈ 34.5 s.

Disturbances are stated relative to the plant they act on (:class:`Push`, :class:`BuoyancyStep`)
and resolved against it by :meth:`Scenario.events_for`, so a push or a buoyancy change means the
same thing on any vehicle of a plant family: forces as fractions of the plant's own weight,
torques as fractions of its thruster layout's torque authority about that axis (what the
allocator can deliver, ``autopilot.allocation.axis_authority``), buoyancy changes as fractions
of the weight. On nominal Leonard they are the paper's figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from autopilot.allocation import axis_authority
from autopilot.config import PlantConfig
from sitl.disturbances import Event, ForcePulse, ParameterChange
from sitl.faults import Fault, SensorFault, ThrusterFault
from sitl.linkfaults import LinkEvent

PUSH_FRAC_WEIGHT = 0.25
"""S1-C1: 25 % of the vehicle's weight, along depth (downwards, +z)."""
YAW_PUSH_FRAC_AUTHORITY = 0.623
"""S1-C2: the paper does not give the torque; 62.3 % of the yaw authority (6.0 N·m on Leonard,
whose allocator delivers 9.6 N·m of pure yaw)."""
S2_FLOATABILITY_GAIN_FRAC_WEIGHT = 27.0 / (28.0 * 9.81)
"""S2: floatability raised by 300 % of Leonard's 9 N (to 36 N), i.e. +27 N, 9.8 % of its weight."""


@dataclass(frozen=True)
class Push:
    """A rectangular push, relative to the plant: resolved to a :class:`ForcePulse`.

    ``force_frac_weight`` along the earth (NED) axes, × the plant's weight; ``torque_frac_authority``
    about the earth axes, × the layout's pure roll/pitch/yaw torque authority.
    """

    t_s: float
    duration_s: float
    force_frac_weight: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_frac_authority: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def resolve(self, plant: PlantConfig) -> ForcePulse:
        W = plant.weight_n
        torque = [
            k * axis_authority(plant.thrusters, axis) if k else 0.0
            for k, axis in zip(self.torque_frac_authority, (3, 4, 5), strict=True)
        ]
        return ForcePulse(
            self.t_s,
            self.duration_s,
            force_n=tuple(k * W for k in self.force_frac_weight),  # type: ignore[arg-type]
            torque_nm=tuple(torque),  # type: ignore[arg-type]
        )


@dataclass(frozen=True)
class BuoyancyStep:
    """A step change of the plant, relative to it: resolved to a :class:`ParameterChange`.

    Buoyancy becomes B + ``gain_frac_weight`` · W (the plant's own B and W); ``damping_scale``
    multiplies its damping per DOF.
    """

    t_s: float
    gain_frac_weight: float = 0.0
    damping_scale: tuple[float, ...] | None = None

    def resolve(self, plant: PlantConfig) -> ParameterChange:
        return ParameterChange(
            self.t_s,
            buoyancy_n=plant.buoyancy_n + self.gain_frac_weight * plant.weight_n,
            damping_scale=self.damping_scale,
        )


RelativeEvent = Push | BuoyancyStep | SensorFault | ThrusterFault
"""Faults (sitl.faults) are events too: ``dataclasses.replace(get_scenario("S1-C1"),
disturbances=(*sc.disturbances, ThrusterFault(20.0, 5)))`` flies S1-C1 with thruster 5 dying."""


@dataclass(frozen=True)
class Waypoint:
    depth_m: float
    yaw_deg: float
    hold_s: float


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    initial_yaw_deg: float
    initial_depth_m: float = 0.0
    waypoints: tuple[Waypoint, ...] = ()
    disturbances: tuple[RelativeEvent, ...] = ()
    """relative to the plant; :meth:`events_for` gives the plant's absolute events."""
    duration_s: float = 60.0
    reference_yaw_deg: float | None = 0.0
    """The reference yaw from t = 0 (the paper holds ψ_d constant from the start; the initial
    offset is an error the controller must remove). None: the reference starts at the vehicle."""
    settle_band: dict[str, float] = field(default_factory=lambda: {"z": 0.02, "yaw": 0.035})
    link_faults: tuple[LinkEvent, ...] = ()
    """tether faults (sitl.linkfaults: cut, corruption, delay, dropped samples), timed from
    arming like the disturbances; the emulated firmware applies them (``autopilot-sitl``)."""

    def events_for(self, plant: PlantConfig) -> tuple[Event | Fault, ...]:
        """The disturbances as absolute events on ``plant`` (its weight, buoyancy, thrusters)."""
        return tuple(d.resolve(plant) for d in self.disturbances)

    @property
    def disturbance_times_s(self) -> Sequence[tuple[float, float]]:
        """(start, end) of each disturbance, for marking plots (a step lasts to the end)."""
        return tuple(
            (d.t_s, d.t_s + d.duration_s) if isinstance(d, Push) else (d.t_s, self.duration_s)
            for d in self.disturbances
        )


PAPER_MISSION = (Waypoint(0.3, 0.0, 25.0), Waypoint(0.2, 0.0, 30.0))
"""The run is cut at ``duration_s`` (60 s, as Table III's ISE/RMSE² implies), inside the last hold."""

_S1_TIMES = (15.0, 31.5, 45.0)

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "paper-reference",
            "surface → 0.3 m, hold, → 0.2 m, hold; yaw held at 0° from −20°; no disturbance",
            initial_yaw_deg=-20.0,
            waypoints=PAPER_MISSION,
        ),
        Scenario(
            "S1-C1",
            "paper reference with three 2 s depth pushes of 25 % of the weight (68.7 N down on Leonard)",
            initial_yaw_deg=-20.0,
            waypoints=PAPER_MISSION,
            disturbances=tuple(
                Push(t, 2.0, force_frac_weight=(0.0, 0.0, PUSH_FRAC_WEIGHT)) for t in _S1_TIMES
            ),
        ),
        Scenario(
            "S1-C2",
            "paper reference with three 2 s yaw pushes (62 % of the yaw authority: 6 N·m on Leonard)",
            initial_yaw_deg=-20.0,
            waypoints=PAPER_MISSION,
            disturbances=tuple(
                Push(t, 2.0, torque_frac_authority=(0.0, 0.0, YAW_PUSH_FRAC_AUTHORITY)) for t in _S1_TIMES
            ),
        ),
        Scenario(
            "S2",
            "floatability raised by 9.8 % of the weight (Leonard: 9 N → 36 N, +300 %),"
            " yaw damping by 90 %, yaw from −40°",
            initial_yaw_deg=-40.0,
            waypoints=PAPER_MISSION,
            disturbances=(
                BuoyancyStep(
                    0.0, gain_frac_weight=S2_FLOATABILITY_GAIN_FRAC_WEIGHT, damping_scale=(1, 1, 1, 1, 1, 1.9)
                ),
            ),
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        known = ", ".join(SCENARIOS)
        raise ValueError(f"unknown scenario {name!r}: expected one of {known}") from None
