"""`autopilot` command line: run (the service on hardware), sim, scenario, mission."""

from __future__ import annotations

import argparse
import asyncio
import functools
import json
import logging
import math
import os
import signal
import sys
from pathlib import Path
from typing import Any

from autopilot import eventloop
from autopilot.argtypes import count, number, seed
from autopilot.cli_checks import (
    DefaultsHelpFormatter,
    UsageError,
    check_links,
    check_module,
    check_output_file,
    ensure_dir,
)
from autopilot.config import CONTROLLERS, ConfigError, VehicleConfig, load_vehicle
from autopilot.install_unit import add_install_unit_command, install_unit_command
from autopilot.oplog import LOG_LEVELS, configure_logging
from autopilot.state import (
    add_params_command,
    log_saved_differences,
    params_command,
    run_log_dir,
    run_state_dir,
    sim_state_dir,
)

TABLE_III = {
    # Table III of the paper: RAC on the real Leonard ROV (depth m, yaw rad).
    "S1-C1": {"z": (3.19e-2, 1.05, 6.14e-2), "yaw": (3.84e-2, 9.56e-1, 7.74e-1)},
    "S1-C2": {"z": (1.58e-2, 5.71e-1, 1.50e-2), "yaw": (9.08e-2, 2.46, 5.07e-1)},
    "S2": {"z": (3.90e-2, 2.31, 9.16e-2), "yaw": (7.99e-2, 1.58, 3.48e-1)},
}

EXIT_USAGE = 2


def _fail(message: str) -> int:
    print(f"autopilot: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def _fail_run(message: str) -> int:
    print(f"autopilot: error: {message}", file=sys.stderr)
    return 1


def _speed(value: str) -> float:
    if value == "max":
        return math.inf
    try:
        v = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0 or 'max', got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0 or 'max', got {value!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="autopilot",
        description="Autopilot for tethered ROVs flying the robust adaptive controller (RAC).",
        formatter_class=DefaultsHelpFormatter,
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log debug messages (--log-level debug)")
    p.add_argument(
        "--log-level",
        choices=LOG_LEVELS,
        help="least severe log messages shown on stderr (default: info for run, warning otherwise)",
    )
    sub = p.add_subparsers(
        dest="command",
        required=True,
        metavar="COMMAND",
        parser_class=functools.partial(argparse.ArgumentParser, formatter_class=DefaultsHelpFormatter),
    )

    run = sub.add_parser("run", help="the service on the vehicle's serial link (what systemd starts)")
    run.add_argument(
        "--config", required=True, metavar="FILE", help="vehicle file (YAML), e.g. configs/leonard.yaml"
    )
    run.add_argument(
        "--link",
        metavar="URL",
        help="firmware link, overrides autopilot.firmware.link (serial:/dev/ttyACM0:115200)",
    )
    run.add_argument("--mission", metavar="FILE", help="mission file (QGC WPL 110 or .plan) to fly")
    run.add_argument(
        "--arm", action="store_true", help="bench testing: arm and start the mission once depth is calibrated"
    )
    run.add_argument("--controller", choices=CONTROLLERS, help="override autopilot.controller")
    run.add_argument("--exit-when-done", action="store_true", help="exit 0 when the mission is finished")
    _gcs_options(
        run,
        default_help="default: autopilot.gcs.links of the config",
        state_help="default: $STATE_DIRECTORY (systemd), else autopilot.state_dir",
        log_help="default: $LOGS_DIRECTORY (systemd), else STATE_DIR/logs",
    )

    sim = sub.add_parser(
        "sim",
        help="fly the built-in SITL over a real pseudo-terminal",
        description="Start autopilot-sitl (its own process) on the slave end of a pseudo-terminal "
        "pair and fly it through the same bridge code `autopilot run` uses on a serial port: by "
        "default the paper's reference mission in real time, with a progress line and the "
        "performance table. --serve flies nothing and waits for a ground station. State "
        "(parameters, the accepted mission) is a fresh temporary folder unless --state-dir is given.",
    )
    sim.add_argument(
        "--vehicle", default="leonard", metavar="FILE", help="what the autopilot believes (default: leonard)"
    )
    sim.add_argument(
        "--plant", metavar="FILE", help="simulated truth (default: the vehicle file's plant section)"
    )
    sim.add_argument(
        "--mission", metavar="FILE", help="mission file (default: the paper's reference mission)"
    )
    sim.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        metavar="N|max",
        help="1 = real time (default), N = N× paced, max = lockstep as fast as possible",
    )
    sim.add_argument("--controller", choices=CONTROLLERS, help="override autopilot.controller")
    sim.add_argument(
        "--seed", type=seed, metavar="N", default=1, help="SITL noise seed, an integer >= 0 (default 1)"
    )
    sim.add_argument(
        "--initial-yaw-deg",
        type=number(-360.0, 360.0),
        default=None,
        metavar="DEG",
        help="initial heading of the vehicle, degrees (default: the scenario's −20, or 0 with --mission)",
    )
    sim.add_argument("--quiet", action="store_true", help="no progress line")
    sim.add_argument(
        "--serve",
        action="store_true",
        help="fly nothing: wait disarmed for a ground station until SIGINT/SIGTERM",
    )
    _gcs_options(
        sim,
        default_help=f"default: {DEFAULT_SIM_GCS}, where QGroundControl listens",
        state_help="default: a fresh temporary folder, forgotten at exit",
        log_help="default: STATE_DIR/logs with --state-dir, else no .tlog",
    )

    sc = sub.add_parser("scenario", help="one of the paper's scenarios in lockstep, with performance indices")
    sc.add_argument("name", help="paper-reference, S1-C1, S1-C2 or S2")
    sc.add_argument("--controller", choices=CONTROLLERS, default="rac", help="the control law to fly")
    sc.add_argument("--vehicle", default="leonard", metavar="FILE", help="what the autopilot believes")
    sc.add_argument(
        "--plant", metavar="FILE", help="simulated truth (default: the vehicle file's plant section)"
    )
    sc.add_argument("--seed", type=seed, default=1, help="SITL noise seed, an integer >= 0 (default 1)")
    sc.add_argument("--json", metavar="PATH|-", help="write the result as JSON ('-' for stdout)")
    sc.add_argument(
        "--plot", metavar="PATH", help="plot depth and yaw tracking to PATH (needs the 'plot' extra)"
    )

    _robustness_commands(sub)

    from autopilot.keygen import add_parser as add_keygen

    add_keygen(sub)
    add_params_command(sub)
    add_install_unit_command(sub)

    mi = sub.add_parser("mission", help="upload or download a mission over MAVLink (a small ground station)")
    mi.add_argument("action", choices=("upload", "download"), help="send FILE, or fetch into FILE")
    mi.add_argument("file", metavar="FILE", help="QGC WPL 110 (.txt, .waypoints) or QGroundControl .plan")
    mi.add_argument(
        "--gcs", required=True, metavar="URL", help="how to reach the vehicle, e.g. udpin:0.0.0.0:14550"
    )
    mi.add_argument(
        "--timeout-s",
        type=number(0.0, lo_open=True),
        default=30,
        help="give up after this long (default 30 s)",
    )
    return p


DEFAULT_SIM_GCS = "udpout:127.0.0.1:14550"


def _workers_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--workers",
        type=count(1, 512),
        metavar="N",
        help="local worker processes (default: one per core)",
    )
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run on this Dask distributed scheduler instead of local processes (the 'cluster' extra)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _robustness_commands(sub: Any) -> None:
    """campaign, tune and report: plant families, robust tuning, the HTML report."""
    ca = sub.add_parser(
        "campaign",
        help="fly a plant family × scenarios × controllers × seeds; resumable results and a summary",
        description="Fly every run of a campaign spec (plant family × scenarios × controllers × seeds) "
        "in lockstep and summarise RMSE per controller and scenario (p50, p90, max, ratio to the "
        "nominal plant). Finished runs in OUT/runs.csv are not flown again.",
    )
    ca.add_argument(
        "spec", metavar="SPEC", help="campaign spec (YAML), e.g. configs/campaigns/leonard-test.yaml"
    )
    ca.add_argument("--out", metavar="DIR", help="results folder (default: campaigns/<spec name>)")
    ca.add_argument("--n", type=count(1, 100000), metavar="N", help="override the spec's family size")
    ca.add_argument("--controllers", metavar="LIST", help="override the spec's controllers (comma-separated)")
    _workers_options(ca)

    tu = sub.add_parser(
        "tune",
        help="tune a controller's z and yaw (or roll and pitch) gains for p90 RMSE over a training family",
        description="Robust tuning (autopilot/tune.py): Optuna's TPE minimises the p90 RMSE over "
        "training plants (seed 1) under an energy cap shared by every law; writes a gains block for "
        "the vehicle file and a record of how it was found.",
    )
    tu.add_argument(
        "--vehicle", default="leonard", metavar="FILE", help="vehicle file or name (default leonard)"
    )
    tu.add_argument("--controller", required=True, choices=CONTROLLERS, help="the law to tune")
    tu.add_argument("--family", default="standard", metavar="SPEC", help="family spec (default: standard)")
    tu.add_argument(
        "--axes",
        default="z,yaw",
        choices=("z,yaw", "roll,pitch"),
        metavar="z,yaw|roll,pitch",
        help="the axes searched (default z,yaw, the paper's; roll,pitch: the attitude held level, "
        "scored on the true roll and pitch RMSE; the other axes keep the vehicle file's gains)",
    )
    tu.add_argument(
        "--trials",
        type=count(0, 100000),
        default=30,
        metavar="N",
        help="trials (default 30; 0 with --storage re-checks a study's winner without searching)",
    )
    tu.add_argument(
        "--plants",
        type=count(1, 10000),
        default=10,
        metavar="N",
        help="training plants searched (default 10)",
    )
    tu.add_argument(
        "--check",
        type=count(0, 10000),
        default=0,
        metavar="N",
        help="further training plants the winner is flown on (default 0)",
    )
    tu.add_argument("--storage", metavar="URL", help="Optuna storage (default: sqlite in --out, resumable)")
    tu.add_argument(
        "--out",
        default="configs/tuning",
        metavar="DIR",
        help="records folder (default configs/tuning); an attitude search keeps the depth and yaw"
        " reference of the last record there when it has the same depth and yaw gains",
    )
    tu.add_argument("--apply", action="store_true", help="write the tuned gains into the vehicle file")
    tu.add_argument("--doc", metavar="PATH", help="regenerate this tuning doc from every record in --out")
    tu.add_argument(
        "--gains",
        metavar="LIST",
        help="search only these gains (comma-separated), the others kept at the vehicle file's: a"
        " stage from tuned gains (default: every gain of the law)",
    )
    tu.add_argument(
        "--from-scratch",
        action="store_true",
        help="do not make the vehicle file's gains the first trial of a new study",
    )
    _workers_options(tu)

    re_ = sub.add_parser(
        "report",
        help="one self-contained HTML report: scenarios per controller, Table III, claims, campaigns",
        description="Fly every paper scenario per controller, compare with Table III, check the "
        "paper's Section V claims and summarise robustness campaigns, into one HTML file that opens "
        "offline.",
    )
    re_.add_argument(
        "--vehicle", default="leonard", metavar="FILE", help="vehicle file or name (default leonard)"
    )
    re_.add_argument(
        "--out", default="report.html", metavar="PATH", help="the HTML file (default report.html)"
    )
    re_.add_argument(
        "--seed", type=seed, default=1, metavar="N", help="SITL seed of the scenario flights (default 1)"
    )
    re_.add_argument(
        "--campaign",
        action="append",
        metavar="DIR",
        help="a campaign results folder to summarise (repeatable)",
    )
    re_.add_argument(
        "--controllers",
        metavar="LIST",
        help=f"controllers to fly (comma-separated; default all: {','.join(CONTROLLERS)})",
    )
    re_.add_argument(
        "--scenarios",
        metavar="LIST",
        help="paper scenarios to fly (comma-separated; default all: paper-reference,S1-C1,S1-C2,S2)",
    )
    _workers_options(re_)


def _gcs_options(p: argparse.ArgumentParser, default_help: str, state_help: str, log_help: str) -> None:
    p.add_argument(
        "--gcs",
        action="append",
        metavar="URL",
        help=f"ground-station link (udpin:, udpout:, tcpin:, tcp:, serial:), repeatable; {default_help}",
    )
    p.add_argument(
        "--state-dir",
        metavar="DIR",
        help=f"parameters and the accepted mission ({state_help})",
    )
    p.add_argument("--log-dir", metavar="DIR", help=f"where .tlog flight logs go ({log_help})")
    p.add_argument("--no-tlog", action="store_true", help="record no .tlog")
    p.add_argument(
        "--tlog-firmware",
        action="store_true",
        help="also record the firmware link's frames, in a firmware-*.tlog beside the GCS log",
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing on every GCS link with this key file (autopilot keygen); "
        "default: autopilot.gcs.signing.key_file, else unsigned",
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    configure_logging(args.log_level, verbose=args.verbose, service=args.command == "run")
    try:
        if args.command == "sim":
            return _cmd_sim(args)
        if args.command == "scenario":
            return _cmd_scenario(args)
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "keygen":
            from autopilot.keygen import cmd_keygen

            return cmd_keygen(args)
        if args.command == "mission":
            return _cmd_mission(args)
        if args.command in ("campaign", "tune", "report"):
            return _cmd_robustness(args)
        if args.command == "params":
            return params_command(args)
        if args.command == "install-unit":
            return install_unit_command(args)
    except (ConfigError, UsageError, eventloop.EventLoopError) as exc:
        return _fail(str(exc))
    except KeyboardInterrupt:
        return 130
    return _fail(f"unknown command {args.command!r}")


# --------------------------------------------------------------------------- sim / scenario


def _cmd_robustness(args: argparse.Namespace) -> int:
    try:
        if args.command == "campaign":
            from autopilot.campaign import cli
        elif args.command == "tune":
            from autopilot.tune import cli
        else:
            from autopilot.report import cli
    except ImportError as exc:
        return _fail(
            f"{args.command} needs the 'campaign' extra ({exc.name} is missing): "
            "pip install 'rac-autopilot[campaign]'"
        )
    return cli(args)


def _load(vehicle: str, plant: str | None) -> VehicleConfig:
    return load_vehicle(vehicle, plant)


def _load_mission(path: str | None) -> list[Any]:
    if path is None:
        return []
    from autopilot.gcs.mission_files import MissionFileError, load_mission_file

    try:
        return load_mission_file(Path(path))
    except MissionFileError as exc:
        raise ConfigError(path, "(mission)", str(exc)) from None
    except OSError as exc:
        raise ConfigError(path, "(mission)", f"a readable mission file ({exc.strerror})") from None


def _install_stop(stop: asyncio.Event) -> None:
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)


def _cmd_sim(args: argparse.Namespace) -> int:
    from autopilot.sim import SimRun, SitlError, fly_sim
    from sitl.scenarios import get_scenario

    if args.gcs:
        check_links("--gcs", args.gcs)
    config = _load(args.vehicle, args.plant)
    mission = _load_mission(args.mission)
    scenario = None if mission or args.serve else get_scenario("paper-reference")
    run = SimRun(
        vehicle_path=config.path,
        plant_path=args.plant,
        controller=args.controller,
        seed=args.seed,
        lockstep=math.isinf(args.speed),
        speed=1.0 if math.isinf(args.speed) else args.speed,
        scenario=scenario,
        mission=mission,
        initial_yaw_deg=args.initial_yaw_deg,
    )
    state_dir = sim_state_dir(config, args.state_dir)
    if args.log_dir:
        ensure_dir("--log-dir", args.log_dir)
    links = args.gcs or [DEFAULT_SIM_GCS]
    from autopilot.gcs.security import load_security

    security = load_security(config, key_file=args.signing_key)
    progress = _Progress(enabled=not args.quiet and not args.serve)

    def ready() -> None:
        if args.serve:  # printed once the GCS links are open and the SITL answers
            print(f"serving {config.name} on {', '.join(links)}; Ctrl-C to stop", file=sys.stderr, flush=True)

    async def go() -> Any:
        stop = asyncio.Event()
        _install_stop(stop)
        return await fly_sim(
            run,
            config,
            on_step=progress.step,
            stop=stop,
            gcs_links=links,
            state_dir=state_dir,
            serve=args.serve,
            tlog_dir=Path(args.log_dir) if args.log_dir else None,
            record_tlog=not args.no_tlog,
            on_ready=ready,
            firmware_tlog=args.tlog_firmware,
            security=security,
            on_vehicle=lambda v: setattr(progress, "vehicle", v),
        )

    try:
        result = eventloop.run(go())
    except SitlError as exc:  # the SITL's own failure, in one line rather than a traceback
        return _fail_run(str(exc))
    progress.close()
    v = result.vehicle
    if args.serve:
        print(f"stopped after {result.wall_s:.1f} s; items reached {v.reached()}")
        return 0
    print(f"vehicle {config.name}, controller {v.core.controller_name}, seed {args.seed}")
    print(
        f"flew {result.sim_s:.1f} s of mission in {result.wall_s:.1f} s of wall time,"
        f" items reached {v.reached()}"
    )
    _print_table(v.recorder.result())
    return _exit_status("sim", v, scenario)


def _completed(v: Any, scenario: Any) -> bool:
    """The mission ran to its end, or a scenario ran for its whole duration."""
    return bool(
        v.mission_finished or (scenario is not None and v.mission_time_s >= scenario.duration_s - 1e-6)
    )


def _exit_status(command: str, v: Any, scenario: Any) -> int:
    """0 for a flight that completed; else 1, saying on stderr how much of it was flown."""
    if _completed(v, scenario):
        return 0
    what = (
        f"{scenario.name} did not complete: {v.mission_time_s:.1f} of {scenario.duration_s:g} s flown"
        if scenario is not None
        else f"the mission did not finish: items reached {v.reached()}"
    )
    print(f"autopilot {command}: {what} (the log above says why the flight ended)", file=sys.stderr)
    return 1


class _Progress:
    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self._last_s = -1.0
        self.vehicle: Any = None
        """set by fly_sim's on_vehicle: the mode and mission item shown."""

    def step(self, r: Any) -> None:
        if not self.enabled or r.reference is None:
            return
        if r.time_s - self._last_s < 1.0:
            return
        self._last_s = r.time_s
        eta, ref = r.estimate.eta, r.reference.eta_d
        v = self.vehicle
        where = "" if v is None else f"{v.mode.name:<10} item {v.current_seq():>3}  "
        print(
            f"\r t {r.time_s:6.1f} s  {where}depth {eta[2]:6.3f} m (ref {ref[2]:5.3f})  "
            f"yaw {math.degrees(eta[5]):6.1f}° (ref {math.degrees(ref[5]):5.1f}°)",
            end="",
            file=sys.stderr,
            flush=True,
        )

    def close(self) -> None:
        if self.enabled and self._last_s >= 0:
            print(file=sys.stderr)


def _print_table(res: dict[str, dict[str, Any]]) -> None:
    print(f"{'axis':<5} {'RMSE':>10} {'IAE':>10} {'ISE':>10} {'energy':>10} {'settle_s':>9}")
    for axis, m in res.items():
        unit = "m" if axis == "z" else "rad"
        if m["rmse"] is None:  # no sample of this axis was recorded: the flight ended first
            print(f"{axis:<5} {'-':>10} {'-':>10} {'-':>10} {'-':>10} {'-':>9}   ({unit})")
            continue
        settle = "-" if m.get("settle_s") is None else f"{m['settle_s']:.1f}"
        extra = f", RMSE {math.degrees(m['rmse']):.2f}°" if axis == "yaw" else ""
        print(
            f"{axis:<5} {m['rmse']:>10.4f} {m['iae']:>10.4f} {m['ise']:>10.5f} {m['energy']:>10.1f}"
            f" {settle:>9}   ({unit}{extra})"
        )


def _cmd_scenario(args: argparse.Namespace) -> int:
    from autopilot.sim import SimRun, SitlError, fly_sim
    from sitl.scenarios import get_scenario

    try:
        scenario = get_scenario(args.name)
    except ValueError as exc:
        return _fail(str(exc))
    check_output_file("--json", args.json)
    check_output_file("--plot", args.plot)
    if args.plot:
        check_module("--plot", "matplotlib", "plot")
    config = _load(args.vehicle, args.plant)
    run = SimRun(
        vehicle_path=config.path,
        plant_path=args.plant,
        controller=args.controller,
        seed=args.seed,
        lockstep=True,
        scenario=scenario,
    )
    from autopilot.flight import TraceRecorder

    holder: dict[str, Any] = {}
    recorder = TraceRecorder(lambda: holder.get("vehicle"))

    try:
        result = eventloop.run(
            fly_sim(run, config, on_step=recorder, on_vehicle=lambda v: holder.__setitem__("vehicle", v))
        )
    except SitlError as exc:
        return _fail_run(str(exc))
    v = result.vehicle
    axes = v.recorder.result()
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "controller": v.core.controller_name,
        "vehicle": config.name,
        "seed": args.seed,
        "sim_s": round(result.sim_s, 3),
        "wall_s": round(result.wall_s, 3),
        "realtime_factor": round(result.sim_s / result.wall_s, 1) if result.wall_s > 0 else None,
        "stepping_s": None if result.stepping_s is None else round(result.stepping_s, 3),
        "completed": _completed(v, scenario),
        "items_reached": v.reached(),
        "axes": axes,
    }
    yaw_rmse = axes["yaw"]["rmse"]
    out["axes"]["yaw"]["rmse_deg"] = None if yaw_rmse is None else math.degrees(yaw_rmse)
    if scenario.name in TABLE_III:
        out["paper_table_iii"] = {
            a: dict(zip(("rmse", "iae", "ise"), vals, strict=True))
            for a, vals in TABLE_III[scenario.name].items()
        }
    out["trace"] = recorder.trace.as_dict()
    if args.plot:
        _plot(
            args.plot,
            recorder.trace,
            f"{scenario.name}: {out['controller']}, {config.name}, seed {args.seed}",
        )
    if args.json == "-":
        print(json.dumps(out, indent=2))
    else:
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
        print(
            f"scenario {scenario.name}, controller {out['controller']}, seed {args.seed}: "
            f"{out['sim_s']:.1f} s simulated in {out['wall_s']:.2f} s ({out['realtime_factor']}x real time)"
        )
        _print_table(axes)
    return _exit_status("scenario", v, scenario)


def _plot(path: str, trace: Any, title: str) -> None:
    """Depth and yaw tracking, with Λ and σ of each axis (NaN panels for laws without them)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # checked before the run (check_module); a broken install is not a no-op
        raise UsageError(f"--plot needs matplotlib ({exc}): pip install 'rac-autopilot[plot]'") from None
    t0 = trace.t_s[0] if trace.t_s else 0.0
    t = [x - t0 for x in trace.t_s]
    fig, ax = plt.subplots(3, 2, sharex=True, figsize=(11, 7))
    for j, (name, unit, k) in enumerate((("depth", "m", 1.0), ("yaw", "°", math.degrees(1.0)))):
        ax[0, j].plot(t, [r[j] * k for r in trace.eta_d], "k--", label="reference")
        ax[0, j].plot(t, [r[j] * k for r in trace.eta], label=name)
        ax[0, j].set_ylabel(f"{name} ({unit})")
        ax[0, j].legend()
        ax[1, j].plot(t, [r[j] for r in trace.Lambda], "C1")
        ax[1, j].set_ylabel("Λ (N)" if j == 0 else "Λ (N·m)")
        ax[2, j].plot(t, [r[j] for r in trace.sigma], "C2")
        ax[2, j].set_ylabel("σ")
        ax[2, j].set_xlabel("time since the mission start (s)")
    ax[0, 0].invert_yaxis()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


# --------------------------------------------------------------------------- run


def _cmd_run(args: argparse.Namespace) -> int:
    from autopilot.app import service_parts
    from autopilot.oplog import log_startup
    from autopilot.runservice import fly_service
    from autopilot.sdnotify import Notifier
    from autopilot.service import FlightOptions

    if args.link:
        check_links("--link", [args.link])
    if args.gcs:
        check_links("--gcs", args.gcs)
    config = load_vehicle(args.config)
    mission = _load_mission(args.mission)
    link_url = args.link or config.autopilot.firmware_link
    if args.link:
        from autopilot.config import link_rate_error

        err = link_rate_error(config, args.link)
        if err is not None:
            return _fail(f"--link: {err[1]} ({config.path}: {err[0]})")
    state_dir = run_state_dir(config, args.state_dir, os.environ)
    log_dir = run_log_dir(args.log_dir, os.environ)
    if log_dir is not None and not args.no_tlog:
        ensure_dir("--log-dir" if args.log_dir else "$LOGS_DIRECTORY", log_dir)
    links = args.gcs or list(config.autopilot.gcs_links)
    check_links("--gcs" if args.gcs else f"{config.path}: autopilot.gcs.links", links)
    from autopilot.gcs.security import exposed_links, load_security

    security = load_security(config, key_file=args.signing_key)
    if not security.signing and exposed_links(links):
        print(
            f"autopilot: WARNING: UNSIGNED ground-station link(s) {', '.join(exposed_links(links))}: anyone "
            "who reaches them can arm, disarm and command this vehicle. Use --signing-key FILE "
            "(autopilot keygen) or autopilot.gcs.signing.key_file (docs/security.md).",
            file=sys.stderr,
            flush=True,
        )

    async def go() -> int:
        stop = asyncio.Event()
        _install_stop(stop)
        notifier = Notifier()
        current, items, first = config, mission or None, True
        surface_pa: float | None = None
        while True:
            async with service_parts(
                current,
                state_dir=state_dir,
                gcs_links=links,
                controller=args.controller,
                mission=items,
                tlog_dir=log_dir,
                record_tlog=not args.no_tlog,
                firmware_tlog=args.tlog_firmware,
                security=security,
                warn_unsigned=True,
            ) as parts:
                parts.ground.restart_supported = True
                if surface_pa is not None:
                    # the depth zero of the run before: a restart at depth keeps the true depth
                    parts.vehicle.core.estimator.restore_surface(surface_pa)
                tlogs = None if args.no_tlog else (log_dir or state_dir / "logs")
                controller = parts.vehicle.core.controller_name
                log_startup(current, controller, link_url, links, state_dir, tlogs, security.signing)
                log_saved_differences(parts.store, current.path, state_dir)
                # --arm is for the first start only: a restart asked for by a ground station comes
                # back disarmed, as ArduSub does after a reboot
                options = FlightOptions(
                    auto_arm=args.arm and first, stop_when_mission_done=args.exit_when_done
                )
                restart = await fly_service(parts, link_url, options, stop, notifier)
                vehicle = parts.vehicle
                surface_pa = vehicle.core.estimator.surface_pressure_pa
            if not restart or stop.is_set():
                break
            # a restart reads the vehicle file and the saved parameters again and keeps the
            # mission flown (the last one uploaded, or --mission's); links and key stay as started
            current, items, first = _reread_vehicle(args.config, current), list(vehicle.mission), False
        if args.exit_when_done and vehicle.mission_finished:
            print(f"mission finished, items reached {vehicle.reached()}")
            _print_table(vehicle.recorder.result())
        return 0

    return eventloop.run(go())


def _reread_vehicle(path: str, last: VehicleConfig) -> VehicleConfig:
    """The vehicle file again for a restart; the one loaded before if it no longer loads (the
    service must come back, and the journal says why it came back unchanged)."""
    try:
        return load_vehicle(path)
    except ConfigError as exc:
        logging.getLogger("autopilot.run").error("restart: %s; the file as loaded before is kept", exc)
        return last


def _cmd_mission(args: argparse.Namespace) -> int:
    from autopilot.gcs.mission_client import mavutil_connection, run_download_with_home, run_upload
    from autopilot.gcs.mission_files import MissionFileError, load_mission_file, save_mission_file

    path = Path(args.file)
    items = []
    if args.action == "upload":
        try:
            items = load_mission_file(path)
        except (MissionFileError, OSError) as exc:
            return _fail(str(exc))
    elif path.suffix.lower() not in (".txt", ".waypoints", ".plan"):
        # refuse before the download, not after it (save_mission_file would raise)
        return _fail(
            f"{path}: unknown mission file type {path.suffix!r} (expected .txt, .waypoints or .plan)"
        )
    else:
        check_output_file("FILE", args.file)  # a folder that does not exist: before the download
    try:
        conn = mavutil_connection(args.gcs, source_system=255, source_component=190)
    except Exception as exc:  # mavutil raises many kinds for a bad URL
        return _fail(f"--gcs {args.gcs!r}: {exc}")
    hb = _wait_vehicle(conn, args.timeout_s)
    if hb is None:
        conn.close()
        return _fail(f"no vehicle heard on {args.gcs} within {args.timeout_s:g} s")
    try:
        if args.action == "upload":
            result = run_upload(conn, items, args.timeout_s)
            from pymavlink.dialects.v20 import common as mav

            if result != mav.MAV_MISSION_ACCEPTED:
                name = (
                    mav.enums["MAV_MISSION_RESULT"][result].name
                    if result in mav.enums["MAV_MISSION_RESULT"]
                    else result
                )
                return _fail(f"the vehicle refused the mission: {name}")
            print(f"uploaded {len(items)} items from {path}")
        else:
            home, got = run_download_with_home(conn, args.timeout_s)
            save_mission_file(path, got, home_item=home)  # the vehicle's home as the home line
            print(f"downloaded {len(got)} items (and home) to {path}")
    except (RuntimeError, TimeoutError, MissionFileError) as exc:
        return _fail(str(exc))
    except OSError as exc:  # the downloaded mission cannot be written
        return _fail(f"{path}: cannot write ({exc.strerror or exc})")
    finally:
        conn.close()
    return 0


def _wait_vehicle(conn: Any, timeout_s: float) -> Any:
    """The vehicle's first HEARTBEAT, announcing ourselves once a second meanwhile.

    A vehicle listening (``udpin``/``tcpin``) learns our address only from what we send, so
    waiting silently on ``udpout`` would never hear it. The heartbeat is not a GCS's
    (``MAV_TYPE_ONBOARD_CONTROLLER``): a GCS heartbeat arms the vehicle's GCS failsafe, which
    would fire FS_GCS_TOUT after this short-lived tool exits and abort the flight.
    """
    import time

    from pymavlink.dialects.v20 import common as mav

    end_s = time.monotonic() + timeout_s
    while (left_s := end_s - time.monotonic()) > 0:
        conn.mav.heartbeat_send(
            mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE
        )
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=min(1.0, left_s))
        if hb is not None and hb.type != mav.MAV_TYPE_GCS:
            return hb
    return None


if __name__ == "__main__":
    sys.exit(main())
