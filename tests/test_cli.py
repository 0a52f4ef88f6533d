"""The command line answers bad input with a clear message and exit code 2, never a traceback."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from firmware_bridge.transport import open_pty_pair
from tests.helpers import Proc, port_held, run_cli


def test_help_lists_the_commands() -> None:
    proc = run_cli("--help")
    assert proc.returncode == 0
    for cmd in ("run", "sim", "scenario"):
        assert cmd in proc.stdout
    for cmd in ("run", "sim", "scenario"):
        sub = run_cli(cmd, "--help")
        assert sub.returncode == 0 and "usage:" in sub.stdout


def test_bad_vehicle_file_names_file_and_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(Path("configs/leonard.yaml").read_text().replace("mass_kg: 28.0 ", "mass_kg: -1 ", 1))
    proc = run_cli("scenario", "paper-reference", "--vehicle", str(bad))
    assert proc.returncode == 2
    assert str(bad) in proc.stderr and "plant.mass_kg" in proc.stderr and "Traceback" not in proc.stderr


def test_a_plant_whose_integration_diverges_is_named_not_a_traceback(tmp_path: Path) -> None:
    stiff = tmp_path / "stiff.yaml"
    text = Path("configs/leonard.yaml").read_text()
    stiff.write_text(text.replace("linear_damping: [9.8,", "linear_damping: [1.0e+9,", 1))
    proc = run_cli("scenario", "paper-reference", "--vehicle", str(stiff))
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "autopilot-sitl: error: at 0.50 s of plant time the plant's integration diverged" in proc.stderr
    assert "plant.integrator_rate_hz = 40 Hz is unstable for this plant" in proc.stderr


def test_truncated_vehicle_file(tmp_path: Path) -> None:
    bad = tmp_path / "cut.yaml"
    bad.write_text(Path("configs/leonard.yaml").read_text()[:1500])
    proc = run_cli("sim", "--vehicle", str(bad), "--speed", "max")
    assert proc.returncode == 2
    assert str(bad) in proc.stderr and "Traceback" not in proc.stderr


def test_missing_config_for_run(tmp_path: Path) -> None:
    proc = run_cli("run", "--config", str(tmp_path / "nope.yaml"))
    assert proc.returncode == 2 and "nope.yaml" in proc.stderr


def test_unknown_scenario() -> None:
    proc = run_cli("scenario", "S9")
    assert proc.returncode == 2 and "S9" in proc.stderr and "paper-reference" in proc.stderr


@pytest.mark.parametrize("speed", ["0", "-3", "fast", "nan"])
def test_bad_speed(speed: str) -> None:
    proc = run_cli("sim", "--speed", speed)
    assert proc.returncode == 2 and "--speed" in proc.stderr


def test_bad_mission_file(tmp_path: Path) -> None:
    bad = tmp_path / "m.txt"
    bad.write_text("QGC WPL 110\n0\t0\t1\t16\tx\n")
    proc = run_cli("sim", "--mission", str(bad), "--speed", "max")
    assert proc.returncode == 2 and str(bad) in proc.stderr and "Traceback" not in proc.stderr


def test_run_waits_for_a_missing_device(tmp_path: Path) -> None:
    """A device that is not there (yet: a USB adapter enumerating late) is waited for, not fatal."""
    args = ["run", "--config", "configs/leonard.yaml", "--link", "serial:/dev/does-not-exist:115200"]
    proc = Proc([sys.executable, "-m", "autopilot.cli", *args, "--state-dir", str(tmp_path), "--no-tlog"])
    proc.wait_for("firmware link serial:/dev/does-not-exist:115200 not available", 30.0)
    assert proc.stop() == 0, proc.output()  # SIGTERM: exit 0


def test_run_waits_for_a_port_another_program_holds(tmp_path: Path) -> None:
    """A second topside (a manual `autopilot run` beside the service) does not share the link:
    it says who holds the port and waits for it, as for a missing device."""
    master, slave = open_pty_pair()
    try:
        with port_held(slave) as holder:
            args = ["run", "--config", "configs/leonard.yaml", "--link", f"serial:{slave}:115200"]
            args += ["--state-dir", str(tmp_path), "--no-tlog"]
            proc = Proc([sys.executable, "-m", "autopilot.cli", *args])
            line = proc.wait_for("is in use by another process", 30.0)
            assert f"PID {holder.pid} python" in line and "retrying" in line
            assert proc.stop() == 0, proc.output()
    finally:
        os.close(master)


def test_sim_flies_a_mission_file_in_lockstep() -> None:
    proc = run_cli("sim", "--mission", "configs/missions/five_items.txt", "--speed", "max", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "items reached [0, 1, 2, 4, 5]" in proc.stdout


def test_firmware_link_recorded_on_request(tmp_path: Path) -> None:
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    logs = tmp_path / "logs"
    proc = run_cli(
        "sim",
        "--mission",
        "configs/missions/paper_reference.txt",
        "--speed",
        "max",
        "--quiet",
        "--state-dir",
        str(tmp_path / "state"),
        "--log-dir",
        str(logs),
        "--tlog-firmware",
    )
    assert proc.returncode == 0, proc.stderr
    (fw,) = logs.glob("firmware-*.tlog")
    (gcs,) = logs.glob("flight-*.tlog")
    kinds: dict[str, int] = {}
    conn = mavutil.mavlink_connection(str(fw))
    while (m := conn.recv_match()) is not None:
        kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
    assert kinds["SCALED_IMU"] > 1000 and kinds["SCALED_PRESSURE"] > 1000
    assert kinds["SERVO_OUTPUT_RAW"] >= kinds["SCALED_IMU"]  # one command per sample, in and out
    assert gcs.stat().st_size > 0


@pytest.mark.parametrize("args", [("scenario", "S1-C1", "--seed", "-3"), ("sim", "--initial-yaw-deg", "nan")])
def test_bad_numbers_are_refused(args: tuple[str, ...]) -> None:
    proc = run_cli(*args)
    assert proc.returncode == 2 and "expected" in proc.stderr and "Traceback" not in proc.stderr


def test_bad_gcs_url_is_refused(tmp_path: Path) -> None:
    proc = run_cli("sim", "--gcs", "bogus:1:2", "--speed", "max", "--state-dir", str(tmp_path))
    assert proc.returncode == 2 and "--gcs" in proc.stderr and "bogus" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("args", "told", "stdout"),
    [
        (
            ("scenario", "paper-reference", "--json", "-"),
            "autopilot scenario: paper-reference did not complete: ",
            '"completed": false',
        ),
        (
            ("sim", "--speed", "max", "--quiet"),
            "autopilot sim: paper-reference did not complete: ",
            "RMSE",
        ),
        (
            ("sim", "--mission", "configs/missions/five_items.txt", "--speed", "max", "--quiet"),
            "autopilot sim: the mission did not finish: items reached [",
            "RMSE",
        ),
    ],
    ids=["scenario", "sim", "sim-mission-file"],
)
def test_a_flight_whose_sitl_falls_silent_ends_with_a_message_not_a_traceback(
    args: tuple[str, ...], told: str, stdout: str
) -> None:
    """The SITL stopped (SIGSTOP) once samples flow: the topside reports the link lost, and
    `autopilot scenario` / `sim` exit 1 saying how much was flown, with no traceback."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "autopilot.cli", *args],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lost = threading.Event()
    err: list[str] = []

    def read_stderr() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            err.append(line)
            if "firmware link lost" in line:
                lost.set()

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
    sitl = None
    try:
        stopped = threading.Event()
        for _ in range(2000):  # the SITL child, once it has written ~20 samples to the link
            pids = children.read_text().split() if children.exists() else []
            if pids:
                io = Path(f"/proc/{pids[0]}/io")
                wchar = int(io.read_text().split("wchar:")[1].split()[0]) if io.exists() else 0
                if wchar > 3000:
                    sitl = int(pids[0])
                    os.kill(sitl, signal.SIGSTOP)
                    break
            stopped.wait(0.005)
        assert sitl is not None, "the SITL never started writing"
        assert lost.wait(30.0), "".join(err)
        os.kill(sitl, signal.SIGCONT)  # it then takes the topside's SIGTERM and exits
        assert proc.stdout is not None
        out = proc.stdout.read()  # stderr is the reader thread's alone
        proc.wait(30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(5.0)
    text = "".join(err)
    assert proc.returncode == 1, text
    assert "Traceback" not in text
    assert told in text and "(the log above says why the flight ended)" in text
    assert ("of 60 s flown" in text) == ("paper-reference" in told)
    assert stdout in out


def test_a_program_a_failed_test_left_running_is_killed_when_the_tests_exit() -> None:
    """tests.helpers.Proc kills at exit what nobody stopped: a stale `autopilot run` retrying a
    pty's path would otherwise open the pty a later test gets under the same number."""
    script = (
        "import sys\n"
        "from tests.helpers import Proc\n"
        "p = Proc([sys.executable, '-c', 'import time; print(\"up\", flush=True); time.sleep(120)'])\n"
        "p.wait_for('up', 30.0)\n"
        "print(p.p.pid, flush=True)\n"  # and exit without p.stop()
    )
    repo = Path(__file__).parent.parent
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, cwd=repo)
    assert out.returncode == 0, out.stderr
    child = int(out.stdout.split()[-1])
    with pytest.raises(ProcessLookupError):
        os.kill(child, 0)


def test_a_test_that_fails_kills_the_programs_it_started(tmp_path: Path) -> None:
    """tests/conftest.py: a test failing before its ``stop()`` leaves no program running for the
    tests after it (run here as an inner pytest session with the hook loaded)."""
    inner = tmp_path / "test_inner.py"
    inner.write_text(
        "import sys\n"
        "from tests.helpers import Proc, _started\n\n"
        "def test_fails_with_a_program_running():\n"
        "    p = Proc([sys.executable, '-c', 'import time; print(\"up\", flush=True); time.sleep(120)'])\n"
        "    p.wait_for('up', 30.0)\n"
        "    assert False, 'on purpose'\n\n"
        "def test_that_program_is_gone():\n"
        "    assert _started and _started[-1].poll() is not None\n"
    )
    repo = Path(__file__).parent.parent
    cmd = [sys.executable, "-m", "pytest", "-q", "-n", "0", "-p", "no:cacheprovider", "-p", "tests.conftest"]
    out = subprocess.run([*cmd, str(inner)], capture_output=True, text=True, timeout=120, cwd=repo)
    assert "1 failed, 1 passed" in out.stdout, out.stdout + out.stderr
