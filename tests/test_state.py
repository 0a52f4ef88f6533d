"""State belongs to its user: sim and scenario get a fresh state, run follows systemd's folders,
and `autopilot params` shows, diffs and resets what a service saved."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mav

from autopilot.config import load_vehicle
from autopilot.gcs.params import build_param_table
from autopilot.state import read_saved, run_log_dir, run_state_dir, write_saved
from tests.e2e_helpers import SERVE_BANNER, VEHICLE_SYSTEM, GcsClient, Proc, free_udp_port
from tests.helpers import REPO

PARAM = "RAC_Z_BETA"


def _default(name: str) -> float:
    c = load_vehicle("leonard")
    return next(s.default for s in build_param_table(c.autopilot, c.thrusters) if s.name == name)


def _cli(*args: str, home: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "autopilot.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
        stdin=subprocess.DEVNULL,
        env={**os.environ, "HOME": str(home)},
    )


def _z_rmse(stdout: str) -> str:
    return next(line.split()[1] for line in stdout.splitlines() if line.startswith("z "))


def _fly(home: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    proc = _cli(
        "sim", "--speed", "max", "--quiet", "--gcs", f"udpin:127.0.0.1:{free_udp_port()}", *extra, home=home
    )
    assert proc.returncode == 0, proc.stderr
    return proc


def test_sim_after_a_serve_that_changed_a_parameter_flies_the_file_gains(tmp_path: Path) -> None:
    home = tmp_path / "home"
    home.mkdir()
    before = _fly(home)
    port = free_udp_port()
    serve = Proc(
        [
            "env",
            f"HOME={home}",
            sys.executable,
            "-m",
            "autopilot.cli",
            "sim",
            "--serve",
            "--speed",
            "5",
            "--no-tlog",
            "--gcs",
            f"udpin:127.0.0.1:{port}",
        ]
    )
    try:
        serve.wait_for(SERVE_BANNER, 30.0)
        changed = 2.0 * _default(PARAM)
        with GcsClient(f"udpout:127.0.0.1:{port}") as c:
            c.connect()
            c.send("param_set", VEHICLE_SYSTEM, 1, PARAM.encode(), changed, mav.MAV_PARAM_TYPE_REAL32)
            c.wait_for("PARAM_VALUE", lambda m: m.param_id == PARAM and abs(m.param_value - changed) < 1e-6)
    finally:
        assert serve.stop() == 0, serve.output()
    after = _fly(home)
    assert _z_rmse(after.stdout) == _z_rmse(before.stdout)
    assert "differ from" not in after.stderr
    assert not (home / ".local" / "state" / "autopilot").exists()  # nobody wrote the shared folder


def test_saved_parameters_that_differ_are_listed_at_start(tmp_path: Path) -> None:
    """The same change kept in a --state-dir does change the flight, and says so at start."""
    home = tmp_path / "home"
    home.mkdir()
    state = tmp_path / "state"
    state.mkdir()
    write_saved(state / "params.json", {PARAM: 2.0 * _default(PARAM)})
    plain = _fly(home)
    kept = _fly(home, "--state-dir", str(state))
    assert _z_rmse(kept.stdout) != _z_rmse(plain.stdout)
    (line,) = [x for x in kept.stderr.splitlines() if "differ from" in x]
    assert f"1 saved parameter(s) in {state / 'params.json'} differ from" in line
    assert f"{PARAM}={2.0 * _default(PARAM):g} (file {_default(PARAM):g})" in line


def test_run_state_follows_systemd(tmp_path: Path) -> None:
    config = load_vehicle("leonard")
    env = {"STATE_DIRECTORY": str(tmp_path / "s"), "LOGS_DIRECTORY": f"{tmp_path / 'l'}:/other"}
    assert run_state_dir(config, None, env) == tmp_path / "s" and (tmp_path / "s").is_dir()
    assert run_state_dir(config, str(tmp_path / "o"), env) == tmp_path / "o"  # the option wins
    assert run_log_dir(None, env) == tmp_path / "l"
    assert run_log_dir(str(tmp_path / "x"), env) == tmp_path / "x"
    assert run_log_dir(None, {}) is None


def test_params_show_diff_reset(tmp_path: Path) -> None:
    home = tmp_path
    state = tmp_path / "state"
    state.mkdir()
    path = state / "params.json"
    beta, lmax = _default(PARAM), _default("RAC_Z_LMAX")
    write_saved(path, {PARAM: 2 * beta, "RAC_Z_LMAX": lmax})  # one differs, one equals the file

    show = _cli("params", "show", "--state-dir", str(state), home=home)
    assert show.returncode == 0 and f"{PARAM:<16} {2 * beta:g}" in show.stdout
    full = _cli("params", "show", "--state-dir", str(state), "--config", "configs/leonard.yaml", home=home)
    assert full.returncode == 0 and len(full.stdout.splitlines()) > 100
    assert [x.split()[1] for x in full.stdout.splitlines() if x.startswith("*")] == [PARAM]

    diff = _cli("params", "diff", "--state-dir", str(state), "--config", "configs/leonard.yaml", home=home)
    assert diff.returncode == 1 and diff.stdout.split() == [PARAM, f"{2 * beta:g}", "file", f"{beta:g}"]

    reset = _cli("params", "reset", PARAM, "--state-dir", str(state), home=home)
    assert reset.returncode == 0 and f"reset 1 parameter(s): {PARAM}" in reset.stdout
    assert read_saved(path) == {"RAC_Z_LMAX": lmax}
    diff = _cli("params", "diff", "--state-dir", str(state), "--config", "configs/leonard.yaml", home=home)
    assert diff.returncode == 0 and diff.stdout == ""
    assert _cli("params", "reset", "--state-dir", str(state), home=home).returncode == 0
    assert read_saved(path) == {}


@pytest.mark.parametrize(
    ("setup", "args", "fragment"),
    [
        (None, ("show",), "not a directory"),
        ("{not json", ("show",), "not JSON"),
        ('{"version": 9, "params": {}}', ("diff",), '"version": 1'),
        ('{"version": 1, "params": {"X": "big"}}', ("show",), "params.X: expected a number"),
        ('{"version": 1, "params": {}}', ("reset", "NO_SUCH"), "NO_SUCH"),
        ('{"version": 1, "params": {}}', ("show", "RAC_Z_BETA"), "reset only"),
    ],
)
def test_params_bad_input(tmp_path: Path, setup: str | None, args: tuple[str, ...], fragment: str) -> None:
    state = tmp_path / "state"
    if setup is not None:
        state.mkdir()
        (state / "params.json").write_text(setup)
    proc = _cli("params", *args, "--state-dir", str(state), home=tmp_path)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith("autopilot: error: ") and fragment in line, line
