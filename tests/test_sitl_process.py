"""The SITL's process: forked from the autopilot (the default) or exec'd, the same flight.

Real processes, a real pty; the child is inspected through /proc while it runs.
"""

from __future__ import annotations

import asyncio
import os
import threading
from pathlib import Path

import pytest

import sitl.cli
from autopilot import sitl_process
from autopilot.config import load_vehicle
from autopilot.core import StepResult
from autopilot.sim import SimRun, SitlError, fly_sim
from sitl.scenarios import get_scenario


def _fly(how: str, monkeypatch: pytest.MonkeyPatch) -> tuple[list[tuple[float, ...]], int, float]:
    monkeypatch.setenv(sitl_process.ENV, how)
    config = load_vehicle("leonard")
    run = SimRun(vehicle_path=config.path, controller="raci", seed=3, scenario=get_scenario("S1-C1"))
    trace: list[tuple[float, ...]] = []

    def on_step(step: StepResult) -> None:
        trace.append((step.time_s, *step.pwm_us, *step.estimate.eta))

    result = asyncio.run(asyncio.wait_for(fly_sim(run, config, on_step=on_step), 120))
    assert result.sitl_returncode == 0
    return trace, result.steps, result.sim_s


def test_a_forked_sitl_flies_the_execd_one_s_flight_bit_for_bit(monkeypatch: pytest.MonkeyPatch) -> None:
    forked = _fly("fork", monkeypatch)
    execd = _fly("exec", monkeypatch)
    assert forked[1] == execd[1] > 1000
    assert forked[2] == execd[2]
    assert forked[0] == execd[0]


def test_fork_is_the_default_in_asyncio_and_exec_can_be_asked_for(monkeypatch: pytest.MonkeyPatch) -> None:
    async def how() -> str:
        return sitl_process.how_to_start()

    monkeypatch.delenv(sitl_process.ENV, raising=False)
    assert asyncio.run(how()) == (
        "fork" if threading.active_count() == 1 else "exec"
    )  # a test worker's threads
    monkeypatch.setenv(sitl_process.ENV, "EXEC")
    assert asyncio.run(how()) == "exec"
    monkeypatch.setenv(sitl_process.ENV, "spawn")
    with pytest.raises(ValueError, match="AUTOPILOT_SITL_START='spawn': expected one of auto, fork, exec"):
        asyncio.run(how())


def test_auto_execs_beside_another_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    async def how() -> str:
        return sitl_process.how_to_start()

    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        monkeypatch.delenv(sitl_process.ENV, raising=False)
        assert asyncio.run(how()) == "exec"
        monkeypatch.setenv(sitl_process.ENV, "fork")
        assert asyncio.run(how()) == "fork"
    finally:
        release.set()
        other.join()


def test_a_bad_start_method_is_a_sitl_error_not_a_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(sitl_process.ENV, "spawn")
    config = load_vehicle("leonard")
    run = SimRun(vehicle_path=config.path, scenario=get_scenario("paper-reference"))
    with pytest.raises(SitlError, match="the SITL could not start: AUTOPILOT_SITL_START='spawn'"):
        asyncio.run(fly_sim(run, config))


def _fds(pid: int) -> dict[int, tuple[str, tuple[int, int]]]:
    """fd → (what it is, (device, inode)): anonymous inodes share a name, not an inode."""
    out = {}
    for name in os.listdir(f"/proc/{pid}/fd"):
        try:
            path = f"/proc/{pid}/fd/{name}"
            st = os.stat(path)
            out[int(name)] = (os.readlink(path), (st.st_dev, st.st_ino))
        except OSError:
            pass
    return out


def _children() -> list[int]:
    kids: list[int] = []
    for tid in os.listdir("/proc/self/task"):
        text = Path(f"/proc/self/task/{tid}/children").read_text(encoding="ascii")
        kids += [int(p) for p in text.split()]
    return kids


def test_a_forked_sitl_keeps_none_of_the_parents_descriptors(monkeypatch: pytest.MonkeyPatch) -> None:
    """Serving (the SITL lives until stop), with a ground-station socket open in the parent: the
    child has /dev/null on stdin and stdout, a pipe on stderr, its pty slave, and nothing of the
    parent's (the pty master, the socket, the parent's event loop)."""
    monkeypatch.setenv(sitl_process.ENV, "fork")
    config = load_vehicle("leonard")
    run = SimRun(vehicle_path=config.path, lockstep=False, speed=1.0)
    seen: dict[str, dict[int, tuple[str, tuple[int, int]]]] = {}

    before = set(_children())  # a test worker may have children of its own
    names: list[str] = []

    async def go() -> None:
        stop = asyncio.Event()

        def ready() -> None:
            (child,) = set(_children()) - before
            names.append(Path(f"/proc/{child}/comm").read_text(encoding="ascii").strip())
            seen["child"] = _fds(child)
            seen["parent"] = _fds(os.getpid())
            stop.set()

        await asyncio.wait_for(
            fly_sim(run, config, stop=stop, serve=True, gcs_links=["udpin:127.0.0.1:0"], on_ready=ready), 60
        )

    asyncio.run(go())
    child, parent = seen["child"], seen["parent"]
    assert child[0][0] == child[1][0] == "/dev/null"
    assert child[2][0].startswith("pipe:")
    assert names == ["autopilot-sitl"]  # what ps and top show for it
    assert any(what.startswith("/dev/pts/") for what, _ in child.values())  # its end of the pty
    # (anonymous inodes, the epoll and pidfd, all share one inode: not comparable)
    parents_own = {ino for what, ino in parent.values() if what.startswith(("socket:", "/dev/ptmx"))}
    assert len(parents_own) >= 3  # the pty master, the ground-station socket, the loop's self-pipe
    assert not parents_own & {ino for _, ino in child.values()}, (parent, child)


def test_a_forked_sitl_whose_main_raises_exits_70_with_the_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(argv: list[str]) -> int:
        raise RuntimeError(f"boom with {argv}")

    monkeypatch.setattr(sitl.cli, "main", boom)  # the child has the parent's modules

    async def go() -> tuple[int, str]:
        proc = await sitl_process.start_sitl([*sitl_process.sitl_program(), "--seed", "4"], how="fork")
        code = await asyncio.wait_for(proc.wait(), 30)
        return code, await asyncio.wait_for(proc.read_stderr(), 30)

    code, err = asyncio.run(go())
    assert code == sitl_process.CRASH_STATUS
    assert "RuntimeError: boom with ['--seed', '4']" in err and "Traceback" in err
