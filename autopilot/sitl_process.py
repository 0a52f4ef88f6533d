"""The SITL's own process, started for `autopilot sim` and `autopilot scenario`.

Two ways to start the same program (``sitl.cli.main`` with the same arguments, on the slave end
of the same pty), chosen by :func:`start_sitl`:

- ``fork`` (the default where it is safe: one thread, asyncio's loop, Linux ≥ 5.3; `autopilot
  sim` and `scenario` start the SITL before any other thread): the autopilot process forks and
  the child runs the
  SITL's ``main``. The child has the modules the autopilot imported already (numpy, pymavlink,
  asyncio, the vehicle-file loader), so the SITL starts in a few milliseconds instead of the
  ~0.15 s a new interpreter spends importing them: in a 60 s lockstep scenario that start-up
  was a fifth of the flight's wall time (bench/README.md). Before ``main`` the child drops
  everything of its parent's that a new process would not have: the parent's running event loop
  and its signal wake-up, the signal handlers, every inherited file descriptor above stderr (the
  pty master, ground-station sockets, logs), the parent's log handlers; stdin and stdout are
  /dev/null and stderr is a pipe the parent reads, as for ``exec``. It never returns into the
  parent's code: it leaves through ``os._exit`` with ``main``'s exit status (70 on a crash, with
  the traceback on its stderr).
- ``exec``: ``python -m sitl …`` in a new interpreter, the way ``autopilot-sitl`` runs by hand.
  Used where forking is not safe: beside other threads, under uvloop (libuv's state does not
  survive a fork), without a working ``os.pidfd_open`` (not Linux, or a kernel before 5.3), or
  when asked for (``AUTOPILOT_SITL_START=exec``; ``fork`` forks beside other threads too).

The flight is the same either way, bit for bit (``tests/test_sitl_process.py``).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import gc
import logging
import os
import signal
import sys
import threading
import traceback
from collections.abc import Sequence

ENV = "AUTOPILOT_SITL_START"
CHOICES = ("auto", "fork", "exec")
PROCESS_NAME = "autopilot-sitl"
"""The forked SITL's name in /proc (``comm``: ps, top), as an exec'd one is named by its command."""
CRASH_STATUS = 70
"""Exit status of a forked SITL whose ``main`` raised (EX_SOFTWARE)."""


class SitlProcess:
    """The running SITL: its exit status, signals, and what it wrote on stderr."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    async def wait(self) -> int:
        raise NotImplementedError

    def send_signal(self, sig: int) -> None:
        raise NotImplementedError

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    async def read_stderr(self) -> str:
        """Everything the SITL wrote on stderr, once it has closed it (at exit)."""
        raise NotImplementedError


class _ExecProcess(SitlProcess):
    def __init__(self, proc: asyncio.subprocess.Process) -> None:
        super().__init__(proc.pid)
        self._proc = proc

    async def wait(self) -> int:
        code = await self._proc.wait()
        self.returncode = code
        return code

    def send_signal(self, sig: int) -> None:
        if self._proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                self._proc.send_signal(sig)

    async def read_stderr(self) -> str:
        assert self._proc.stderr is not None
        return (await self._proc.stderr.read()).decode("utf-8", "replace")


class _ForkedProcess(SitlProcess):
    def __init__(self, pid: int, stderr_fd: int) -> None:
        super().__init__(pid)
        self._loop = asyncio.get_running_loop()
        self._exited = self._loop.create_future()
        self._pidfd = os.pidfd_open(pid)
        self._loop.add_reader(self._pidfd, self._reap)
        self._stderr_fd = stderr_fd
        self._stderr = bytearray()
        self._stderr_done = self._loop.create_future()
        os.set_blocking(stderr_fd, False)
        self._loop.add_reader(stderr_fd, self._read_some)

    def _reap(self) -> None:
        try:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
        except ChildProcessError:  # reaped by someone else's waitpid(-1): the status is lost
            pid, status = self.pid, 255 << 8
        if pid == 0:
            return  # not yet (a spurious wake-up)
        self._loop.remove_reader(self._pidfd)
        os.close(self._pidfd)
        self.returncode = os.waitstatus_to_exitcode(status)
        if not self._exited.done():
            self._exited.set_result(self.returncode)

    def _read_some(self) -> None:
        try:
            data = os.read(self._stderr_fd, 65536)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if data:
            self._stderr += data
            return
        self._loop.remove_reader(self._stderr_fd)
        os.close(self._stderr_fd)
        if not self._stderr_done.done():
            self._stderr_done.set_result(None)

    async def wait(self) -> int:
        return await asyncio.shield(self._exited)

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, sig)

    async def read_stderr(self) -> str:
        await asyncio.shield(self._stderr_done)
        return self._stderr.decode("utf-8", "replace")


def how_to_start() -> str:
    """'fork' or 'exec' for ``AUTOPILOT_SITL_START`` (unset: auto; the module docstring says
    when each is used). ``fork`` forks even beside other threads (tests compare the two)."""
    wanted = os.environ.get(ENV, "").strip().lower() or "auto"
    if wanted not in CHOICES:
        raise ValueError(f"{ENV}={os.environ.get(ENV)!r}: expected one of {', '.join(CHOICES)}")
    if wanted == "exec" or not _pidfd_works():
        return "exec"
    loop = asyncio.get_running_loop()
    if not isinstance(loop, asyncio.BaseEventLoop):
        return "exec"  # uvloop's (not an asyncio.BaseEventLoop)
    if wanted == "auto" and threading.active_count() > 1:
        return "exec"  # a lock another thread holds at the fork would stay held in the child
    return "fork"


@functools.cache
def _pidfd_works() -> bool:
    """os.fork and os.pidfd_open both there, and the kernel (Linux ≥ 5.3) gives a pidfd."""
    if not hasattr(os, "fork") or not hasattr(os, "pidfd_open"):
        return False
    try:
        os.close(os.pidfd_open(os.getpid()))
    except OSError:
        return False
    return True


def sitl_program() -> list[str]:
    """How ``exec`` runs the SITL: this interpreter, ``-m sitl``."""
    return [sys.executable, "-m", "sitl"]


async def start_sitl(command: Sequence[str], how: str | None = None) -> SitlProcess:
    """Start the SITL ``command`` (:func:`sitl_program` + its arguments).

    A command that is not :func:`sitl_program`'s (wrapped, e.g. in ``python -m cProfile``) is
    exec'd as it is.
    """
    how = how or how_to_start()
    prefix = sitl_program()
    if how == "exec" or list(command[: len(prefix)]) != prefix:
        proc = await asyncio.create_subprocess_exec(
            *command,
            stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.DEVNULL,
            stderr=asyncio.subprocess.PIPE,
        )  # fmt: skip
        return _ExecProcess(proc)
    read_fd, write_fd = os.pipe()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()  # or the child would write the parent's buffered output a second time
    try:
        pid = os.fork()
    except OSError:
        os.close(read_fd)
        os.close(write_fd)
        raise
    if pid == 0:
        _run_in_child(list(command[len(prefix) :]), write_fd)  # never returns
    os.close(write_fd)
    return _ForkedProcess(pid, read_fd)


_kept: list[object] = []


def _run_in_child(args: list[str], stderr_fd: int) -> None:
    status = CRASH_STATUS
    try:
        gc.freeze()  # the parent's objects stay as they are: no finaliser closes a reused fd
        asyncio.events._set_running_loop(None)  # the parent's loop is not ours to run
        asyncio.set_event_loop_policy(None)
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGPIPE, signal.SIGCHLD):
            signal.signal(sig, signal.SIG_DFL)
        with contextlib.suppress(OSError), open("/proc/self/comm", "w", encoding="ascii") as comm:
            comm.write(PROCESS_NAME)  # what ps, top and systemd show for it
        devnull = os.open(os.devnull, os.O_RDWR)
        os.dup2(devnull, 0)
        os.dup2(devnull, 1)
        os.dup2(stderr_fd, 2)
        os.closerange(3, _max_fd())
        # fresh text streams on fds 0-2: the parent's may be anything (pytest's capture, a file);
        # the old ones are kept referenced, so that none is finalised onto a reused fd
        _kept.extend((sys.stdin, sys.stdout, sys.stderr))
        sys.stdin = open(0, encoding="utf-8", closefd=False)
        sys.stdout = open(1, "w", encoding="utf-8", closefd=False)
        sys.stderr = open(2, "w", encoding="utf-8", errors="backslashreplace", buffering=1, closefd=False)
        root = logging.getLogger()
        for handler in list(root.handlers):
            root.removeHandler(handler)  # not closed: its stream is sys.stderr, now the pipe
        root.setLevel(logging.WARNING)
        for logger in list(logging.Logger.manager.loggerDict.values()):
            if isinstance(logger, logging.Logger):
                logger.setLevel(logging.NOTSET)
                logger.handlers.clear()
        from sitl.cli import main

        status = main(args)
    except SystemExit as exc:
        status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:
        with contextlib.suppress(BaseException):
            traceback.print_exc()
    finally:
        with contextlib.suppress(BaseException):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(status)


def _max_fd() -> int:
    try:
        return max(int(name) for name in os.listdir("/proc/self/fd")) + 1
    except (OSError, ValueError):
        try:
            return os.sysconf("SC_OPEN_MAX")
        except (OSError, ValueError):
            return 4096
