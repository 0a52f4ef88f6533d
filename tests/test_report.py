"""`autopilot report` (autopilot/report.py): the measurement functions on hand-made traces, the
claims and campaign comparisons on hand-made numbers, one small real report, and the errors that
must come before any flight."""

from __future__ import annotations

import contextlib
import io
import math
import re
from pathlib import Path
from typing import Any

import pytest

from autopilot import report
from autopilot.campaign import parse_campaign, run_campaign
from autopilot.cli import main
from autopilot.flight import FlightResult, Trace

DT_S = 0.5
T0_S = 100.0
"""The synthetic traces start at t = 100 s: every time must be relative to the first row."""


def _trace(e_z: list[float], e_yaw: list[float] | None = None, yaw_offset_rad: float = 0.0) -> Trace:
    """A trace with η_d = (0.3 m, 0 rad) and the given errors e = η_d − η, one row per DT_S."""
    e_yaw = e_yaw if e_yaw is not None else [0.0] * len(e_z)
    tr = Trace()
    for k, (ez, ey) in enumerate(zip(e_z, e_yaw, strict=True)):
        tr.t_s.append(T0_S + k * DT_S)
        tr.eta_d.append((0.3, 0.0))
        tr.eta.append((0.3 - ez, -ey + yaw_offset_rad))
        tr.tau_eta.append((0.0, 0.0))
        tr.Lambda.append((math.nan, math.nan))
        tr.sigma.append((math.nan, math.nan))
        tr.saturated.append((False, False))
        tr.pwm_us.append((1500,) * 6)
    return tr


# --------------------------------------------------------------------------- pure functions


def _at(n: int, values_at_s: dict[float, float]) -> list[float]:
    """n samples DT_S apart, zero except at the given times (s from the first row)."""
    return [values_at_s.get(k * DT_S, 0.0) for k in range(n)]


def test_recovery_times_per_push_window() -> None:
    push_1 = {2.0: 0.2, 2.5: 0.2, 3.0: 0.2, 3.5: 0.1, 4.0: 0.03, 4.5: 0.08, 5.0: 0.02}
    push_2 = {6.0: 0.2, 6.5: 0.2, 7.0: 0.04}
    push_3 = {8.5: 0.3, 9.0: 0.3, 9.5: 0.1, 10.0: 0.1}
    e = _at(21, push_1 | push_2 | push_3)
    pushes = [(2.0, 3.0), (6.0, 7.0), (8.5, 9.0)]
    times = report.recovery_times_s(_trace(e), pushes, 0.05)
    # push 1: window [3, 6); last sample outside is 4.5 s, back for good at 5.0 s → 2.0 s
    # push 2: window [7, 8.5): inside all along → 0.0
    # push 3: window [9, end]: still outside at the last sample → inf
    assert times == [2.0, 0.0, math.inf]
    assert all(isinstance(v, float) for v in times)


def test_recovery_times_order_and_yaw_axis() -> None:
    e_yaw = [0.0] * 4 + [0.5, 0.5, 0.2, 0.1, 0.0, 0.0]
    pushes = [(2.0, 3.0)]
    # yaw: window [3, end]; 0.2 at 3.0 s and 0.1 at 3.5 s are outside 0.05 rad, back at 4.0 s
    assert report.recovery_times_s(_trace([0.0] * 10, e_yaw), pushes, 0.05, axis_index=1) == [1.0]
    # depth is untouched by the yaw push
    assert report.recovery_times_s(_trace([0.0] * 10, e_yaw), pushes, 0.05) == [0.0]
    # no disturbance, no recovery; a window with no sample is NaN
    assert report.recovery_times_s(_trace([0.0] * 10), [], 0.05) == []
    assert math.isnan(report.recovery_times_s(_trace([0.0] * 10), [(0.0, 50.0)], 0.05)[0])


def test_convergence_time() -> None:
    e_yaw = [-0.7, -0.3, -0.04, 0.06, 0.01, 0.0, 0.0]
    tr = _trace([0.0] * 7, e_yaw)
    # last sample outside 0.05 rad is at 1.5 s; inside for good from 2.0 s (relative to the first row)
    assert report.convergence_time_s(tr, 1, 0.05) == 2.0
    assert report.convergence_time_s(tr, 0, 0.05) == 0.0
    assert report.convergence_time_s(_trace([0.0, 0.0, 0.1]), 0, 0.05) == math.inf
    assert math.isnan(report.convergence_time_s(Trace(), 0, 0.05))


def test_yaw_error_is_wrapped() -> None:
    # the vehicle at 2π − 0.01 rad with ψ_d = 0 is 0.01 rad off, not 6.27
    tr = _trace([0.0] * 3, [0.0, 0.0, 0.0], yaw_offset_rad=2 * math.pi - 0.01)
    assert report.convergence_time_s(tr, 1, 0.05) == 0.0


def _flight(
    scenario: str, controller: str, z: dict[str, float], yaw: dict[str, float], tr: Trace
) -> FlightResult:
    return FlightResult(scenario, controller, 1, {"z": z, "yaw": yaw}, True, 60.0, tr)


def test_claims_s2_comparison_with_npdgb() -> None:
    quick = _trace([0.0] * 10, [-0.7, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # in band at 1.0 s
    slow = _trace([0.0] * 10, [-0.7] * 7 + [0.0] * 3)  # in band at 3.5 s
    npdgb = _flight("S2", "npdgb", {"rmse": 0.112, "energy": 100.0}, {"energy": 10.0}, quick)
    flights = {
        ("S2", "npdgb"): npdgb,
        # the paper's numbers: RMSE ratio 0.35, depth energy 0.74, yaw energy 1.40
        ("S2", "rac"): _flight("S2", "rac", {"rmse": 0.039, "energy": 74.0}, {"energy": 14.0}, quick),
        # RMSE ratio 0.5 (> 0.44), depth energy 1.1, yaw energy 2.0 (> 1.75)
        ("S2", "raci"): _flight("S2", "raci", {"rmse": 0.056, "energy": 110.0}, {"energy": 20.0}, slow),
    }

    def by_claim(law: str) -> dict[str, report.ClaimResult]:
        return {c.claim: c for c in report.evaluate_claims(flights, law)}

    def find(results: dict[str, report.ClaimResult], prefix: str) -> report.ClaimResult:
        (claim,) = [c for text, c in results.items() if text.startswith(prefix)]
        return claim

    rac, raci = by_claim("rac"), by_claim("raci")
    s2 = [k for k in rac if k.startswith("S2")]
    assert len(s2) == 4  # yaw convergence, depth RMSE, depth energy, yaw energy
    assert [rac[k].status for k in s2] == ["held"] * 4
    assert [raci[k].status for k in s2] == ["not held"] * 4
    # flights a claim needs were not flown: not measured, and said so
    assert find(rac, "S1-C1").status == "not measured" and "not flown" in find(rac, "S1-C1").measured
    assert find(rac, "Table III").held is None
    assert "= 0.35" in find(rac, "S2: depth RMSE").measured
    assert find(rac, "S2: yaw converges").measured == "1.00 s"
    assert find(raci, "S2: yaw converges").measured == "3.50 s"


def test_comparisons_lost() -> None:
    def row(c: str, sc: str, axis: str, p90: float) -> dict[str, Any]:
        return {"controller": c, "scenario": sc, "axis": axis, "p90": p90}

    summary = [
        row("rac", "S2", "z", 0.03),
        row("raci", "S2", "z", 0.01),
        row("pid", "S2", "z", 0.02),
        row("npdgb", "S2", "z", 0.025),
        row("smc", "S2", "z", 0.029999),  # a tie (within 0.1 %): not a loss
        row("rac", "S2", "yaw", 0.05),
        row("raci", "S2", "yaw", 0.07),
        row("pid", "S2", "yaw", 0.06),
    ]
    lost = report.comparisons_lost(summary, "rac")
    # rac loses S2 depth to pid and npdgb (raci is not a baseline), wins yaw
    assert lost == [
        {"scenario": "S2", "axis": "z", "law_p90": 0.03, "better": [("pid", 0.02), ("npdgb", 0.025)]}
    ]
    lost_i = report.comparisons_lost(summary, "raci")
    assert lost_i == [{"scenario": "S2", "axis": "yaw", "law_p90": 0.07, "better": [("pid", 0.06)]}]


# --------------------------------------------------------------------------- the command


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("campaign")
    spec = parse_campaign(
        {
            "vehicle": "leonard",
            "family": "standard",
            "n": 2,
            "seed": 5,
            "scenarios": ["paper-reference"],
            "controllers": ["rac", "pid"],
        }
    )
    run_campaign(spec, out, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def small_report(tmp_path_factory: pytest.TempPathFactory, campaign_dir: Path) -> tuple[int, Path, str]:
    folder = tmp_path_factory.mktemp("report")
    out = folder / "report.html"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(
            [
                "report",
                "--vehicle", "leonard",
                "--out", str(out),
                "--controllers", "rac",
                "--scenarios", "S1-C1",
                "--seed", "3",
                "--campaign", str(campaign_dir),
                "--workers", "1",
                "--quiet",
            ]
        )  # fmt: skip
    return rc, out, buf.getvalue()


def test_report_is_one_self_contained_html_file(small_report: tuple[int, Path, str]) -> None:
    rc, out, stdout = small_report
    assert rc == 0
    assert sorted(p.name for p in out.parent.iterdir()) == ["report.html"]
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert "http://" not in text and "https://" not in text
    assert "<script" not in text and "<link" not in text
    srcs = re.findall(r'src="([^"]*)"', text)
    assert len(srcs) >= 2  # the flight's figure and the campaign's box plots
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert str(out) in stdout and "MB" in stdout


def test_report_figure_title_names_controller_vehicle_seed(small_report: tuple[int, Path, str]) -> None:
    text = small_report[1].read_text(encoding="utf-8")
    captions = re.findall(r"<figcaption>(.*?)</figcaption>", text)
    assert len(captions) == 1
    assert report.figure_title("rac", "S1-C1", "leonard", 3) in captions[0]
    assert all(w in captions[0] for w in ("rac", "leonard", "seed 3", "RMSE"))


def test_report_claims_and_tables(small_report: tuple[int, Path, str], campaign_dir: Path) -> None:
    text = small_report[1].read_text(encoding="utf-8")
    verdicts = re.findall(r'<td class="(?:held|notheld|nm)">(held|not held|not measured)</td>', text)
    # 7 claims for rac and 7 for raci; S1-C1 recovery is measured for rac, raci was not flown
    assert len(verdicts) == 14
    assert {"held", "not held"} & set(verdicts)
    assert "not measured" in verdicts
    assert 'id="table3"' in text and "paper (RAC, real)" in text
    assert str(campaign_dir) in text
    assert "Which comparisons RAC loses" in text
    assert "p90" in text
    # the attitude table: one row per controller and scenario of the campaign, in degrees
    level = text[text.index("How level the vehicle stayed") :]
    assert "largest tilt after 10 s, nominal" in level and re.search(r"<td>\d+\.\d°</td>", level)


@pytest.fixture
def no_flying(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_a: Any, **_k: Any) -> None:
        raise AssertionError("flew before checking its arguments")

    monkeypatch.setattr(report, "fly_scenario", refuse)


def _err(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    rc = main(["report", "--workers", "1", "--quiet", *argv])
    return rc, capsys.readouterr().err


@pytest.mark.usefixtures("no_flying")
def test_missing_output_folder_fails_before_flying(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc, err = _err(capsys, "--out", str(tmp_path / "nope" / "r.html"))
    assert rc == 2
    assert err.startswith("autopilot: error: --out") and "does not exist" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "nope").exists()


@pytest.mark.usefixtures("no_flying")
def test_output_path_that_is_a_folder_fails(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, err = _err(capsys, "--out", str(tmp_path))
    assert rc == 2 and "is a folder" in err


@pytest.mark.usefixtures("no_flying")
def test_bad_campaign_folder_fails_before_flying(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "empty").mkdir()
    rc, err = _err(capsys, "--out", str(tmp_path / "r.html"), "--campaign", str(tmp_path / "empty"))
    assert rc == 2
    assert err.startswith("autopilot: error: --campaign") and "no runs.csv" in err
    rc, err = _err(capsys, "--out", str(tmp_path / "r.html"), "--campaign", str(tmp_path / "absent"))
    assert rc == 2 and "no such folder" in err
    assert not (tmp_path / "r.html").exists()


@pytest.mark.usefixtures("no_flying")
def test_missing_matplotlib_fails_before_flying(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(__import__("sys").modules, "matplotlib", None)
    rc, err = _err(capsys, "--out", str(tmp_path / "r.html"))
    assert rc == 2 and "autopilot: error: report needs matplotlib" in err


@pytest.mark.usefixtures("no_flying")
def test_bad_names_fail_before_flying(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, err = _err(capsys, "--out", str(tmp_path / "r.html"), "--controllers", "rac,lqr")
    assert rc == 2 and "--controllers lqr" in err
    rc, err = _err(capsys, "--out", str(tmp_path / "r.html"), "--scenarios", "S3")
    assert rc == 2 and "--scenarios S3" in err


def test_a_campaign_from_before_the_attitude_columns_is_still_reported() -> None:
    html = report._attitude_html([{"plant": "-1", "scenario": "S2", "controller": "pid", "z_rmse": "0.01"}])
    assert "no attitude columns" in html and "<table>" not in html
