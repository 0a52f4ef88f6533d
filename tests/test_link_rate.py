"""The firmware link at its rate: the SITL paces its bytes to 115200 baud on a real pty
(``autopilot-sitl --uart-pacing``, realtime pace) and the service keeps up at the highest sample
rate the link budget allows — 175 Hz with single frames, the budget's ceiling with each frame
twice — with no lost sample and no missed command; a rate above the link's capacity is refused
with the arithmetic (docs/firmware-link.md, "Budget").

Nothing here reads the wall clock: losses are counted (topside stamps gaps, samples sent against
samples decoded, samples the SITL saw no command for, UART overruns, samples the link did not
take).
"""

from __future__ import annotations

import asyncio
import math
import re
import sys
from pathlib import Path

import pytest
import yaml

from autopilot.config import ConfigError, load_vehicle
from autopilot.core import StepResult
from autopilot.service import FirmwarePump, FlightOptions
from autopilot.vehicle import Vehicle, waypoints_to_items
from firmware_bridge.budget import link_budget
from firmware_bridge.transport import open_pty_pair, stream_from_fd
from sitl import cli as sitl_cli

ROOT = Path(__file__).resolve().parent.parent
BAUD = 115200
COPIES_2_MAX_HZ = math.floor(link_budget(1.0, BAUD)["max_rate_hz"])  # 93 Hz
TIMEOUT_S = 30.0


def vehicle_file(tmp_path: Path, rate_hz: float, copies: int) -> Path:
    doc = yaml.safe_load((ROOT / "configs" / "leonard.yaml").read_text(encoding="utf-8"))
    doc["autopilot"]["sample_rate_hz"] = rate_hz
    doc["plant"]["sensors"]["rate_hz"] = rate_hz
    doc["autopilot"]["firmware"]["copies"] = copies
    path = tmp_path / f"leonard_{rate_hz:g}hz_{copies}.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def test_the_budget_ceilings() -> None:
    assert COPIES_2_MAX_HZ == 93
    assert link_budget(175.0, BAUD, sample_copies=1, command_copies=1)["load"] < 1.0
    assert link_budget(COPIES_2_MAX_HZ, BAUD)["load"] < 1.0 < link_budget(COPIES_2_MAX_HZ + 1, BAUD)["load"]


def test_a_rate_above_the_link_is_refused_with_the_arithmetic(tmp_path: Path) -> None:
    path = vehicle_file(tmp_path, 175.0, 2)
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    text = str(info.value)
    assert str(path) in text and "autopilot.sample_rate_hz" in text
    assert "11520 B/s" in text and "122 B = 10.59 ms" in text and "175 Hz × 122 B" in text
    assert "186%" in text and "at most 93.8 Hz" in text and "187.7 Hz with copies: 1" in text
    load_vehicle(vehicle_file(tmp_path, 175.0, 1))  # single frames: it fits


def test_the_sitl_refuses_to_pace_a_rate_above_the_baud(capsys: pytest.CaptureFixture[str]) -> None:
    rc = sitl_cli.main(
        ["--link", f"serial:/nonexistent/tty:{BAUD}", "--rate-hz", "100", "--copies", "2", "--uart-pacing"]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert "--rate-hz: 100 Hz does not fit 115200 baud" in err and "at most 93.8 Hz" in err


def test_the_service_refuses_a_link_override_above_the_rate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from autopilot.cli import main

    path = vehicle_file(tmp_path, 175.0, 1)
    rc = main(["run", "--config", str(path), "--link", "serial:/nonexistent/tty:57600", "--no-tlog"])
    assert rc == 2
    assert "57600 baud" in capsys.readouterr().err


async def fly_paced(path: Path, duration_s: float) -> tuple[dict[str, int], FirmwarePump]:
    """The SITL (realtime, UART-paced at 115200 baud) against the service's pump, armed in
    flying a mission, for ``duration_s`` of plant time; every sample the SITL sent is read."""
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
        assert m, err
        want.update(sent=int(m[1]), commands=int(m[2]), unanswered=int(m[3]))
        want["overruns"] = int(re.search(r"(\d+) UART overruns", err)[1])  # type: ignore[index]
        want["nobody_read"] = int(m2[1]) if (m2 := re.search(r"(\d+) samples nobody read", err)) else 0
        period_s = 1.0 / config.plant.sensors.rate_hz
        want["last_ms"] = round((want["sent"] - 1) * period_s * 1000.0)
        if last_ms["t"] < want["last_ms"]:
            await seen.wait()  # the last sample's bytes are still in the pty
        want["armed_steps"] = last_ms.get("armed", 0)
        pump.done.set()

    try:
        await asyncio.wait_for(asyncio.gather(pump.run(), until_the_sitl_is_done()), TIMEOUT_S)
    finally:
        await stream.close()
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
    return want, pump


@pytest.mark.parametrize(
    ("rate_hz", "copies"), [(175.0, 1), (float(COPIES_2_MAX_HZ), 2)], ids=["175Hz-copies1", "max-copies2"]
)
async def test_the_link_sustains_its_rate_on_a_paced_pty(tmp_path: Path, rate_hz: float, copies: int) -> None:
    duration_s = 4.0
    sitl, pump = await fly_paced(vehicle_file(tmp_path, rate_hz, copies), duration_s)
    health = pump.link.health
    assert sitl["sent"] == round(duration_s * rate_hz)
    assert sitl["nobody_read"] == 0 and sitl["overruns"] == 0  # every sample went on the wire
    assert health.samples == sitl["sent"] and health.gaps == 0  # ... and reached the topside
    assert pump.commands_sent == health.samples  # each answered
    assert sitl["unanswered"] == 0  # no command lost on the way to the firmware
    assert sitl["commands"] >= sitl["sent"] - 16  # the last few were in flight at the end
    assert health.repeats == (sitl["sent"] * 2 if copies == 2 else 0)
    assert sitl["armed_steps"] > sitl["sent"] // 2  # armed (once depth was calibrated), flying
