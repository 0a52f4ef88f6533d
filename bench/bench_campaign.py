"""Benchmark: campaign throughput, runs per minute, local process pool against a Dask LocalCluster.

The same small campaign (a plant family × scenarios × controllers) is flown both ways in one
process, each in a fresh results folder, after a warm-up; the rows must be identical (the test in
tests/test_campaign.py asserts it), so only the throughput differs.

    python bench/bench_campaign.py [--n 12] [--workers 2] [--repeats 3] [--warmup 1]

Prints, per executor, the median and max over the repeats of runs per minute and of seconds per
run (with fewer than 100 repeats a p99 is the max), with the load average beside them.
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import tempfile
import time
from pathlib import Path

from autopilot.campaign import parse_campaign, run_campaign


def _load() -> str:
    a, b, c = os.getloadavg()
    return f"loadavg {a:.2f} {b:.2f} {c:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=12, help="family members (default 12)")
    ap.add_argument("--workers", type=int, default=2, help="workers of each executor (default 2)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=1, help="untimed rounds first (default 1)")
    a = ap.parse_args()
    if a.warmup < 0 or a.repeats < 1:
        ap.error(f"--warmup must be >= 0 and --repeats >= 1, got {a.warmup} and {a.repeats}")
    spec = parse_campaign(
        {
            "vehicle": "leonard",
            "family": "standard",
            "n": a.n,
            "seed": 9,
            "scenarios": ["paper-reference", "S1-C1"],
            "controllers": ["rac", "pid"],
        }
    )
    runs = (a.n + 1) * 2 * 2
    print(
        f"{runs} runs per campaign ({a.n} plants + nominal × 2 scenarios × 2 controllers),"
        f" {a.workers} workers"
    )
    from distributed import LocalCluster

    results: dict[str, list[float]] = {"local pool": [], "dask LocalCluster": []}
    # silence_logs: the workers' heartbeat to a scheduler that is shutting down is logged with a
    # traceback by distributed itself at teardown; it is noise, not a failure of the campaign
    with LocalCluster(
        n_workers=a.workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
    ) as cluster:
        for rep in range(1 - a.warmup, a.repeats + 1):  # rounds up to 0 warm both up
            for name in results:
                with tempfile.TemporaryDirectory() as tmp:
                    t0 = time.perf_counter()
                    kwargs = (
                        {"scheduler": cluster.scheduler_address}
                        if name.startswith("dask")
                        else {"workers": a.workers}
                    )
                    run_campaign(spec, Path(tmp), progress=False, **kwargs)  # type: ignore[arg-type]
                    dt = time.perf_counter() - t0
                if rep > 0:
                    results[name].append(runs / dt * 60.0)
                    print(
                        f"  {name:18s} run {rep}: {runs / dt * 60.0:6.1f} runs/min  ({_load()})", flush=True
                    )
    print()
    for name, rpm in results.items():
        spr = [60.0 / r for r in rpm]
        print(
            f"{name:18s} runs/min median {statistics.median(rpm):6.1f} (min {min(rpm):6.1f})   "
            f"s/run median {statistics.median(spr):.3f} max {max(spr):.3f}   {_load()}"
        )


if __name__ == "__main__":
    main()
