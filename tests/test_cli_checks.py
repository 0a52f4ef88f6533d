"""Every command-line path and link is checked before anything flies: one line, exit 2."""

from __future__ import annotations

import argparse
import json
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.cli import build_parser
from autopilot.gcs.mission import MissionItem
from autopilot.gcs.mission_files import load_mission_file, save_mission_file
from sitl.cli import build_parser as sitl_parser
from tests.helpers import REPO, run_cli

FAST_S = 15.0  # a refusal comes before the SITL starts; a whole scenario takes longer
"""generous for a loaded 2-core machine: the Python start-up and config load, nothing more."""


def _one_line_error(proc, *fragments: str) -> str:  # type: ignore[no-untyped-def]
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("autopilot: error: "), proc.stderr
    for f in fragments:
        assert f in lines[0], lines[0]
    assert proc.stdout == ""  # nothing flew: no result table
    return lines[0]


@pytest.mark.parametrize("option", ["--json", "--plot"])
def test_output_into_a_missing_folder(tmp_path: Path, option: str) -> None:
    target = tmp_path / "no-such-folder" / "out.file"
    t0 = time.monotonic()
    proc = run_cli("scenario", "S1-C1", option, str(target))
    _one_line_error(proc, option, str(target.parent), "does not exist")
    assert time.monotonic() - t0 < FAST_S


def test_output_onto_a_directory(tmp_path: Path) -> None:
    _one_line_error(run_cli("scenario", "S1-C1", "--json", str(tmp_path)), "--json", "a directory")


def test_plot_without_matplotlib(tmp_path: Path) -> None:
    """matplotlib made unimportable (a module that raises ImportError first on the path)."""
    blocker = tmp_path / "blocker"
    blocker.mkdir()
    (blocker / "matplotlib.py").write_text("raise ImportError('matplotlib blocked by the test')\n")
    env = {**os.environ, "PYTHONPATH": f"{blocker}{os.pathsep}{REPO}"}
    import subprocess

    proc = subprocess.run(
        [sys.executable, "-m", "autopilot.cli", "scenario", "S1-C1", "--plot", str(tmp_path / "p.png")],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
        stdin=subprocess.DEVNULL,
    )
    _one_line_error(proc, "--plot needs matplotlib", "rac-autopilot[plot]")
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize(
    "url", ["udpin:127.0.0.1:70000", "udpout:127.0.0.1:port", "udpout:127.0.0.1:0", "bogus:1:2"]
)
@pytest.mark.parametrize("command", ["sim", "run"])
def test_bad_gcs_is_blamed_on_the_option(tmp_path: Path, url: str, command: str) -> None:
    base = ("sim", "--speed", "max") if command == "sim" else ("run", "--config", "configs/leonard.yaml")
    proc = run_cli(*base, "--gcs", url, "--state-dir", str(tmp_path))
    line = _one_line_error(proc, f"--gcs {url!r}")
    assert "leonard.yaml" not in line


def test_gcs_port_in_use_is_blamed_on_the_option(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as held:
        held.bind(("127.0.0.1", 0))
        port = held.getsockname()[1]
        proc = run_cli(
            "sim", "--speed", "max", "--gcs", f"udpin:127.0.0.1:{port}", "--state-dir", str(tmp_path)
        )
    line = _one_line_error(proc, "--gcs", f"udpin:127.0.0.1:{port}")
    assert "leonard.yaml" not in line


def test_bad_firmware_link_string() -> None:
    _one_line_error(
        run_cli("run", "--config", "configs/leonard.yaml", "--link", "serial:/dev/x:fast"), "--link", "baud"
    )


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


@pytest.mark.parametrize("name", [*sorted(_subcommands(build_parser())), "autopilot-sitl"])
def test_every_option_has_help_with_its_default(name: str) -> None:
    parser = sitl_parser() if name == "autopilot-sitl" else _subcommands(build_parser())[name]
    text = " ".join(parser.format_help().split())
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        assert action.help, f"{name} {action.option_strings or action.dest}: no help"
        if action.default not in (None, False):
            shown = f"{action.default}"
            helped = " ".join(parser._get_formatter()._expand_help(action).split())
            assert "default" in helped and shown.split(".")[0] in helped, (name, action.dest, helped)
    assert "usage:" in text


def test_sim_help_has_a_description() -> None:
    proc = run_cli("sim", "--help")
    assert proc.returncode == 0 and "fresh temporary folder unless" in " ".join(proc.stdout.split())


def test_one_default_seed_everywhere() -> None:
    subs = _subcommands(build_parser())
    seeds = {
        name: next(a.default for a in p._actions if a.dest == "seed")
        for name, p in subs.items()
        if any(a.dest == "seed" for a in p._actions)
    }
    seeds["autopilot-sitl"] = next(a.default for a in sitl_parser()._actions if a.dest == "seed")
    assert {"sim", "scenario", "report", "autopilot-sitl"} <= set(seeds)
    assert set(seeds.values()) == {1}, seeds


def test_downloaded_values_are_float32_shortest(tmp_path: Path) -> None:
    """What crosses MAVLink is float32: 0.05 arrives as 0.05000000074505806 and is written 0.05."""
    f32 = lambda v: float(np.float32(v))  # noqa: E731
    items = [
        MissionItem(
            seq=0,
            frame=mav.MAV_FRAME_LOCAL_NED,
            command=mav.MAV_CMD_NAV_WAYPOINT,
            param1=f32(3.0),
            param2=f32(0.05),
            param4=f32(-20.1),
            z=f32(0.3),
        ),
    ]
    txt, plan = tmp_path / "m.txt", tmp_path / "m.plan"
    save_mission_file(txt, items)
    save_mission_file(plan, items)
    text = txt.read_text()
    assert "0.05\t" in text and "-20.1\t" in text and "\t0.3\t" in text and "0.0500000" not in text
    params = json.loads(plan.read_text())["mission"]["items"][0]["params"]
    assert params[:4] == [3.0, 0.05, 0.0, -20.1]
    for path in (txt, plan):  # and each reads back as the same float32
        (back,) = load_mission_file(path)
        assert [f32(back.param2), f32(back.param4), f32(back.z)] == [
            items[0].param2,
            items[0].param4,
            items[0].z,
        ]
    # a double that no float32 equals (a hand-written file) keeps its own shortest repr
    exact = [MissionItem(seq=0, frame=mav.MAV_FRAME_LOCAL_NED, command=mav.MAV_CMD_NAV_WAYPOINT, param2=0.1)]
    save_mission_file(txt, exact)
    assert load_mission_file(txt)[0].param2 == 0.1


@pytest.mark.parametrize("option", ["--state-dir", "--log-dir"])
def test_folders_that_cannot_be_made(tmp_path: Path, option: str) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    proc = run_cli("sim", "--speed", "max", option, str(blocker / "sub"))
    line = _one_line_error(proc, option, "cannot create the folder")
    assert "leonard.yaml" not in line


def test_mission_download_into_a_missing_folder(tmp_path: Path) -> None:
    """Refused before any vehicle is waited for (no --timeout-s spent)."""
    target = tmp_path / "nowhere" / "m.txt"
    t0 = time.monotonic()
    proc = run_cli("mission", "download", str(target), "--gcs", "udpout:127.0.0.1:9", "--timeout-s", "30")
    _one_line_error(proc, str(target.parent), "does not exist")
    assert time.monotonic() - t0 < FAST_S
