"""Benchmark: the control step's compute time, median and p99, beside the code before the change.

One step = what ``Vehicle.on_firmware_message`` does with the IMU sample that closes a sample
(sensor checks, estimation, the DEPTH_HOLD reference, 6-axis RAC, τ = Jᵀ(η)τ(η), allocation,
inverse thrust curve and PWM clamp) + encoding its SERVO_OUTPUT_RAW (``TopsideLink
.encode_command``), armed in DEPTH_HOLD with every axis that mode holds held (z, roll, pitch,
yaw; x and y are the pilot's, at neutral). The samples are MAVLink frames the SITL produced
while the same vehicle flew it in closed loop (seeded), decoded before timing: decoding is the
link's job, timed by bench_link.py. Timed per step by this thread's CPU time
(``time.thread_time_ns``) and by the wall clock. Target: thread-CPU p99 ≤ 50 µs (issue 9).

The old code is measured in the same run: ``--baseline REV`` (a git revision, default the one
before the control-step work) is extracted with ``git archive`` into a temporary directory and
this same script runs against it in a child process (``PYTHONPATH``), beside a child running
the current code, on the same frames; the two take turns every ``--chunk`` steps, so both see
the same load. ``--baseline none`` measures the current code only. Also prints the load average
and the peak memory (max RSS) of the children.

The old code runs as it ran then, with pymavlink's pure-Python CRC (its child cannot import
fastcrc); ``--old-crc installed`` gives it whatever the environment has, which separates what the
code change bought from what the ``fast`` extra buys. Each row prints the CRC its child used.

    python bench/bench_control_step.py [--steps 3000] [--repeats 5] [--chunk 500] [--baseline REV|none]
                                       [--old-crc python|installed]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import pickle
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEFAULT_BASELINE = "8ea5e36"
"""The last revision before the control step was made cheaper (issue 9 part 3)."""
VEHICLE_FILE = REPO / "configs" / "leonard.yaml"
"""Both codes fly this file, the current one (an old tree's own copy has older gains)."""
CALIBRATION_STEPS = 20
"""Samples fed disarmed first: the surface pressure is averaged over the first 10."""


def load_for_this_code() -> object:
    """VEHICLE_FILE as the importable ``autopilot`` reads it. An older tree refuses the keys
    added since (RACI's sigma_fast, Gamma_fast): they are dropped for it, one refusal at a time,
    from a temporary copy; none belongs to the law flown here (the file's ``controller``), so the
    PWM check still compares the same flight."""
    import tempfile

    import yaml

    from autopilot.config import ConfigError, UnknownKeyError, load_vehicle

    data = yaml.safe_load(VEHICLE_FILE.read_text(encoding="utf-8"))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / VEHICLE_FILE.name
        for _ in range(1000):
            path.write_text(yaml.safe_dump(data), encoding="utf-8")
            try:
                return load_vehicle(str(path))
            except ConfigError as exc:
                # an older tree tells one unknown key per reading, this one all (ConfigErrors)
                problems = getattr(exc, "errors", (exc,))
                if not all(isinstance(e, UnknownKeyError) for e in problems):
                    raise
                for e in problems:
                    *parents, leaf = e.key.split(".")
                    node = data
                    for k in parents:
                        node = node[k]
                    if leaf not in node:
                        raise
                    del node[leaf]
    raise RuntimeError(f"{VEHICLE_FILE}: too many keys this code does not know")


def sample_frames(steps: int, seed: int = 1) -> list[bytes]:
    """MAVLink bytes of ``steps`` samples from the SITL plant flown by the vehicle in DEPTH_HOLD."""
    import numpy as np

    from autopilot.config import load_vehicle
    from autopilot.gcs.modes import Mode
    from autopilot.vehicle import Vehicle
    from firmware_bridge.link import FirmwareLink, TopsideLink
    from firmware_bridge.messages import ImuSample, PressureSample
    from sitl.simulator import Simulator

    cfg = load_vehicle(str(VEHICLE_FILE))
    sim = Simulator(cfg.plant, seed=seed, eta0=[0, 0, 0.0, 0, 0, -0.35])
    fw = FirmwareLink()
    topside = TopsideLink()
    vehicle = Vehicle(cfg, mode=Mode.DEPTH_HOLD)
    pwm = np.full(sim.thruster_count, 1500.0)
    out = []
    dt = 1.0 / cfg.plant.sensors.rate_hz
    for k in range(steps):
        if k == CALIBRATION_STEPS:
            vehicle.arm()
        r = sim.read_sensors()
        t_ms = round(r.time_s * 1000)
        imu = ImuSample(t_ms, r.accel_m_s2, r.gyro_rad_s, r.mag_gauss)
        p = PressureSample(t_ms, r.pressure_pa, r.temperature_c)
        frame = fw.encode_sample(imu, p, None)
        out.append(frame)
        for m in topside.receive(frame, 0.0):
            res = vehicle.on_firmware_message(m)
            if res is not None:
                pwm = np.asarray(res.pwm_us, dtype=float)
        sim.advance(pwm, dt)
    return out


class Stepper:
    """The vehicle on ``frames``, timed a chunk of armed steps at a time (with whatever
    ``autopilot`` is importable), so that two codes can take turns on the CPU."""

    def __init__(self, frames: list[bytes]) -> None:
        from autopilot.gcs.modes import Mode
        from autopilot.vehicle import Vehicle
        from firmware_bridge.link import TopsideLink
        from firmware_bridge.messages import ThrusterCommand

        self.vehicle = Vehicle(load_for_this_code(), mode=Mode.DEPTH_HOLD)  # type: ignore[arg-type]
        self.link = TopsideLink()
        self.command = ThrusterCommand
        decoded = [self.link.receive(f, 0.0) for f in frames]
        for msgs in decoded[:CALIBRATION_STEPS]:
            for m in msgs:
                self.vehicle.on_firmware_message(m)
        self.vehicle.arm()
        self.todo = decoded[CALIBRATION_STEPS:]
        self.pwm: list[tuple[int, ...]] = []
        self.saturated = 0
        gc.collect()

    def run(self, n: int) -> tuple[list[float], list[float]]:
        """Thread-CPU and wall µs of each of the next ``n`` steps."""
        chunk, self.todo = self.todo[:n], self.todo[n:]
        vehicle, command = self.vehicle, self.command
        on_message, encode = vehicle.on_firmware_message, self.link.encode_command
        thread_ns, perf_ns = time.thread_time_ns, time.perf_counter_ns
        cpu: list[float] = []
        wall: list[float] = []
        for msgs in chunk:
            t0 = perf_ns()
            c0 = thread_ns()
            for m in msgs:
                r = on_message(m)
                if r is not None:
                    encode(command(round(r.time_s * 1000), r.pwm_us))
            c1 = thread_ns()
            t1 = perf_ns()
            cpu.append((c1 - c0) / 1000.0)
            wall.append((t1 - t0) / 1000.0)
            last = vehicle.last
            assert last is not None and last.controlling, "the step did not fly the controller"
            self.pwm.append(last.pwm_us)
            self.saturated += bool(last.saturated.any())
        return cpu, wall

    def summary(self) -> dict[str, object]:
        import autopilot
        from autopilot.gcs.modes import HELD_AXES, Mode

        held = tuple(self.vehicle.core.held_axes)
        assert held == HELD_AXES[Mode.DEPTH_HOLD], f"held axes {held}"
        return {
            "pwm_hash": hash(tuple(self.pwm)),
            "saturated_steps": self.saturated,
            "held": held,
            "controller": self.vehicle.core.controller_name,
            "autopilot": str(Path(autopilot.__file__).resolve().parent.parent),
            "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "crc": crc_backend(),
        }


def crc_backend() -> str:
    """Which CRC-16/MCRF4XX pymavlink's codec computes frames with in this process."""
    from pymavlink.dialects.v20 import common

    return "fastcrc" if common.mcrf4xx is not None else "python"


def serve(frames_file: Path) -> None:
    """Child: a line "N" times the next N steps and answers their times; "end" the summary."""
    stepper = Stepper(pickle.loads(frames_file.read_bytes()))
    print("ready", flush=True)
    for line in sys.stdin:
        if line.strip() == "end":
            print(json.dumps(stepper.summary()), flush=True)
            return
        cpu, wall = stepper.run(int(line))
        print(json.dumps({"cpu_us": cpu, "wall_us": wall}), flush=True)


def extract(rev: str, into: Path) -> Path:
    """The tree of git revision ``rev`` under ``into`` (git archive: the checkout is not touched)."""
    tar = into / "tree.tar"
    with tar.open("wb") as fh:
        subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", rev], stdout=fh, check=True)
    root = into / "tree"
    with tarfile.open(tar) as tf:
        if hasattr(tarfile, "data_filter"):  # Python ≥ 3.11.4: refuse members that leave root
            tf.extractall(root, filter="data")
        else:  # our own `git archive` of our own tree
            tf.extractall(root)
    return root


class Child:
    """This script serving ``Stepper`` chunks against the tree at ``tree`` (``PYTHONPATH``)."""

    def __init__(self, tree: Path, frames_file: Path, python_crc: bool = False) -> None:
        env = dict(os.environ, PYTHONPATH=str(tree))
        crc = ["--python-crc"] if python_crc else []
        self.proc = subprocess.Popen(
            [sys.executable, __file__, "--child", str(frames_file), *crc],
            env=env,
            cwd=str(tree),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert self._line() == "ready"

    def _line(self) -> str:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"child exited ({self.proc.wait()})")
        return line.strip()

    def ask(self, line: str) -> dict[str, object]:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        out: dict[str, object] = json.loads(self._line())
        return out

    def close(self) -> dict[str, object]:
        out = self.ask("end")
        self.proc.wait()
        return out


def stats(xs: list[float]) -> tuple[float, float, float]:
    q = statistics.quantiles(xs, n=100)
    return statistics.median(xs), q[98], max(xs)


def run(steps: int, repeats: int, baseline: str, chunk: int, old_crc: str = "python") -> None:
    load0 = os.getloadavg()
    la = f"{load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}"
    print(f"load average (1, 5, 15 min) at start: {la} on {os.cpu_count()} cores")
    frames = sample_frames(steps + CALIBRATION_STEPS)
    with tempfile.TemporaryDirectory(prefix="bench_control_step_") as tmp:
        tmpdir = Path(tmp)
        frames_file = tmpdir / "frames.pickle"
        frames_file.write_bytes(pickle.dumps(frames))
        trees: dict[str, Path] = {"new": REPO}
        if baseline != "none":
            try:
                trees = {"old": extract(baseline, tmpdir), "new": REPO}
            except (OSError, subprocess.CalledProcessError) as exc:
                print(f"baseline {baseline}: not available ({exc}); measuring the current code only")
        cpu: dict[str, list[float]] = {k: [] for k in trees}
        wall: dict[str, list[float]] = {k: [] for k in trees}
        summaries: dict[str, list[dict[str, object]]] = {k: [] for k in trees}
        for rep in range(repeats):
            # one process per code and run; they take turns chunk by chunk, so that both see
            # the same load (this machine's speed drifts by tens of % within seconds)
            children = {
                name: Child(tree, frames_file, python_crc=name == "old" and old_crc == "python")
                for name, tree in trees.items()
            }
            run_cpu: dict[str, list[float]] = {k: [] for k in trees}
            run_wall: dict[str, list[float]] = {k: [] for k in trees}
            for _ in range(0, steps, chunk):
                for name, c in children.items():
                    r = c.ask(str(chunk))
                    run_cpu[name] += r["cpu_us"]  # type: ignore[arg-type]
                    run_wall[name] += r["wall_us"]  # type: ignore[arg-type]
            for name, c in children.items():
                summaries[name].append(c.close())
                cs, ws = stats(run_cpu[name]), stats(run_wall[name])
                cpu[name] += run_cpu[name]
                wall[name] += run_wall[name]
                print(
                    f"run {rep + 1} {name:3s}: thread CPU median {cs[0]:6.1f} µs p99 {cs[1]:6.1f} µs"
                    f" max {cs[2]:7.1f} µs | wall median {ws[0]:6.1f} µs p99 {ws[1]:6.1f} µs"
                    f" max {ws[2]:7.1f} µs"
                )
    load1 = os.getloadavg()
    first = summaries["new"][0]
    print(
        f"\nscenario: leonard, armed in DEPTH_HOLD, held axes {first['held']}, controller"
        f" {first['controller']}, {steps} steps x {repeats} runs per code, in turns of {chunk} steps"
        f" ({first['saturated_steps']} steps with an axis saturated)"
    )
    if "old" in summaries:
        same = all(r["pwm_hash"] == first["pwm_hash"] for rs in summaries.values() for r in rs)
        where = summaries["old"][0]["autopilot"]
        print(f"old code: {baseline} (from {where}); PWM identical to the new code's: {same}")
    print(f"code | {'CPU median':>10s} | {'CPU p99':>8s} | {'wall median':>11s} | {'wall p99':>8s} | max RSS")
    for name in trees:
        c, w = stats(cpu[name]), stats(wall[name])
        rss = max(float(r["max_rss_mb"]) for r in summaries[name])  # type: ignore[arg-type]
        print(
            f"{name:4s} | {c[0]:7.1f} µs | {c[1]:5.1f} µs | {w[0]:8.1f} µs | {w[1]:5.1f} µs | {rss:.1f} MB"
            f"   (all {len(cpu[name])} steps, CRC {summaries[name][0]['crc']})"
        )
    print("target: thread-CPU p99 ≤ 50 µs")
    print(f"load average (1, 5, 15 min) at end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, help="git revision of the old code, or none")
    ap.add_argument("--chunk", type=int, default=500, help="steps per turn of each code")
    ap.add_argument(
        "--old-crc",
        choices=("python", "installed"),
        default="python",
        help="the old code's CRC: pymavlink's pure-Python one, as it ran then (default), or as installed",
    )
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--python-crc", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child is not None:
        sys.path.remove(str(Path(__file__).resolve().parent))  # import only the tree under test
        if a.python_crc:
            sys.modules["fastcrc"] = None  # type: ignore[assignment]  # pymavlink falls back
        serve(a.child)
    else:
        run(a.steps, a.repeats, a.baseline, max(1, min(a.chunk, a.steps)), a.old_crc)
