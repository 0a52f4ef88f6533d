"""Benchmark: the firmware link at its rate for a minute, and a closed-loop depth run at 100 Hz
beside the 20 Hz one (issue 9).

1. **The link at 175 Hz.** The realtime SITL, its bytes paced to 115200 baud on a real pty
   (``autopilot-sitl --uart-pacing``), against the service's ``FirmwarePump`` armed and flying a
   mission, for ``--seconds`` of plant time at ``--rate-hz`` with ``--copies`` of each frame:
   the machinery of ``tests/test_link_rate.py`` (``tests/link_rate_helpers.fly_paced``), run
   longer. Everything is counted, nothing timed: samples the SITL sent, samples the topside
   decoded, stamp gaps, samples the link did not take, UART overruns, commands the service sent
   and the SITL received, samples no command came back for (missed commands), watchdog trips.
2. **Closed loop at 100 Hz.** The paper-reference scenario flown in lockstep in this process
   (``autopilot.flight.fly_scenario``, the same pieces as the pty path, which
   ``tests/test_flight.py`` checks gives the same indices bit for bit) with the vehicle's
   ``sample_rate_hz`` and the plant's sensor rate both at each ``--closed-loop-rate-hz``
   (default 20 and 100), copies 1, the same seed. It prints the depth and yaw RMSE the vehicle
   measures (Table III's, sensor noise included) and against the plant's true η. The gains
   were tuned at 20 Hz and are not changed.

    python bench/bench_link_rate.py [--seconds 60] [--rate-hz 175] [--copies 1]
                                    [--closed-loop-rate-hz 20 --closed-loop-rate-hz 100]
                                    [--seed 1] [--scenario-s S] [--skip-link] [--skip-closed-loop]
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import math
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench_lockstep import machine_notes

from autopilot.config import load_vehicle
from autopilot.flight import fly_scenario
from firmware_bridge.budget import link_budget
from sitl.scenarios import get_scenario
from tests.link_rate_helpers import BAUD, fly_paced, vehicle_file


def load_text() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f}"


def link_run(seconds: float, rate_hz: float, copies: int) -> int:
    budget = link_budget(rate_hz, BAUD, sample_copies=copies, command_copies=copies)
    print(
        f"\nlink: realtime SITL, UART-paced at {BAUD} baud on a pty, {rate_hz:g} Hz, copies {copies},"
        f" {seconds:g} s of plant time; the link's load {budget['load']:.0%}"
        f" (at most {budget['max_rate_hz']:.1f} Hz)"
    )
    print(f"  load average before: {load_text()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="bench-link-rate-") as tmp:
        path = vehicle_file(Path(tmp), rate_hz, copies)
        t0 = time.monotonic()
        sitl, pump = asyncio.run(fly_paced(path, seconds, timeout_s=seconds + 60.0))
        wall_s = time.monotonic() - t0
    health = pump.link.health
    lost = sitl["sent"] - health.samples
    print(f"  load average after:  {load_text()}  ({wall_s:.1f} s of wall time)")
    rows = [
        ("samples sent (SITL)", sitl["sent"], f"{round(seconds * rate_hz)} expected"),
        ("samples decoded (topside)", health.samples, f"{health.repeats} copies ignored"),
        ("samples lost", lost, f"sent − decoded; {health.gaps} stamp gaps"),
        ("samples the link did not take", sitl["nobody_read"], "the SITL's writes nobody read"),
        ("UART overruns", sitl["overruns"], "writes dropped behind > 50 ms of queued bytes"),
        ("commands sent (service)", pump.commands_sent, "one per decoded sample"),
        ("commands received (SITL)", sitl["commands"], "the last few are in flight at the end"),
        ("commands missed", sitl["unanswered"], "samples no command came back for within 16"),
        ("watchdog trips", sitl["watchdog_trips"], ""),
        ("steps armed", sitl["armed_steps"], "armed once depth was calibrated"),
        ("CRC errors / dropped bytes", health.crc_errors, f"{health.dropped_bytes} bytes"),
    ]
    for name, value, note in rows:
        print(f"  {name:<32} {value:>8}   {note}".rstrip())
    missed = sitl["unanswered"] + max(0, health.samples - pump.commands_sent)
    ok = lost == 0 and health.gaps == 0 and sitl["nobody_read"] == 0 and sitl["overruns"] == 0 and missed == 0
    verdict = "met" if ok else "NOT met"
    print(f"  0 lost samples and 0 missed commands at {rate_hz:g} Hz for {seconds:g} s: {verdict}")
    return 0


def closed_loop(rates_hz: list[float], seed: int, scenario_s: float | None) -> int:
    sc = get_scenario("paper-reference")
    if scenario_s is not None:
        sc = dataclasses.replace(sc, duration_s=scenario_s)
    print(
        f"\nclosed loop: {sc.name} ({sc.duration_s:g} s), in-process lockstep"
        f" (autopilot.flight.fly_scenario), seed {seed}, copies 1, the vehicle's sample_rate_hz"
        " = the plant's sensor rate; gains as tuned at 20 Hz"
    )
    print(f"  load average before: {load_text()}", flush=True)
    head = (
        f"  {'rate':>7} {'steps':>6} {'depth RMSE':>11} {'yaw RMSE':>9} {'true depth RMSE':>16}"
        f" {'true yaw RMSE':>14} {'depth settle':>13} {'completed':>9}"
    )
    print(head)
    rc = 0
    with tempfile.TemporaryDirectory(prefix="bench-closed-loop-") as tmp:
        for rate_hz in rates_hz:
            config = load_vehicle(vehicle_file(Path(tmp), rate_hz, 1))
            res = fly_scenario(config, sc, seed=seed)
            z, yaw = res.axes["z"], res.axes["yaw"]
            tz, tyaw = res.true_axes["z"], res.true_axes["yaw"]
            settle = "-" if z.get("settle_s") is None else f"{z['settle_s']:.2f} s"
            print(
                f"  {rate_hz:>4g} Hz {int(z['n']):>6} {z['rmse'] * 1000:>8.2f} mm"
                f" {math.degrees(yaw['rmse']):>7.3f}°"
                f" {tz['rmse'] * 1000:>13.2f} mm {math.degrees(tyaw['rmse']):>13.3f}° {settle:>13}"
                f" {'yes' if res.completed else 'NO':>9}",
                flush=True,
            )
            rc |= 0 if res.completed else 1
    print(f"  load average after:  {load_text()}")
    print("  (depth and yaw RMSE: the vehicle's own indices, against its estimate;")
    print("   true: the same steps against the plant's true η)")
    return rc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="plant time of the link run (default 60)")
    ap.add_argument("--rate-hz", type=float, default=175.0, help="sample rate of the link run (default 175)")
    ap.add_argument("--copies", type=int, default=1, help="copies of each frame on the link (default 1)")
    ap.add_argument(
        "--closed-loop-rate-hz",
        type=float,
        action="append",
        help="sample rate of a closed-loop run, repeatable (default: 20 and 100)",
    )
    ap.add_argument("--seed", type=int, default=1, help="the closed-loop runs' seed (default 1)")
    ap.add_argument("--scenario-s", type=float, help="cut the scenario here (default: its 60 s)")
    ap.add_argument("--skip-link", action="store_true")
    ap.add_argument("--skip-closed-loop", action="store_true")
    a = ap.parse_args(argv)
    print(f"bench_link_rate: {machine_notes()}")
    rc = 0
    if not a.skip_link:
        rc |= link_run(max(0.5, a.seconds), a.rate_hz, a.copies)
    if not a.skip_closed_loop:
        rc |= closed_loop(a.closed_loop_rate_hz or [20.0, 100.0], a.seed, a.scenario_s)
    return rc


if __name__ == "__main__":
    sys.exit(main())
