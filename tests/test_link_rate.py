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

import math
from pathlib import Path

import pytest

from autopilot.config import ConfigError, load_vehicle
from firmware_bridge.budget import link_budget
from sitl import cli as sitl_cli
from tests.link_rate_helpers import BAUD, fly_paced, vehicle_file

COPIES_2_MAX_HZ = math.floor(link_budget(1.0, BAUD)["max_rate_hz"])  # 93 Hz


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
