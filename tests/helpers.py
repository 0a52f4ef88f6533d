"""Shared helpers for tests that run the real command-line programs."""

from __future__ import annotations

import atexit
import json
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent


def run_cli(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    """`autopilot ARGS` as a real subprocess (the installed entry point's module)."""
    return subprocess.run(
        [sys.executable, "-m", "autopilot.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        stdin=subprocess.DEVNULL,
    )


def scenario_json(name: str, controller: str = "rac", *extra: str) -> dict[str, Any]:
    proc = run_cli("scenario", name, "--controller", controller, "--json", "-", *extra)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def free_udp_port() -> int:
    """A UDP port nobody holds on 127.0.0.1 right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


_started: list[subprocess.Popen[str]] = []
"""every :class:`Proc`'s process, killed at exit if still running (see ``_kill_leftovers``)."""


@atexit.register
def _kill_leftovers() -> None:
    """A test that fails before its ``stop()`` must not leave a program running after the test
    session: an ``autopilot run`` that keeps retrying a pty's path opens the pty that a later
    run gets under the same number, and takes its bytes."""
    for p in _started:
        if p.poll() is None:
            p.kill()
            p.wait()


class Proc:
    """A child process whose output lines (stdout and stderr merged) are read into a queue.

    Killed when the test process exits if nobody stopped it."""

    def __init__(self, args: Sequence[str], *, cwd: Path = REPO, stdin: bool = False) -> None:
        self.args = list(args)
        self.p = subprocess.Popen(
            self.args,
            stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            cwd=cwd,
        )
        _started.append(self.p)
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.p.stdout is not None
        for line in self.p.stdout:
            self.lines.put(line.rstrip("\n"))

    def send(self, line: str) -> None:
        """A line on the child's standard input (``stdin=True``)."""
        assert self.p.stdin is not None
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()

    def alive(self) -> bool:
        return self.p.poll() is None

    def wait_for(self, text: str, timeout_s: float = 30.0) -> str:
        """The first new output line containing ``text``; AssertionError after ``timeout_s``."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=min(0.2, max(end - time.monotonic(), 0.01)))
            except queue.Empty:
                if self.p.poll() is not None and self.lines.empty():
                    break
                continue
            self.seen.append(line)
            if text in line:
                return line
        raise AssertionError(f"no line with {text!r} within {timeout_s} s; output:\n{self.output()}")

    def output(self) -> str:
        """Every line read so far (after the process ended: all of them)."""
        while True:
            try:
                self.seen.append(self.lines.get_nowait())
            except queue.Empty:
                return "\n".join(self.seen[-60:])

    def stop(self, timeout_s: float = 20.0) -> int:
        """SIGTERM, then the exit status (killed after ``timeout_s``, which fails the caller).

        A piped standard input is closed first: programs that read commands there (MAVProxy)
        take its end as the signal to quit.
        """
        if self.p.stdin is not None and not self.p.stdin.closed:
            try:
                self.p.stdin.close()
            except OSError:
                pass
            try:
                return self._finish(self.p.wait(timeout=5.0))
            except subprocess.TimeoutExpired:
                pass
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
        try:
            rc = self.p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()
            raise AssertionError(
                f"{self.args[:4]} did not exit on SIGTERM; output:\n{self.output()}"
            ) from None
        return self._finish(rc)

    def _finish(self, rc: int) -> int:
        self._reader.join(timeout=5.0)
        return rc


_HOLD_PORT = """
import sys, serial
port = serial.Serial(sys.argv[1], 115200, exclusive=True)
print("held", flush=True)
sys.stdin.read()
"""


@contextmanager
def port_held(path: str) -> Iterator[subprocess.Popen[str]]:
    """Another program holding the serial port at ``path`` (pyserial, exclusive) while inside."""
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLD_PORT, path], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        yield holder
    finally:
        holder.communicate("", timeout=10.0)  # EOF on its stdin: it exits, the lock goes
