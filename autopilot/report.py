"""`autopilot report`: one self-contained HTML file on how the controllers fly a vehicle.

    autopilot report --vehicle leonard --out report.html [--campaign DIR ...]
                     [--controllers rac,pid] [--scenarios S1-C1,S2] [--seed N] [--workers N]

The file opens offline: figures are inline base64 PNG (matplotlib's Agg backend), the CSS is
inline, and there are no scripts and no external references. It holds, for one vehicle:

1. **The paper's Section V claims**, each checked for ``rac`` (the paper's law) and ``raci`` (this
   project's extension) separately, with the measured figure, the paper's figure and the rule
   that decides "held" / "not held" beside it: S1-C1/S1-C2 pushes rejected and back on the
   trajectory within ~2 s (:func:`recovery_times_s`), yaw converging from −40° in S2 within ~2 s
   (:func:`convergence_time_s`), the S2 comparison with NPDGB (depth RMSE ratio 0.35, depth
   energy ratio 0.74, yaw energy ratio ~1.40), and Table III's orders of magnitude.
2. **Table III beside our indices**: RMSE, IAE, ISE (and control energy ∫|τ| dt) for depth and
   yaw per scenario, the paper's RAC on the real Leonard next to every controller flown here;
   yaw in radians with degrees beside.
3. **Campaign summaries**, one per ``--campaign DIR`` (a folder ``autopilot campaign`` wrote):
   box plots of the RMSE ratio (a family member's RMSE ÷ the same controller's RMSE on the
   nominal plant) per controller, one panel per scenario and axis; the summary table
   (p50, p90, max, their ratios to nominal, share of flight with Λ at Λ*); and the comparisons
   RAC (and separately RACI) loses: where some baseline's p90 RMSE is lower.
4. **Every paper scenario flown by every controller** (paper-reference, S1-C1, S1-C2, S2), each
   with one figure: depth and yaw tracking, error, τ, Λ and σ (grey when the law has none), and
   the PWM of every thruster, disturbance intervals shaded, RMSE written on the figure.

Flights are :func:`autopilot.flight.fly_scenario` with ``trace=True``, flown in a local process
pool (or on a Dask scheduler) with a progress bar; each worker also draws its flight's figure.
Every check that can fail (names, vehicle file, output folder, matplotlib, campaign folders, the
scheduler) is made before the first flight: ``autopilot: error: …`` and exit 2.

The measurement functions (:func:`recovery_times_s`, :func:`convergence_time_s`,
:func:`evaluate_claims`, :func:`comparisons_lost`) are pure and importable.
"""

from __future__ import annotations

import base64
import concurrent.futures
import datetime
import html
import io
import math
import os
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.campaign import AXES_REPORTED, KEY_COLUMNS, NOMINAL, attitude, read_rows, summarise
from autopilot.cli import TABLE_III  # the paper's Table III (RAC on the real Leonard; depth m, yaw rad)
from autopilot.config import CONTROLLERS, ConfigError, VehicleConfig, load_vehicle
from autopilot.flight import FlightResult, Trace, fly_scenario
from sitl.scenarios import SCENARIOS, Scenario, get_scenario

PAPER_SCENARIOS = ("paper-reference", "S1-C1", "S1-C2", "S2")
RAC_FAMILY = ("rac", "raci")
"""The paper's law and this project's extension: the laws with Λ, and the ones claims are checked for."""
AXIS_LABEL = {"z": "depth", "yaw": "yaw"}

CLAIM_TIME_S = 2.0
"""The paper's "within ~2 s" (push recovery, yaw convergence)."""
APPROX_TOL = 0.25
"""How far "~" stretches: a measured time or ratio may exceed the paper's by 25 % and still hold."""
S2_DEPTH_RMSE_RATIO = 0.0390 / 0.1120
"""RAC ÷ NPDGB depth RMSE in S2 (0.35: −65 %)."""
S2_DEPTH_ENERGY_RATIO = 0.74
"""RAC ÷ NPDGB depth control energy ∫|τ_z| dt in S2 (26 % less)."""
S2_YAW_ENERGY_RATIO = 1.40
"""RAC ÷ NPDGB yaw control energy in S2 (~40 % more)."""
ORDER_OF_MAGNITUDE = math.sqrt(10.0)
"""Same order of magnitude: within a factor √10 (|log10(ours / paper)| ≤ 0.5)."""
TABLE_III_MISPRINTS = {("S1-C1", "yaw", "ise"): 7.74e-2}
"""Table III entries that are most likely misprints, and the value meant (rac-law.md: the printed
yaw ISE of S1-C1, 7.74 × 10⁻¹, gives a run of 525 s by ISE ≈ T·RMSE²; 7.74 × 10⁻² gives 52 s).
The orders-of-magnitude claim is judged on the value meant; the printed one's factor is shown."""
FIGURE_DPI = 80
PNG_COLOURS = 128
DISTURBANCE_COLOUR = "tab:orange"


class ReportError(RuntimeError):
    """A report that cannot be made; the message says why (printed as ``autopilot: error:``, exit 2)."""


# --------------------------------------------------------------------------- measurements


def _errors(trace: Trace, axis_index: int) -> tuple[np.ndarray, np.ndarray]:
    """(t − t0, e = η_d − η) of one axis (index into TRACE_AXES: 0 depth, 1 yaw, wrapped to ±π)."""
    t = np.asarray(trace.t_s, dtype=float)
    if t.size == 0:
        return t, t
    e = np.array([d[axis_index] for d in trace.eta_d], dtype=float) - np.array(
        [x[axis_index] for x in trace.eta], dtype=float
    )
    if axis_index == 1:
        e = (e + math.pi) % (2.0 * math.pi) - math.pi
    return t - t[0], e


def _settle_time(t: np.ndarray, e: np.ndarray, band: float, t_from: float) -> float:
    """Time from ``t_from`` to the first sample after which |e| stays ≤ band (over these samples)."""
    ok = np.isfinite(e)
    t, e = t[ok], e[ok]
    if t.size == 0:
        return math.nan
    out = np.nonzero(np.abs(e) > band)[0]
    if out.size == 0:
        return 0.0
    last = int(out[-1])
    if last == t.size - 1:
        return math.inf
    return max(0.0, float(t[last + 1]) - t_from)


def recovery_times_s(
    trace: Trace,
    disturbance_times_s: Sequence[tuple[float, float]],
    band_m: float,
    *,
    axis_index: int = 0,
) -> list[float]:
    """Per disturbance, the time from its end until |e| is back within ``band_m`` for good.

    "For good" is over the window from the end of the disturbance to the start of the next one
    (or the end of the trace). Times are relative to mission start, the trace's first row, as
    :attr:`sitl.scenarios.Scenario.disturbance_times_s` gives them. Depth (``axis_index`` 0,
    band in m) by default; ``axis_index`` 1 is yaw (band in rad). 0.0 if |e| is within the band
    all through the window, ``math.inf`` if it is still outside at the window's last sample,
    NaN if the window holds no sample.
    """
    t, e = _errors(trace, axis_index)
    spans = sorted((float(a), float(b)) for a, b in disturbance_times_s)
    out: list[float] = []
    for k, (_start, end) in enumerate(spans):
        stop = spans[k + 1][0] if k + 1 < len(spans) else math.inf
        sel = (t >= end - 1e-9) & (t < stop - 1e-9)
        out.append(_settle_time(t[sel], e[sel], band_m, end))
    return out


def convergence_time_s(trace: Trace, axis_index: int, band: float) -> float:
    """Time from the start (the trace's first row) until |e| of the axis enters ``band`` and stays.

    ``axis_index`` 0 is depth (band in m), 1 yaw (band in rad). 0.0 if it never leaves the band,
    ``math.inf`` if the last sample is still outside, NaN for an empty trace.
    """
    t, e = _errors(trace, axis_index)
    return _settle_time(t, e, band, 0.0)


# --------------------------------------------------------------------------- claims


@dataclass(frozen=True)
class ClaimResult:
    """One Section V claim checked for one law."""

    law: str
    claim: str
    """The paper's claim, with its figure."""
    measured: str
    """What we measured."""
    criterion: str
    """The rule that decides."""
    held: bool | None
    """None: not measured (a flight it needs was not flown)."""

    @property
    def status(self) -> str:
        return "not measured" if self.held is None else ("held" if self.held else "not held")


def _fmt_times(times: Sequence[float]) -> str:
    return ", ".join("never" if math.isinf(v) else ("n/a" if math.isnan(v) else f"{v:.2f} s") for v in times)


def _ratio(a: float | None, b: float | None) -> float:
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)) or b <= 0:
        return math.nan
    return a / b


def _index(fr: FlightResult, axis: str, name: str) -> float:
    v = fr.axes.get(axis, {}).get(name)
    return math.nan if v is None else float(v)


def _same_order(ratio: float) -> bool:
    return math.isfinite(ratio) and ratio > 0 and abs(math.log10(ratio)) <= math.log10(ORDER_OF_MAGNITUDE)


def evaluate_claims(flights: Mapping[tuple[str, str], FlightResult], law: str) -> list[ClaimResult]:
    """The paper's Section V claims for ``law``, from flights keyed (scenario, controller).

    A claim whose flights are missing (or flown without a trace) is "not measured".
    """
    limit_s = CLAIM_TIME_S * (1.0 + APPROX_TOL)
    time_rule = f"every time ≤ {limit_s:.1f} s (~{CLAIM_TIME_S:.0f} s + {APPROX_TOL:.0%})"
    results: list[ClaimResult] = []

    def missing(claim: str, criterion: str, *keys: tuple[str, str]) -> ClaimResult:
        need = ", ".join(f"{c} {s}" for s, c in keys if (s, c) not in flights or flights[s, c].trace is None)
        return ClaimResult(law, claim, f"not flown ({need})", criterion, None)

    # pushes rejected, back on the trajectory within ~2 s
    for name, axis_index, axis in (("S1-C1", 0, "z"), ("S1-C2", 1, "yaw")):
        sc = get_scenario(name)
        band = sc.settle_band[axis]
        band_txt = f"{band * 100:.0f} cm" if axis == "z" else f"{band:.3f} rad ({math.degrees(band):.1f}°)"
        claim = (
            f"{name}: each {AXIS_LABEL[axis]} push is rejected and the vehicle is back on its "
            f"trajectory within ~{CLAIM_TIME_S:.0f} s"
        )
        criterion = f"|e_{axis}| back within {band_txt} for good after each push; {time_rule}"
        fr = flights.get((name, law))
        if fr is None or fr.trace is None:
            results.append(missing(claim, criterion, (name, law)))
            continue
        times = recovery_times_s(fr.trace, sc.disturbance_times_s, band, axis_index=axis_index)
        finite = [v for v in times if math.isfinite(v)]
        held = bool(times) and len(finite) == len(times) and max(finite) <= limit_s
        worst = max(times) if times else math.nan
        results.append(
            ClaimResult(law, claim, f"{_fmt_times(times)} (worst {_fmt_times([worst])})", criterion, held)
        )

    # S2: yaw converges from −40° within ~2 s
    sc = get_scenario("S2")
    band = sc.settle_band["yaw"]
    claim = f"S2: yaw converges from {sc.initial_yaw_deg:.0f}° within ~{CLAIM_TIME_S:.0f} s"
    criterion = f"|e_ψ| within {band:.3f} rad ({math.degrees(band):.1f}°) for good; {time_rule}"
    fr = flights.get(("S2", law))
    if fr is None or fr.trace is None:
        results.append(missing(claim, criterion, ("S2", law)))
    else:
        tc = convergence_time_s(fr.trace, 1, band)
        results.append(
            ClaimResult(law, claim, _fmt_times([tc]), criterion, math.isfinite(tc) and tc <= limit_s)
        )

    # S2: the comparison with NPDGB
    comparisons = (
        (
            "rmse",
            "z",
            f"S2: depth RMSE cut by 65 % versus NPDGB (0.1120 → 0.0390 m, ratio {S2_DEPTH_RMSE_RATIO:.2f})",
            "≤",
            S2_DEPTH_RMSE_RATIO,
            "m",
        ),
        (
            "energy",
            "z",
            f"S2: 26 % less depth control energy ∫|τ_z| dt than NPDGB (ratio {S2_DEPTH_ENERGY_RATIO:.2f})",
            "≤",
            S2_DEPTH_ENERGY_RATIO,
            "N·s",
        ),
        (
            "energy",
            "yaw",
            f"S2: ~40 % more yaw control energy than NPDGB (ratio {S2_YAW_ENERGY_RATIO:.2f})",
            "≈",
            S2_YAW_ENERGY_RATIO,
            "N·m·s",
        ),
    )
    for index, axis, claim, kind, paper, unit in comparisons:
        if kind == "≤":
            hi = paper * (1.0 + APPROX_TOL)
            criterion = f"{law} ÷ npdgb ≤ {hi:.2f} (the paper's ratio + {APPROX_TOL:.0%})"
        else:
            lo, hi = paper / (1.0 + APPROX_TOL), paper * (1.0 + APPROX_TOL)
            criterion = f"{lo:.2f} ≤ {law} ÷ npdgb ≤ {hi:.2f} (the paper's ratio ± {APPROX_TOL:.0%})"
        ours, base = flights.get(("S2", law)), flights.get(("S2", "npdgb"))
        if ours is None or base is None:
            need = [f"{c} S2" for c, f in ((law, ours), ("npdgb", base)) if f is None]
            results.append(ClaimResult(law, claim, f"not flown ({', '.join(need)})", criterion, None))
            continue
        a, b = _index(ours, axis, index), _index(base, axis, index)
        r = _ratio(a, b)
        fmt = ".4f" if index == "rmse" else ".1f"
        measured = f"{law} {a:{fmt}} {unit} ÷ npdgb {b:{fmt}} {unit} = {r:.2f}" + (
            f" ({(r - 1.0):+.0%})" if math.isfinite(r) else ""
        )
        if not math.isfinite(r):
            held = False
        elif kind == "≤":
            held = r <= hi
        else:
            held = lo <= r <= hi
        results.append(ClaimResult(law, claim, measured, criterion, held))

    # Table III: orders of magnitude
    claim = "Table III: RMSE, IAE and ISE of depth and yaw in S1-C1, S1-C2 and S2 (the orders of magnitude)"
    criterion = f"all 18 within ×{ORDER_OF_MAGNITUDE:.2f} of the paper's (|log10 ratio| ≤ 0.5)" + "".join(
        f"; {AXIS_LABEL[a]} {n.upper()} {s} read as {v:.3g} (likely misprint)"
        for (s, a, n), v in TABLE_III_MISPRINTS.items()
    )
    have = [s for s in TABLE_III if (s, law) in flights]
    if len(have) < len(TABLE_III):
        need = [s for s in TABLE_III if (s, law) not in flights]
        results.append(ClaimResult(law, claim, f"not flown ({law} {', '.join(need)})", criterion, None))
    else:
        factors: list[tuple[float, str]] = []
        printed: list[str] = []
        for s, per_axis in TABLE_III.items():
            for axis, vals in per_axis.items():
                for name, paper in zip(("rmse", "iae", "ise"), vals, strict=True):
                    ours = _index(flights[s, law], axis, name)
                    meant = TABLE_III_MISPRINTS.get((s, axis, name), paper)
                    what = f"{AXIS_LABEL[axis]} {name.upper()} {s}"
                    factors.append((_ratio(ours, meant), what))
                    if meant != paper:
                        printed.append(f"{what} ×{_ratio(ours, paper):.3g} of the printed {paper:.3g}")
        outside = [(r, what) for r, what in factors if not _same_order(r)]
        worst = max(factors, key=lambda f: abs(math.log10(f[0])) if f[0] > 0 else math.inf)
        n_in = len(factors) - len(outside)
        txt = f"{n_in}/{len(factors)} within ×{ORDER_OF_MAGNITUDE:.2f}"
        if outside:
            txt += "; outside: " + ", ".join(f"{what} ×{r:.3g}" for r, what in outside)
        else:
            txt += f"; furthest {worst[1]} ×{worst[0]:.3g}"
        if printed:
            txt += " (" + "; ".join(printed) + ")"
        results.append(ClaimResult(law, claim, txt, criterion, not outside))
    return results


# --------------------------------------------------------------------------- campaigns


def comparisons_lost(
    summary: Sequence[Mapping[str, Any]],
    law: str,
    baselines: Sequence[str] | None = None,
    *,
    rel_tol: float = 1e-3,
) -> list[dict[str, Any]]:
    """Per scenario and axis, the baselines whose p90 RMSE is lower than ``law``'s.

    ``summary`` is :func:`autopilot.campaign.summarise`'s; baselines default to every controller
    outside :data:`RAC_FAMILY`. "Lower" means by more than ``rel_tol`` of ``law``'s p90 (so two
    laws that both hit the same worst plant tie). One entry per (scenario, axis) that ``law``
    loses, with the baselines that beat it (best first).
    """
    by_key: dict[tuple[str, str], dict[str, float]] = {}
    for s in summary:
        by_key.setdefault((s["scenario"], s["axis"]), {})[s["controller"]] = float(s["p90"])
    out = []
    for (scenario, axis), p90s in sorted(
        by_key.items(),
        key=lambda kv: _summary_order({"controller": "", "scenario": kv[0][0], "axis": kv[0][1]}),
    ):
        mine = p90s.get(law)
        if mine is None or not math.isfinite(mine):
            continue
        better = sorted(
            (p, c)
            for c, p in p90s.items()
            if c != law
            and (c in baselines if baselines is not None else c not in RAC_FAMILY)
            and math.isfinite(p)
            and p < mine * (1.0 - rel_tol)
        )
        if better:
            out.append(
                {
                    "scenario": scenario,
                    "axis": axis,
                    "law_p90": mine,
                    "better": [(c, p) for p, c in better],
                }
            )
    return out


@dataclass
class CampaignData:
    path: Path
    rows: list[dict[str, str]]
    summary: list[dict[str, Any]]
    meta: dict[str, Any]


def load_campaign_dir(path: Path) -> CampaignData:
    """A campaign results folder: its rows, their summary and campaign.json (ReportError if unusable)."""
    import json

    runs = path / "runs.csv"
    if not path.is_dir():
        raise ReportError(f"--campaign {path}: no such folder")
    if not runs.is_file():
        raise ReportError(f"--campaign {path}: no runs.csv (not a folder `autopilot campaign` wrote)")
    try:
        rows = read_rows(runs)
    except (OSError, UnicodeDecodeError) as exc:
        raise ReportError(f"--campaign {path}: cannot read runs.csv ({exc})") from None
    need = [*KEY_COLUMNS, *(f"{a}_rmse" for a in AXES_REPORTED)]
    if not rows:
        raise ReportError(f"--campaign {path}: runs.csv holds no runs")
    lacking = [c for c in need if c not in rows[0]]
    if lacking:
        raise ReportError(f"--campaign {path}: runs.csv lacks the columns {', '.join(lacking)}")
    try:
        summary = summarise(rows)
    except (KeyError, ValueError, TypeError) as exc:
        raise ReportError(f"--campaign {path}: runs.csv is malformed ({exc})") from None
    meta: dict[str, Any] = {}
    meta_path = path / "campaign.json"
    if meta_path.is_file():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            meta = {}
    return CampaignData(path, rows, summary, meta if isinstance(meta, dict) else {})


def rmse_ratios(rows: Sequence[Mapping[str, str]]) -> dict[tuple[str, str, str], list[float]]:
    """(scenario, axis, controller) → each family run's RMSE ÷ the same controller's nominal RMSE."""
    nominal: dict[tuple[str, str, str], list[float]] = {}
    family: dict[tuple[str, str, str], list[float]] = {}
    for r in rows:
        for axis in AXES_REPORTED:
            try:
                v = float(r.get(f"{axis}_rmse") or "nan")
                plant = int(r["plant"])
            except ValueError:
                continue
            key = (r["scenario"], axis, r["controller"])
            (nominal if plant == NOMINAL else family).setdefault(key, []).append(v)
    out: dict[tuple[str, str, str], list[float]] = {}
    for key, vals in family.items():
        nom = [v for v in nominal.get(key, []) if math.isfinite(v)]
        n = float(np.mean(nom)) if nom else math.nan
        out[key] = [v / n for v in vals if math.isfinite(v)] if n > 0 else []
    return out


# --------------------------------------------------------------------------- figures


def figure_title(controller: str, scenario: str, vehicle: str, seed: int) -> str:
    """The title of a flight's figure (on the PNG and as its HTML caption)."""
    return f"{controller} · {scenario} · vehicle {vehicle} · seed {seed}"


def _rmse_text(fr: FlightResult) -> str:
    z, y = _index(fr, "z", "rmse"), _index(fr, "yaw", "rmse")
    txt = f"depth RMSE {z:.4f} m   yaw RMSE {y:.4f} rad ({math.degrees(y):.2f}°)"
    return txt if fr.completed else txt + "   (flight did not complete)"


def _png(fig: Any, dpi: int) -> bytes:
    """PNG bytes, quantised to a palette (a third of the size of RGBA for line plots)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    try:
        from PIL import Image  # matplotlib's own dependency
    except ImportError:
        return buf.getvalue()
    buf.seek(0)
    with Image.open(buf) as im:
        small = im.convert("RGB").quantize(colors=PNG_COLOURS, method=Image.Quantize.MEDIANCUT)
    out = io.BytesIO()
    small.save(out, format="PNG", optimize=True)
    return out.getvalue()


def _new_figure(width_in: float, height_in: float) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), layout="constrained")


def _shade(ax: Any, spans: Sequence[tuple[float, float]]) -> None:
    for a, b in spans:
        ax.axvspan(a, b, color=DISTURBANCE_COLOUR, alpha=0.15, lw=0)


def _grey(ax: Any, text: str) -> None:
    ax.set_facecolor("0.9")
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4", fontsize=8)


def flight_figure_png(
    fr: FlightResult,
    scenario: Scenario,
    vehicle: str,
    *,
    thruster_names: Sequence[str] = (),
    lambda_bounds: Mapping[str, tuple[float, float, float]] | None = None,
    dpi: int = FIGURE_DPI,
) -> bytes:
    """The figure of one flight as PNG bytes: tracking, error, τ, Λ, σ per axis, and thruster PWM.

    ``lambda_bounds`` per axis ("z", "yaw"): (λ floor, Λ*, μ) drawn on the Λ and σ panels.
    """
    tr = fr.trace
    if tr is None:
        raise ValueError("flight_figure_png needs a flight flown with trace=True")
    t = np.asarray(tr.t_s, dtype=float)
    t = t - t[0] if t.size else t
    spans = scenario.disturbance_times_s
    fig = _new_figure(10.0, 11.5)
    gs = fig.add_gridspec(6, 2)
    first = None
    axes = []
    for col, (axis, j) in enumerate((("z", 0), ("yaw", 1))):
        yaw = axis == "yaw"
        conv = math.degrees(1.0) if yaw else 1.0
        eta = np.array([r[j] for r in tr.eta], dtype=float)
        eta_d = np.array([r[j] for r in tr.eta_d], dtype=float)
        _, e = _errors(tr, j)
        tau = np.array([r[j] for r in tr.tau_eta], dtype=float)
        lam = np.array([r[j] for r in tr.Lambda], dtype=float)
        sig = np.array([r[j] for r in tr.sigma], dtype=float)
        name = "ψ" if yaw else "z"
        tau_unit = "N·m" if yaw else "N"
        panels = []
        for row in range(5):
            ax = fig.add_subplot(gs[row, col], sharex=first)
            first = first or ax
            panels.append(ax)
            axes.append(ax)
        ax = panels[0]
        ax.plot(t, eta_d * conv, "k--", lw=1.0, label="reference")
        ax.plot(t, eta * conv, lw=1.2, label=AXIS_LABEL[axis])
        ax.set_ylabel("yaw (°)" if yaw else "depth (m)")
        if not yaw:
            ax.invert_yaxis()
        ax.legend(fontsize=7, loc="best")
        ax.set_title(f"{AXIS_LABEL[axis]} tracking", fontsize=9)
        panels[1].plot(t, e * conv, lw=1.0, color="tab:red")
        panels[1].axhline(0.0, color="0.5", lw=0.6)
        panels[1].set_ylabel(f"e_{name} ({'°' if yaw else 'm'})")
        panels[2].plot(t, tau, lw=0.8, color="tab:green")
        panels[2].set_ylabel(f"τ_{name} ({tau_unit})")
        bounds = (lambda_bounds or {}).get(axis)
        if np.isfinite(lam).any():
            panels[3].plot(t, lam, lw=1.0, color="tab:purple", label="Λ")
            if bounds is not None:
                panels[3].axhline(bounds[1], color="tab:purple", ls=":", lw=0.8, label="Λ*")
                panels[3].axhline(bounds[0], color="0.5", ls=":", lw=0.8, label="λ")
                panels[3].legend(fontsize=6, loc="best")
        else:
            _grey(panels[3], "no Λ: the law has no adaptive gain")
        panels[3].set_ylabel(f"Λ_{name} ({tau_unit})")
        if np.isfinite(sig).any():
            panels[4].plot(t, sig, lw=0.8, color="tab:brown")
            if bounds is not None:
                for s in (-bounds[2], bounds[2]):
                    panels[4].axhline(s, color="0.5", ls=":", lw=0.8)
        else:
            _grey(panels[4], "no σ: the law has no sliding surface")
        panels[4].set_ylabel(f"σ_{name}")
    ax = fig.add_subplot(gs[5, :], sharex=first)
    axes.append(ax)
    pwm = np.array(tr.pwm_us, dtype=float)
    if pwm.ndim == 2 and pwm.size:
        for k in range(pwm.shape[1]):
            label = thruster_names[k] if k < len(thruster_names) else f"T{k + 1}"
            ax.plot(t, pwm[:, k], lw=0.7, label=label)
        ax.legend(fontsize=6, ncol=min(6, pwm.shape[1]), loc="upper right")
    ax.set_ylabel("PWM (µs)")
    ax.set_xlabel("time since mission start (s)")
    ax.set_title("thruster commands", fontsize=9)
    for row, a in enumerate(axes):
        if row % 5 != 4 and row < 10:  # x tick labels on the bottom panel of each column
            a.tick_params(labelbottom=False)
        _shade(a, spans)
        a.tick_params(labelsize=7)
        a.yaxis.label.set_size(8)
        a.grid(True, lw=0.3, alpha=0.5)
    fig.suptitle(
        figure_title(fr.controller, scenario.name, vehicle, fr.seed) + "\n" + _rmse_text(fr),
        fontsize=10,
    )
    return _png(fig, dpi)


def campaign_figure_png(data: CampaignData, controllers: Sequence[str], dpi: int = FIGURE_DPI) -> bytes:
    """Box plots of the RMSE ratio to nominal per controller, one panel per scenario and axis."""
    ratios = rmse_ratios(data.rows)
    scenarios = [s for s in SCENARIOS if any(k[0] == s for k in ratios)]
    scenarios += sorted({k[0] for k in ratios} - set(scenarios))
    present = {k[2] for k in ratios}
    names = [c for c in controllers if c in present] + sorted(present - set(controllers))
    n = max(1, len(scenarios))
    fig = _new_figure(10.0, 2.6 * n)
    grid = fig.subplots(n, 2, squeeze=False)
    for i, sc in enumerate(scenarios or ["(no family runs)"]):
        for j, axis in enumerate(AXES_REPORTED):
            ax = grid[i][j]
            vals = [ratios.get((sc, axis, c), []) for c in names]
            if any(vals):
                ax.boxplot([v if v else [math.nan] for v in vals], tick_labels=names, showfliers=True)
                ax.axhline(1.0, color="0.5", ls=":", lw=0.8)
                flat = [x for v in vals for x in v if x > 0]
                if flat and max(flat) / min(flat) > 30:
                    ax.set_yscale("log")
            else:
                _grey(ax, "no family runs")
            ax.set_title(f"{sc}: {AXIS_LABEL[axis]}", fontsize=9)
            ax.set_ylabel("RMSE ÷ nominal", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, axis="y", lw=0.3, alpha=0.5)
    fig.suptitle(f"campaign {data.path.name}: RMSE ratio to the nominal plant per controller", fontsize=10)
    return _png(fig, dpi)


# --------------------------------------------------------------------------- flying


@dataclass(frozen=True)
class _Job:
    config: VehicleConfig
    scenario: str
    controller: str
    seed: int
    dpi: int


def _lambda_bounds(config: VehicleConfig, controller: str) -> dict[str, tuple[float, float, float]]:
    params = getattr(config.autopilot, controller, None)
    out: dict[str, tuple[float, float, float]] = {}
    if isinstance(params, Mapping):
        for axis in ("z", "yaw"):
            p = params.get(axis)
            if p is not None and hasattr(p, "Lambda_max"):
                out[axis] = (float(p.lambda_min), float(p.Lambda_max), float(p.mu))
    return out


def _fly_job(job: _Job) -> tuple[FlightResult, bytes]:
    """One flight and its figure (what a worker runs)."""
    fr = fly_scenario(job.config, job.scenario, controller=job.controller, seed=job.seed, trace=True)
    png = flight_figure_png(
        fr,
        get_scenario(job.scenario),
        job.config.name,
        thruster_names=[t.name for t in job.config.thrusters.layout],
        lambda_bounds=_lambda_bounds(job.config, job.controller),
        dpi=job.dpi,
    )
    return fr, png


def _connect(scheduler: str) -> Any:
    try:
        from distributed import Client
    except ImportError:
        raise ReportError(
            "--scheduler needs Dask distributed: pip install 'rac-autopilot[cluster]'"
        ) from None
    try:
        return Client(scheduler, timeout="10s")
    except OSError as exc:
        raise ReportError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc})") from None


def _fly_all(
    jobs: Sequence[_Job], workers: int | None, client: Any
) -> Iterator[tuple[_Job, FlightResult, bytes]]:
    if client is not None:
        from distributed import as_completed

        futures = client.map(_fly_job, list(jobs), pure=False)
        index = {f.key: j for f, j in zip(futures, jobs, strict=True)}
        try:
            for fut in as_completed(futures):
                yield (index[fut.key], *fut.result())
        finally:
            client.cancel(futures)
        return
    n = min(len(jobs), workers or max(1, os.cpu_count() or 1))
    if n <= 1:
        for j in jobs:
            yield (j, *_fly_job(j))
        return
    with concurrent.futures.ProcessPoolExecutor(max_workers=n) as pool:
        futs = {pool.submit(_fly_job, j): j for j in jobs}
        try:
            for fut in concurrent.futures.as_completed(futs):
                yield (futs[fut], *fut.result())
        finally:
            for fut in futs:
                fut.cancel()


def _progress(total: int, description: str, enabled: bool) -> Any:
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=description, unit="flight", dynamic_ncols=True, file=sys.stderr)


# --------------------------------------------------------------------------- HTML

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:1.5em auto;max-width:1100px;
color:#222;line-height:1.4;padding:0 1em}
h1{font-size:1.6em}h2{border-bottom:2px solid #ccc;padding-bottom:.2em;margin-top:2em}h3{margin-top:1.5em}
table{border-collapse:collapse;margin:.6em 0;font-size:.85em}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right;vertical-align:top}
th{background:#f0f0f0}td.l,th.l{text-align:left}
.held{background:#dff0d8;color:#2d5f2d;font-weight:bold;text-align:center}
.notheld{background:#f2dede;color:#8a1f1f;font-weight:bold;text-align:center}
.nm{background:#eee;color:#666;text-align:center}
.sub{color:#777;font-size:.85em}.note{color:#555;font-size:.9em}
figure{margin:1em 0;border:1px solid #ddd;padding:.4em}figure img{max-width:100%;height:auto}
figcaption{font-size:.9em;color:#333;margin-top:.3em}
nav ul{columns:2}code{background:#f4f4f4;padding:0 .2em}
"""


def _e(x: object) -> str:
    return html.escape(str(x))


def _num(v: float | None, fmt: str = ".4g") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return f"{v:{fmt}}"


def _img(png: bytes, alt: str) -> str:
    return f'<img alt="{_e(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode("ascii")}">'


def _claims_html(claims: Mapping[str, list[ClaimResult]]) -> str:
    parts = [
        '<p class="note">Each claim of the paper\'s Section V, checked on our flights (seed and vehicle '
        "above) for the paper's law <code>rac</code> and for this project's extension <code>raci</code>. "
        f'"~" allows {APPROX_TOL:.0%} beyond the paper\'s figure; the rule is in the last column.</p>'
    ]
    for law, results in claims.items():
        parts.append(f"<h3>{_e(law)}</h3>")
        parts.append(
            '<table><tr><th class="l">claim (paper)</th><th>verdict</th><th class="l">measured</th>'
            '<th class="l">rule</th></tr>'
        )
        for c in results:
            cls = {"held": "held", "not held": "notheld"}.get(c.status, "nm")
            parts.append(
                f'<tr><td class="l">{_e(c.claim)}</td><td class="{cls}">{_e(c.status)}</td>'
                f'<td class="l">{_e(c.measured)}</td><td class="l sub">{_e(c.criterion)}</td></tr>'
            )
        parts.append("</table>")
    return "\n".join(parts)


_INDEX_ROWS = (
    ("z", "rmse", "RMSE (m)"),
    ("z", "iae", "IAE (m·s)"),
    ("z", "ise", "ISE (m²·s)"),
    ("z", "energy", "energy ∫|τ| dt (N·s)"),
    ("yaw", "rmse", "RMSE (rad)"),
    ("yaw", "iae", "IAE (rad·s)"),
    ("yaw", "ise", "ISE (rad²·s)"),
    ("yaw", "energy", "energy ∫|τ| dt (N·m·s)"),
)


def _yaw_deg(name: str, v: float) -> str:
    if not math.isfinite(v):
        return ""
    if name == "rmse":
        return f" ({math.degrees(v):.2f}°)"
    if name == "iae":
        return f" ({math.degrees(v):.3g}°·s)"
    if name == "ise":
        return f" ({math.degrees(1.0) ** 2 * v:.3g}°²·s)"
    return ""


def _table_iii_html(
    flights: Mapping[tuple[str, str], FlightResult], scenarios: Sequence[str], controllers: Sequence[str]
) -> str:
    parts = [
        '<p class="note">The paper\'s Table III is RAC on the real Leonard ROV in a 1.2 m pool; ours are '
        "the software-in-the-loop flights of this report, every controller. Yaw in radians with degrees "
        "beside (the paper's unit reads as radians: shared/docs/rac-law.md). Grey beneath each of ours: "
        "÷ the paper's. The paper's yaw ISE in S1-C1 (7.74 × 10⁻¹) is most likely a misprint of "
        "7.74 × 10⁻² (ISE ≈ T·RMSE² gives 525 s for it, 60 s for the others). The paper gives no energy.</p>"
    ]
    for sc in scenarios:
        paper = TABLE_III.get(sc)
        parts.append(f"<h3>{_e(sc)}</h3>")
        head = "".join(f"<th>{_e(c)}</th>" for c in controllers)
        parts.append(
            f'<table><tr><th class="l">axis</th><th class="l">index</th><th>paper (RAC, real)</th>{head}</tr>'
        )
        for axis, name, label in _INDEX_ROWS:
            pv = None
            if paper is not None and name != "energy":
                pv = paper[axis][("rmse", "iae", "ise").index(name)]
            cells = []
            for c in controllers:
                fr = flights.get((sc, c))
                if fr is None:
                    cells.append("<td>—</td>")
                    continue
                v = _index(fr, axis, name)
                extra = _yaw_deg(name, v) if axis == "yaw" else ""
                ratio = _ratio(v, pv) if pv is not None else math.nan
                rtxt = f'<br><span class="sub">×{ratio:.2g}</span>' if math.isfinite(ratio) else ""
                flag = "" if fr.completed else ' <span class="sub">(incomplete)</span>'
                cells.append(f"<td>{_num(v)}{_e(extra)}{rtxt}{flag}</td>")
            ptxt = "—" if pv is None else _num(pv) + (_e(_yaw_deg(name, pv)) if axis == "yaw" else "")
            parts.append(
                f'<tr><td class="l">{AXIS_LABEL[axis]}</td><td class="l">{_e(label)}</td>'
                f"<td>{ptxt}</td>{''.join(cells)}</tr>"
            )
        parts.append("</table>")
    return "\n".join(parts)


def _summary_order(s: Mapping[str, Any]) -> tuple[int, str, int, str, int]:
    c, sc, a = s["controller"], s["scenario"], s["axis"]
    return (
        CONTROLLERS.index(c) if c in CONTROLLERS else len(CONTROLLERS),
        c,
        PAPER_SCENARIOS.index(sc) if sc in PAPER_SCENARIOS else len(PAPER_SCENARIOS),
        sc,
        AXES_REPORTED.index(a) if a in AXES_REPORTED else len(AXES_REPORTED),
    )


def _summary_table_html(summary: Sequence[Mapping[str, Any]]) -> str:
    head = (
        "controller", "scenario", "axis", "n", "nominal", "p50", "p90", "max",
        "p50 ÷ nom", "p90 ÷ nom", "max ÷ nom", "Λ at Λ*", "holdable", "p90 holdable",
    )  # fmt: skip
    parts = ["<table><tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr>"]
    for s in sorted(summary, key=_summary_order):
        unit = " m" if s["axis"] == "z" else " rad"
        lam = s["lambda_at_max"]
        parts.append(
            f'<tr><td class="l">{_e(s["controller"])}</td><td class="l">{_e(s["scenario"])}</td>'
            f'<td class="l">{AXIS_LABEL.get(s["axis"], s["axis"])}</td><td>{s["n"]}</td>'
            f"<td>{_num(s['nominal'], '.4f')}{unit}</td><td>{_num(s['p50'], '.4f')}</td>"
            f"<td>{_num(s['p90'], '.4f')}</td><td>{_num(s['max'], '.4f')}</td>"
            f"<td>{_num(s['p50_ratio'], '.2f')}</td><td>{_num(s['p90_ratio'], '.2f')}</td>"
            f"<td>{_num(s['max_ratio'], '.2f')}</td>"
            f"<td>{'—' if math.isnan(lam) else f'{lam:.0%}'}</td>"
            f"<td>{s.get('n_holdable', '—')}/{s['n']}</td><td>{_num(s.get('p90_holdable'), '.4f')}</td></tr>"
        )
    parts.append("</table>")
    parts.append(
        "<p>holdable: family plants whose thrusters can hold the scenario's static depth load "
        "(|B − W| after any buoyancy step ≤ 85 % of the depth authority); no law can hold the others.</p>"
    )
    return "\n".join(parts)


def _losses_html(summary: Sequence[Mapping[str, Any]]) -> str:
    parts = []
    present = {s["controller"] for s in summary}
    for law in RAC_FAMILY:
        if law not in present:
            parts.append(f"<p><b>{law}</b>: not in this campaign.</p>")
            continue
        lost = comparisons_lost(summary, law)
        if not lost:
            parts.append(f"<p><b>{law}</b> loses no comparison: no baseline has a lower p90 RMSE.</p>")
            continue
        items = []
        for x in lost:
            unit = "m" if x["axis"] == "z" else "rad"
            better = ", ".join(f"{c} {p:.4f}" for c, p in x["better"])
            items.append(
                f"<li>{_e(x['scenario'])} {AXIS_LABEL[x['axis']]}: {law} p90 {x['law_p90']:.4f} {unit}; "
                f"lower: {_e(better)}</li>"
            )
        parts.append(
            f"<p><b>{law}</b> loses {len(lost)} comparison(s) (p90 RMSE):</p><ul>{''.join(items)}</ul>"
        )
    return "\n".join(parts)


def _deg(v: float) -> str:
    return "—" if math.isnan(v) else f"{v:.1f}°"


def _attitude_html(rows: Sequence[Mapping[str, str]]) -> str:
    """How level the family's plants stayed per law (true roll and pitch; every scenario holds them at 0)."""
    if not rows or "tilt_max_deg" not in rows[0]:
        return "<p>This campaign's runs.csv has no attitude columns (written before they were recorded).</p>"
    head = (
        "controller", "scenario", "n", "largest tilt after 10 s, nominal", "p50", "p90", "max",
        "p90 roll RMSE", "p90 pitch RMSE", "can be held level", "p90 of those",
    )  # fmt: skip
    parts = ["<table><tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr>"]
    for a in sorted(attitude(rows), key=lambda r: (r["scenario"], r["controller"])):
        parts.append(
            f'<tr><td class="l">{_e(a["controller"])}</td><td class="l">{_e(a["scenario"])}</td>'
            f"<td>{a['n']}</td><td>{_deg(a['nominal_tilt_max_deg'])}</td>"
            f"<td>{_deg(a['tilt_max_deg_p50'])}</td><td>{_deg(a['tilt_max_deg_p90'])}</td>"
            f"<td>{_deg(a['tilt_max_deg_max'])}</td><td>{_deg(a['roll_rmse_deg_p90'])}</td>"
            f"<td>{_deg(a['pitch_rmse_deg_p90'])}</td>"
            f"<td>{'—' if a['levelable'] is None else a['levelable']}/{a['n']}</td>"
            f"<td>{_deg(a['tilt_max_deg_p90_levelable'])}</td></tr>"
        )
    parts.append("</table>")
    parts.append(
        "<p>largest tilt: each flight's largest true angle between the vehicle's z axis and the "
        "vertical, arccos(cos φ cos θ), once 10 s of the mission have passed (every plant starts at "
        "its rest attitude, tilted when its CG is off centre); roll and pitch RMSE: over the whole "
        "mission, against level; can be held level: plants whose thrusters can hold them at depth "
        "and level together, their static load and the CG shift's moments within 85 % of every "
        "thruster (on the others the shift forces a tilt that no gain can take back), and the p90 "
        "of the largest tilt over them.</p>"
    )
    return "\n".join(parts)


def _campaign_html(data: CampaignData, png: bytes, k: int) -> str:
    meta = data.meta
    desc = ", ".join(f"{key} {meta[key]}" for key in ("vehicle", "family", "n", "seed") if key in meta)
    n_runs = len(data.rows)
    return "\n".join(
        [
            f'<h3 id="campaign-{k}">{_e(data.path)}</h3>',
            f'<p class="note">{_e(desc or "no campaign.json")}; {n_runs} runs. RMSE ratio: a family '
            "member's RMSE ÷ the same controller's RMSE on the nominal plant (plant −1). "
            "Λ at Λ*: mean share of each flight with the adaptive gain at its bound.</p>",
            f"<figure>{_img(png, f'campaign {data.path.name} RMSE ratios')}</figure>",
            _summary_table_html(data.summary),
            "<h4>Which comparisons RAC loses</h4>",
            _losses_html(data.summary),
            "<h4>How level the vehicle stayed</h4>",
            _attitude_html(data.rows),
        ]
    )


# --------------------------------------------------------------------------- command line


def _names(text: str | None, known: Sequence[str], option: str) -> tuple[str, ...]:
    if text is None:
        return tuple(known)
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    bad = [n for n in names if n not in known]
    if bad or not names:
        raise ReportError(f"{option} {','.join(bad) or '(empty)'}: expected names among {', '.join(known)}")
    return names


@dataclass
class _Plan:
    config: VehicleConfig
    out: Path
    controllers: tuple[str, ...]
    scenarios: tuple[str, ...]
    campaigns: list[CampaignData]
    client: Any


def _prepare(args: Any) -> _Plan:
    """Everything that can refuse the report, before any flight."""
    controllers = _names(getattr(args, "controllers", None), CONTROLLERS, "--controllers")
    scenarios = _names(getattr(args, "scenarios", None), PAPER_SCENARIOS, "--scenarios")
    try:
        config = load_vehicle(args.vehicle)
    except ConfigError as exc:
        raise ReportError(str(exc)) from None
    out = Path(args.out)
    folder = out.parent if str(out.parent) else Path(".")
    if out.is_dir():
        raise ReportError(f"--out {out}: is a folder; give the HTML file's path")
    if not folder.is_dir():
        raise ReportError(f"--out {out}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ReportError(f"--out {out}: the folder {folder} is not writable")
    try:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure  # noqa: F401
    except ImportError:
        raise ReportError("report needs matplotlib: pip install 'rac-autopilot[plot]'") from None
    campaigns = [load_campaign_dir(Path(d)) for d in (getattr(args, "campaign", None) or [])]
    scheduler = getattr(args, "scheduler", None)
    client = _connect(scheduler) if scheduler else None
    return _Plan(config, out, controllers, scenarios, campaigns, client)


def _no_gains(config: VehicleConfig, controller: str) -> list[str]:
    params = getattr(config.autopilot, controller, None)
    if isinstance(params, Mapping):
        return [a for a in ("z", "yaw") if a not in params]
    return []


def build_html(
    config: VehicleConfig,
    seed: int,
    flights: Mapping[tuple[str, str], FlightResult],
    figures: Mapping[tuple[str, str], bytes],
    scenarios: Sequence[str],
    controllers: Sequence[str],
    campaigns: Sequence[tuple[CampaignData, bytes]],
    flight_wall_s: float,
) -> str:
    """The whole report as one HTML string."""
    now = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    claims = {law: evaluate_claims(flights, law) for law in RAC_FAMILY}
    warnings = []
    for c in controllers:
        missing = _no_gains(config, c)
        if missing:
            warnings.append(
                f"{c}: the vehicle file has no {c} gains for {', '.join(missing)}; "
                "the law commands nothing on that axis"
            )
    for (sc, c), fr in sorted(flights.items()):
        if not fr.completed:
            warnings.append(f"{c} {sc}: the flight did not complete ({fr.sim_s:.1f} s flown)")
    toc = [
        '<li><a href="#claims">Section V claims</a></li>',
        '<li><a href="#table3">Table III and our indices</a></li>',
        '<li><a href="#campaigns">Campaigns</a></li>',
        '<li><a href="#flights">Flights</a></li>',
    ]
    body = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>RAC report: {_e(config.name)}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>RAC autopilot report: vehicle {_e(config.name)}</h1>",
        f'<p class="note">Generated {_e(now)} from <code>{_e(config.path)}</code>; SITL seed {seed}; '
        f"controllers {_e(', '.join(controllers))}; scenarios {_e(', '.join(scenarios))}; "
        f"{len(flights)} flights in {flight_wall_s:.0f} s. Paper: Tijjani, Chemori &amp; Creuze, "
        '"Robust Adaptive Tracking Control of Underwater Vehicles", IEEE/ASME Trans. Mechatronics 2020 '
        "(DOI 10.1109/TMECH.2020.3012502).</p>",
    ]
    if warnings:
        body.append(
            '<p class="notheld" style="text-align:left">' + "<br>".join(_e(w) for w in warnings) + "</p>"
        )
    body += [
        f"<nav><ul>{''.join(toc)}</ul></nav>",
        '<h2 id="claims">The paper\'s Section V claims</h2>',
        _claims_html(claims),
        '<h2 id="table3">Table III beside our indices</h2>',
        _table_iii_html(flights, scenarios, controllers),
        '<h2 id="campaigns">Campaigns</h2>',
    ]
    if campaigns:
        body += [_campaign_html(d, png, k) for k, (d, png) in enumerate(campaigns)]
    else:
        body.append('<p class="note">No <code>--campaign DIR</code> given.</p>')
    body.append('<h2 id="flights">Flights</h2>')
    body.append(
        '<p class="note">One figure per controller and scenario. Shaded: the scenario\'s disturbances '
        "(times from mission start, the first controlled step). Λ and σ grey for laws without them; "
        "dotted: Λ* and the floor λ on Λ, ±μ on σ.</p>"
    )
    for c in controllers:
        body.append(f"<h3>{_e(c)}</h3>")
        for sc in scenarios:
            fr, png = flights.get((sc, c)), figures.get((sc, c))
            if fr is None or png is None:
                continue
            title = figure_title(c, sc, config.name, seed)
            body.append(
                f'<figure id="fig-{_e(c)}-{_e(sc)}">{_img(png, title)}'
                f"<figcaption>{_e(title)}: {_e(_rmse_text(fr))}</figcaption></figure>"
            )
    body.append("</body></html>")
    return "\n".join(body)


def cli(args: Any) -> int:
    """`autopilot report`: 0 when the report is written, 2 when it cannot be made."""
    try:
        plan = _prepare(args)
    except ReportError as exc:
        print(f"autopilot: error: {exc}", file=sys.stderr)
        return 2
    config = plan.config
    jobs = [
        _Job(config, sc, c, int(args.seed), FIGURE_DPI) for c in plan.controllers for sc in plan.scenarios
    ]
    flights: dict[tuple[str, str], FlightResult] = {}
    figures: dict[tuple[str, str], bytes] = {}
    bar = _progress(len(jobs), f"report {config.name}", not getattr(args, "quiet", False))
    t0 = time.monotonic()
    try:
        for job, fr, png in _fly_all(jobs, getattr(args, "workers", None), plan.client):
            flights[job.scenario, job.controller] = fr
            figures[job.scenario, job.controller] = png
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if plan.client is not None:
            plan.client.close()
    wall_s = time.monotonic() - t0
    campaigns = [(d, campaign_figure_png(d, CONTROLLERS)) for d in plan.campaigns]
    text = build_html(
        config, int(args.seed), flights, figures, plan.scenarios, plan.controllers, campaigns, wall_s
    )
    tmp = plan.out.with_name(plan.out.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, plan.out)
    except OSError as exc:
        print(f"autopilot: error: --out {plan.out}: cannot write ({exc.strerror})", file=sys.stderr)
        return 1
    size = plan.out.stat().st_size
    print(f"report: {plan.out} ({size / 1e6:.2f} MB, {size} bytes)")
    return 0
