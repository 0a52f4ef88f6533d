"""Robust gain tuning: the paper's Section V-C procedure made systematic, the same for every law.

    autopilot tune --vehicle leonard --controller raci [--trials 30] [--plants 10] [--out DIR]

What is optimised, for each controlled axis of the paper (depth z and yaw; with ``--axes
roll,pitch`` the attitude held level instead, scored on depth's scenarios by the RMSE against the
plant's true roll and pitch, the other axes keeping the file's gains, which a trial may not
cost more than ``OTHER_AXES_TOLERANCE`` of their training p90):

- the objective is the **p90 of RMSE over a training family**: for each scenario, the first
  ``--plants`` members of the family (seed 1) whose thrusters can hold that scenario's static
  depth load at all (``autopilot.campaign.plant_holds``; an unholdable plant says nothing about
  the law) (the standard family of
  ``configs/families/``, seed 1 — never the test family's seed), summed over the scenarios that
  exercise the axis (z: paper-reference, S1-C1, S2; yaw: paper-reference, S1-C2, S2), in m or
  rad: the same objective for every law, whatever gains it starts from;
- under **one shared energy budget**: the mean ∫|τ|dt of the training runs may not exceed the
  mean of their caps, each the run's duration × (the static force its plant needs — |B − W|
  for depth, with the scenario's buoyancy step — plus ``BUDGET_FRACTION`` of the axis'
  authority, what the allocator delivers to that axis alone,
  ``autopilot.allocation.axis_authority``). The cap depends on the vehicle and the plants
  only, never on the law; a trial above it is infeasible (an Optuna constraint), not merely
  penalised;
- searched by Optuna's TPE sampler (seeded), its study kept in SQLite (``--storage``), so a
  search resumes and can run from several processes. Every gain of the law is searched, over
  ranges stated relative to the axis' authority (so the same space fits any vehicle). A winner
  within ``EDGE_FRACTION`` of a bound (in log space) widens that bound ×``WIDEN`` and the
  search goes on, for up to ``WIDENING_ROUNDS`` rounds, so no winner sits on an edge of its range
  (one that still does is named in the record and the doc).

z and yaw are two studies flown together: one trial of each shares its flights (the axes are
allocated from separate thruster blocks on Leonard and nearly decoupled elsewhere), which
halves the cost. Flights are :func:`autopilot.flight.fly_scenario` on the campaign engine.
Cost is kept down by common random numbers: the same ``--plants`` training members and seeds
for every trial, as ``shared/docs/findings.md`` suggests; the winner is then flown on
``--check`` further training members and reported.

A retune keeps what the file had unless it generalises better: when a study's first trial was
the vehicle file's gains (``start_from_file``) and ``--check`` is given, those gains are flown on
the check plants too, and per axis the search's winner replaces them only if its check score
is lower as well (:func:`_keep_or_replace`). A winner that is better on the training plants
alone has fitted them; on the BlueROV2 Heavy RAC's yaw winner scored 0.131 on its 8 training
plants against the file's 0.141, but 0.190 against 0.178 on the 24 check plants.

Output: ``gains-<vehicle>-<controller>.yaml`` (a block for the vehicle file; ``--apply``
writes it into the vehicle file itself) and ``tune-<vehicle>-<controller>.json``, the record
of how it was found, from which ``docs/tuning.md`` is regenerated (``--doc``).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.allocation import axis_authority, frame_axis_names
from autopilot.campaign import (
    ATTITUDE_AXES,
    NOMINAL,
    Task,
    cell_float,
    local_pool,
    plant_holds,
    plant_levels,
    run_tasks,
    with_gains,
)
from autopilot.config import AXES, VehicleConfig
from sitl.family import FamilySpec, sample_family

AXIS_SCENARIOS: dict[str, tuple[str, ...]] = {
    "z": ("paper-reference", "S1-C1", "S2"),
    "yaw": ("paper-reference", "S1-C2", "S2"),
    # no paper scenario exercises roll and pitch: every one holds them at 0 while the plant's
    # CG shift leans on them all flight and S1-C1's pushes and S2's buoyancy step load the
    # vertical thrusters they share with depth, so they are scored on depth's scenarios (those
    # with a training plant that can be held at depth and level: on Leonard not S2, _search)
    "roll": ("paper-reference", "S1-C1", "S2"),
    "pitch": ("paper-reference", "S1-C1", "S2"),
}
AXIS_SETS: dict[str, tuple[str, ...]] = {"z,yaw": ("z", "yaw"), "roll,pitch": ("roll", "pitch")}
"""What ``--axes`` accepts: the paper's two axes, or the attitude held level, each a pair of
studies flown together (their trials share flights)."""
BUDGET_FRACTION = 0.4
"""Mean |τ| allowed beyond the static need, as a fraction of the axis' authority (every law)."""
LAMBDA_AT_MAX_SHARE = {("raci", "z"): 0.2}
"""The largest mean share of a training flight that Λ may sit at Λ* (controller, axis): a law
whose adaptive gain rests on its bound is a fixed-gain law, so for the extension that exists to
adapt, a trial above it is infeasible (the issue's bar: Λ_z at Λ* < 20 % of S2). Not for
``rac``: the paper's law is flown as it is, and that it pins is the finding. Not for yaw: on
the BlueROV2 Heavy no RACI yaw trial of 48 met both the energy budget and this share (the 4
with Λ_ψ off its bound used 2.8–6.7 × the budget; docs/robustness.md)."""
OTHER_AXES = ("z", "yaw")
OTHER_AXES_TOLERANCE = 0.01
"""An attitude trial (``--axes roll,pitch``) may not raise the training p90 of depth or yaw (each
summed over the attitude search's scenarios, on its own flights) by more than this share over
the vehicle file's gains: roll and pitch share the vertical thrusters with depth and tilt the
yaw axis, so gains that hold level at the paper's axes' cost are infeasible (an Optuna
constraint), the same for every law. Scoring roll and pitch alone let the baselines' attitude
winners cost them 3–28 % of yaw p90 on Leonard's test family while RAC's moved by 2 % at most
(docs/results.md). A later attitude search with the same depth and yaw gains keeps the lower
reference of the earlier one (:func:`carried_reference`)."""
EDGE_FRACTION = 0.03
WIDEN = 3.0
WIDENING_ROUNDS = 4
"""At most this many widening rounds (of half the trials each) after the search: they go on while
a winner sits on an edge; one still there after the last is named in the record and the doc."""
TRAIN_SEED = 1
TRAIN_FAMILY_N = 200
"""Members of the training family (seed 1); the search and the check fly a part of them."""
"""The training family's seed; the test family of the report uses another (2)."""

# Search space per law: name → (low, high, log, unit). Unit "A" multiplies by the axis'
# authority (N or N·m), "A/m" by authority per metre (or radian) of error, "1" is as given.
Space = Mapping[str, tuple[float, float, bool, str]]
SPACES: dict[str, Space] = {
    "rac": {
        "beta": (0.3, 10.0, True, "1"),
        "sigma0": (0.3, 30.0, True, "1"),
        "Gamma": (0.5, 500.0, True, "A"),
        "mu": (0.001, 0.2, True, "1"),
        "lambda_min": (0.01, 1.0, True, "A"),
        "Lambda_max": (0.2, 10.0, True, "A"),
        # Λ(0), the gain each flight starts from: a gain of the law (the paper's Table II gives
        # it apart from λ), searched like the others; a drawn Λ(0) above Λ* starts at Λ*
        "Lambda0": (0.01, 10.0, True, "A"),
    },
    # RACI: the RAC's gains, and its bias rate and leakage
    "raci": {},
    "smc": {
        "K": (0.05, 10.0, True, "A"),
        "beta": (0.3, 10.0, True, "1"),
        "sigma0": (0.3, 30.0, True, "1"),
    },
    "npdgb": {
        "kp": (0.5, 500.0, True, "A"),
        "kd": (0.1, 200.0, True, "A"),
        "sat_p": (0.05, 3.0, True, "A"),
        "sat_d": (0.05, 3.0, True, "A"),
    },
    "pid": {
        "kp": (0.5, 500.0, True, "A"),
        "ki": (0.05, 500.0, True, "A"),
        "kd": (0.1, 200.0, True, "A"),
        "i_max": (0.02, 2.0, True, "A"),
    },
    "ardusub": {
        "pos_p": (0.3, 30.0, True, "1"),
        "vel_p": (0.3, 100.0, True, "1"),
        "vel_i": (0.01, 100.0, True, "1"),
        "acc_p": (0.005, 5.0, True, "1"),
        "acc_i": (0.005, 20.0, True, "1"),
    },
}
SPACES["raci"] = {
    **SPACES["rac"],
    "Gamma_b": (0.05, 100.0, True, "A"),
    "leak": (0.005, 5.0, True, "1"),
    # the two-rate adaptation: beyond |σ| = σf (a push, far outside the noise) Λ grows at Γf too
    "sigma_fast": (0.02, 2.0, True, "1"),
    "Gamma_fast": (0.5, 2000.0, True, "A"),
}
ATTITUDE_SPACES: dict[str, Space] = {
    # ArduSub's attitude is its angle P (ATC_ANG_RLL_P, default 6) feeding a rate PID
    # (ATC_RAT_RLL_P/I/D, 0.135/0.09/0.0036, scaled by the authority): no third loop, so its
    # acceleration gains stay 0 and the rate D is searched instead
    "ardusub": {
        "pos_p": (0.3, 30.0, True, "1"),
        "vel_p": (0.01, 2.0, True, "1"),
        "vel_i": (0.005, 2.0, True, "1"),
        "vel_d": (0.0001, 0.05, True, "1"),
    },
}
"""Roll and pitch spaces where the law's structure differs there; the others use SPACES."""
OFF_AT_TOP = frozenset({"sigma_fast"})
"""Gains that are off at 0 and, on their log range, as good as off at its top (see file_start)."""
FIXED = {"raci": {"bias_max": ("A", 1.0)}}
"""Bounds that are physics, not gains: |d̂| ≤ the axis' authority."""


class TuneError(RuntimeError):
    """A search that found nothing usable; the message says what to do."""


@dataclass
class Bounds:
    low: float
    high: float
    log: bool


def space_for(controller: str, config: VehicleConfig, axis: str) -> dict[str, Bounds]:
    if controller not in SPACES:
        raise ValueError(
            f"no search space for controller {controller!r}: expected one of {', '.join(SPACES)}"
        )
    A = axis_authority(config.thrusters, AXES.index(axis))
    out = {}
    space = SPACES[controller]
    if axis in ATTITUDE_AXES:
        space = ATTITUDE_SPACES.get(controller, space)
    for name, (lo, hi, log, unit) in space.items():
        k = A if unit == "A" else 1.0
        out[name] = Bounds(lo * k, hi * k, log)
    return out


def file_start(
    controller: str, config: VehicleConfig, axis: str, bounds: dict[str, Bounds]
) -> dict[str, float]:
    """The vehicle file's gains for ``controller`` on ``axis``, as the searched parameters: the
    first trial of a new study. A value outside its range, or on an edge of it (``on_edge``),
    widens that side (``WIDEN`` beyond the value), so that the trial is the file's gains exactly
    and does not sit on an edge: a retune may keep it (``_keep_or_replace``). A gain the file has
    at 0 on a log range (Leonard's hand-set roll and pitch PID had no integral) cannot be drawn:
    it starts at the bottom of its range, the nearest gain the search can give (and that range
    widens beneath it, as for any file gain on an edge); a threshold in ``OFF_AT_TOP`` starts at
    the top instead, where it is as off as at 0."""
    params = getattr(config.autopilot, controller).get(axis)
    if params is None:
        raise TuneError(f"{config.path}: no {controller} gains for axis {axis} to start the search from")
    start = {}
    for name, b in bounds.items():
        v = float(getattr(params, name))
        if b.log and v <= 0.0:
            # a threshold that is off at 0 is off at the top of its range too (RACI's σf: no |σ|
            # reaches it), so the first trial is the file's law; any other gain starts at the bottom
            v = b.high if name in OFF_AT_TOP else b.low
        side = "low" if v < b.low else "high" if v > b.high else on_edge(v, b)
        if side == "low":
            b.low = v / WIDEN
        elif side == "high":
            b.high = v * WIDEN
        start[name] = v
    return start


def run_energy_cap(config: VehicleConfig, axis: str, row: Mapping[str, Any]) -> float:
    """The ∫|τ|dt one run may use, the same for every law: over the run's duration, the static
    force the plant needs (|B − W| for depth, with any buoyancy step of the scenario; the
    moment that holds its CG shift level for roll and pitch; 0 for yaw) plus
    ``BUDGET_FRACTION`` of the axis' authority."""
    A = axis_authority(config.thrusters, AXES.index(axis))
    column = {"z": "static_z_n", "roll": "static_roll_nm", "pitch": "static_pitch_nm"}.get(axis)
    static = float(row.get(column) or 0.0) if column else 0.0
    return (static + BUDGET_FRACTION * A) * float(row.get("duration_s") or 60.0)


def on_edge(value: float, b: Bounds) -> str | None:
    """'low' or 'high' when ``value`` is within EDGE_FRACTION of that bound (log space if log)."""
    if b.log:
        lo, hi, v = math.log(b.low), math.log(b.high), math.log(value)
    else:
        lo, hi, v = b.low, b.high, value
    span = hi - lo
    if span <= 0:
        return None
    if v - lo <= EDGE_FRACTION * span:
        return "low"
    if hi - v <= EDGE_FRACTION * span:
        return "high"
    return None


@dataclass
class AxisStudy:
    axis: str
    study: Any
    bounds: dict[str, Bounds]
    cap: float
    nominal_rmse: dict[str, float]


def resumed_bounds(study: Any, bounds: dict[str, Bounds]) -> None:
    """Give a resumed study the ranges its last trial was drawn from: the widenings of an
    earlier search stay, and the old trials stay inside the space TPE now samples."""
    done = [t for t in study.trials if t.distributions]
    if not done:
        return
    last = done[-1].distributions
    sides = {}
    for name, b in bounds.items():
        d = last.get(name)
        if d is None:
            continue
        if float(d.low) < b.low:
            sides[name] = "low"
        if float(d.high) > b.high:
            sides[name] = "low and high" if name in sides else "high"
        b.low, b.high = min(b.low, float(d.low)), max(b.high, float(d.high))
    if sides and "widened" not in study.user_attrs:  # a study from before widenings were kept
        axis = study.study_name.rsplit("-", 1)[-1]
        study.set_user_attr("widened", [{f"{axis}.{n}": side for n, side in sides.items()}])


def _suggest(trial: Any, bounds: Mapping[str, Bounds]) -> dict[str, float]:
    return {n: trial.suggest_float(n, b.low, b.high, log=b.log) for n, b in bounds.items()}


def _kept_gains(
    controller: str, config: VehicleConfig, axis: str, only: Sequence[str] | None
) -> dict[str, float]:
    """The file's value of each gain of the law's space that a ``--gains`` search leaves alone."""
    if not only:
        return {}
    params = getattr(config.autopilot, controller)[axis]
    return {n: float(getattr(params, n)) for n in SPACES[controller] if n not in only}


def gain_names_error(controller: str, names: Sequence[str]) -> str | None:
    """Why ``--gains`` cannot be searched for ``controller`` (None: it can)."""
    unknown = [n for n in names if n not in SPACES.get(controller, {})]
    if not names or unknown:
        return (
            f"--gains {','.join(names)}: expected gains of {controller}'s search space "
            f"({', '.join(SPACES.get(controller, {}))})"
        )
    return None


def _full_gains(
    controller: str, config: VehicleConfig, axis: str, values: Mapping[str, float]
) -> dict[str, float]:
    gains = dict(values)
    if "lambda_min" in gains and "Lambda_max" in gains:
        # λ ≤ Λ* and Λ(0) ≤ Λ* (Remark 2): a drawn value above the drawn Λ* is lowered to it
        for name in ("lambda_min", "Lambda0"):
            if name in gains:
                gains[name] = min(gains[name], gains["Lambda_max"])
    A = axis_authority(config.thrusters, AXES.index(axis))
    for name, (unit, k) in FIXED.get(controller, {}).items():
        gains[name] = k * (A if unit == "A" else 1.0)
    return gains


def tune(
    config: VehicleConfig,
    controller: str,
    family: FamilySpec,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    **options: Any,
) -> dict[str, Any]:
    """Run the search and return the record (gains per axis and how they were found).

    ``options`` are :func:`_search`'s (trials, plants, check, seeds, storage, sampler_seed,
    progress, axes); the local worker pool lives for the whole search and is closed after it.
    """
    pool = None if scheduler is not None else local_pool(workers)
    try:
        return _search(config, controller, family, scheduler=scheduler, pool=pool, **options)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)


def _search(
    config: VehicleConfig,
    controller: str,
    family: FamilySpec,
    *,
    trials: int = 30,
    plants: int = 10,
    check: int = 0,
    seeds: Sequence[int] = (1,),
    storage: str | None = None,
    scheduler: str | None = None,
    sampler_seed: int = 0,
    progress: bool = True,
    axes: Sequence[str] = ("z", "yaw"),
    start_from_file: bool = True,
    previous: Mapping[str, Any] | None = None,
    pool: Any = None,
    only: Sequence[str] | None = None,
) -> dict[str, Any]:
    """The search itself, on ``pool`` (local) or at ``scheduler`` (Dask).

    ``only``: search just these gains of each axis, the others kept at the vehicle file's (a
    stage from tuned gains, e.g. a law's new parameters; ``--gains``).

    ``start_from_file``: a new study's first trial is the vehicle file's gains for the law
    (:func:`file_start`), so that a search never ends worse than what the file had.
    ``previous``: the last record of the same search (an attitude search's depth and yaw
    reference is carried from it, :func:`carried_reference`)."""
    try:
        import optuna
    except ImportError:
        raise RuntimeError("autopilot tune needs Optuna: pip install 'rac-autopilot[campaign]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    pool_members = sample_family(family, config.plant, max(TRAIN_FAMILY_N, 4 * (plants + check)), TRAIN_SEED)
    # per scenario, the first training plants that can hold it at all (search, then check)
    train: dict[str, list[Any]] = {}
    held: dict[str, list[Any]] = {}
    # the attitude is scored on plants that can be held at depth and level: on the rest the p90
    # is the tilt their CG shift forces beyond the thrusters' authority, the same for any gains
    level = any(a in ATTITUDE_AXES for a in axes)
    for sc in sorted({s for a in axes for s in AXIS_SCENARIOS[a]}):
        ok = [
            m for m in pool_members if plant_holds(m.plant, sc) and (not level or plant_levels(m.plant, sc))
        ]
        if ok[:plants]:
            train[sc], held[sc] = ok[:plants], ok[plants : plants + check]
    # an axis is scored on its scenarios that have a training plant to fly (on Leonard no plant
    # that holds S2's depth load can be held level as well, so roll and pitch leave S2 out)
    axis_scenarios = {a: tuple(sc for sc in AXIS_SCENARIOS[a] if sc in train) for a in axes}
    for a, scs in axis_scenarios.items():
        if not scs:
            raise TuneError(
                f"no plant of the {len(pool_members)} training plants of family {family.name!r} can be"
                f" held {'at depth and level' if level else 'at depth'} in any of {AXIS_SCENARIOS[a]}"
                f" (axis {a}): nothing to score it on"
            )
    scenarios = sorted(train)
    # the paper's axes an attitude search must not cost (OTHER_AXES_TOLERANCE)
    others = tuple(o for o in OTHER_AXES if o not in axes) if level else ()

    def others_p90(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
        """Per other axis, the Σ over the flown scenarios of its p90 RMSE on ``rows``."""
        return {o: sum(_p90s(rows, o, scenarios).values()) for o in others}

    def tasks_for(cfg: VehicleConfig, which: Mapping[str, Sequence[Any]] | None, nominal: bool) -> list[Task]:
        out = []
        for sc in scenarios:
            pl = ([(NOMINAL, {})] if nominal else []) + [
                (m.index, m.values) for m in (which or {}).get(sc, [])
            ]
            out += [Task(cfg, i, v, sc, controller, s) for s in seeds for i, v in pl]
        return out

    studies: dict[str, AxisStudy] = {}  # opened (and refused, if they must be) before any flight
    for k, a in enumerate(axes):
        cap = BUDGET_FRACTION * axis_authority(config.thrusters, AXES.index(a))
        name = f"{config.name}-{controller}-{a}"
        sampler = optuna.samplers.TPESampler(seed=sampler_seed + k, n_startup_trials=8)
        study = optuna.create_study(
            study_name=name, storage=storage, sampler=sampler, direction="minimize", load_if_exists=True
        )
        # a study resumes only with the same objective: the same plants, seeds and budget
        settings = {
            "family": family.digest(),
            "plants": plants,
            "seeds": list(seeds),
            "budget": BUDGET_FRACTION,
            "vehicle": config.name,
        }
        if (controller, a) in LAMBDA_AT_MAX_SHARE:
            settings["lambda_at_max_share"] = LAMBDA_AT_MAX_SHARE[(controller, a)]
        if only:
            settings["gains"] = sorted(only)
        if others:
            settings["other_axes_tolerance"] = OTHER_AXES_TOLERANCE
        old = study.user_attrs.get("settings")
        if old is None:
            study.set_user_attr("settings", settings)
        elif old != settings:
            raise TuneError(
                f"study {name} in {storage} was searched with {old}, not {settings}: "
                "use another --storage (or --out) to start afresh"
            )
        if trials == 0 and not any(t.value is not None for t in study.trials):
            raise TuneError(
                f"--trials 0 re-checks a stored study, and study {name} in {storage or 'memory'} has no "
                "finished trial: give --trials N, or the --storage of an earlier search"
            )
        bounds = space_for(controller, config, a)
        if only:
            bounds = {n: b for n, b in bounds.items() if n in only}
        resumed_bounds(study, bounds)
        if start_from_file and not study.trials:
            study.enqueue_trial(file_start(controller, config, a, bounds))
        studies[a] = AxisStudy(a, study, bounds, cap, {})
    # the vehicle file's gains, flown once: on the nominal plant (recorded as the starting point)
    # and, for an attitude search, on the training plants (the other axes' reference)
    base_rows = list(
        run_tasks(tasks_for(config, train if others else None, True), scheduler=scheduler, pool=pool)
    )
    nominal_rows = [r for r in base_rows if int(r["plant"]) == NOMINAL]
    for a, st in studies.items():
        st.nominal_rmse = {
            r["scenario"]: float(r[f"{a}_rmse"]) for r in nominal_rows if r["scenario"] in axis_scenarios[a]
        }
    others_measured = others_p90([r for r in base_rows if int(r["plant"]) != NOMINAL]) if others else {}
    # what this search flies (kept in its record), and the depth and yaw gains the reference is
    # flown with: a repeated attitude search with both the same keeps the lowest reference any
    # search had, so that each cannot spend the tolerance again
    flown = {
        "family_digest": family.digest(),
        "train_plants": {sc: [m.index for m in ms] for sc, ms in train.items()},
        "check_plants": {sc: [m.index for m in ms] for sc, ms in held.items()},
        "sim_seeds": list(seeds),
    }
    law_gains = getattr(config.autopilot, controller)
    other_gains = {o: dataclasses.asdict(law_gains[o]) for o in others if o in law_gains}
    carried = carried_reference(previous, flown, other_gains) if others else None
    others_ref = lower_of(others_measured, carried["reference"] if carried else None)
    check_floor = carried["check_reference"] if carried else None

    def objective_rows(
        rows: Sequence[Mapping[str, Any]], st: AxisStudy
    ) -> tuple[float, float, float, dict[str, float]]:
        """Score (Σ of the scenarios' p90 RMSEs), mean energy, budget excess (> 0: infeasible), p90s."""
        p90s = _p90s(rows, st.axis, axis_scenarios[st.axis])
        mine = [r for sc in p90s for r in rows if r["scenario"] == sc]  # the order summed before
        mean_e = float(np.mean([float(r[f"{st.axis}_energy"]) for r in mine]))
        mean_cap = float(np.mean([run_energy_cap(config, st.axis, r) for r in mine]))
        return sum(p90s.values()), mean_e, mean_e / mean_cap - 1.0, p90s

    def gains_of(a: str, params: Mapping[str, float]) -> dict[str, float]:
        """A trial's gains for the record: with the file's for what ``only`` leaves alone."""
        return _full_gains(controller, config, a, {**_kept_gains(controller, config, a, only), **params})

    def run_round(n_trials: int, label: str) -> None:
        bar = None
        if progress:
            try:
                from tqdm import tqdm

                bar = tqdm(total=n_trials, desc=f"tune {config.name} {controller} ({label})", unit="trial")
            except ImportError:
                bar = None
        for _ in range(n_trials):
            asked = {a: st.study.ask() for a, st in studies.items()}
            # with the kept gains: λ ≤ Λ* and Λ(0) ≤ Λ* hold for a drawn Λ* under the file's λ too
            gains = {a: gains_of(a, _suggest(asked[a], studies[a].bounds)) for a in studies}
            cfg = with_gains(config, controller, gains)
            rows = list(run_tasks(tasks_for(cfg, train, False), scheduler=scheduler, pool=pool))
            for a, st in studies.items():
                score, energy, excess, p90s = objective_rows(rows, st)
                t = asked[a]
                t.set_constraint("energy", excess)
                t.set_user_attr("energy_excess", excess)
                share_max = LAMBDA_AT_MAX_SHARE.get((controller, a))
                if share_max is not None:
                    share = _lambda_at_max(rows, a, axis_scenarios[a])
                    t.set_constraint("lambda_at_max", share - share_max)
                    t.set_user_attr("lambda_at_max", share)
                    t.set_user_attr("lambda_excess", share - share_max)
                if others:
                    mine = others_p90(rows)
                    worst = _other_axes_excess(mine, others_ref)
                    t.set_constraint("other_axes", worst)
                    t.set_user_attr("other_axes_p90", mine)
                    t.set_user_attr("other_axes_excess", worst)
                t.set_user_attr("energy", energy)
                t.set_user_attr("p90", p90s)
                st.study.tell(t, score)
            if bar is not None:
                best = {a: _best_value(st.study) for a, st in studies.items()}
                bar.set_postfix({a: f"{v:.3f}" for a, v in best.items()})
                bar.update(1)
        if bar is not None:
            bar.close()

    run_round(trials, "search")
    for _round in range(WIDENING_ROUNDS):  # a winner on an edge widens that edge, the search goes on
        edges = {}
        for a, st in studies.items():
            best = _best_trial(st.study)
            if best is None:
                continue
            for n, b in st.bounds.items():
                side = on_edge(best.params[n], b)
                if side == "low":
                    b.low /= WIDEN
                    edges[(a, n)] = side
                elif side == "high":
                    b.high *= WIDEN
                    edges[(a, n)] = side
        if not edges:
            break
        for a, st in studies.items():  # kept with the study: the record, and a search that resumes it
            mine = {f"{b}.{n}": side for (b, n), side in edges.items() if b == a}
            if mine:
                st.study.set_user_attr("widened", [*st.study.user_attrs.get("widened", []), mine])
        run_round(max(trials // 2, 5), "widened")

    result_gains: dict[str, dict[str, float]] = {}
    axes_record: dict[str, Any] = {}
    history = [  # every trial of the study, a resumed search's earlier ones too
        {"axis": a, "trial": t.number, "score": t.value, "energy": t.user_attrs.get("energy"), **t.params}
        for a, st in studies.items()
        for t in st.study.trials
        if t.value is not None
    ]
    n_trials = {a: len(st.study.trials) for a, st in studies.items()}
    # every widening of every round, a resumed search's earlier ones too, one entry per axis
    widened = [w for st in studies.values() for w in st.study.user_attrs.get("widened", [])]
    for a, st in studies.items():
        best = _best_trial(st.study)
        share_cap = LAMBDA_AT_MAX_SHARE.get((controller, a))
        if best is None:
            also = "" if share_cap is None else f" with Λ at Λ* at most {share_cap:.0%} of the time"
            raise TuneError(
                f"no trial met the energy budget{also} for axis {a}; run more --trials (the study resumes)"
            )
        result_gains[a] = gains_of(a, best.params)
        axes_record[a] = {
            "score": best.value,
            "energy": best.user_attrs["energy"],
            "energy_excess": best.user_attrs["energy_excess"],
            **(
                {"lambda_at_max": best.user_attrs["lambda_at_max"], "lambda_at_max_cap": share_cap}
                if share_cap is not None
                else {}
            ),
            **(
                {
                    "other_axes_p90": best.user_attrs["other_axes_p90"],
                    "other_axes_reference": others_ref,
                    "other_axes_tolerance": OTHER_AXES_TOLERANCE,
                }
                if others
                else {}
            ),
            "allowance_beyond_static": st.cap,
            "train_p90": best.user_attrs["p90"],
            "nominal_rmse_before": st.nominal_rmse,
            "bounds": {n: [b.low, b.high, b.log] for n, b in st.bounds.items()},
            "edges": {n: on_edge(best.params[n], b) for n, b in st.bounds.items()},
            "trials": len(st.study.trials),
        }
    if check:

        def checked(gains: Mapping[str, Mapping[str, float]]) -> dict[str, dict[str, Any]]:
            cfg = with_gains(config, controller, gains)
            rows = list(
                run_tasks(tasks_for(cfg, held, False), scheduler=scheduler, pool=pool, progress=progress)
            )
            out = {}
            for a, st in studies.items():
                score, energy, _, p90s = objective_rows(rows, st)
                n_check = min(len(held[sc]) for sc in axis_scenarios[a])
                out[a] = {"plants": n_check, "score": score, "energy": energy, "p90": p90s}
                if (controller, a) in LAMBDA_AT_MAX_SHARE:
                    out[a]["lambda_at_max"] = _lambda_at_max(rows, a, axis_scenarios[a])
                if others:
                    out[a]["other_axes_p90"] = others_p90(rows)
            return out

        winner_check = checked(result_gains)
        for a in studies:
            axes_record[a]["check"] = winner_check[a]
        # the file's gains (a study's first trial) stay unless the winner also checks better
        differ = {}
        for a, st in studies.items():
            start = _start_trial(st.study)
            if start is not None and _feasible(start) and start.number != _best_trial(st.study).number:
                differ[a] = start
        start_check: dict[str, dict[str, Any]] = {}
        if differ:
            start_gains = {a: gains_of(a, t.params) for a, t in differ.items()}
            # every differing axis' file gains in one set of flights (z and yaw are nearly
            # decoupled, as in the search itself); each axis then chooses on its own score
            start_check = checked({**result_gains, **start_gains})
            # the keep rule's depth and yaw reference: the file's gains', or lower if carried
            for a, t in differ.items():
                _keep_or_replace(
                    axes_record[a], result_gains, a, start_gains[a], t, start_check[a], check_floor
                )
    other_axes: dict[str, Any] = {}
    if others:
        other_axes = {
            "gains": other_gains,
            "reference": others_ref,
            "measured": others_measured,
            "carried_from": carried["date"] if carried else None,
        }
        if check:
            # what the file's gains gave depth and yaw on the check plants (the winner's flights
            # when the winner is the file's gains), lowered by a carried one, for the next search
            file_check = (
                next(iter(start_check.values()))["other_axes_p90"]
                if start_check
                else next(iter(winner_check.values()))["other_axes_p90"]
            )
            other_axes["check_reference"] = lower_of(file_check, check_floor)
    return {
        "vehicle": config.name,
        "controller": controller,
        "date": _dt.date.today().isoformat(),
        "family": family.name,
        "family_digest": flown["family_digest"],
        "train_seed": TRAIN_SEED,
        **{k: flown[k] for k in ("train_plants", "check_plants", "sim_seeds")},
        "scenarios": {a: list(axis_scenarios[a]) for a in axes},
        "budget_fraction": BUDGET_FRACTION,
        "sampler": f"optuna TPE (seed {sampler_seed}), "
        + ", ".join(f"{n} trials for {a}" for a, n in n_trials.items())
        + " (widening rounds included)"
        + (", the first the vehicle file's gains" if start_from_file else ""),
        "widened": widened,
        **({"searched": sorted(only)} if only else {}),
        "gains": result_gains,
        "axes": axes_record,
        **({"other_axes": other_axes} if other_axes else {}),
        "history": history,
    }


def _start_trial(study: Any) -> Any:
    """The study's trial 0 if it was enqueued (the vehicle file's gains) and finished, else None."""
    first = next((t for t in study.trials if t.number == 0), None)
    if first is None or first.value is None or "fixed_params" not in first.system_attrs:
        return None
    return first


def _keep_or_replace(
    rec: dict[str, Any],
    gains: dict[str, dict[str, float]],
    axis: str,
    start_gains: dict[str, float],
    start: Any,
    start_check: Mapping[str, Any],
    other_axes_floor: Mapping[str, float] | None = None,
) -> None:
    """Keep the file's gains (``start``, the study's first trial) on ``axis`` unless the search's
    winner checks better too: ``rec`` (the axis' record) and ``gains`` (the result) are updated.
    ``other_axes_floor``: a carried depth and yaw reference on the check plants
    (:func:`carried_reference`), used where it is below what the file's gains give."""
    winner_check = rec["check"]
    # an attitude winner must also leave the paper's axes on the check plants within the
    # tolerance of what the file's gains give them there (OTHER_AXES_TOLERANCE), or of a lower
    # reference an earlier search with the same depth and yaw gains had
    reference = (
        lower_of(start_check["other_axes_p90"], other_axes_floor) if "other_axes_p90" in start_check else {}
    )
    costs_others = (
        "other_axes_p90" in winner_check
        and _other_axes_excess(winner_check["other_axes_p90"], reference) > 0.0
    )
    kept = start_check["score"] <= winner_check["score"] or costs_others
    rec["file_gains"] = {
        "training_score": start.value,
        "check_score": start_check["score"],
        "winner_training_score": rec["score"],
        "winner_check_score": winner_check["score"],
        "kept": kept,
        **(
            {
                "costs_other_axes": costs_others,
                "winner_check_other_axes_p90": winner_check["other_axes_p90"],
                "check_other_axes_p90": start_check["other_axes_p90"],
                **(
                    {"check_other_axes_reference": reference}
                    if reference != start_check["other_axes_p90"]
                    else {}
                ),
            }
            if "other_axes_p90" in winner_check
            else {}
        ),
    }
    if not kept:
        return
    gains[axis] = start_gains
    rec.update(
        score=start.value,
        energy=start.user_attrs["energy"],
        energy_excess=start.user_attrs["energy_excess"],
        train_p90=start.user_attrs["p90"],
        check=dict(start_check),
        edges={n: on_edge(start.params[n], Bounds(*b)) for n, b in rec["bounds"].items()},
    )
    if "lambda_at_max" in start.user_attrs:
        rec["lambda_at_max"] = start.user_attrs["lambda_at_max"]
    if "other_axes_p90" in start.user_attrs:
        rec["other_axes_p90"] = start.user_attrs["other_axes_p90"]


def carried_reference(
    previous: Mapping[str, Any] | None, flown: Mapping[str, Any], other_gains: Mapping[str, Any]
) -> dict[str, Any] | None:
    """The depth and yaw reference of an earlier attitude search (its record, ``previous``)
    that a new one keeps: only when that search flew the same family, training and check
    plants and seeds (``flown``, the record's fields of those names) with the same depth and
    yaw gains (``other_gains``, the record's ``other_axes.gains``).
    Each attitude search may cost depth and yaw up to OTHER_AXES_TOLERANCE over its reference;
    with the reference carried, a series of searches cannot spend it once per search. None
    when there is nothing to carry (the first search, or the depth or yaw gains changed)."""
    if not previous:
        return None
    kept = previous.get("other_axes")
    if not isinstance(kept, Mapping) or "reference" not in kept:
        return None
    then = {**{k: previous.get(k) for k in flown}, "gains": kept.get("gains")}
    if json.dumps(then, sort_keys=True) != json.dumps({**flown, "gains": other_gains}, sort_keys=True):
        return None
    return {
        "reference": dict(kept["reference"]),
        "check_reference": dict(kept["check_reference"]) if "check_reference" in kept else None,
        "date": previous.get("date"),
    }


def lower_of(p90: Mapping[str, float], floor: Mapping[str, float] | None) -> dict[str, float]:
    """Per axis the lower of ``p90`` and ``floor`` (a carried reference; None: ``p90``)."""
    return {o: min(v, floor[o]) if floor and o in floor else v for o, v in p90.items()}


def _p90s(rows: Sequence[Mapping[str, Any]], axis: str, scenarios: Sequence[str]) -> dict[str, float]:
    """Per scenario, the p90 of the axis' RMSE over ``rows`` (the search's and the check's score)."""
    return {
        sc: float(np.percentile([float(r[f"{axis}_rmse"]) for r in rows if r["scenario"] == sc], 90))
        for sc in scenarios
    }


def _other_axes_excess(p90: Mapping[str, float], reference: Mapping[str, float]) -> float:
    """How far the worst of the paper's axes is above ``reference`` beyond OTHER_AXES_TOLERANCE
    (> 0: the attitude gains cost it too much)."""
    return max(v / reference[o] - 1.0 - OTHER_AXES_TOLERANCE for o, v in p90.items())


def _lambda_at_max(
    rows: Sequence[Mapping[str, Any]], axis: str, scenarios: Sequence[str] | None = None
) -> float:
    """The mean share of the axis' flights (its ``scenarios``, by default all it has) that its Λ
    sat at Λ* (the campaign's column)."""
    mine = [r for r in rows if r["scenario"] in (AXIS_SCENARIOS[axis] if scenarios is None else scenarios)]
    shares = [v for r in mine if math.isfinite(v := cell_float(r.get(f"{axis}_lambda_at_max")))]
    return float(np.mean(shares)) if shares else 0.0


def _feasible(t: Any) -> bool:
    """Within the energy budget and, where they apply, Λ off its bound (LAMBDA_AT_MAX_SHARE) and
    the paper's axes no worse than the file's gains leave them (OTHER_AXES_TOLERANCE)."""
    a = t.user_attrs
    return (
        t.value is not None
        and a.get("energy_excess", 0.0) <= 0.0
        and a.get("lambda_excess", 0.0) <= 0.0
        and a.get("other_axes_excess", 0.0) <= 0.0
    )


def _best_trial(study: Any) -> Any:
    feasible = [t for t in study.trials if _feasible(t)]
    return min(feasible, key=lambda t: t.value) if feasible else None


def _best_value(study: Any) -> float:
    t = _best_trial(study)
    return math.nan if t is None else float(t.value)


# --------------------------------------------------------------------------- outputs


def _fmt(v: float) -> str:
    return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.0f}"


def gains_block(record: Mapping[str, Any], config: VehicleConfig) -> str:
    """The controller's section for the vehicle file: tuned axes from the record, others kept."""
    controller = record["controller"]
    section = getattr(config.autopilot, controller)
    lines = [f"  {controller}:  # autopilot tune, {record['date']}: docs/tuning.md"]
    for axis in AXES:
        if axis not in section:
            continue
        p = dataclasses.asdict(section[axis])
        p.update(record["gains"].get(axis, {}))
        body = ", ".join(f"{k}: {_fmt(float(v))}" for k, v in p.items())
        lines.append(f"    {axis + ':':6s} {{{body}}}")
    return "\n".join(lines) + "\n"


def apply_to_vehicle_file(path: Path, block: str, controller: str) -> None:
    """Replace the controller's section under ``autopilot:`` in the vehicle file with ``block``."""
    text = path.read_text(encoding="utf-8")
    pattern = re.compile(rf"^  {re.escape(controller)}:.*\n(?:    .*\n|\s*#.*\n)*", re.MULTILINE)
    if not pattern.search(text):
        raise ValueError(f"{path}: no 'autopilot.{controller}' section to replace")
    path.write_text(pattern.sub(lambda _m: block, text, count=1), encoding="utf-8")


def write_record(record: Mapping[str, Any], out_dir: Path, config: VehicleConfig) -> tuple[Path, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = record_stem(record)
    rec_path = out_dir / f"tune-{stem}.json"
    rec_path.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    block_path = out_dir / f"gains-{stem}.yaml"
    block_path.write_text(gains_block(record, config), encoding="utf-8")
    return rec_path, block_path


def record_stem(record: Mapping[str, Any]) -> str:
    """``<vehicle>-<controller>`` for the paper's axes, ``…-roll-pitch`` for the attitude: a
    law's two searches are two records, and neither overwrites the other."""
    axes = tuple(record["axes"])
    stem = f"{record['vehicle']}-{record['controller']}"
    return stem if axes == AXIS_SETS["z,yaw"] else f"{stem}-{'-'.join(axes)}"


def _n_train(rec: Mapping[str, Any]) -> int:
    tp = rec["train_plants"]
    return min(len(v) for v in tp.values()) if isinstance(tp, Mapping) else len(tp)


def _is_attitude(rec: Mapping[str, Any]) -> bool:
    return tuple(rec["axes"]) == AXIS_SETS["roll,pitch"]


def _other_axes_lines(rec: Mapping[str, Any]) -> list[str]:
    """What an attitude search left the paper's axes (OTHER_AXES_TOLERANCE), for the doc."""
    ref = next((a for a in rec["axes"].values() if "other_axes_reference" in a), None)
    if ref is None:
        return []

    def fmt(p90: Mapping[str, float]) -> str:
        return ", ".join(f"{o} {v:.4f}" for o, v in p90.items())

    kept = rec.get("other_axes", {})
    if kept.get("carried_from"):
        parts = [
            f"the reference carried from the search of {kept['carried_from']} (the same depth and yaw"
            f" gains) {fmt(ref['other_axes_reference'])}, the file's gains now {fmt(kept['measured'])}"
        ]
    else:
        parts = [f"the file's gains {fmt(ref['other_axes_reference'])}"]
    against = "the reference" if kept.get("carried_from") else "the file's gains"
    parts += [f"{axis}'s winner {fmt(a['other_axes_p90'])}" for axis, a in rec["axes"].items()]
    chk = ref.get("check", {})
    if "other_axes_p90" in chk:
        parts.append(f"the result on the {chk['plants']} check plants {fmt(chk['other_axes_p90'])}")
    return [
        "",
        "Depth and yaw on the same flights (Σ of p90 RMSE over the scenarios; a trial more than"
        f" {ref['other_axes_tolerance']:.0%} above {against}"
        " on either was infeasible): " + "; ".join(parts) + ".",
    ]


def _kept_or_took(fg: Mapping[str, Any]) -> str:
    """Which gains a retune kept, and why (the record's ``file_gains``), for the doc."""
    if not fg["kept"]:
        return "took the winner: it scored lower on the training and the check plants"
    if not fg.get("costs_other_axes"):
        return "**kept the file's gains**: the winner scored lower on the training plants only"
    cost = fg.get("winner_check_other_axes_p90", {})
    against = fg.get("check_other_axes_reference", fg.get("check_other_axes_p90", {}))
    said = ", ".join(f"{o} {v:.4f} against {against[o]:.4f}" for o, v in cost.items())
    return "**kept the file's gains**: the winner cost depth or yaw on the check plants" + (
        f" ({said})" if said else ""
    )


def tuning_doc(records: Sequence[Mapping[str, Any]]) -> str:
    """docs/tuning.md, generated from the tuning records."""
    out = [
        "# Tuning: every gain flown, and how it was found",
        "",
        "Generated by `autopilot tune --doc docs/tuning.md` from the records in `configs/tuning/`",
        "(`tune-<vehicle>-<controller>.json`); do not edit by hand. The method is `autopilot/tune.py`:",
        f"the p90 of RMSE over a training family (`configs/families/standard.yaml`, {TRAIN_FAMILY_N}",
        f"members, seed {TRAIN_SEED}) — per scenario its first plants that can hold the scenario's",
        "static depth load (searched), then the next ones (the check) — summed over the scenarios of",
        "the axis (z: paper-reference, S1-C1, S2; yaw: paper-reference, S1-C2, S2), minimised by",
        "Optuna's TPE for every law with the same number of trials, under one energy budget per run",
        f"that every law shares: ∫|τ|dt ≤ T × (the plant's static depth load + {BUDGET_FRACTION:.0%} of the",
        "axis' authority). Ranges are relative to the authority; a winner within 3 % of a bound (log",
        "space) widens it ×3 and the search goes on with half as many trials again, up to",
        f"{WIDENING_ROUNDS} rounds (so a law whose winner sat on an edge has more trials in all: each",
        "record gives its count per axis). The",
        "figures we report (docs/results.md,",
        "`autopilot report`) are on a separate test family (seed 2), never on these plants.",
        "A record whose first trial was the vehicle file's gains says so: that search went on from",
        "the gains an earlier search had written, and cannot end with a worse training score; with a",
        "check, it keeps those gains unless its winner scores lower on the check plants too (a winner",
        "better on the training plants alone has fitted them). Each such record says which it kept.",
        "",
        "## Table II as published, and what it gives here",
        "",
        "| axis  | Λ(0)  | Γ      | σ0     | μ     | γ     | λ     | β     | δ     |",
        "|-------|-------|--------|--------|-------|-------|-------|-------|-------|",
        "| depth | 1.000 | 20.000 | 3.000  | 0.010 | 0.150 | 3.000 | 0.300 | 0.015 |",
        "| yaw   | 1.000 | 20.000 | 10.000 | 0.010 | 0.150 | 8.000 | 0.100 | 0.015 |",
        "",
        "Flown literally in SI units (τ in N and N·m, Λ* = 300 N and 20 N·m) on nominal Leonard, the",
        "reference mission gives 0.220 m depth RMSE and 0.104 rad yaw RMSE, as rac-law.md predicted:",
        "Γ = 20 lets Λ climb by ~1 N/s, far too slowly for 9 N of floatability, and β = 0.1 gives the",
        "yaw surface a 10 s time constant. The paper's Section V-C steps (μ above the σ noise, Γ raised",
        "while watching the error, β for the convergence rate) are what the search below automates;",
        "Λ(0), the gain each flight starts from, is searched apart from λ as Table II gives it (it was",
        "tied to λ until 2026-12-16: every flight then started at the floor, a low gain that the noise",
        "raised over tens of seconds), and γ = 0.15 is kept.",
        "",
        "Roll and pitch (`--axes roll,pitch`, the records titled so) are searched the same way, with",
        "z and yaw kept at the file's gains: no paper scenario exercises them, so each is scored on",
        "depth's scenarios by the p90 of its RMSE against the plant's *true* attitude (every scenario",
        "holds it level, and every plant starts at its rest attitude, tilted when its CG is off",
        "centre), under the same budget with the moment that holds the plant's CG shift level as its",
        "static need, on the training plants that can be held at depth and level at all (the static",
        "load and the CG shift's moments together within 85 % of every thruster; a scenario without",
        "one is left out: on Leonard S2). Depth and yaw are flown on the same flights, and a trial",
        f"that raises either's training p90 by more than {OTHER_AXES_TOLERANCE:.0%} over the file's gains is",
        "infeasible; a winner replaces the file's gains only if depth and yaw stay within that on the",
        "check plants too (the attitude shares the vertical thrusters with depth, and tilts the yaw",
        "axis; since 2026-12-21). An attitude search after another with the same depth and yaw gains,",
        "plants and seeds keeps the earlier search's reference where it is lower, so that a series of",
        "searches cannot spend the tolerance once each. A vehicle without such a record holds them",
        "with gains set by hand. The BlueROV2 Heavy's start from ArduSub's default attitude",
        "stiffness scaled to the axis authority (docs/control.md), and its records below kept them",
        "for every law.",
        "",
        "Not searched here: the estimator (`estimation.depth_accel_hz` 0.6 Hz, chosen earlier for the",
        "lowest ż noise, 0.8 cm/s, of 0.5–1.5 Hz), and x and y (held only with a position source).",
        "",
    ]
    for rec in sorted(records, key=lambda r: (r["vehicle"], r["controller"], _is_attitude(r))):
        out += [
            f"## {rec['vehicle']}: {rec['controller']}" + (", roll and pitch" if _is_attitude(rec) else ""),
            "",
            f"{rec['sampler']}; per scenario the first {_n_train(rec)} training plants that hold it"
            + (" at depth and level" if _is_attitude(rec) else "")
            + f", of family `{rec['family']}` ({rec['family_digest']}), SITL seeds {rec['sim_seeds']},"
            f" {rec['date']}.",
            "",
            "| axis | gain | value | searched over | edge |",
            "|---|---|---|---|---|",
        ]
        for axis, a in rec["axes"].items():
            for name, value in rec["gains"][axis].items():
                b = a["bounds"].get(name)
                if b:
                    rng = f"{_fmt(b[0])} – {_fmt(b[1])}{' (log)' if b[2] else ''}"
                elif rec.get("searched") and name in SPACES.get(rec["controller"], {}):
                    rng = "kept (this stage searched only " + ", ".join(rec["searched"]) + ")"
                else:  # a record from before Λ(0) was searched had it tied to λ
                    rng = "tied to λ" if name == "Lambda0" else "fixed"
                edge = a["edges"].get(name) or ""
                out.append(f"| {axis} | {name} | {_fmt(float(value))} | {rng} | {edge} |")
        out += [
            "",
            "| axis | score | energy (mean ∫\\|τ\\|dt) | of the budget | training p90 RMSE | check |",
            "|---|---|---|---|---|---|",
        ]
        for axis, a in rec["axes"].items():
            p90 = ", ".join(f"{k} {v:.4f}" for k, v in a["train_p90"].items())
            chk = a.get("check")
            chk_s = f"{chk['plants']} plants: {chk['score']:.3f}" if chk else "—"
            out.append(
                f"| {axis} | {a['score']:.3f} | {a['energy']:.0f} | {1 + a['energy_excess']:.0%}"
                f" | {p90} | {chk_s} |"
            )
        out += _other_axes_lines(rec)
        for axis, a in rec["axes"].items():
            fg = a.get("file_gains")
            if fg:
                which = _kept_or_took(fg)
                out += [
                    "",
                    f"{axis}: {which} (training {fg['winner_training_score']:.4g} against the file's"
                    f" {fg['training_score']:.4g}; check {fg['winner_check_score']:.4g} against"
                    f" {fg['check_score']:.4g}).",
                ]
        for axis, a in rec["axes"].items():
            if "lambda_at_max" in a:
                out += [
                    "",
                    f"{axis}: Λ sat at Λ* for {a['lambda_at_max']:.0%} of the winner's training flights"
                    f" (mean); a trial above {a['lambda_at_max_cap']:.0%} was infeasible.",
                ]
        if rec.get("widened"):
            out += ["", f"Ranges widened after a winner on an edge: {rec['widened']}."]
        still = [
            f"{axis}.{name} ({side})"
            for axis, a in rec["axes"].items()
            for name, side in a["edges"].items()
            if side
        ]
        if still:
            out += ["", f"**Still on an edge after the last widening round: {', '.join(still)}.**"]
        out.append("")
    return "\n".join(out)


# --------------------------------------------------------------------------- command line


def cli(args: Any) -> int:
    """`autopilot tune`: exit 0 with the gains written, 2 for bad input."""
    import sys

    from autopilot.campaign import _resolve_family
    from autopilot.cli_checks import UsageError, ensure_dir
    from autopilot.config import ConfigError, load_vehicle
    from sitl.family import load_spec

    try:
        config = load_vehicle(args.vehicle)
        family = load_spec(_resolve_family(args.family, Path.cwd()))
    except ConfigError as exc:
        print(f"autopilot: error: {exc}", file=sys.stderr)
        return 2
    if args.controller not in SPACES:
        print(f"autopilot: error: --controller: no search space for {args.controller}", file=sys.stderr)
        return 2
    axes = AXIS_SETS[args.axes]
    driven, _ = frame_axis_names(config.thrusters, config.autopilot.low_priority_axes)
    passive = [a for a in axes if a not in driven]
    if passive:
        print(
            f"autopilot: error: --axes {args.axes}: {config.path} is a reduced frame whose thrusters"
            f" drive {' '.join(driven)}, not {' '.join(passive)}: nothing to tune there",
            file=sys.stderr,
        )
        return 2
    only = [n.strip() for n in args.gains.split(",") if n.strip()] if args.gains else None
    if only is not None and (why := gain_names_error(args.controller, only)) is not None:
        print(f"autopilot: error: {why}", file=sys.stderr)
        return 2
    out = Path(args.out)
    try:
        ensure_dir("--out", out)
    except UsageError as exc:
        print(f"autopilot: error: {exc}", file=sys.stderr)
        return 2
    storage = args.storage or f"sqlite:///{(out / 'optuna.sqlite3').resolve()}"
    # the last record of an attitude search, whose depth and yaw reference the next one keeps
    prev_path = (
        out
        / f"tune-{record_stem({'vehicle': config.name, 'controller': args.controller, 'axes': axes})}.json"
    )
    previous = None
    if axes == AXIS_SETS["roll,pitch"] and prev_path.is_file():
        try:
            previous = json.loads(prev_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            print(
                f"autopilot: warning: {prev_path}: not a readable record ({exc}); not carried",
                file=sys.stderr,
            )
    try:
        record = tune(
            config,
            args.controller,
            family,
            trials=int(args.trials),
            plants=int(args.plants),
            check=int(args.check),
            storage=storage,
            workers=None if args.workers is None else int(args.workers),
            scheduler=args.scheduler,
            progress=not args.quiet,
            start_from_file=not args.from_scratch,
            axes=axes,
            previous=previous,
            only=only,
        )
    except TuneError as exc:
        print(f"autopilot: error: {exc}", file=sys.stderr)
        return 1
    rec_path, block_path = write_record(record, out, config)
    print(gains_block(record, config), end="")
    for axis, a in record["axes"].items():
        edges = [n for n, e in a["edges"].items() if e]
        left_out = [sc for sc in AXIS_SCENARIOS[axis] if sc not in record["scenarios"][axis]]
        if left_out:
            print(f"{axis}: not scored on {', '.join(left_out)} (no training plant to fly)", file=sys.stderr)
        print(
            f"{axis}: score {a['score']:.3f}, energy {a['energy']:.0f}"
            f" ({1 + a['energy_excess']:.0%} of the budget)"
            f"{', on an edge: ' + ', '.join(edges) if edges else ''}",
            file=sys.stderr,
        )
        if "other_axes_reference" in a:
            since = record.get("other_axes", {}).get("carried_from")
            label = f"reference carried from {since}" if since else "file's gains"
            beside = ", ".join(
                f"{o} {v:.4f} ({label} {a['other_axes_reference'][o]:.4f})"
                for o, v in a["other_axes_p90"].items()
            )
            print(f"{axis}: depth and yaw on its flights, Σ p90: {beside}", file=sys.stderr)
    print(f"record: {rec_path}  gains: {block_path}", file=sys.stderr)
    if args.apply:
        apply_to_vehicle_file(Path(config.path), gains_block(record, config), args.controller)
        print(f"written into {config.path}", file=sys.stderr)
        # the parameter defaults a ground station reads follow the file's gains; the shipped
        # parameter reference (docs/parameters.md) is Leonard's
        print(
            f"its parameter defaults changed: python -m autopilot.gcs.params {config.name}"
            " prints their table (docs/parameters.md is leonard's)",
            file=sys.stderr,
        )
    if args.doc:
        records = [json.loads(p.read_text(encoding="utf-8")) for p in sorted(out.glob("tune-*.json"))]
        Path(args.doc).write_text(tuning_doc(records), encoding="utf-8")
        print(f"regenerated {args.doc}", file=sys.stderr)
    return 0
