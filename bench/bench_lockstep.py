"""Benchmark: a whole lockstep scenario, wall time and real-time factor over N runs.

Each run is a real ``autopilot scenario NAME --controller C --json -`` subprocess: it spawns the
SITL on a pty and flies 60 s of plant time in lockstep, every sample and command crossing the pty
as MAVLink 2 frames. Target (issue 9): ≥ 100× faster than real time, median of 7 runs (the
first issue's was 20×).

    python bench/bench_lockstep.py [--runs 7] [--scenario paper-reference --scenario S1-C1]
                                   [--controller rac --controller npdgb] [--profile]

For each scenario × controller it prints, over the runs, median / max / min of

- the flight wall time the CLI reports (``wall_s``: SITL start-up + the flight) and the real-time
  factor sim_s / wall_s (the figure issue 9's target is judged on),
- the stepping alone (``stepping_s``: from the first command written to the end, without the
  SITL's start-up) and its factor, which is what lockstep itself costs per simulated second,
- the process wall time (fork to exit: imports, SITL start-up, flight, shutdown) and its factor,
- CPU seconds of the autopilot process and of the SITL child (read from /proc while they run).

With N < 100 runs a p99 cannot be told apart from the largest sample, so the table prints the
max as the upper tail (a p99 estimate from 7 runs would just be an interpolation towards it).
``--profile`` adds one more run under cProfile, self time grouped by package: the autopilot side in
this process (``autopilot.sim.fly_sim``, as the CLI calls it) and the SITL child under
``python -m cProfile``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import pstats
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

CLK_TCK = os.sysconf("SC_CLK_TCK")


def machine_notes() -> str:
    """One line on the machine, so figures are read with their context (shared, noisy)."""
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return (
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}  nproc {os.cpu_count()}  {platform.machine()}"
        f"  {platform.processor() or platform.platform()}  python {platform.python_version()}"
        f"  loadavg {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
        f"  OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE')}"
    )


def autopilot_command() -> list[str]:
    """The installed ``autopilot`` console script, or the module when it is not on PATH."""
    exe = shutil.which("autopilot")
    return [exe] if exe else [sys.executable, "-m", "autopilot.cli"]


# --------------------------------------------------------------------------- /proc polling


def read_status_kb(pid: int) -> dict[str, int]:
    """VmHWM / VmRSS of a live process in kB; empty once it has gone."""
    out: dict[str, int] = {}
    try:
        with open(f"/proc/{pid}/status", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith(("VmHWM:", "VmRSS:")):
                    key, val = line.split(":", 1)
                    out[key] = int(val.split()[0])
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        pass
    return out


def read_cpu_s(pid: int) -> float | None:
    """utime + stime of a live process in seconds (fields 14, 15 of /proc/PID/stat)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            data = f.read()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return None
    fields = data.rsplit(")", 1)[1].split()  # the command name may hold spaces and parentheses
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def children_of(pid: int) -> list[int]:
    """Direct children of ``pid`` (every thread's children file)."""
    kids: list[int] = []
    with contextlib.suppress(FileNotFoundError, ProcessLookupError, PermissionError):
        for tid in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{tid}/children", encoding="ascii") as f:
                kids += [int(x) for x in f.read().split()]
    return kids


@dataclass
class ProcStats:
    """The last values seen for one process while it was alive."""

    pid: int
    hwm_kb: int = 0
    rss_kb: int = 0
    cpu_s: float = 0.0

    def poll(self) -> bool:
        st = read_status_kb(self.pid)
        cpu = read_cpu_s(self.pid)
        if not st or cpu is None:
            return False
        self.hwm_kb = max(self.hwm_kb, st.get("VmHWM", 0))
        self.rss_kb = st.get("VmRSS", 0)
        self.cpu_s = max(self.cpu_s, cpu)
        return True


@dataclass
class Poller:
    """Polls the autopilot process and its SITL child every ``period_s`` from a thread.

    VmHWM only grows, so the last reading before exit is the peak up to one period; the SITL
    is told apart as the autopilot's child named ``autopilot-sitl`` (forked) or running
    ``-m sitl`` (exec'd).
    """

    pid: int
    period_s: float = 0.02
    autopilot: ProcStats = field(init=False)
    sitl: ProcStats | None = field(default=None, init=False)
    _stop: threading.Event = field(default_factory=threading.Event, init=False)
    _thread: threading.Thread | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.autopilot = ProcStats(self.pid)

    def start(self) -> Poller:
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def _find_sitl(self) -> None:
        for kid in children_of(self.pid):
            try:
                with open(f"/proc/{kid}/cmdline", "rb") as f:
                    argv = f.read().split(b"\0")
                with open(f"/proc/{kid}/comm", "rb") as f:
                    name = f.read().strip()  # a forked SITL names itself (autopilot.sitl_process)
            except OSError:
                continue
            exec_d = b"sitl" in argv or any(a.endswith(b"autopilot-sitl") for a in argv)
            if name == b"autopilot-sitl" or exec_d:
                self.sitl = ProcStats(kid)
                return

    def _run(self) -> None:
        while not self._stop.is_set():
            self.poll_once()
            self._stop.wait(self.period_s)

    def poll_once(self) -> None:
        if not self.autopilot.poll():
            return
        if self.sitl is None:
            self._find_sitl()
        if self.sitl is not None:
            self.sitl.poll()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


# --------------------------------------------------------------------------- one run


TARGET_RTF = 100.0
"""Issue 9: lockstep paper-reference through the pty, median of 7 runs (ArduPilot's autotest speed-up)."""


@dataclass
class Run:
    returncode: int
    process_wall_s: float
    sim_s: float
    wall_s: float  # what the CLI reports: SITL start-up + flight
    completed: bool
    autopilot_cpu_s: float
    sitl_cpu_s: float | None
    autopilot_hwm_mb: float
    sitl_hwm_mb: float | None
    maxrss_tree_mb: float  # wait4: max RSS over the autopilot and its reaped SITL
    stepping_s: float = float("nan")  # the CLI's: first command to the end (no SITL start-up)

    @property
    def stepping_rtf(self) -> float:
        return self.sim_s / self.stepping_s if self.stepping_s > 0 else float("nan")

    @property
    def rtf(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("nan")

    @property
    def process_rtf(self) -> float:
        return self.sim_s / self.process_wall_s if self.process_wall_s > 0 else float("nan")


def run_scenario(scenario: str, controller: str, seed: int = 1, timeout_s: float = 300.0) -> Run:
    """One ``autopilot scenario … --json -`` subprocess, timed and polled."""
    args = [*autopilot_command(), "scenario", scenario, "--controller", controller, "--seed", str(seed)]
    args += ["--json", "-"]
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=out, stderr=err)
        poller = Poller(proc.pid).start()
        deadline = time.monotonic() + timeout_s
        status, ru = 0, None
        while True:
            # wait4 reaps this child only and gives its rusage (it includes the reaped SITL)
            pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
            if pid == proc.pid:
                break
            if time.monotonic() > deadline:
                proc.kill()
                _, status, ru = os.wait4(proc.pid, 0)
                break
            time.sleep(0.005)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)  # so Popen does not wait again
        poller.stop()
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read().decode(), err.read().decode("utf-8", "replace")
    try:
        doc = json.loads(stdout)
    except json.JSONDecodeError:
        raise RuntimeError(
            f"{' '.join(args)} exited {proc.returncode} without JSON:\n{stdout[-400:]}\n{stderr[-800:]}"
        ) from None
    total_cpu = ru.ru_utime + ru.ru_stime if ru is not None else float("nan")
    sitl = poller.sitl
    # the tree's CPU is exact (wait4); the SITL's is its last reading, so the autopilot's is the rest
    sitl_cpu = sitl.cpu_s if sitl is not None else None
    ap_cpu = total_cpu - sitl_cpu if sitl_cpu is not None else poller.autopilot.cpu_s
    return Run(
        returncode=proc.returncode,
        process_wall_s=wall,
        sim_s=float(doc["sim_s"]),
        wall_s=float(doc["wall_s"]),
        completed=bool(doc.get("completed")),
        autopilot_cpu_s=ap_cpu,
        sitl_cpu_s=sitl_cpu,
        autopilot_hwm_mb=poller.autopilot.hwm_kb / 1024,
        sitl_hwm_mb=sitl.hwm_kb / 1024 if sitl is not None else None,
        maxrss_tree_mb=(ru.ru_maxrss / 1024) if ru is not None else float("nan"),
        stepping_s=float(doc.get("stepping_s") or "nan"),
    )


# --------------------------------------------------------------------------- statistics


def summary(values: Sequence[float]) -> tuple[float, float, float]:
    """(median, upper tail, min); the upper tail is the max: with few runs p99 is the max."""
    return statistics.median(values), max(values), min(values)


def tail_label(n: int) -> str:
    return "p99" if n >= 100 else "max"


def print_table(title: str, rows: list[tuple[str, Sequence[float], str]], n: int) -> None:
    tl = tail_label(n)
    print(f"  {title}")
    print(f"    {'':<34} {'median':>10} {tl:>10} {'min':>10}")
    for name, values, fmt in rows:
        med, hi, lo = summary(values)
        if name.startswith("real-time factor"):
            # the bad tail of a speed is its smallest value
            hi, lo = lo, hi
        print(f"    {name:<34} {med:>10{fmt}} {hi:>10{fmt}} {lo:>10{fmt}}")


def bench(scenario: str, controller: str, runs: int, seed: int) -> list[Run]:
    print(f"\n{scenario} --controller {controller}: {runs} runs (seed {seed})")
    results: list[Run] = []
    for k in range(runs):
        r = run_scenario(scenario, controller, seed)
        results.append(r)
        sitl_cpu = f"{r.sitl_cpu_s:.2f}" if r.sitl_cpu_s is not None else "?"
        print(
            f"  run {k + 1}: wall {r.wall_s:.2f} s ({r.rtf:.1f}× real time; stepping alone"
            f" {r.stepping_s:.2f} s, {r.stepping_rtf:.1f}×),"
            f" process {r.process_wall_s:.2f} s,"
            f" CPU autopilot {r.autopilot_cpu_s:.2f} s / SITL {sitl_cpu} s,"
            f" rc {r.returncode}{'' if r.completed else ' NOT COMPLETED'}",
            flush=True,
        )
    n = len(results)
    rows: list[tuple[str, Sequence[float], str]] = [
        ("flight wall_s (CLI) [s]", [r.wall_s for r in results], ".3f"),
        ("real-time factor sim_s/wall_s", [r.rtf for r in results], ".1f"),
        ("stepping (first command→end) [s]", [r.stepping_s for r in results], ".3f"),
        ("real-time factor sim_s/stepping", [r.stepping_rtf for r in results], ".1f"),
        ("process wall (fork→exit) [s]", [r.process_wall_s for r in results], ".3f"),
        ("real-time factor sim_s/process", [r.process_rtf for r in results], ".1f"),
        ("CPU autopilot process [s]", [r.autopilot_cpu_s for r in results], ".3f"),
    ]
    sitl = [r.sitl_cpu_s for r in results if r.sitl_cpu_s is not None]
    if len(sitl) == n:
        rows.append(("CPU SITL process [s]", sitl, ".3f"))
    title = f"summary over {n} runs (real-time factor: its {tail_label(n)} column is the slowest run)"
    print_table(title, rows, n)
    med_rtf = statistics.median(r.rtf for r in results)
    verdict = "meets" if med_rtf >= TARGET_RTF else "MISSES"
    slowest = min(r.rtf for r in results)
    stepping = statistics.median(r.stepping_rtf for r in results)
    print(
        f"  median real-time factor {med_rtf:.1f}× {verdict} the target ≥ {TARGET_RTF:g}×;"
        f" slowest run {slowest:.1f}×; stepping alone {stepping:.1f}×"
    )
    return results


# --------------------------------------------------------------------------- profile


AREAS = (
    ("autopilot/control", "autopilot/control/"),
    ("autopilot/estimation", "autopilot/estimation.py"),
    ("autopilot/gcs", "autopilot/gcs/"),
    ("autopilot (core, vehicle, service, …)", "autopilot/"),
    ("firmware_bridge", "firmware_bridge/"),
    ("sitl/plant (6-DOF RK4)", "sitl/plant.py"),
    ("sitl (firmware, sensors, …)", "sitl/"),
    ("pymavlink", "pymavlink/"),
    ("numpy", "numpy/"),
    ("asyncio + selectors", "asyncio/"),
)


def area_of(filename: str) -> str:
    f = filename.replace(os.sep, "/")
    if "selectors.py" in f or "{method 'poll' of 'select.epoll'" in f:
        return "asyncio + selectors"
    for name, needle in AREAS:
        if needle in f:
            return name
    if f.startswith("~"):
        return "builtins (C)"
    return "other Python"


def print_profile(title: str, st: pstats.Stats, wall_s: float, top: int) -> None:
    """Self time grouped by package, then the top functions."""
    raw = st.stats  # type: ignore[attr-defined]  # {(file, line, func): (cc, nc, tt, ct, callers)}
    by_area: dict[str, float] = {}
    total = 0.0
    for (fname, _line, func), (_cc, _nc, tt, _ct, _callers) in raw.items():
        key = fname if fname != "~" else f"~{func}"
        if fname == "~" and "epoll" in func:
            key = "{method 'poll' of 'select.epoll'"
        area = area_of(key)
        by_area[area] = by_area.get(area, 0.0) + tt
        total += tt
    print(f"\n{title} ({wall_s:.2f} s wall under cProfile)")
    print("  self time by area (cProfile inflates call-heavy Python; epoll = waiting for the other side)")
    for area, tt in sorted(by_area.items(), key=lambda kv: -kv[1]):
        print(f"    {area:<40} {tt:7.3f} s  {100 * tt / max(total, 1e-12):5.1f} %")
    print(f"  top {top} functions by self time")
    rows = sorted(raw.items(), key=lambda kv: -kv[1][2])[:top]
    for (fname, line, func), (_cc, nc, tt, ct, _callers) in rows:
        short = fname.replace(os.sep, "/")
        for mark in ("site-packages/", "/work/main/", "lib/python3"):
            if mark in short:
                short = short.split(mark, 1)[1]
        print(f"    {tt:7.3f} s self {ct:7.3f} s cum {nc:>8} calls  {short}:{line}({func})")


def profile(scenario: str, controller: str, seed: int, top: int = 15) -> None:
    """One scenario in this process under cProfile, with the SITL child under cProfile too.

    The flight is ``autopilot.sim.fly_sim`` as ``autopilot scenario`` calls it; only the SITL's
    command line is wrapped in ``python -m cProfile`` (the SITL exits 0 on SIGTERM, so the
    profile is written).
    """
    import asyncio
    import cProfile

    import autopilot.sim as sim
    from autopilot.config import load_vehicle
    from sitl.scenarios import get_scenario

    config = load_vehicle("leonard")
    run = sim.SimRun(
        vehicle_path=config.path,
        controller=controller,
        seed=seed,
        lockstep=True,
        scenario=get_scenario(scenario),
    )
    with tempfile.TemporaryDirectory() as tmp:
        sitl_out = os.path.join(tmp, "sitl.prof")
        original = sim.sitl_command

        def wrapped(run: sim.SimRun, slave_path: str, cfg: object) -> list[str]:
            args = original(run, slave_path, cfg)  # type: ignore[arg-type]
            return [args[0], "-m", "cProfile", "-o", sitl_out, *args[1:]]

        sim.sitl_command = wrapped  # type: ignore[assignment]
        prof = cProfile.Profile()
        try:
            t0 = time.perf_counter()
            prof.enable()
            result = asyncio.run(sim.fly_sim(run, config))
            prof.disable()
            wall = time.perf_counter() - t0
        finally:
            sim.sitl_command = original
        print(
            f"\nprofile: {scenario} --controller {controller}: {result.sim_s:.1f} s simulated,"
            f" {result.steps} commands, in {wall:.2f} s under cProfile (both processes)"
        )
        print_profile("autopilot side (this process: fly_sim)", pstats.Stats(prof), wall, top)
        if os.path.exists(sitl_out):
            print_profile("SITL side (its own process)", pstats.Stats(sitl_out), wall, top)
        else:
            print("  (the SITL wrote no profile)")


# --------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="runs per scenario × controller (default 7)")
    ap.add_argument(
        "--scenario", action="append", help="scenario name, repeatable (default: paper-reference and S1-C1)"
    )
    ap.add_argument("--controller", action="append", help="rac, npdgb or pid, repeatable (default: rac)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--profile", action="store_true", help="also one run under cProfile, by package")
    a = ap.parse_args(argv)
    scenarios = a.scenario or ["paper-reference", "S1-C1"]
    controllers = a.controller or ["rac"]
    runs = max(1, a.runs)
    print(f"bench_lockstep: {machine_notes()}")
    print(f"command: {' '.join(autopilot_command())} scenario NAME --controller C --seed {a.seed} --json -")
    failed = False
    for sc in scenarios:
        for ctl in controllers:
            results = bench(sc, ctl, runs, a.seed)
            failed |= any(r.returncode != 0 for r in results)
    if a.profile:
        profile(scenarios[0], controllers[0], a.seed)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
