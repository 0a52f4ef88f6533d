"""argparse value types shared by `autopilot` and `autopilot-sitl`: bad values are refused
with a message saying what was expected (argparse turns it into exit 2)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def number(
    lo: float | None = None, hi: float | None = None, *, lo_open: bool = False
) -> Callable[[str], float]:
    """A finite float within [lo, hi] (or (lo, hi] with ``lo_open``)."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise argparse.ArgumentTypeError(
                f"expected a number {'>' if lo_open else '>='} {lo:g}, got {text}"
            )
        if hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"expected a number <= {hi:g}, got {text}")
        return v

    return parse


def seed(text: str) -> int:
    """A noise seed: an integer >= 0 (numpy's generators refuse negative seeds)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return v


def count(lo: int, hi: int) -> Callable[[str], int]:
    """A whole number within [lo, hi] (workers, trials, family sizes)."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected a whole number in {lo}..{hi}, got {text}")
        return v

    return parse
