"""Gain tuning by grid search on the SITL, the same for every controller (docs/tuning.md).

Each candidate flies the paper's scenarios with the plant, sensors, MAVLink codec and control
step of the real service, in one process and in lockstep (no pty, so a grid runs in minutes;
the numbers equal `autopilot scenario`'s for the same seed). The score of an axis is the sum of
its RMSE over the scenarios that exercise it. Among the candidates whose control energy
(∫|τ| dt summed over the scenarios) is within ``--energy-slack`` (20 %) of the least any
candidate used, the lowest score wins: higher gains keep shaving RMSE on a simulated plant
by chattering the thrusters, and that is not a fair win for any controller.

    python bench/tune_gains.py --controller rac --axis z
    python bench/tune_gains.py --controller npdgb --axis yaw --seed 2
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
from collections.abc import Mapping, Sequence

from autopilot.config import VehicleConfig, load_vehicle
from autopilot.flight import fly_scenario

SCENARIOS = {"z": ("paper-reference", "S1-C1", "S2"), "yaw": ("paper-reference", "S1-C2", "S2")}

GRIDS: dict[tuple[str, str], dict[str, Sequence[float]]] = {
    ("rac", "z"): {
        "Gamma": (500, 2000, 5000),
        "beta": (3, 4, 6),
        "Lambda_max": (200, 300, 500),
        "sigma0": (3, 4),
    },
    ("rac", "yaw"): {"Gamma": (100, 300), "beta": (3, 4, 5), "Lambda_max": (10, 12), "sigma0": (1.5, 2, 3)},
    ("npdgb", "z"): {"kp": (800, 1600, 3200), "kd": (200, 300, 500), "sat_p": (60, 120)},
    ("npdgb", "yaw"): {"kp": (40, 80, 160), "kd": (12, 20, 30), "sat_p": (9, 12)},
    ("pid", "z"): {"kp": (800, 1600, 3200), "ki": (200, 400, 800), "kd": (300, 500, 800)},
    ("pid", "yaw"): {"kp": (40, 80, 160), "ki": (1, 4), "kd": (12, 20, 30)},
}


def with_gains(cfg: VehicleConfig, controller: str, axis: str, gains: Mapping[str, float]) -> VehicleConfig:
    ap = cfg.autopilot
    section = dict(getattr(ap, controller))
    section[axis] = dataclasses.replace(section[axis], **gains)
    return dataclasses.replace(cfg, autopilot=dataclasses.replace(ap, **{controller: section}))


def fly(cfg: VehicleConfig, controller: str, scenario_name: str, seed: int) -> dict[str, dict[str, float]]:
    """One scenario in lockstep, in process (autopilot.flight, the runner every caller shares)."""
    return fly_scenario(cfg, scenario_name, controller=controller, seed=seed).axes  # type: ignore[return-value]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", choices=("rac", "npdgb", "pid"), default="rac")
    ap.add_argument("--axis", choices=("z", "yaw"), default="z")
    ap.add_argument("--vehicle", default="leonard")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--top", type=int, default=5)
    ap.add_argument(
        "--energy-slack", type=float, default=0.2, help="allowed energy above the least (0.2 = 20 %%)"
    )
    a = ap.parse_args()
    base = load_vehicle(a.vehicle)
    grid = GRIDS[(a.controller, a.axis)]
    names = list(grid)
    rows = []
    for values in itertools.product(*(grid[n] for n in names)):
        gains = dict(zip(names, (float(x) for x in values), strict=True))
        cfg = with_gains(base, a.controller, a.axis, gains)
        res = [fly(cfg, a.controller, s, a.seed)[a.axis] for s in SCENARIOS[a.axis]]
        score = sum(r["rmse"] for r in res)
        energy = sum(r["energy"] for r in res)
        rows.append((score, energy, gains, [r["rmse"] for r in res]))
        rmses = [round(r["rmse"], 4) for r in res]
        print(f"{score:.4f}  energy {energy:8.1f}  {gains}  rmse {rmses}", flush=True)
    e_min = min(r[1] for r in rows)
    rows = [r for r in rows if r[1] <= (1.0 + a.energy_slack) * e_min]
    rows.sort(key=lambda r: (round(r[0], 4), r[1]))
    print(
        f"\nbest {a.controller} {a.axis} over {', '.join(SCENARIOS[a.axis])} (seed {a.seed}),"
        f" energy within {a.energy_slack:.0%} of the least ({e_min:.1f}):"
    )
    for score, energy, gains, rmses in rows[: a.top]:
        print(f"  {score:.4f}  energy {energy:8.1f}  {gains}  rmse {[round(x, 4) for x in rmses]}")


if __name__ == "__main__":
    main()
