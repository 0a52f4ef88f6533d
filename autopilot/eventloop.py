"""The event loop every process of the project runs on: asyncio's own, or uvloop on request.

    AUTOPILOT_EVENT_LOOP=asyncio   asyncio's own loop (the default)
    AUTOPILOT_EVENT_LOOP=uvloop    uvloop (the ``uvloop`` extra); an error, before anything
                                   runs, where it is not installed

``autopilot run``, ``sim`` and ``scenario`` and ``autopilot-sitl`` read it; the SITL a ``sim``
spawns inherits it. Nothing in the project depends on which loop runs: lockstep flights give the
same numbers bit for bit on both (tests/test_eventloop.py). uvloop is not the default because
it was measured, not assumed (bench/README.md, "uvloop"): over 8 interleaved pairs of lockstep
flights the median real-time factor was 43.2× against asyncio's 41.4× (+4 %, inside the
machine's spread of 38–50×), and the sample → command latency was the same within noise.
"""

from __future__ import annotations

import asyncio
import os
from collections.abc import Coroutine
from typing import Any, TypeVar

ENV = "AUTOPILOT_EVENT_LOOP"
CHOICES = ("asyncio", "uvloop")

T = TypeVar("T")


class EventLoopError(ValueError):
    """A bad AUTOPILOT_EVENT_LOOP, or uvloop asked for and not installed."""


def choice() -> str:
    """'asyncio' or 'uvloop', from AUTOPILOT_EVENT_LOOP (unset or empty: asyncio)."""
    wanted = os.environ.get(ENV, "").strip().lower() or "asyncio"
    if wanted not in CHOICES:
        raise EventLoopError(f"{ENV}={os.environ.get(ENV)!r}: expected one of {', '.join(CHOICES)}")
    if wanted == "uvloop":
        try:
            import uvloop  # noqa: F401
        except ImportError:
            raise EventLoopError(
                f"{ENV}=uvloop but uvloop is not installed: pip install 'rac-autopilot[uvloop]'"
            ) from None
    return wanted


def run(main: Coroutine[Any, Any, T]) -> T:
    """``asyncio.run(main)`` on the chosen loop."""
    try:
        which = choice()
    except EventLoopError:
        main.close()  # never started: no "coroutine was never awaited" warning
        raise
    if which == "uvloop":
        import uvloop

        with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner:
            return runner.run(main)
    return asyncio.run(main)
