"""Roll and pitch held against a payload that moves the centre of gravity (docs/control.md, "Roll
and pitch: one attitude stiffness for every law").

The BlueROV2 Heavy rights itself passively with only W × 1 cm per radian; with its CG 3 cm off
in x and y (the plant family's limit) the hand-set attitude gains let it sit at 17–67° and
S1-C2's yaw pushes roll it over under SMC, NPDGB and PID. Every law now holds roll and pitch
with ArduSub's default attitude stiffness scaled to the axis authority. Flown in lockstep
(`autopilot.flight.fly_scenario`) on the plant truth with the shifted CG; the autopilot's model
keeps the nominal one, as on a vehicle it was not told about.
"""

from __future__ import annotations

import math

import pytest

from autopilot.config import load_vehicle
from autopilot.flight import fly_scenario
from sitl.family import perturb

# Largest |roll| or |pitch| (degrees, true attitude) after the first 10 s of S1-C2, CG shifted
# +3 cm in x and y, SITL seed 1; the plant starts at rest, rolled 71.7° and pitched −43.5°
# (sitl.plant.initial_eta; until 2026-12-21 it started level and npdgb measured 20.1°).
# Measured 2026-12-21 with the gains of the vehicle file (below);
# with the hand-set attitude gains before, 55.9 (rac), 32.7 (raci), 179.0 (smc), 176.3 (npdgb),
# 178.6 (pid) and 1.0 (ardusub, whose gains did not change).
MEASURED_DEG = {"rac": 8.3, "raci": 1.1, "smc": 18.9, "npdgb": 20.4, "pid": 1.2, "ardusub": 1.0}
"""The laws with an integral (raci, pid, ardusub) hold level; rac's Λ rises until the tilt is a
few degrees; smc and npdgb are fixed proportional laws and keep a steady tilt."""
MARGIN = 1.15


@pytest.mark.parametrize("controller", sorted(MEASURED_DEG))
def test_a_shifted_centre_of_gravity_does_not_tip_the_bluerov2_heavy_over(controller: str) -> None:
    config = load_vehicle("bluerov2_heavy")
    plant = perturb(config.plant, {"cg_x_m": 0.03, "cg_y_m": 0.03})
    tilt_rad: list[float] = []

    def record(flight, r, _now) -> None:  # type: ignore[no-untyped-def]
        if r.time_s > 10.0:
            eta = flight.sim.truth.eta
            tilt_rad.append(max(abs(float(eta[3])), abs(float(eta[4]))))

    result = fly_scenario(config, "S1-C2", controller=controller, plant=plant, seed=1, on_step=[record])
    assert result.completed
    worst_deg = math.degrees(max(tilt_rad))
    assert worst_deg <= MARGIN * MEASURED_DEG[controller] + 0.2, (
        f"{controller}: tilted {worst_deg:.1f}° (measured {MEASURED_DEG[controller]}°)"
    )
