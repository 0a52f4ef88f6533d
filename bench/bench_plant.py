"""Wall time to advance the SITL plant by one 50 ms sample (the lockstep budget is ~0.5 ms).

    python bench/bench_plant.py [--vehicle leonard] [--samples 1000] [--repeats 5]
                                [--compare-rate-hz 400]

Prints the median and p99 over ``--samples`` samples, for each of ``--repeats`` runs, with a
PWM that changes every sample (as in closed loop) so the thruster lag is always active. Each
run also times the same plant at ``--compare-rate-hz`` (the old 400 Hz RK4 by default; 0
skips it) on the same PWM, alternating the two plants sample by sample so both see the same
load, and prints the per-sample speed-up of the medians and the load average
(``os.getloadavg()``: 1, 5, 15 min) beside them.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from autopilot.config import PlantConfig, load_vehicle
from sitl.simulator import Simulator


def time_samples(cfgs: list[PlantConfig], pwm: np.ndarray, seed: int, sample_s: float) -> np.ndarray:
    """Wall time (ms) of ``advance`` + ``read_sensors``, (plant, sample): one simulator per
    configuration, all fed the same ``pwm`` rows and timed in turn within each sample."""
    sims = [Simulator(cfg, seed=seed, eta0=[0, 0, 0.5, 0.1, -0.05, 0.3]) for cfg in cfgs]
    times = np.empty((len(sims), len(pwm)))
    for k, row in enumerate(pwm):
        for i, sim in enumerate(sims):
            t0 = time.perf_counter()
            sim.advance(row, sample_s)
            sim.read_sensors()
            times[i, k] = time.perf_counter() - t0
    return times * 1e3


def _load() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def bench(vehicle: str, samples: int, repeats: int, compare_rate_hz: float, sample_s: float = 0.05) -> None:
    cfg = load_vehicle(vehicle).plant
    n = cfg.thrusters.count
    rng = np.random.default_rng(0)
    rate = cfg.integrator_rate_hz
    old_cfg = dataclasses.replace(cfg, integrator_rate_hz=compare_rate_hz) if compare_rate_hz > 0 else None
    print(f"{vehicle}: {n} thrusters, RK4 at {rate:g} Hz, sample {sample_s * 1e3:g} ms", end="")
    print(f"; compared with RK4 at {compare_rate_hz:g} Hz" if old_cfg else "")
    medians, old_medians = [], []
    for rep in range(repeats):
        pwm = 1500.0 + rng.uniform(-150.0, 150.0, size=(samples, n))
        all_ms = time_samples([cfg] if old_cfg is None else [cfg, old_cfg], pwm, rep, sample_s)
        ms = all_ms[0]
        medians.append(float(np.median(ms)))
        line = f"  run {rep + 1}: {rate:g} Hz median {medians[-1]:.3f} ms  p99 {np.percentile(ms, 99):.3f} ms"
        if old_cfg is not None:
            old_ms = all_ms[1]
            old_medians.append(float(np.median(old_ms)))
            line += (
                f"  |  {compare_rate_hz:g} Hz median {old_medians[-1]:.3f} ms"
                f"  p99 {np.percentile(old_ms, 99):.3f} ms  |  speed-up {old_medians[-1] / medians[-1]:.1f}x"
            )
        print(f"{line}  ({_load()}; advance + read_sensors, {samples} samples)")
    if old_medians:
        new, old = float(np.median(medians)), float(np.median(old_medians))
        print(
            f"  median of the runs: {rate:g} Hz {new:.3f} ms, {compare_rate_hz:g} Hz {old:.3f} ms,"
            f" speed-up {old / new:.1f}x per sample ({_load()})"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="leonard")
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument(
        "--compare-rate-hz",
        type=float,
        default=400.0,
        help="also time the plant at this RK4 rate, same PWM, same load (0: skip)",
    )
    args = ap.parse_args()
    bench(args.vehicle, max(args.samples, 1), max(args.repeats, 1), args.compare_rate_hz)


if __name__ == "__main__":
    main()
