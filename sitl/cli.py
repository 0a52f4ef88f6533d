"""``autopilot-sitl``: the simulated plant behind the emulated firmware, on a serial device,
pseudo-terminal or socket, for a separately started ``autopilot run`` (docs/firmware-link.md).

Exit status: 0 after ``--duration-s``, EOF, SIGINT or SIGTERM; 2 for a bad argument, vehicle
file or scenario; 1 when the link cannot be opened.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import csv
import logging
import math
import signal
import sys
from collections.abc import Sequence
from typing import IO, TYPE_CHECKING, Any

from autopilot import eventloop
from autopilot.argtypes import number, seed
from autopilot.config import ConfigError, load_vehicle
from firmware_bridge.connection import parse_connection
from firmware_bridge.transport import open_stream
from sitl.plant import PlantDiverged

if TYPE_CHECKING:
    from sitl.disturbances import Event
    from sitl.faults import Fault
    from sitl.linkfaults import LinkEvent
    from sitl.simulator import Simulator

PROG = "autopilot-sitl"
TRUTH_COLUMNS = (
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "u_m_s",
    "v_m_s",
    "w_m_s",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description=(
            "Run the 6-DOF SITL plant behind an emulated microcontroller firmware that speaks the "
            "firmware-link contract (MAVLink 2: SCALED_PRESSURE, [LOCAL_POSITION_NED], SCALED_IMU "
            "per sample, HEARTBEAT and SYS_STATUS at 1 Hz; SERVO_OUTPUT_RAW and HEARTBEAT in). "
            "For a separately started `autopilot run`."
        ),
        epilog=(
            "link examples: pty:./ttyV0 (creates a pty, symlinks its slave there), "
            "serial:/dev/pts/5:115200, /dev/ttyUSB0, udpin:0.0.0.0:14560, udpout:127.0.0.1:14560, "
            "tcpin:0.0.0.0:5770, tcp:127.0.0.1:5770. "
            "Exit status: 0 on --duration-s, EOF, SIGINT or SIGTERM; 2 bad arguments, vehicle or "
            "scenario; 1 the link cannot be opened."
        ),
    )
    p.add_argument("--link", required=True, metavar="URL", help="connection string of the firmware link")
    p.add_argument(
        "--vehicle",
        default="leonard",
        metavar="NAME|FILE",
        help="vehicle name (configs/NAME.yaml) or file; its plant section is simulated (default: leonard)",
    )
    p.add_argument("--plant", metavar="FILE", help="take the plant truth from this file instead")
    p.add_argument(
        "--seed", type=seed, default=1, help="seed of the sensor noise, an integer >= 0 (default: 1)"
    )
    p.add_argument(
        "--pace",
        choices=("lockstep", "realtime"),
        default="realtime",
        help="realtime: a timer at the sample rate; lockstep: advance one period per command "
        "(as ArduPilot's JSON SITL; bit-for-bit repeatable) (default: realtime)",
    )
    p.add_argument(
        "--speed",
        type=number(0.0, 1000.0, lo_open=True),
        default=1.0,
        metavar="X",
        help="realtime pace: plant seconds per wall second (default: 1)",
    )
    p.add_argument(
        "--rate-hz",
        type=number(0.0, 1000.0, lo_open=True),
        metavar="HZ",
        help="sample rate (default: the plant's sensors.rate_hz, 20 Hz for leonard)",
    )
    p.add_argument(
        "--watchdog-s",
        type=number(0.0, 60.0, lo_open=True),
        metavar="S",
        help="no command for this long (wall clock) → every output neutral "
        "(default: the vehicle's autopilot.firmware.watchdog_s, 0.5 s)",
    )
    p.add_argument(
        "--copies",
        type=int,
        choices=(1, 2),
        default=None,
        help="each sample frame goes this many times (default: the vehicle's "
        "autopilot.firmware.copies, 2)",
    )
    p.add_argument(
        "--uart-pacing",
        action="store_true",
        help="deliver the firmware's bytes at the baud of a serial: --link (10 bits a byte), as a "
        "real UART would, instead of as fast as a pty takes them; a --rate-hz above what the baud "
        "carries is refused (default: off)",
    )
    p.add_argument("--system-id", type=int, default=None, metavar="ID", help="MAVLink system id (default: 1)")
    p.add_argument("--initial-yaw-deg", type=number(-360.0, 360.0), metavar="D", help="initial heading ψ(0)")
    p.add_argument("--initial-depth-m", type=number(-1.0, 1000.0), metavar="D", help="initial depth z(0)")
    p.add_argument(
        "--duration-s",
        type=number(0.0, lo_open=True),
        metavar="S",
        help="stop after this much plant time (default: run until SIGINT/SIGTERM or EOF)",
    )
    p.add_argument(
        "--scenario",
        metavar="NAME",
        help="one of the paper's scenarios (paper-reference, S1-C1, S1-C2, S2, …): its disturbances "
        "and initial state (explicit --initial-* options win)",
    )
    p.add_argument(
        "--fault",
        action="append",
        default=None,
        metavar="WHAT:KIND[=V]@T[+D]",
        help="inject a sensor or thruster fault at T s after arming, for D s (default: to the end); "
        "repeatable. WHAT is pressure, gyro, accel, mag (KIND freeze, nan, bias=V, drift=V per s, "
        "V in Pa, rad/s, m/s², gauss, one value or x,y,z) or thrusterN (KIND dead, weak=EFFICIENCY "
        "0..1), e.g. thruster5:dead@20, pressure:freeze@15+10, gyro:bias=0.01@5 (sitl/faults.py) "
        "(default: none)",
    )
    p.add_argument(
        "--truth-log", metavar="FILE.csv", help="write plant time, true η and ν each sample period"
    )
    p.add_argument(
        "--hil",
        metavar="udpin:HOST:PORT",
        help="firmware-in-the-loop: simulate only the plant, served on this UDP address to a real "
        "firmware (firmware/, rovfw-host) that owns the --link serial device or pty; lockstep with "
        "the firmware's sample clock (--pace and --speed do not apply) (default: the emulated firmware)",
    )
    p.add_argument(
        "--firmware-exec",
        metavar="PATH",
        help="with --hil: start this firmware (rovfw-host) on the --link serial path against the "
        "plant, and stop when it exits (default: wait for a separately started firmware)",
    )
    faults = p.add_argument_group(
        "link faults",
        "a noisy tether between the emulated firmware and the topside (sitl/linkfaults.py, "
        "docs/reliability.md), seeded by --seed; not with --hil",
    )
    rate = number(0.0, 1.0)
    faults.add_argument(
        "--corrupt-down",
        type=rate,
        default=0.0,
        metavar="RATE",
        help="probability that a vehicle → topside byte has one bit flipped, from boot "
        "(0.01: 1 %% of the bytes, ≈ 30 %% of the IMU samples lost) (default: 0)",
    )
    faults.add_argument(
        "--corrupt-up",
        type=rate,
        default=0.0,
        metavar="RATE",
        help="the same for topside → vehicle bytes (commands, heartbeats) (default: 0)",
    )
    faults.add_argument(
        "--latency-ms",
        type=number(0.0, 10000.0),
        default=0.0,
        metavar="MS",
        help="added delay each way, plant time, quantised to the sample period (default: 0)",
    )
    faults.add_argument(
        "--jitter-ms",
        type=number(0.0, 10000.0),
        default=0.0,
        metavar="MS",
        help="uniform ± spread of that delay; bytes stay in order (default: 0)",
    )
    faults.add_argument(
        "--drop-samples",
        type=rate,
        default=0.0,
        metavar="RATE",
        help="probability that the firmware sends no sample in a period (default: 0)",
    )
    faults.add_argument(
        "--link-cut",
        type=_cut,
        metavar="START_S:DURATION_S",
        help="cut the tether both ways for DURATION_S, START_S after arming (default: no cut)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log the firmware's state changes")
    return p


def _cut(text: str) -> tuple[float, float]:
    start, sep, duration = text.partition(":")
    try:
        t, d = float(start), float(duration)
    except ValueError:
        t = d = math.nan
    if not sep or not (math.isfinite(t) and math.isfinite(d) and t >= 0.0 and d > 0.0):
        raise argparse.ArgumentTypeError(f"expected START_S:DURATION_S, seconds >= 0 and > 0, got {text!r}")
    return t, d


def _fail(message: str) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return 2


class _TruthLog:
    def __init__(self, fh: IO[str]) -> None:
        self._fh = fh
        self._w = csv.writer(fh)
        self._w.writerow(TRUTH_COLUMNS)

    def __call__(self, sim: Simulator) -> None:
        s = sim.truth
        self._w.writerow(
            [repr(sim.time_s), *(repr(float(v)) for v in s.eta), *(repr(float(v)) for v in s.nu)]
        )


async def _run(args: argparse.Namespace) -> int:
    from sitl.firmware import UartPacedStream, run_firmware
    from sitl.plant import initial_eta
    from sitl.simulator import Simulator

    try:
        vehicle = load_vehicle(args.vehicle, args.plant)
    except ConfigError as exc:
        return _fail(str(exc))
    plant = vehicle.plant

    events: tuple[Event | Fault, ...] = ()
    link_events: tuple[LinkEvent, ...] = ()
    yaw_deg, depth_m = 0.0, 0.0
    if args.scenario is not None:
        try:
            from sitl.scenarios import get_scenario
        except ImportError as exc:
            return _fail(f"--scenario: scenarios are not available ({exc})")
        try:
            scenario = get_scenario(args.scenario)
        except (KeyError, ValueError, LookupError) as exc:
            return _fail(f"--scenario: {exc.args[0] if exc.args else exc}")
        events = scenario.events_for(plant)
        link_events = scenario.link_faults
        yaw_deg, depth_m = scenario.initial_yaw_deg, scenario.initial_depth_m
    if args.fault:
        from sitl.faults import parse_fault

        try:
            events = (*events, *(parse_fault(f) for f in args.fault))
        except ValueError as exc:
            return _fail(f"--fault: {exc}")
    if args.initial_yaw_deg is not None:
        yaw_deg = args.initial_yaw_deg
    if args.initial_depth_m is not None:
        depth_m = args.initial_depth_m
    system_id = args.system_id if args.system_id is not None else vehicle.autopilot.system_id
    if not 1 <= system_id <= 255:
        return _fail(f"--system-id: expected an integer in [1, 255], got {system_id}")

    try:
        spec = parse_connection(args.link)
    except ValueError as exc:
        return _fail(f"--link: {exc}")
    rate_hz = args.rate_hz if args.rate_hz is not None else plant.sensors.rate_hz
    watchdog_s = args.watchdog_s if args.watchdog_s is not None else vehicle.autopilot.firmware_watchdog_s
    copies = args.copies if args.copies is not None else vehicle.autopilot.firmware_copies
    if spec.kind == "serial" and spec.baud:
        from firmware_bridge.budget import rate_error

        sensors = plant.sensors
        why = rate_error(
            rate_hz, spec.baud, position_hz=sensors.position.rate_hz if sensors.position.enabled else 0.0,
            sample_copies=copies, command_copies=copies,
        )  # fmt: skip
        if why is not None and args.uart_pacing:
            return _fail(f"--rate-hz: {why}")
        if why is not None:
            print(f"{PROG}: warning: {why}; a real tether would drop samples", file=sys.stderr)
    elif args.uart_pacing:
        return _fail(f"--uart-pacing: needs a serial: --link with a baud, got {args.link!r}")

    try:
        sim = Simulator(
            plant,
            seed=args.seed,
            eta0=initial_eta(plant, depth_m, math.radians(yaw_deg)),
            events=events,
        )
    except ValueError as exc:  # a fault on a thruster the plant does not have
        return _fail(f"--fault: {exc}")

    link_faults = link_faults_from_args(args, link_events, system_id)
    if args.hil is not None or args.firmware_exec is not None:
        if link_faults is not None:
            return _fail("link faults: not with --hil (the real firmware owns the tether)")
        from sitl.hil import run_hil_cli

        return await run_hil_cli(args, vehicle, sim, spec, rate_hz=rate_hz, watchdog_s=watchdog_s,
                                 system_id=system_id, truth_log=_TruthLog)  # fmt: skip
    try:
        stream = await open_stream(spec, flush_input=False)  # keep the topside's first HEARTBEAT
    except (OSError, ValueError) as exc:
        print(f"{PROG}: error: cannot open the link: {exc}", file=sys.stderr)
        return 1
    if args.uart_pacing:
        assert spec.baud is not None
        stream = UartPacedStream(stream, spec.baud)

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)

    scen = f", scenario {args.scenario}" if args.scenario else ""
    print(
        f"{PROG}: link {stream.description}, pace {args.pace}, seed {args.seed}, vehicle {vehicle.name}, "
        f"{rate_hz:g} Hz, copies {copies}, watchdog {watchdog_s:g} s{scen}",
        file=sys.stderr,
        flush=True,
    )
    with contextlib.ExitStack() as stack:
        truth = None
        if args.truth_log:
            try:
                fh = stack.enter_context(open(args.truth_log, "w", newline="", encoding="utf-8"))
            except OSError as exc:
                await stream.close()
                return _fail(f"--truth-log: cannot write {args.truth_log}: {exc.strerror}")
            truth = _TruthLog(fh)
        diverged: PlantDiverged | None = None
        try:
            stats = await run_firmware(
                stream,
                sim,
                pace=args.pace,
                rate_hz=rate_hz,
                pwm=plant.thrusters.pwm,
                watchdog_s=watchdog_s,
                duration_s=args.duration_s,
                speed=args.speed,
                system_id=system_id,
                stop=stop,
                on_sample=truth,
                link_faults=link_faults,
                sample_copies=copies,
            )
        except* PlantDiverged as group:
            diverged = group.exceptions[0]  # type: ignore[assignment]
        if diverged is not None:
            with contextlib.suppress(OSError):
                await stream.close()
            print(f"{PROG}: error: at {sim.time_s:.2f} s of plant time {diverged}", file=sys.stderr)
            return 1
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.remove_signal_handler(sig)
    print(
        f"{PROG}: {stats.stop_reason}: {stats.samples_sent} samples, {stats.sim_time_s:.2f} s of plant time "
        f"in {stats.wall_s:.2f} s, {stats.commands_received} commands, "
        f"{stats.watchdog_trips} watchdog trips, {stats.lockstep_timeouts} lockstep timeouts"
        + f", {stats.unanswered_samples} samples unanswered"
        + (f", {stats.dropped_writes} samples nobody read" if stats.dropped_writes else "")
        + (f", {stream.overruns} UART overruns" if isinstance(stream, UartPacedStream) else "")
        + ("" if link_faults is None else f", link faults {link_faults.summary()}"),
        file=sys.stderr,
    )
    return 0



def link_faults_from_args(args: argparse.Namespace, events: Sequence[Any] = (), system_id: int = 1) -> Any:
    """The tether's faults from the link-fault options (and a scenario's link events), seeded by
    ``--seed``; None for a clean tether."""
    from sitl.linkfaults import LinkFaults

    return LinkFaults.from_options(
        seed=args.seed,
        corrupt_down=args.corrupt_down,
        corrupt_up=args.corrupt_up,
        latency_ms=args.latency_ms,
        jitter_ms=args.jitter_ms,
        drop_samples=args.drop_samples,
        cut=args.link_cut,
        events=tuple(events),
        system_id=system_id,
    )

def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format=f"{PROG}: %(message)s",
        stream=sys.stderr,
    )
    try:
        return eventloop.run(_run(args))
    except eventloop.EventLoopError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # a second Ctrl-C before the handler is installed
        return 0


if __name__ == "__main__":
    sys.exit(main())
