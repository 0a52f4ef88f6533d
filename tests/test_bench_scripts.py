"""Smoke test: every benchmark script runs with tiny arguments and exits 0.

The scripts are run as a user runs them (``python bench/NAME.py …``, real subprocesses, the
lockstep ones with a real SITL on a pty). Only the shape of the output is checked: tests never
assert wall-clock figures.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench"

CASES = [
    ("bench_control_step.py", ["--steps", "50", "--repeats", "1"], "p99"),
    ("bench_estimation.py", ["--samples", "200", "--repeats", "1"], "p99"),
    ("bench_link.py", ["--n", "200"], "p99"),
    ("bench_plant.py", ["--samples", "20", "--repeats", "1"], "p99"),
    # its SITL child found (a forked one by its name): the table has the SITL's CPU row
    ("bench_lockstep.py", ["--runs", "1", "--scenario", "paper-reference"], "CPU SITL process [s]"),
    ("bench_latency.py", ["--samples", "20", "--rate-hz", "100", "--rate-hz", "0"], "ratio p50"),
    ("bench_memory.py", ["--runs", "1", "--serve-s", "1", "--hour-s", "5", "--warmup-s", "2"], "growth over"),
    ("bench_link_rate.py", ["--seconds", "1", "--scenario-s", "2"], "true depth RMSE"),
    ("bench_campaign.py", ["--n", "1", "--repeats", "1", "--warmup", "0"], "runs/min median"),
    ("fuzz_links.py", ["--frames", "400", "--chunk", "100"], "no exception, no refused state change"),
]


@pytest.mark.parametrize(("script", "args", "expect"), CASES, ids=[c[0] for c in CASES])
def test_bench_script_runs(script: str, args: list[str], expect: str) -> None:
    done = subprocess.run(
        [sys.executable, str(BENCH / script), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    output = f"{done.stdout[-1500:]}\n{done.stderr[-1500:]}"
    assert done.returncode == 0, f"{script} exited {done.returncode}:\n{output}"
    assert expect in done.stdout
    assert "Traceback" not in done.stderr


def test_every_bench_script_is_smoke_tested() -> None:
    scripts = {p.name for p in BENCH.glob("bench_*.py")}
    assert scripts <= {c[0] for c in CASES}, f"add a smoke case for {sorted(scripts - {c[0] for c in CASES})}"
