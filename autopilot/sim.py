"""`autopilot sim` and `autopilot scenario`: the service against the SITL over a real pty.

The SITL (`autopilot-sitl`) runs as its own process (forked from this one where that is safe:
``autopilot.sitl_process``) on the slave end of a pseudo-terminal pair; the service talks to the
master end through the same bridge code that `autopilot run` uses on a real serial port. There
is no in-process shortcut: every sample and command crosses the pty as MAVLink 2 frames.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import os
import signal
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from autopilot.app import ServiceParts, service_parts
from autopilot.config import VehicleConfig
from autopilot.core import StepResult
from autopilot.flight import scenario_mission
from autopilot.gcs.security import GcsSecurity
from autopilot.mission_runner import MissionItem
from autopilot.service import FirmwarePump, FlightOptions
from autopilot.sitl_process import SitlProcess, sitl_program, start_sitl
from autopilot.state import log_saved_differences
from autopilot.vehicle import Vehicle
from firmware_bridge.transport import open_pty_pair, stream_from_fd
from sitl.scenarios import Scenario


@dataclass
class SimRun:
    """One run's settings: what flies, against which plant, at which pace."""

    vehicle_path: str
    plant_path: str | None = None
    controller: str | None = None
    seed: int = 1
    lockstep: bool = True
    speed: float = 1.0
    scenario: Scenario | None = None
    mission: Sequence[MissionItem] = ()
    initial_yaw_deg: float | None = None
    """None: the scenario's (or 0°); a value overrides it."""
    initial_depth_m: float = 0.0
    reference_yaw_deg: float | None = None
    watchdog_s: float = 0.5
    extra_sitl_args: Sequence[str] = field(default_factory=tuple)


@dataclass
class SimResult:
    vehicle: Vehicle
    sim_s: float
    wall_s: float
    sitl_returncode: int | None
    steps: int
    stepping_s: float | None = None
    """wall time from the first command written to the end: ``wall_s`` without the SITL's
    start-up (its imports, the plant, the first sample), i.e. what lockstep stepping costs."""


def sitl_command(run: SimRun, slave_path: str, config: VehicleConfig) -> list[str]:
    """The SITL's command line (``autopilot.sitl_process.start_sitl`` forks or execs it)."""
    args = [
        *sitl_program(),
        "--link",
        f"serial:{slave_path}:115200",
        "--vehicle",
        run.vehicle_path,
        "--seed",
        str(run.seed),
        "--pace",
        "lockstep" if run.lockstep else "realtime",
        "--speed",
        repr(run.speed),
        "--rate-hz",
        repr(config.plant.sensors.rate_hz),
        "--watchdog-s",
        repr(run.watchdog_s if not run.lockstep else 5.0),
    ]
    if run.plant_path:
        args += ["--plant", run.plant_path]
    if run.scenario is not None:
        args += ["--scenario", run.scenario.name]
    else:
        args += ["--initial-depth-m", repr(run.initial_depth_m)]
    if run.initial_yaw_deg is not None or run.scenario is None:
        args += ["--initial-yaw-deg", repr(run.initial_yaw_deg or 0.0)]  # explicit wins over the scenario
    return [*args, *run.extra_sitl_args]


async def fly_sim(
    run: SimRun,
    config: VehicleConfig,
    *,
    on_step: Callable[[StepResult], None] | None = None,
    stop: asyncio.Event | None = None,
    gcs_links: Sequence[str] = (),
    state_dir: Path | None = None,
    serve: bool = False,
    tlog_dir: Path | None = None,
    record_tlog: bool = True,
    on_ready: Callable[[], None] | None = None,
    firmware_tlog: bool = False,
    on_vehicle: Callable[[Vehicle], None] | None = None,
    security: GcsSecurity | None = None,
) -> SimResult:
    """Start the SITL on a pty (``autopilot.sitl_process``) and fly; thrusters neutral and the
    SITL stopped at the end.

    ``serve``: fly nothing, wait disarmed for a ground station until ``stop``. Without a
    ``state_dir`` (``sim`` and ``scenario`` without ``--state-dir``) parameters and missions come
    from the config alone, in a throw-away directory, and a .tlog only into ``tlog_dir``.
    """
    mission = list(run.mission) or (scenario_mission(run.scenario) if run.scenario else [])
    ref_yaw = run.reference_yaw_deg
    settle = None
    if run.scenario is not None:
        ref_yaw = run.scenario.reference_yaw_deg
        settle = run.scenario.settle_band
    with contextlib.ExitStack() as stack:
        if state_dir is None:
            state_dir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="autopilot-sim-")))
            record_tlog = record_tlog and tlog_dir is not None  # a log in a throw-away folder is lost
        async with service_parts(
            config,
            state_dir=state_dir,
            gcs_links=gcs_links,
            controller=run.controller,
            mission=None if serve else mission,
            tlog_dir=tlog_dir,
            record_tlog=record_tlog,
            reference_yaw_rad=None if ref_yaw is None else math.radians(ref_yaw),
            settle_band=settle,
            security=security,
            firmware_tlog=firmware_tlog and record_tlog,
        ) as parts:
            log_saved_differences(parts.store, config.path, state_dir)
            if on_vehicle is not None:
                on_vehicle(parts.vehicle)  # e.g. a trace recorder that reads the controller's Λ, σ
            result = await _fly(
                run, config, parts, on_step=on_step, stop=stop, serve=serve, on_ready=on_ready
            )
    return result


async def _fly(
    run: SimRun,
    config: VehicleConfig,
    parts: ServiceParts,
    *,
    on_step: Callable[[StepResult], None] | None,
    stop: asyncio.Event | None,
    serve: bool,
    on_ready: Callable[[], None] | None = None,
) -> SimResult:
    vehicle = parts.vehicle
    master_fd, slave_path = open_pty_pair()
    try:
        proc = await start_sitl(sitl_command(run, slave_path, config))
    except (ValueError, OSError) as exc:  # a bad AUTOPILOT_SITL_START; no process (EAGAIN, ENOMEM)
        os.close(master_fd)
        raise SitlError(f"the SITL could not start: {exc}") from None
    stream = await stream_from_fd(master_fd)
    options = FlightOptions(
        auto_arm=not serve,
        stop_when_mission_done=not serve and run.scenario is None,
        stop_at_mission_time_s=None if serve or run.scenario is None else run.scenario.duration_s,
        stop_on_link_loss=True,
    )
    first_command_s: list[float] = []

    def ready() -> None:
        first_command_s.append(time.monotonic())
        if on_ready is not None:
            on_ready()

    pump = parts.pump(stream, options, on_step=on_step, on_ready=ready)
    stderr_task = asyncio.create_task(proc.read_stderr())
    t0 = time.monotonic()
    # the SITL exiting (a bad argument, a crash) ends the flight: the link will never speak again
    watcher = asyncio.create_task(_stop_when_exits(proc, pump))
    try:
        await pump.run(stop)
    finally:
        watcher.cancel()
        t1 = time.monotonic()
        wall_s = t1 - t0
        stepping_s = t1 - first_command_s[0] if first_command_s else None
        exited_first = proc.returncode is not None  # before we asked it to stop
        await stream.close()
        proc.send_signal(signal.SIGTERM)
        try:
            await asyncio.wait_for(proc.wait(), 5.0)
        except TimeoutError:
            proc.kill()
            await proc.wait()
        err = await stderr_task
    if exited_first and proc.returncode != 0:
        raise SitlError(f"the SITL exited with {proc.returncode}: {err.strip()[-800:]}")
    return SimResult(vehicle, vehicle.mission_time_s, wall_s, proc.returncode, pump.commands_sent, stepping_s)


class SitlError(RuntimeError):
    """The SITL process could not run (its own message says why)."""


async def _stop_when_exits(proc: SitlProcess, pump: FirmwarePump) -> None:
    await proc.wait()
    pump.done.set()
