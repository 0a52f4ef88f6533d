"""The event loop choice (autopilot/eventloop.py): asyncio's own by default, uvloop on request,
a clear error for a bad value or a missing uvloop; a lockstep flight gives the same numbers on
both."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from autopilot import eventloop


@pytest.mark.parametrize(
    ("value", "expected"), [(None, "asyncio"), ("", "asyncio"), ("asyncio", "asyncio"), ("UVLOOP", "uvloop")]
)
def test_the_choice_follows_the_variable(
    monkeypatch: pytest.MonkeyPatch, value: str | None, expected: str
) -> None:
    pytest.importorskip("uvloop")  # the test extra installs the uvloop extra
    if value is None:
        monkeypatch.delenv(eventloop.ENV, raising=False)
    else:
        monkeypatch.setenv(eventloop.ENV, value)
    assert eventloop.choice() == expected


def test_uvloop_asked_for_and_missing_is_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "uvloop", None)  # as if not installed
    monkeypatch.setenv(eventloop.ENV, "asyncio")
    assert eventloop.choice() == "asyncio"
    monkeypatch.setenv(eventloop.ENV, "uvloop")

    async def never() -> None:
        raise AssertionError("must not run")

    with pytest.raises(
        eventloop.EventLoopError, match=r"uvloop is not installed: pip install 'rac-autopilot\[uvloop\]'"
    ):
        eventloop.run(never())


def test_a_bad_value_is_refused_by_both_programs_before_anything_runs() -> None:
    env = {"AUTOPILOT_EVENT_LOOP": "epoll", "PATH": "/usr/bin:/bin"}
    for argv in (
        [sys.executable, "-m", "autopilot.cli", "scenario", "paper-reference"],
        [sys.executable, "-m", "sitl", "--link", "serial:/nonexistent:115200"],
    ):
        p = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=60)
        assert p.returncode == 2, p.stderr
        assert "AUTOPILOT_EVENT_LOOP='epoll': expected one of asyncio, uvloop" in p.stderr
        assert "Traceback" not in p.stderr


def test_a_lockstep_flight_gives_the_same_numbers_on_both_loops() -> None:
    pytest.importorskip("uvloop")
    out = {}
    for loop in ("asyncio", "uvloop"):
        p = subprocess.run(
            [sys.executable, "-m", "autopilot.cli", "scenario", "S1-C1", "--json", "-"],
            env={"AUTOPILOT_EVENT_LOOP": loop, "PATH": "/usr/bin:/bin"},
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert p.returncode == 0, p.stderr
        out[loop] = json.loads(p.stdout)["axes"]
    assert out["asyncio"] == out["uvloop"]
    assert out["uvloop"]["z"]["rmse"] > 0
