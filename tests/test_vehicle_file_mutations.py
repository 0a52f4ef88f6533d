"""Any number in a vehicle file, set to something extreme, gets a clear answer, never a traceback.

One numeric leaf of configs/leonard.yaml at a time is set to 0, −1, 10⁹, 10⁻⁹, NaN or ∞; the
file must then either be refused by the loader (ConfigError, which the CLI prints as one line)
or fly a short lockstep flight without an exception and with every PWM finite and within the
configured range (a plant whose integration diverges ends it incomplete, with its reason in
``FlightResult.diverged``).
The full sweep of all 421 leaves × 6 values found 27 plant values that crashed the SITL's
sensor encoding with a NaN traceback before ``sitl.plant.PlantDiverged``; this samples it.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import yaml
from hypothesis import example, given, settings
from hypothesis import strategies as st

from autopilot.config import CONFIG_DIR, ConfigError, load_vehicle
from autopilot.flight import fly_scenario
from sitl.scenarios import Waypoint, get_scenario

BASE = yaml.safe_load((CONFIG_DIR / "leonard.yaml").read_text())
SHORT = dataclasses.replace(get_scenario("paper-reference"), waypoints=(Waypoint(0.3, 0.0, 2.0),))


def _leaves(d: object, path: tuple = ()) -> list[tuple]:
    if isinstance(d, dict):
        return [p for k, v in d.items() for p in _leaves(v, (*path, k))]
    if isinstance(d, list):
        return [p for i, v in enumerate(d) for p in _leaves(v, (*path, i))]
    if isinstance(d, int | float) and not isinstance(d, bool):
        return [path]
    return []


LEAVES = _leaves(BASE)
VALUES = (0, -1, 1e9, 1e-9, math.nan, math.inf)


def test_the_sweep_covers_the_whole_file() -> None:
    assert len(LEAVES) > 400  # 421 on today's leonard.yaml: every section, gains included


@settings(max_examples=12, deadline=None, derandomize=True)
@given(st.sampled_from(LEAVES), st.sampled_from(VALUES))
# three of the 27 that crashed the SITL with a NaN traceback before PlantDiverged
@example(("plant", "mass_kg"), 1e9)
@example(("plant", "r_g_m", 0), -1)
@example(("plant", "current_m_s", 1), 1e9)
def test_an_extreme_number_is_refused_or_flown_safely(tmp_path_factory, leaf: tuple, value: float) -> None:
    data = copy.deepcopy(BASE)
    node = data
    for key in leaf[:-1]:
        node = node[key]
    node[leaf[-1]] = value
    path = Path(tmp_path_factory.mktemp("mut")) / "v.yaml"
    path.write_text(yaml.safe_dump(data))
    try:
        config = load_vehicle(path)
    except ConfigError as exc:
        assert str(path) in str(exc)  # names the file (and the key, tests/test_config.py)
        return
    pwm: list[tuple[int, ...]] = []
    r = fly_scenario(config, SHORT, on_step=[lambda _f, res, _now: pwm.append(res.pwm_us)])
    a = np.array(pwm, dtype=float)
    lo, hi = config.thrusters.pwm.min_us, config.thrusters.pwm.max_us
    assert a.size == 0 or (np.all(np.isfinite(a)) and a.min() >= lo and a.max() <= hi)
    assert r.diverged is None or (not r.completed and "integration diverged" in r.diverged)
