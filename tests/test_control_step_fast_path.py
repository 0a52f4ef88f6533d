"""The control step's plain-float paths give what the code they replaced gave: the inverse
thrust curve written out in ``ControlCore.thrust_to_pwm`` against ``ThrustCurve.pwm_one``, and
RAC/RACI ``update_lists`` against ``update``."""

from __future__ import annotations

import math
import random

import numpy as np

from autopilot.config import load_vehicle
from autopilot.control import make_controller
from autopilot.core import ControlCore


def reference_pwm(core: ControlCore, f_n: np.ndarray) -> tuple[int, ...]:
    """``thrust_to_pwm`` as it was: ``pwm_one`` per thruster, then the clamp."""
    lo, hi = core.pwm_min_us, core.pwm_max_us
    out = []
    for f, d, neutral in zip(f_n.tolist(), core.direction.tolist(), core.neutral_pwm, strict=True):
        v = core.curve.pwm_one(f * d)
        out.append(round(min(max(v, lo), hi)) if math.isfinite(v) else neutral)
    return tuple(out)


def test_thrust_to_pwm_is_pwm_one_and_the_clamp() -> None:
    rng = random.Random(5)
    special = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e-300, -1e-300, 1e300, -1e300]
    for name in ("leonard", "bluerov2_heavy"):
        core = ControlCore(load_vehicle(name))
        n = len(core.neutral_pwm)
        for setup in range(3):
            if setup == 1:
                core.direction[0] = -1.0
                core.set_pwm_limits(1200.0, 1750.0)
            if setup == 2:
                core.set_pwm_limits(1460.0, 1540.0)
            for _ in range(2000):
                f = [rng.choice(special) if rng.random() < 0.1 else rng.gauss(0.0, 15.0) for _ in range(n)]
                f_n = np.array(f)
                assert core.thrust_to_pwm(f_n) == reference_pwm(core, f_n), (name, setup, f)


def test_update_lists_is_update() -> None:
    rng = random.Random(6)
    ap = load_vehicle("leonard").autopilot
    for law in ("rac", "raci"):
        a = make_controller(law, ap, (False, False, True, True, True, True))
        b = make_controller(law, ap, (False, False, True, True, True, True))
        for k in range(3000):
            e = [rng.gauss(0.0, 0.3) for _ in range(6)]
            ed = [rng.gauss(0.0, 0.3) for _ in range(6)]
            if k % 97 == 0:
                e[2] = math.nan
            sat = [rng.random() < 0.2 for _ in range(6)]
            dt = rng.choice((0.05, 0.05, 0.0, 0.1, math.nan))
            want = a.update(np.array(e), np.array(ed), np.zeros(6), dt, np.array(sat))
            got = b.update_lists(list(e), list(ed), [0.0] * 6, dt, list(sat))
            assert np.array(got).tobytes() == want.tobytes()
            assert a.telemetry().keys() == b.telemetry().keys()
            for key, value in a.telemetry().items():
                assert value.tobytes() == b.telemetry()[key].tobytes(), (law, k, key)
