"""Benchmark: peak memory (VmHWM, max RSS) of the autopilot process and of its SITL child.

Two cases, each a real subprocess; /proc/PID/status of the autopilot process and of the SITL
(its child) is read every 20 ms while they run, and the last VmHWM before exit is the peak
(VmHWM only grows; up to 20 ms of growth could be missed at the very end):

1. a lockstep scenario, ``autopilot scenario paper-reference --controller rac --json -``, over
   ``--runs`` runs (median and max: with few runs the max is the upper tail, not a p99);
2. ``autopilot sim --serve --speed 5`` with a pymavlink ground station connected for
   ``--serve-s`` seconds: it fetches every parameter and the mission, then arms, switches to
   DEPTH_HOLD (the RAC holds depth and heading) and listens to the telemetry;
3. with ``--hour-s S`` (off by default; issue 9 asks for 3600): ``autopilot sim --speed max
   --mission LOOP`` in lockstep, LOOP being ``configs/missions/paper_reference.txt`` with a
   DO_JUMP back to its first item, repeated forever (~57 s a lap). The service's VmRSS is read
   once ``--warmup-s`` of plant time has been flown (the progress line's ``t``), every
   ``--report-s`` of plant time (a progress line), and ``S`` later, when the bench stops the
   service with SIGTERM; it prints both, the growth, and the peak (VmHWM), against the targets
   (growth ≤ 2 MB, peak ≤ 80 MB).

    python bench/bench_memory.py [--runs 3] [--serve-s 10] [--skip-serve] [--skip-scenario]
                                 [--hour-s 3600 --warmup-s 60 --report-s 300]

``wait4`` gives one more figure per scenario run: the max RSS over the autopilot *and* its reaped
SITL (the kernel does not tell the two apart there), printed as a cross-check.
"""

from __future__ import annotations

import argparse
import os
import re
import select
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from bench_lockstep import Poller, autopilot_command, machine_notes, read_status_kb, run_scenario

os.environ["MAVLINK20"] = "1"  # before mavutil is imported: it picks MAVLink 1 otherwise
from pymavlink import mavutil

MODE_DEPTH_HOLD = 2  # ArduSub ALT_HOLD, autopilot.gcs.modes.Mode.DEPTH_HOLD
PAPER_MISSION = Path(__file__).resolve().parent.parent / "configs" / "missions" / "paper_reference.txt"
LOOP_JUMP = "# {seq}: DO_JUMP to item 1, forever (param2 = -1)\n{seq}\t0\t2\t177\t1\t-1\t0\t0\t0\t0\t0\t1\n"
"""QGC WPL 110: seq, current, frame MISSION, MAV_CMD_DO_JUMP, param1 target seq, param2 repeat."""
PROGRESS_T = re.compile(rb"^ t +(-?[0-9.]+) s ")
"""The time on ``autopilot sim``'s progress line (written every second of plant time)."""
TARGET_GROWTH_MB = 2.0
TARGET_PEAK_MB = 80.0


def reap(proc: subprocess.Popen[bytes]) -> int:
    """Its exit code, waiting up to 20 s after it was asked to stop, then killing it."""
    try:
        return proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def fmt_mb(values: list[float]) -> str:
    if not values:
        return "        ?"
    if len(values) == 1:
        return f"{values[0]:8.1f} MB"
    return f"{statistics.median(values):8.1f} MB (max {max(values):.1f}, min {min(values):.1f})"


def scenario_memory(runs: int, scenario: str, controller: str) -> None:
    print(
        f"\nlockstep scenario: autopilot scenario {scenario} --controller {controller} --json -, {runs} runs"
    )
    ap, sitl, tree = [], [], []
    for k in range(runs):
        r = run_scenario(scenario, controller)
        ap.append(r.autopilot_hwm_mb)
        tree.append(r.maxrss_tree_mb)
        if r.sitl_hwm_mb is not None:
            sitl.append(r.sitl_hwm_mb)
        s = f"{r.sitl_hwm_mb:.1f}" if r.sitl_hwm_mb is not None else "?"
        print(
            f"  run {k + 1}: autopilot VmHWM {r.autopilot_hwm_mb:.1f} MB, SITL VmHWM {s} MB,"
            f" wait4 max RSS (either) {r.maxrss_tree_mb:.1f} MB, rc {r.returncode}",
            flush=True,
        )
    print(f"  autopilot process peak (VmHWM), median: {fmt_mb(ap)}")
    print(f"  SITL process peak (VmHWM), median:      {fmt_mb(sitl)}")
    print(f"  wait4 ru_maxrss (max of the two):       {fmt_mb(tree)}")


class StderrLines:
    """The service's stderr, read by a thread, to wait for its "serving" line."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        self.serving = threading.Event()
        self._proc = proc
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self._proc.stderr is not None
        for line in self._proc.stderr:
            self.lines.append(line.rstrip())
            if line.startswith("serving "):
                self.serving.set()


def command_ack(conn: mavutil.mavfile, command: int, timeout_s: float = 5.0) -> int | None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
        if m is not None and m.command == command:
            return int(m.result)
    return None


def ground_station(port: int, serve_s: float, stop: threading.Event) -> dict[str, object]:
    """A pymavlink client on udpin:PORT for ``serve_s`` seconds from the first heartbeat."""
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    out: dict[str, object] = {}
    try:
        hb = conn.wait_heartbeat(timeout=30)
        if hb is None:
            out["error"] = "no heartbeat within 30 s"
            return out
        t_end = time.monotonic() + serve_s
        sysid, compid = conn.target_system, conn.target_component
        conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        conn.mav.param_request_list_send(sysid, compid)
        params: set[str] = set()
        total = None
        deadline = min(t_end, time.monotonic() + 8.0)
        while time.monotonic() < deadline and (total is None or len(params) < total):
            m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
            if m is not None:
                params.add(m.param_id)
                total = m.param_count
        out["params"] = f"{len(params)}/{total}"
        conn.mav.mission_request_list_send(sysid, compid)
        mc = conn.recv_match(type="MISSION_COUNT", blocking=True, timeout=3)
        out["mission_count"] = None if mc is None else mc.count
        conn.mav.command_long_send(
            sysid, compid, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )
        out["arm_ack"] = command_ack(conn, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
        conn.mav.command_long_send(
            sysid,
            compid,
            mavutil.mavlink.MAV_CMD_DO_SET_MODE,
            0,
            mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            MODE_DEPTH_HOLD,
            0,
            0,
            0,
            0,
            0,
        )
        out["mode_ack"] = command_ack(conn, mavutil.mavlink.MAV_CMD_DO_SET_MODE)
        counts: dict[str, int] = {}
        next_hb = 0.0
        while time.monotonic() < t_end and not stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                conn.mav.heartbeat_send(
                    mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
                )
                next_hb = now + 1.0
            m = conn.recv_match(blocking=True, timeout=0.2)
            if m is not None:
                counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
        out["telemetry_msgs"] = sum(counts.values())
        out["telemetry_types"] = len(counts)
    finally:
        conn.close()
    return out


def serve_memory(serve_s: float, speed: float) -> int:
    port = free_udp_port()
    print(
        f"\nautopilot sim --serve --speed {speed:g} --gcs udpout:127.0.0.1:PORT, a pymavlink ground station"
        f" connected for {serve_s:g} s (params, mission, arm, DEPTH_HOLD, telemetry)"
    )
    with tempfile.TemporaryDirectory(prefix="bench-memory-") as state_dir:
        args = [*autopilot_command(), "sim", "--serve", "--speed", f"{speed:g}"]
        args += ["--gcs", f"udpout:127.0.0.1:{port}", "--state-dir", state_dir]
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        poller = Poller(proc.pid).start()
        err = StderrLines(proc)
        gcs: dict[str, object] = {}
        try:
            if not err.serving.wait(30.0):
                print(f"  the service did not start: {err.lines[-10:]}")
                return 1
            stop = threading.Event()
            gcs = ground_station(port, serve_s, stop)
            poller.poll_once()  # a last reading of both while they are still running
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
            rc = reap(proc)
            poller.stop()
        wall = time.perf_counter() - t0
    ap = poller.autopilot
    print(f"  ground station: {gcs}")
    print(f"  service ran {wall:.1f} s, exit {rc}")
    print(f"  autopilot process peak (VmHWM): {ap.hwm_kb / 1024:8.1f} MB  (last {ap.rss_kb / 1024:.1f} MB)")
    if poller.sitl is not None:
        s = poller.sitl
        print(f"  SITL process peak (VmHWM):      {s.hwm_kb / 1024:8.1f} MB  (last {s.rss_kb / 1024:.1f} MB)")
    else:
        print("  SITL process: not seen")
    sitl_cpu_s = poller.sitl.cpu_s if poller.sitl else float("nan")
    print(f"  CPU over the run: autopilot {ap.cpu_s:.2f} s, SITL {sitl_cpu_s:.2f} s")
    return 0 if rc == 0 and "error" not in gcs else 1


def loop_mission(folder: str) -> str:
    """The paper-reference mission file with a DO_JUMP back to its first item, forever."""
    text = PAPER_MISSION.read_text(encoding="utf-8")
    seq = sum(1 for line in text.splitlines() if line.strip() and not line.startswith(("#", "QGC")))
    path = os.path.join(folder, "paper_reference_loop.txt")
    with open(path, "w", encoding="utf-8") as f:
        f.write(text.rstrip("\n") + "\n" + LOOP_JUMP.format(seq=seq))
    return path


def mb(kb: int) -> str:
    return f"{kb / 1024:.1f} MB"


def hour_memory(hour_s: float, warmup_s: float, report_s: float, controller: str) -> int:
    """``autopilot sim --speed max`` flying the looped mission for ``warmup_s + hour_s`` of plant
    time; VmRSS of the service at ``warmup_s`` and ``hour_s`` later."""
    end_s = warmup_s + hour_s
    port = free_udp_port()
    print(
        f"\nlockstep, a repeating mission: autopilot sim --speed max --mission LOOP --controller {controller}"
        f" (the paper reference + DO_JUMP forever), VmRSS at t = {warmup_s:g} s and {hour_s:g} s later"
    )
    with tempfile.TemporaryDirectory(prefix="bench-memory-hour-") as tmp, tempfile.TemporaryFile() as out:
        args = [*autopilot_command(), "sim", "--speed", "max", "--mission", loop_mission(tmp)]
        args += ["--controller", controller, "--gcs", f"udpout:127.0.0.1:{port}"]
        t0 = time.monotonic()
        proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.PIPE)
        poller = Poller(proc.pid, period_s=0.5).start()
        assert proc.stderr is not None
        fd = proc.stderr.fileno()
        deadline = t0 + 120.0 + end_s / 5.0  # slower than 5x real time is a failure
        start: dict[str, int] = {}
        end: dict[str, int] = {}
        sitl_start: dict[str, int] = {}
        sitl_end: dict[str, int] = {}
        rss_seen: list[int] = []
        next_report_s = warmup_s
        last_t_s = -1.0
        buf = b""
        tail: list[bytes] = []
        while time.monotonic() < deadline:
            ready, _, _ = select.select([fd], [], [], 1.0)
            if not ready:
                continue
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            *lines, buf = re.split(rb"[\r\n]", buf + chunk)
            for line in lines:
                m = PROGRESS_T.match(line)
                if m is None:
                    if line.strip():
                        tail = [*tail[-9:], line]
                    continue
                last_t_s = float(m[1])
                if last_t_s < warmup_s or end:
                    continue
                st = read_status_kb(proc.pid)
                if "VmRSS" in st:
                    rss_seen.append(st["VmRSS"])
                sitl_pid = poller.sitl.pid if poller.sitl is not None else None
                if not start:
                    start = st
                    sitl_start = read_status_kb(sitl_pid) if sitl_pid else {}
                if last_t_s >= next_report_s:
                    s_rss = read_status_kb(sitl_pid).get("VmRSS", 0) if sitl_pid else 0
                    print(
                        f"  t {last_t_s:7.0f} s  wall {time.monotonic() - t0:6.1f} s  autopilot VmRSS"
                        f" {mb(st.get('VmRSS', 0))}, VmHWM {mb(st.get('VmHWM', 0))}; SITL VmRSS {mb(s_rss)}"
                        f"  loadavg {os.getloadavg()[0]:.2f}",
                        flush=True,
                    )
                    next_report_s += report_s
                if last_t_s >= end_s:
                    end = st
                    sitl_end = read_status_kb(sitl_pid) if sitl_pid else {}
                    proc.send_signal(signal.SIGTERM)
        wall_s = time.monotonic() - t0
        if proc.poll() is None and not end:
            proc.kill()
        rc = reap(proc)
        poller.stop()
        out.seek(0)
        stdout = out.read().decode("utf-8", "replace")
    if not start or not end:
        print(
            f"  FAILED: the flight reached t = {last_t_s:.0f} s of {end_s:g} s in {wall_s:.0f} s, exit {rc}"
        )
        print("  " + "\n  ".join(x.decode("utf-8", "replace") for x in tail))
        return 1
    flew = next((line for line in stdout.splitlines() if line.startswith("flew ")), "(no summary line)")
    head, sep, reached = flew.partition(", items reached ")
    if sep:  # the list of items reached: two a lap
        flew = f"{head}, {reached.count(',') + 1} items reached"
    print(
        f"  stopped by SIGTERM at t = {last_t_s:.0f} s after {wall_s:.1f} s of wall time, exit {rc}: {flew}"
    )
    growth_kb = end["VmRSS"] - start["VmRSS"]
    peak_kb = max(poller.autopilot.hwm_kb, end.get("VmHWM", 0))
    grew = "met" if growth_kb / 1024 <= TARGET_GROWTH_MB else "NOT met"
    peaked = "met" if peak_kb / 1024 <= TARGET_PEAK_MB else "NOT met"
    print(f"  autopilot VmRSS at the start (t = {warmup_s:g} s): {mb(start['VmRSS'])} ({start['VmRSS']} kB)")
    print(f"  autopilot VmRSS at the end (t = {end_s:g} s):  {mb(end['VmRSS'])} ({end['VmRSS']} kB)")
    print(
        f"  growth over {hour_s:g} s of plant time: {growth_kb / 1024:+.2f} MB ({growth_kb:+d} kB);"
        f" target ≤ {TARGET_GROWTH_MB:g} MB: {grew}"
    )
    print(f"  VmRSS after the warm-up, min / max: {mb(min(rss_seen))} / {mb(max(rss_seen))}")
    print(f"  autopilot process peak (VmHWM):     {mb(peak_kb)}; target ≤ {TARGET_PEAK_MB:g} MB: {peaked}")
    if sitl_start and sitl_end:
        s_growth_mb = (sitl_end["VmRSS"] - sitl_start["VmRSS"]) / 1024
        print(
            f"  SITL process peak (VmHWM):          {mb(sitl_end.get('VmHWM', 0))};"
            f" VmRSS {mb(sitl_start['VmRSS'])} → {mb(sitl_end['VmRSS'])} ({s_growth_mb:+.2f} MB)"
        )
    print(f"  loadavg at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    # a forever-repeating mission never finishes: stopped, `autopilot sim` exits 1 ("not completed")
    return 0 if rc in (0, 1) and flew.startswith("flew ") else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="lockstep scenario runs (default 3)")
    ap.add_argument("--scenario", default="paper-reference")
    ap.add_argument("--controller", default="rac")
    ap.add_argument("--serve-s", type=float, default=10.0, help="GCS connected this long (default 10)")
    ap.add_argument("--speed", type=float, default=5.0, help="--speed of autopilot sim --serve (default 5)")
    ap.add_argument("--skip-scenario", action="store_true")
    ap.add_argument("--skip-serve", action="store_true")
    ap.add_argument(
        "--hour-s", type=float, default=0.0, help="plant time of the repeating-mission case (default 0: off)"
    )
    ap.add_argument("--warmup-s", type=float, default=60.0, help="plant time before the first reading (60)")
    ap.add_argument("--report-s", type=float, default=300.0, help="a progress line every (default 300)")
    a = ap.parse_args(argv)
    print(f"bench_memory: {machine_notes()}")
    rc = 0
    if not a.skip_scenario:
        scenario_memory(max(1, a.runs), a.scenario, a.controller)
    if not a.skip_serve:
        rc |= serve_memory(max(0.5, a.serve_s), a.speed)
    if a.hour_s > 0:
        rc |= hour_memory(a.hour_s, max(0.0, a.warmup_s), max(1.0, a.report_s), a.controller)
    return rc


if __name__ == "__main__":
    sys.exit(main())
