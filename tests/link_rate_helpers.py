"""The firmware link at its rate, shared by tests/test_link_rate.py (a few seconds) and
bench/bench_link_rate.py (a minute): a vehicle file at a sample rate, and the service's pump
flown against the realtime SITL whose bytes are paced to 115200 baud on a real pty
(``autopilot-sitl --uart-pacing``).

Nothing here reads the wall clock: losses are counted (the SITL's summary line, the topside's
``LinkHealth``).
"""

from __future__ import annotations

import asyncio
import re
import sys
from pathlib import Path

import yaml

from autopilot.config import load_vehicle
from autopilot.core import StepResult
from autopilot.service import FirmwarePump, FlightOptions
from autopilot.vehicle import Vehicle, waypoints_to_items
from firmware_bridge.transport import open_pty_pair, stream_from_fd

ROOT = Path(__file__).resolve().parent.parent
BAUD = 115200


def vehicle_file(tmp_path: Path, rate_hz: float, copies: int) -> Path:
    """configs/leonard.yaml with the autopilot's and the plant's sensor rate at ``rate_hz`` and
    ``copies`` of each frame on the firmware link, written into ``tmp_path``."""
    doc = yaml.safe_load((ROOT / "configs" / "leonard.yaml").read_text(encoding="utf-8"))
    doc["autopilot"]["sample_rate_hz"] = rate_hz
    doc["plant"]["sensors"]["rate_hz"] = rate_hz
    doc["autopilot"]["firmware"]["copies"] = copies
    path = tmp_path / f"leonard_{rate_hz:g}hz_{copies}.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


async def fly_paced(
    path: Path, duration_s: float, timeout_s: float = 30.0
) -> tuple[dict[str, int], FirmwarePump]:
    """The SITL (realtime, UART-paced at 115200 baud) against the service's pump, armed in
    flying a mission, for ``duration_s`` of plant time; every sample the SITL sent is read.

    Returns the SITL's counts (``sent``, ``commands``, ``unanswered``, ``overruns``,
    ``nobody_read``, ``watchdog_trips``, ``armed_steps``) and the pump (its ``link.health``,
    ``commands_sent``).
    """
    config = load_vehicle(path)
    vehicle = Vehicle(config, mission=waypoints_to_items([(0.2, 0.0, 60.0)]))
    master, slave = open_pty_pair()
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "sitl", "--link", f"serial:{slave}:{BAUD}", "--vehicle", str(path),
        "--pace", "realtime", "--uart-pacing", "--duration-s", repr(duration_s),
        stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.PIPE,
    )  # fmt: skip
    stream = await stream_from_fd(master)
    last_ms = {"t": -1}
    seen = asyncio.Event()
    want: dict[str, int] = {}

    def on_step(r: StepResult) -> None:
        last_ms["t"] = round(r.time_s * 1000.0)
        last_ms["armed"] = last_ms.get("armed", 0) + vehicle.armed
        if want and last_ms["t"] >= want["last_ms"]:
            seen.set()

    pump = FirmwarePump(vehicle, stream, options=FlightOptions(auto_arm=True), on_step=on_step)

    async def until_the_sitl_is_done() -> None:
        assert proc.stderr is not None
        err = (await proc.stderr.read()).decode()
        await proc.wait()
        m = re.search(r"duration: (\d+) samples.*?(\d+) commands.*?(\d+) samples unanswered", err)
        overruns = re.search(r"(\d+) UART overruns", err)
        if m is None or overruns is None:
            raise RuntimeError(f"the SITL's summary line is missing:\n{err}")
        want.update(sent=int(m[1]), commands=int(m[2]), unanswered=int(m[3]), overruns=int(overruns[1]))
        want["nobody_read"] = int(m2[1]) if (m2 := re.search(r"(\d+) samples nobody read", err)) else 0
        want["watchdog_trips"] = int(m3[1]) if (m3 := re.search(r"(\d+) watchdog trips", err)) else 0
        period_s = 1.0 / config.plant.sensors.rate_hz
        want["last_ms"] = round((want["sent"] - 1) * period_s * 1000.0)
        if last_ms["t"] < want["last_ms"]:
            await seen.wait()  # the last sample's bytes are still in the pty
        want["armed_steps"] = last_ms.get("armed", 0)
        pump.done.set()

    try:
        await asyncio.wait_for(asyncio.gather(pump.run(), until_the_sitl_is_done()), timeout_s)
    finally:
        await stream.close()
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
    return want, pump
