"""Robustness campaigns: a plant family × scenarios × controllers × seeds, one row per run.

    autopilot campaign configs/campaigns/leonard.yaml [--out DIR] [--workers N]
    autopilot campaign SPEC --scheduler tcp://HOST:PORT        # a Dask distributed cluster

Every run is :func:`autopilot.flight.fly_scenario`, the in-process lockstep runner whose numbers
equal `autopilot scenario`'s bit for bit, on one member of the family (plant −1 is the nominal
plant of the vehicle file). Runs go to a local process pool (``concurrent.futures``) or, with
``--scheduler``, to a Dask cluster (the ``cluster`` extra); nothing here schedules work itself.
Rows are appended to ``runs.csv`` as they finish, so an interrupted campaign resumes where it
stopped: a run whose key (plant, scenario, controller, seed) is already in the file is not
flown again. The summary gives, per controller, scenario and axis, the p50, p90 and max RMSE
over the family and their ratio to the nominal plant's.

A campaign spec (YAML)::

    vehicle: leonard                  # a vehicle file or a name in configs/
    family: standard                  # configs/families/standard.yaml, or a path
    n: 200                            # members
    seed: 2                           # the family's seed (train and test families differ here)
    scenarios: [paper-reference, S1-C1, S1-C2, S2]
    controllers: [rac, raci, smc, npdgb, pid, ardusub]
    seeds: [1]                        # SITL noise seeds
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import difflib
import hashlib
import json
import math
import os
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.allocation import axis_authority, load_share
from autopilot.config import (
    CONFIG_DIR,
    CONTROLLERS,
    ConfigError,
    PlantConfig,
    VehicleConfig,
    load_vehicle,
    read_yaml,
)
from autopilot.flight import fly_scenario
from autopilot.kinematics import restoring_forces
from sitl.disturbances import ParameterChange
from sitl.family import FamilySpec, load_spec, perturb, sample_family
from sitl.scenarios import SCENARIOS, get_scenario

NOMINAL = -1
"""The plant index of the vehicle file's own plant."""
AXES_REPORTED = ("z", "yaw")
INDICES = ("rmse", "iae", "ise", "energy", "max_abs_e", "settle_s")
ATTITUDE_AXES = ("roll", "pitch")
"""Held level by every scenario and reported beside z and yaw (true, from the plant): a law
that tracks depth while the vehicle lies on its side is not tracking."""
ATTITUDE_INDICES = ("rmse", "energy")
"""Per attitude axis: the RMSE against the true attitude and ∫|τ|dt (what `autopilot tune
--axes roll,pitch` minimises and budgets)."""
KEY_COLUMNS = ("plant", "scenario", "controller", "seed")
SPEC_KEYS = ("vehicle", "family", "n", "seed", "scenarios", "controllers", "seeds")


@dataclass(frozen=True)
class Task:
    """One run: everything a worker needs, picklable (no open files, no callables)."""

    config: VehicleConfig
    plant_index: int
    plant_values: Mapping[str, float]
    scenario: str
    controller: str
    seed: int

    @property
    def key(self) -> tuple[str, str, str, str]:
        return (str(self.plant_index), self.scenario, self.controller, str(self.seed))


def run_task(task: Task) -> dict[str, Any]:
    """Fly one task and return its row (the function a worker runs, local or on Dask)."""
    plant = (
        task.config.plant if task.plant_index == NOMINAL else perturb(task.config.plant, task.plant_values)
    )
    r = fly_scenario(
        task.config, task.scenario, controller=task.controller, plant=plant, seed=task.seed, trace=True
    )
    row: dict[str, Any] = dict(zip(KEY_COLUMNS, task.key, strict=True))
    row["completed"] = int(r.completed)
    row["duration_s"] = repr(r.sim_s)
    row["static_z_n"] = repr(static_depth_force_n(plant, task.scenario))
    row["authority_z_n"] = repr(axis_authority(plant.thrusters, 2))
    for axis in AXES_REPORTED:
        for name in INDICES:
            v = r.axes[axis][name]
            row[f"{axis}_{name}"] = "" if v is None else repr(float(v))
    # share of the flight with Λ at its bound, for the adaptive laws (NaN: the law has none)
    params = getattr(task.config.autopilot, task.controller, {})
    for j, axis in enumerate(AXES_REPORTED):
        p = params.get(axis) if isinstance(params, Mapping) else None
        lam_max = getattr(p, "Lambda_max", None)
        frac = r.trace.fraction_at(j, lam_max) if (lam_max is not None and r.trace is not None) else math.nan
        row[f"{axis}_lambda_at_max"] = "" if math.isnan(frac) else repr(frac)
    for axis in ATTITUDE_AXES:
        for name in ATTITUDE_INDICES:
            v = r.true_axes.get(axis, {}).get(name)
            row[f"{axis}_{name}"] = "" if v is None else repr(float(v))
    g = static_wrench(plant, task.scenario)  # once: the moments and the share are both its
    for axis, moment_nm in zip(ATTITUDE_AXES, _attitude_moments_nm(g), strict=True):
        row[f"static_{axis}_nm"] = repr(moment_nm)
    row["level_load_share"] = repr(load_share(plant.thrusters, g))
    row["tilt_max_deg"] = "" if r.max_tilt_rad is None else repr(math.degrees(r.max_tilt_rad))
    for name, v in task.plant_values.items():
        row[f"p_{name}"] = repr(float(v))
    return row


def static_depth_force_n(plant: PlantConfig, scenario: str) -> float:
    """|B − W| the depth axis must hold for the scenario on this plant (after any buoyancy step)."""
    return abs(_scenario_buoyancy_n(plant, scenario) - plant.weight_n)


def _scenario_buoyancy_n(plant: PlantConfig, scenario: str) -> float:
    B = plant.buoyancy_n
    for ev in get_scenario(scenario).events_for(plant):
        if isinstance(ev, ParameterChange) and ev.buoyancy_n is not None:
            B = ev.buoyancy_n
    return B


def static_wrench(plant: PlantConfig, scenario: str) -> np.ndarray:
    """τ that holds the plant still at depth and level in the scenario (after any buoyancy
    step): g(η) at φ = θ = 0 (Fossen eq. 4.6), B − W on z and the moments of its CG shift."""
    return restoring_forces(
        np.zeros(6), plant.weight_n, _scenario_buoyancy_n(plant, scenario), plant.r_g_m, plant.r_b_m
    )


def static_attitude_moments_nm(plant: PlantConfig, scenario: str) -> tuple[float, float]:
    """|roll|, |pitch| moment the law must hold to keep this plant level in the scenario:
    :func:`static_wrench`'s, −(y_g W − y_b B) and x_g W − x_b B. A CG off the vertical through
    the centre of buoyancy needs it for the whole flight; a law that lets the vehicle hang at its
    rest attitude spends less."""
    return _attitude_moments_nm(static_wrench(plant, scenario))


def _attitude_moments_nm(g: np.ndarray) -> tuple[float, float]:
    return abs(float(g[3])), abs(float(g[4]))


def columns(dimension_names: Sequence[str]) -> list[str]:
    cols = [*KEY_COLUMNS, "completed", "duration_s", "static_z_n", "authority_z_n"]
    cols += [f"{a}_{n}" for a in AXES_REPORTED for n in INDICES]
    cols += [f"{a}_lambda_at_max" for a in AXES_REPORTED]
    cols += [f"{a}_{n}" for a in ATTITUDE_AXES for n in ATTITUDE_INDICES]
    cols += [f"static_{a}_nm" for a in ATTITUDE_AXES] + ["level_load_share", "tilt_max_deg"]
    cols += [f"p_{n}" for n in dimension_names]
    return cols


# --------------------------------------------------------------------------- executing


def run_tasks(
    tasks: Sequence[Task],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    description: str = "runs",
    pool: concurrent.futures.Executor | None = None,
) -> Iterator[dict[str, Any]]:
    """Rows of ``tasks`` as they finish: a local process pool (``pool`` if given, kept by the
    caller across calls, as the tuner does), or Dask at ``scheduler``."""
    if not tasks:
        return
    bar = _progress(len(tasks), description) if progress else None
    try:
        if pool is not None:
            yield from _run_pool(pool, tasks, bar)
        elif scheduler is not None:
            yield from _run_dask(tasks, scheduler, bar)
        elif workers == 1:
            for t in tasks:
                yield run_task(t)
                if bar is not None:
                    bar.update(1)
        else:
            with local_pool(workers) as own:
                yield from _run_pool(own, tasks, bar)
    finally:
        if bar is not None:
            bar.close()


def local_pool(workers: int | None = None) -> concurrent.futures.ProcessPoolExecutor:
    """Worker processes on this machine (default one per core)."""
    return concurrent.futures.ProcessPoolExecutor(max_workers=workers or max(1, os.cpu_count() or 1))


def _run_pool(pool: concurrent.futures.Executor, tasks: Sequence[Task], bar: Any) -> Iterator[dict[str, Any]]:
    futures = [pool.submit(run_task, t) for t in tasks]
    try:
        for fut in concurrent.futures.as_completed(futures):
            yield fut.result()
            if bar is not None:
                bar.update(1)
    finally:
        for fut in futures:
            fut.cancel()


def _run_dask(tasks: Sequence[Task], scheduler: str, bar: Any) -> Iterator[dict[str, Any]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise CampaignError(
            "--scheduler needs Dask distributed: pip install 'rac-autopilot[cluster]'"
        ) from None
    try:
        client = Client(scheduler, timeout="10s")
    except OSError as exc:
        raise CampaignError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc})") from None
    with client:
        futures = client.map(run_task, list(tasks), pure=False)
        try:
            for fut in as_completed(futures):
                yield fut.result()
                if bar is not None:
                    bar.update(1)
        finally:
            client.cancel(futures)


def _progress(total: int, description: str) -> Any:
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=description, unit="run", dynamic_ncols=True, smoothing=0.1)


class CampaignError(RuntimeError):
    """A campaign that cannot run; the message says why (the CLI prints it, exit 2)."""


# --------------------------------------------------------------------------- the spec


@dataclass(frozen=True)
class CampaignSpec:
    vehicle: str
    family: FamilySpec
    n: int
    seed: int
    scenarios: tuple[str, ...]
    controllers: tuple[str, ...]
    seeds: tuple[int, ...]
    path: str = "(inline)"


def _resolve_family(name: str, base: Path) -> Path:
    p = Path(name)
    if p.suffix in (".yaml", ".yml") or "/" in name:
        return p if p.is_absolute() or p.exists() else base / p
    return CONFIG_DIR / "families" / f"{name}.yaml"


def parse_campaign(data: object, path: str = "(inline)") -> CampaignSpec:
    if not isinstance(data, Mapping):
        raise ConfigError(path, "(top level)", "a mapping with " + ", ".join(SPEC_KEYS), type(data).__name__)
    for key in data:
        if key not in SPEC_KEYS:
            close = difflib.get_close_matches(str(key), SPEC_KEYS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(path, str(key), "one of " + ", ".join(SPEC_KEYS) + hint)

    def names(key: str, known: Sequence[str], default: Sequence[str]) -> tuple[str, ...]:
        v = data.get(key, list(default))
        if not isinstance(v, list) or not v or not all(isinstance(x, str) and x in known for x in v):
            raise ConfigError(path, key, f"a non-empty list among {', '.join(known)}", v)
        return tuple(v)

    def integer(key: str, default: int, lo: int) -> int:
        v = data.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ConfigError(path, key, f"an integer >= {lo}", v)
        return v

    vehicle = data.get("vehicle", "leonard")
    if not isinstance(vehicle, str) or not vehicle:
        raise ConfigError(path, "vehicle", "a vehicle file or name", vehicle)
    fam = data.get("family", "standard")
    if isinstance(fam, Mapping):
        from sitl.family import parse_spec

        family = parse_spec(fam, f"{path}: family")
    elif isinstance(fam, str):
        family = load_spec(_resolve_family(fam, Path(path).parent))
    else:
        raise ConfigError(path, "family", "a family spec file, name or mapping", fam)
    seeds = data.get("seeds", [1])
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise ConfigError(path, "seeds", "a non-empty list of integers >= 0", seeds)
    return CampaignSpec(
        vehicle=vehicle,
        family=family,
        n=integer("n", 200, 1),
        seed=integer("seed", 2, 0),
        scenarios=names("scenarios", list(SCENARIOS), list(SCENARIOS)),
        controllers=names("controllers", list(CONTROLLERS), list(CONTROLLERS)),
        seeds=tuple(seeds),
        path=path,
    )


def load_campaign(path: str | Path) -> CampaignSpec:
    return parse_campaign(read_yaml(path, "campaign spec"), str(path))


def build_tasks(
    config: VehicleConfig,
    family: FamilySpec,
    n: int,
    family_seed: int,
    scenarios: Iterable[str],
    controllers: Iterable[str],
    seeds: Iterable[int],
    *,
    nominal: bool = True,
) -> tuple[list[Task], list[str]]:
    """Every run of the set (the nominal plant first), and the family's dimension names."""
    members = sample_family(family, config.plant, n, family_seed)
    dims = list(members[0].values) if members else []
    plants: list[tuple[int, Mapping[str, float]]] = [(NOMINAL, {})] if nominal else []
    plants += [(m.index, m.values) for m in members]
    tasks = [
        Task(config, i, values, sc, c, s)
        for c in controllers
        for sc in scenarios
        for s in seeds
        for i, values in plants
    ]
    return tasks, dims


# --------------------------------------------------------------------------- results


def read_rows(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def vehicle_digest(config: VehicleConfig) -> str:
    """A short hash of everything the vehicle file sets (gains, model, estimator, thrusters, plant):
    a campaign resumes only with the vehicle its finished rows were flown with (a retune between
    two runs into the same folder must not mix old gains' rows with new ones)."""

    def plain(o: object) -> object:
        return o.tolist() if isinstance(o, np.ndarray) else str(o)

    body = dataclasses.asdict(dataclasses.replace(config, path=""))
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=plain).encode()).hexdigest()[:12]


def run_campaign(
    spec: CampaignSpec,
    out_dir: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    config: VehicleConfig | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, str]]:
    """Fly what is not in ``out_dir/runs.csv`` yet, append it, and return every row."""
    config = config or load_vehicle(spec.vehicle)
    out_dir.mkdir(parents=True, exist_ok=True)
    meta = {
        "vehicle": config.name,
        "vehicle_digest": vehicle_digest(config),
        "family": spec.family.name,
        "family_digest": spec.family.digest(),
        "n": spec.n,
        "seed": spec.seed,
    }
    meta_path = out_dir / "campaign.json"
    if meta_path.exists():
        old = json.loads(meta_path.read_text(encoding="utf-8"))
        if {k: old.get(k) for k in meta} != meta:
            changed = ", ".join(k for k in meta if old.get(k) != meta[k])
            why = ": the vehicle's gains, model or plant changed since" if "vehicle_digest" in changed else ""
            raise CampaignError(
                f"{out_dir}: holds a different campaign ({old.get('vehicle')}, family {old.get('family')}, "
                f"n {old.get('n')}, seed {old.get('seed')}; differs in {changed}{why}); use another --out"
            )
    meta_path.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    tasks, dims = build_tasks(
        config, spec.family, spec.n, spec.seed, spec.scenarios, spec.controllers, spec.seeds
    )
    runs_path = out_dir / "runs.csv"
    cols = columns(dims)
    new_file = not runs_path.exists() or runs_path.stat().st_size == 0
    if not new_file:
        with runs_path.open(newline="", encoding="utf-8") as f:
            header = next(csv.reader(f), [])
        if header != cols:
            missing = [c for c in cols if c not in header]
            raise CampaignError(
                f"{runs_path}: its columns are not the ones this version writes"
                f"{' (missing ' + ', '.join(missing) + ')' if missing else ''}; "
                "it was written by another version of the autopilot: use another --out"
            )
    rows = read_rows(runs_path)
    done = {tuple(r[k] for k in KEY_COLUMNS) for r in rows}
    todo = [t for t in tasks if t.key not in done]
    with runs_path.open("a", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        if new_file:
            writer.writeheader()
        for row in run_tasks(
            todo,
            workers=workers,
            scheduler=scheduler,
            progress=progress,
            description=f"campaign {config.name}",
        ):
            writer.writerow(row)
            f.flush()
            rows.append({k: str(row.get(k, "")) for k in cols})
            if on_row is not None:
                on_row(row)
    return rows


def cell_float(v: str | None) -> float:
    """A result cell as a float: NaN when empty or not a number."""
    try:
        return float(v) if v not in (None, "") else math.nan
    except ValueError:
        return math.nan


HOLD_MARGIN = 0.85
"""A plant 'holds' a scenario when its static depth load is at most this share of its authority."""


def plant_holds(plant: PlantConfig, scenario: str) -> bool:
    """The plant's thrusters can hold its static depth load (|B − W| after the scenario's
    buoyancy step) with a margin of 15 % of their authority; otherwise no law can."""
    return static_depth_force_n(plant, scenario) <= HOLD_MARGIN * axis_authority(plant.thrusters, 2)


def level_load_share(plant: PlantConfig, scenario: str) -> float:
    """How much of its busiest thruster holding the plant at depth *and* level takes: its
    static wrench at φ = θ = 0 (:func:`static_wrench`) through
    :func:`autopilot.allocation.load_share`."""
    return load_share(plant.thrusters, static_wrench(plant, scenario))


def plant_levels(plant: PlantConfig, scenario: str) -> bool:
    """The plant's thrusters can hold it at depth and level with the margin of
    :func:`plant_holds` (:func:`level_load_share` ≤ ``HOLD_MARGIN``). Otherwise no law can
    hold it level: on Leonard depth, roll and pitch share three vertical thrusters, and depth
    has the priority."""
    return level_load_share(plant, scenario) <= HOLD_MARGIN


def holdable(row: Mapping[str, str]) -> bool:
    """:func:`plant_holds` from a result row's ``static_z_n`` and ``authority_z_n``."""
    static, authority = cell_float(row.get("static_z_n")), cell_float(row.get("authority_z_n"))
    return not (math.isfinite(static) and math.isfinite(authority)) or static <= HOLD_MARGIN * authority


def levels(row: Mapping[str, str]) -> bool:
    """:func:`plant_levels` from a result row's ``level_load_share``."""
    return cell_float(row.get("level_load_share")) <= HOLD_MARGIN


def summarise(rows: Iterable[Mapping[str, str]]) -> list[dict[str, Any]]:
    """Per controller, scenario and axis: nominal RMSE, and p50/p90/max over the family with
    their ratio to nominal (family rows only: plant ≥ 0), and the share of runs with Λ at Λ*."""
    groups: dict[tuple[str, str, str], dict[str, list[float]]] = {}
    for r in rows:
        for axis in AXES_REPORTED:
            g = groups.setdefault(
                (r["controller"], r["scenario"], axis), {"nom": [], "fam": [], "lam": [], "feasible": []}
            )
            v = cell_float(r.get(f"{axis}_rmse"))
            if int(r["plant"]) == NOMINAL:
                g["nom"].append(v)
            else:
                g["fam"].append(v)
                g["lam"].append(cell_float(r.get(f"{axis}_lambda_at_max")))
                if holdable(r):
                    g["feasible"].append(v)
    out = []
    for (controller, scenario, axis), g in sorted(groups.items()):
        fam = np.array([v for v in g["fam"] if math.isfinite(v)])
        nom = float(np.mean(g["nom"])) if g["nom"] else math.nan
        p50, p90, mx = (
            (float(np.percentile(fam, 50)), float(np.percentile(fam, 90)), float(fam.max()))
            if fam.size
            else (math.nan,) * 3
        )
        lam = [v for v in g["lam"] if math.isfinite(v)]
        feas = np.array([v for v in g["feasible"] if math.isfinite(v)])
        out.append(
            {
                "controller": controller,
                "scenario": scenario,
                "axis": axis,
                "n": int(fam.size),
                "nominal": nom,
                "p50": p50,
                "p90": p90,
                "max": mx,
                "p50_ratio": p50 / nom if nom > 0 else math.nan,
                "p90_ratio": p90 / nom if nom > 0 else math.nan,
                "max_ratio": mx / nom if nom > 0 else math.nan,
                "lambda_at_max": float(np.mean(lam)) if lam else math.nan,
                "n_holdable": int(feas.size),
                "p90_holdable": float(np.percentile(feas, 90)) if feas.size else math.nan,
            }
        )
    return out


def attitude(rows: Iterable[Mapping[str, str]]) -> list[dict[str, Any]]:
    """Per controller and scenario: how level the plants stayed. The largest true tilt of each
    flight after its first 10 s (``tilt_max_deg``, ``flight.TILT_FROM_S``) on the nominal plant
    and its p50/p90/max over the family, and the p90 of the family's roll and pitch RMSE in
    degrees (every scenario holds both at 0); and the count of plants whose thrusters can hold
    them level at all (:func:`levels`) with the p90 of the largest tilt over them, what the gains
    decide (on the others the CG shift forces a tilt beyond the authority); None and NaN for
    rows written before the moments were recorded."""
    groups: dict[tuple[str, str], dict[str, list[float]]] = {}
    unknown: set[tuple[str, str]] = set()  # groups with rows from before the share was recorded
    for r in rows:
        key = (r["controller"], r["scenario"])
        g = groups.setdefault(key, {"nom": [], "tilt": [], "roll": [], "pitch": [], "level": []})
        tilt = cell_float(r.get("tilt_max_deg"))
        if int(r["plant"]) == NOMINAL:
            g["nom"].append(tilt)
            continue
        g["tilt"].append(tilt)
        if "level_load_share" not in r:
            unknown.add(key)
        elif levels(r):
            g["level"].append(tilt)
        for axis in ATTITUDE_AXES:
            g[axis].append(math.degrees(cell_float(r.get(f"{axis}_rmse"))))

    def pct(values: list[float], q: float) -> float:
        finite = [v for v in values if math.isfinite(v)]
        return float(np.percentile(finite, q)) if finite else math.nan

    out = []
    for (controller, scenario), g in sorted(groups.items()):
        tilt = [v for v in g["tilt"] if math.isfinite(v)]
        known = (controller, scenario) not in unknown
        out.append(
            {
                "controller": controller,
                "scenario": scenario,
                "n": len(tilt),
                "nominal_tilt_max_deg": float(np.mean(g["nom"])) if g["nom"] else math.nan,
                "tilt_max_deg_p50": pct(tilt, 50),
                "tilt_max_deg_p90": pct(tilt, 90),
                "tilt_max_deg_max": max(tilt) if tilt else math.nan,
                "roll_rmse_deg_p90": pct(g["roll"], 90),
                "pitch_rmse_deg_p90": pct(g["pitch"], 90),
                "levelable": sum(math.isfinite(v) for v in g["level"]) if known else None,
                "tilt_max_deg_p90_levelable": pct(g["level"], 90) if known else math.nan,
            }
        )
    return out


def attitude_markdown(table: Sequence[Mapping[str, Any]]) -> str:
    """:func:`attitude` as a Markdown table, one row per scenario and controller."""
    lines = [
        "| scenario | controller | largest tilt after 10 s, nominal (°) | p50 (°) | p90 (°) | max (°)"
        " | p90 roll RMSE (°) | p90 pitch RMSE (°) | can be held level | p90 of those (°) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for a in sorted(table, key=lambda r: (r["scenario"], r["controller"])):
        lines.append(
            f"| {a['scenario']} | {a['controller']} | {a['nominal_tilt_max_deg']:.1f}"
            f" | {a['tilt_max_deg_p50']:.1f} | {a['tilt_max_deg_p90']:.1f} | {a['tilt_max_deg_max']:.1f}"
            f" | {a['roll_rmse_deg_p90']:.1f} | {a['pitch_rmse_deg_p90']:.1f}"
            f" | {'—' if a['levelable'] is None else a['levelable']}/{a['n']}"
            f" | {'—' if math.isnan(p90_level := a['tilt_max_deg_p90_levelable']) else f'{p90_level:.1f}'} |"
        )
    return "\n".join(lines) + "\n"


def drivers(rows: Iterable[Mapping[str, str]], top: int = 3) -> list[dict[str, Any]]:
    """What drives the spread: per controller, scenario and axis, the family dimensions whose
    sampled value ranks most with the RMSE (Spearman's ρ over the family's plants, strongest
    |ρ| first, ``top`` of them). A sensitivity screen from the rows alone, no extra flight."""
    from scipy.stats import spearmanr

    groups: dict[tuple[str, str, str], list[Mapping[str, str]]] = {}
    for r in rows:
        if int(r["plant"]) == NOMINAL:
            continue
        for axis in AXES_REPORTED:
            groups.setdefault((r["controller"], r["scenario"], axis), []).append(r)
    out = []
    for (controller, scenario, axis), group in sorted(groups.items()):
        y = np.array([cell_float(r.get(f"{axis}_rmse")) for r in group])
        ranked = []
        for col in (k for k in group[0] if k.startswith("p_")):
            x = np.array([cell_float(r.get(col)) for r in group])
            ok = np.isfinite(x) & np.isfinite(y)
            if ok.sum() < 3 or np.ptp(x[ok]) == 0.0 or np.ptp(y[ok]) == 0.0:
                continue
            rho = float(spearmanr(x[ok], y[ok]).statistic)
            if math.isfinite(rho):
                ranked.append((col[2:], rho))
        ranked.sort(key=lambda kv: -abs(kv[1]))
        out.append(
            {
                "controller": controller,
                "scenario": scenario,
                "axis": axis,
                "n": len(group),
                "drivers": ranked[:top],
            }
        )
    return out


def drivers_markdown(table: Sequence[Mapping[str, Any]]) -> str:
    """:func:`drivers` as a Markdown table, one row per controller, scenario and axis."""
    lines = [
        "| scenario | axis | controller | strongest drivers of the RMSE (Spearman ρ) |",
        "|---|---|---|---|",
    ]
    for d in sorted(table, key=lambda r: (r["scenario"], r["axis"] != "z", r["controller"])):
        cells = ", ".join(f"{name} {rho:+.2f}" for name, rho in d["drivers"]) or "(none varies)"
        lines.append(f"| {d['scenario']} | {d['axis']} | {d['controller']} | {cells} |")
    return "\n".join(lines) + "\n"


def format_summary(summary: Sequence[Mapping[str, Any]]) -> str:
    lines = [
        f"{'controller':10s} {'scenario':16s} {'axis':4s} {'n':>4s} {'nominal':>9s} {'p50':>9s} {'p90':>9s}"
        f" {'max':>9s} {'p90/nom':>8s} {'Λ@Λ*':>6s} {'holdable':>8s} {'p90 hold':>9s}"
    ]
    for s in summary:
        lam = s["lambda_at_max"]
        lines.append(
            f"{s['controller']:10s} {s['scenario']:16s} {s['axis']:4s} {s['n']:4d} {s['nominal']:9.4f}"
            f" {s['p50']:9.4f} {s['p90']:9.4f} {s['max']:9.4f} {s['p90_ratio']:8.2f}"
            f" {'' if math.isnan(lam) else f'{lam:6.2f}':6s} {s['n_holdable']:8d} {s['p90_holdable']:9.4f}"
        )
    return "\n".join(lines)


def summary_markdown(summary: Sequence[Mapping[str, Any]]) -> str:
    """The summary as a Markdown table (docs/results.md takes it as it is)."""
    lines = [
        "| scenario | axis | controller | nominal | p50 | p90 | max | p90 ÷ nominal | Λ at Λ* | holdable"
        " | p90 holdable |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in sorted(summary, key=lambda r: (r["scenario"], r["axis"] != "z", r["controller"])):
        lam = s["lambda_at_max"]
        lam_s = "" if math.isnan(lam) else f"{lam:.0%}"
        lines.append(
            f"| {s['scenario']} | {s['axis']} | {s['controller']} | {s['nominal']:.4f} | {s['p50']:.4f}"
            f" | {s['p90']:.4f} | {s['max']:.4f} | {s['p90_ratio']:.2f} | {lam_s}"
            f" | {s['n_holdable']}/{s['n']} | {s['p90_holdable']:.4f} |"
        )
    return "\n".join(lines) + "\n"


def with_gains(
    config: VehicleConfig, controller: str, gains: Mapping[str, Mapping[str, float]]
) -> VehicleConfig:
    """``config`` with some of one controller's per-axis gains replaced (tuning's trials)."""
    ap = config.autopilot
    section = dict(getattr(ap, controller))
    for axis, values in gains.items():
        section[axis] = dataclasses.replace(section[axis], **values)
    return dataclasses.replace(config, autopilot=dataclasses.replace(ap, **{controller: section}))


# --------------------------------------------------------------------------- command line


def cli(args: Any) -> int:
    """`autopilot campaign SPEC`: exit 0 when every run is in the results, 2 for a bad spec."""
    import sys

    from autopilot.cli_checks import UsageError, ensure_dir

    try:
        spec = load_campaign(args.spec)
        if args.n is not None:
            spec = dataclasses.replace(spec, n=int(args.n))
        if args.controllers:
            names = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
            bad = [c for c in names if c not in CONTROLLERS]
            if bad or not names:
                raise ConfigError(
                    "--controllers", ",".join(bad) or "(empty)", f"names among {', '.join(CONTROLLERS)}"
                )
            spec = dataclasses.replace(spec, controllers=names)
        config = load_vehicle(spec.vehicle)
    except ConfigError as exc:
        print(f"autopilot: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("campaigns") / Path(spec.path).stem
    try:
        ensure_dir("--out", out)
    except UsageError as exc:
        print(f"autopilot: error: {exc}", file=sys.stderr)
        return 2
    total = spec.n + 1
    print(
        f"campaign {Path(spec.path).stem}: {config.name}, family {spec.family.name}"
        f" (n {spec.n}, seed {spec.seed}) "
        f"+ nominal = {total} plants × {len(spec.scenarios)} scenarios × {len(spec.controllers)} controllers"
        f" × {len(spec.seeds)} seeds → {out}",
        file=sys.stderr,
    )
    try:
        rows = run_campaign(
            spec,
            out,
            workers=None if args.workers is None else int(args.workers),
            scheduler=args.scheduler,
            progress=not args.quiet,
            config=config,
        )
    except CampaignError as exc:
        print(f"autopilot: error: {exc}", file=sys.stderr)
        return 2
    summary = summarise(rows)
    table = drivers(rows)
    level = attitude(rows)
    (out / "summary.json").write_text(
        json.dumps({"summary": summary, "drivers": table, "attitude": level}, indent=1) + "\n",
        encoding="utf-8",
    )
    (out / "summary.md").write_text(
        summary_markdown(summary)
        + "\nWhat drives the spread over the family:\n\n"
        + drivers_markdown(table)
        + "\nHow level the plants stayed (true roll and pitch, every scenario holds both at 0):\n\n"
        + attitude_markdown(level),
        encoding="utf-8",
    )
    print(format_summary(summary))
    print(f"runs: {out / 'runs.csv'}  summary: {out / 'summary.json'}", file=sys.stderr)
    return 0
