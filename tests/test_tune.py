"""Robust tuning (autopilot/tune.py): search space, budget, edges, outputs, a tiny real search."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from autopilot.allocation import axis_authority
from autopilot.campaign import plant_holds, plant_levels, with_gains
from autopilot.config import CONFIG_DIR, load_vehicle
from autopilot.tune import (
    AXIS_SCENARIOS,
    BUDGET_FRACTION,
    LAMBDA_AT_MAX_SHARE,
    OTHER_AXES_TOLERANCE,
    TRAIN_FAMILY_N,
    TRAIN_SEED,
    Bounds,
    _best_trial,
    _feasible,
    _full_gains,
    _keep_or_replace,
    _kept_gains,
    _lambda_at_max,
    _start_trial,
    apply_to_vehicle_file,
    carried_reference,
    file_start,
    gain_names_error,
    gains_block,
    lower_of,
    on_edge,
    resumed_bounds,
    run_energy_cap,
    space_for,
    tune,
    tuning_doc,
)
from sitl.family import load_spec, sample_family

LEONARD = load_vehicle("leonard")


def test_every_law_has_a_space_relative_to_the_axis_authority() -> None:
    for controller in ("rac", "raci", "smc", "npdgb", "pid", "ardusub"):
        z, yaw = space_for(controller, LEONARD, "z"), space_for(controller, LEONARD, "yaw")
        assert z and set(z) == set(yaw)
        for name in z:
            assert 0 < z[name].low < z[name].high
    A_z, A_yaw = axis_authority(LEONARD.thrusters, 2), axis_authority(LEONARD.thrusters, 5)
    assert space_for("smc", LEONARD, "z")["K"].high == pytest.approx(10.0 * A_z)
    assert space_for("smc", LEONARD, "yaw")["K"].high == pytest.approx(10.0 * A_yaw)
    assert set(space_for("npdgb", LEONARD, "z")) == {"kp", "kd", "sat_p", "sat_d"}  # sat_d searched too


def test_the_energy_cap_is_the_same_for_every_law_and_follows_the_plant() -> None:
    row = {"static_z_n": "36.0", "duration_s": "60.0"}
    A = axis_authority(LEONARD.thrusters, 2)
    assert run_energy_cap(LEONARD, "z", row) == pytest.approx((36.0 + BUDGET_FRACTION * A) * 60.0)
    assert run_energy_cap(LEONARD, "yaw", row) == pytest.approx(
        BUDGET_FRACTION * axis_authority(LEONARD.thrusters, 5) * 60.0
    )


@pytest.mark.parametrize(
    ("value", "expected"),
    [(1.0, "low"), (1.05, "low"), (10.0, None), (95.0, "high"), (100.0, "high"), (3.0, None)],
)
def test_a_winner_near_a_bound_is_on_an_edge_in_log_space(value: float, expected: str | None) -> None:
    assert on_edge(value, Bounds(1.0, 100.0, True)) == expected


FAMILY = load_spec(CONFIG_DIR / "families" / "standard.yaml")


@pytest.fixture(scope="module")
def tiny_search(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, str]:
    """One tiny real search (3 trials, 1 plant, 1 check plant) kept in SQLite; the record and
    the storage, which the resume test searches again."""
    storage = f"sqlite:///{tmp_path_factory.mktemp('tune') / 'studies.sqlite3'}"
    record = tune(
        LEONARD, "smc", FAMILY, trials=3, plants=1, check=1, storage=storage, workers=1, progress=False
    )
    return record, storage


def test_a_tiny_search_writes_a_record_a_gains_block_and_the_doc(
    tiny_search: tuple[dict, str], tmp_path: Path
) -> None:
    family = FAMILY
    record = tiny_search[0]
    assert record["controller"] == "smc"
    assert all(len(v) == 1 for v in record["train_plants"].values())
    members = sample_family(family, LEONARD.plant, TRAIN_FAMILY_N, TRAIN_SEED)
    for sc, train in record["train_plants"].items():
        check = record["check_plants"][sc]
        # the first plants of the training family that can hold the scenario's depth load at all
        assert train + check == [m.index for m in members if plant_holds(m.plant, sc)][:2]
    for axis in ("z", "yaw"):
        gains = record["gains"][axis]
        bounds = record["axes"][axis]["bounds"]
        assert set(gains) == {"K", "beta", "sigma0"}
        for name, value in gains.items():
            lo, hi, _ = bounds[name]
            assert lo <= value <= hi
        assert record["axes"][axis]["energy_excess"] <= 0.0  # the winner meets the budget
        assert "check" in record["axes"][axis]
    # a new study's first trial is the vehicle file's gains, exactly
    for axis in ("z", "yaw"):
        first = next(h for h in record["history"] if h["axis"] == axis and h["trial"] == 0)
        file_gains = LEONARD.autopilot.smc[axis]
        assert {n: first[n] for n in ("K", "beta", "sigma0")} == {
            n: getattr(file_gains, n) for n in ("K", "beta", "sigma0")
        }
    assert "the first the vehicle file's gains" in record["sampler"]
    block = gains_block(record, LEONARD)
    assert block.startswith("  smc:") and f"K: {record['gains']['z']['K']:.4g}" in block
    # written into a copy of the vehicle file, it loads and flies with the new gains
    vehicle = tmp_path / "leonard.yaml"
    shutil.copy(CONFIG_DIR / "leonard.yaml", vehicle)
    apply_to_vehicle_file(vehicle, block, "smc")
    reloaded = load_vehicle(vehicle)
    assert reloaded.autopilot.smc["z"].K == pytest.approx(record["gains"]["z"]["K"], rel=1e-3)
    assert reloaded.autopilot.rac == LEONARD.autopilot.rac  # the other sections untouched
    doc = tuning_doc([json.loads(json.dumps(record))])
    assert "## leonard: smc" in doc and "| z | K |" in doc
    # a winner left on an edge after the last widening round is said in the doc, by name
    stuck = json.loads(json.dumps(record))
    stuck["axes"]["yaw"]["edges"]["beta"] = "high"
    assert "Still on an edge after the last widening round: yaw.beta (high)" in tuning_doc([stuck])


def test_the_cli_refuses_bad_input_before_searching(tmp_path: Path) -> None:
    import subprocess
    import sys

    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "autopilot.cli",
            "tune",
            "--controller",
            "smc",
            "--family",
            "no-such",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "no-such.yaml" in r.stderr and "Traceback" not in r.stderr


def test_a_study_resumes_only_with_the_same_objective(tiny_search: tuple[dict, str]) -> None:
    from autopilot.tune import TuneError

    first, storage = tiny_search
    again = tune(LEONARD, "smc", FAMILY, trials=1, plants=1, storage=storage, workers=1, progress=False)
    assert again["axes"]["z"]["trials"] > first["axes"]["z"]["trials"]  # resumed: the trials add up
    with pytest.raises(TuneError, match="was searched with"):
        tune(LEONARD, "smc", FAMILY, trials=1, plants=2, storage=storage, workers=1, progress=False)


def test_a_resumed_study_keeps_the_ranges_it_was_widened_to() -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(study_name="leonard-pid-yaw")
    wide = optuna.distributions.FloatDistribution(0.1, 300.0, log=True)  # low widened ×3, high ×3
    study.add_trial(optuna.trial.create_trial(params={"kp": 0.2}, distributions={"kp": wide}, value=1.0))
    bounds = {"kp": Bounds(0.3, 100.0, True), "kd": Bounds(1.0, 10.0, True)}
    resumed_bounds(study, bounds)
    assert (bounds["kp"].low, bounds["kp"].high) == (0.1, 300.0)  # TPE samples where the old trials are
    assert (bounds["kd"].low, bounds["kd"].high) == (1.0, 10.0)  # a gain the old trials lacked: as given
    assert study.user_attrs["widened"] == [{"yaw.kp": "low and high"}]
    fresh = {"kp": Bounds(0.3, 100.0, True)}
    resumed_bounds(optuna.create_study(), fresh)
    assert (fresh["kp"].low, fresh["kp"].high) == (0.3, 100.0)


def test_the_extension_must_keep_lambda_off_its_bound_and_the_papers_law_need_not() -> None:
    import optuna

    assert LAMBDA_AT_MAX_SHARE == {("raci", "z"): 0.2}  # the bar, and only for the extension
    rows = [
        {"scenario": "S2", "z_lambda_at_max": "0.5"},
        {"scenario": "S1-C1", "z_lambda_at_max": "0.1"},
        {"scenario": "S1-C2", "z_lambda_at_max": "1.0"},  # not a depth scenario: not counted
        {"scenario": "paper-reference", "z_lambda_at_max": ""},  # a law without Λ: no figure
    ]
    assert _lambda_at_max(rows, "z") == pytest.approx(0.3)
    yaw_rows = [
        {"scenario": "S1-C2", "yaw_lambda_at_max": "0.9"},
        {"scenario": "S2", "yaw_lambda_at_max": "0.5"},
        {"scenario": "S1-C1", "yaw_lambda_at_max": "1.0"},  # not a yaw scenario: not counted
    ]
    assert _lambda_at_max(yaw_rows, "yaw") == pytest.approx(0.7)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study()
    for value, lam_excess in ((0.1, 0.05), (0.2, -0.1), (0.3, None)):
        attrs = {"energy_excess": -0.5, **({} if lam_excess is None else {"lambda_excess": lam_excess})}
        study.add_trial(optuna.trial.create_trial(value=value, user_attrs=attrs))
    assert _best_trial(study).value == 0.2  # the best score had Λ at its bound too long


def test_the_search_starts_from_the_file_and_widens_a_range_that_does_not_hold_it() -> None:
    bounds = space_for("pid", LEONARD, "z")
    pid_z = LEONARD.autopilot.pid["z"]
    high = bounds["kp"].high
    start = file_start("pid", LEONARD, "z", bounds)
    assert start == {n: getattr(pid_z, n) for n in bounds}
    for name, b in bounds.items():  # every file gain lies inside its range, off its edges
        assert b.low < start[name] < b.high and on_edge(start[name], b) is None
    narrow = {"kp": Bounds(pid_z.kp * 2.0, high, True)}
    assert file_start("pid", LEONARD, "z", narrow)["kp"] == pid_z.kp
    assert narrow["kp"].low == pytest.approx(pid_z.kp / 3.0)  # widened, WIDEN beyond the file's value
    # inside the range but on its edge: widened too, so that a kept file gain is off the edge
    edge = {"kp": Bounds(pid_z.kp / 100.0, pid_z.kp * 1.01, True)}
    assert on_edge(pid_z.kp, edge["kp"]) == "high"
    file_start("pid", LEONARD, "z", edge)
    assert edge["kp"].high == pytest.approx(pid_z.kp * 3.0) and on_edge(pid_z.kp, edge["kp"]) is None


def test_lambda0_is_searched_apart_from_lambda_and_never_starts_above_its_bound() -> None:
    for law in ("rac", "raci"):
        assert "Lambda0" in space_for(law, LEONARD, "z")
        g = _full_gains(law, LEONARD, "z", {"lambda_min": 5.0, "Lambda_max": 100.0, "Lambda0": 40.0})
        assert (g["lambda_min"], g["Lambda0"]) == (5.0, 40.0)  # Λ(0) apart from λ, as Table II has it
        g = _full_gains(law, LEONARD, "z", {"lambda_min": 150.0, "Lambda_max": 100.0, "Lambda0": 300.0})
        assert (g["lambda_min"], g["Lambda0"]) == (100.0, 100.0)  # both lowered to the drawn Λ*


def test_a_search_with_no_feasible_trial_names_the_axis_and_the_remedy(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import autopilot.tune as tune_module
    from autopilot.tune import TuneError

    # a yaw budget of a millionth of the authority: no trial meets it, the file's own gains included
    monkeypatch.setattr(tune_module, "BUDGET_FRACTION", 1e-6)
    storage = f"sqlite:///{tmp_path / 'studies.sqlite3'}"
    with pytest.raises(TuneError, match=r"no trial met the energy budget for axis yaw; run more --trials"):
        tune(
            LEONARD,
            "smc",
            FAMILY,
            trials=1,
            plants=1,
            storage=storage,
            workers=1,
            progress=False,
            axes=("yaw",),
        )


def _scored_study(*trials: tuple) -> object:
    """An in-memory study of trials (K, score, enqueued[, more user attributes]) with the
    attributes a search leaves."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize")
    dist = {"K": optuna.distributions.FloatDistribution(0.1, 100.0, log=True)}
    for k, score, enqueued, *more in trials:
        if enqueued:
            study.enqueue_trial({"K": k})
        t = study.ask(dist)
        t.set_user_attr("energy", 10.0 * k)
        t.set_user_attr("energy_excess", -0.5)
        t.set_user_attr("p90", {"paper-reference": score})
        for name, value in (more[0] if more else {}).items():
            t.set_user_attr(name, value)
        study.tell(t, score)
    return study


def _winner_record(check_score: float, **check: object) -> dict:
    """An axis record as a search leaves it for _keep_or_replace (its winner's check beside)."""
    return {
        "score": 0.15,
        "energy": 20.0,
        "energy_excess": -0.5,
        "train_p90": {"paper-reference": 0.15},
        "check": {"plants": 24, "score": check_score, "energy": 21.0, "p90": {}, **check},
        "bounds": {"K": [0.1, 100.0, True]},
        "edges": {"K": None},
    }


def test_a_retune_keeps_the_file_gains_unless_the_winner_also_checks_better() -> None:
    study = _scored_study((1.0, 0.20, True), (2.0, 0.15, True))
    start = _start_trial(study)
    assert start is not None and start.number == 0 and start.params == {"K": 1.0}
    assert _start_trial(_scored_study((3.0, 0.3, False))) is None  # drawn, not the file's gains

    # better on the training plants, worse on the check plants: the file's gains stay
    rec, gains = _winner_record(0.30), {"yaw": {"K": 2.0}}
    start_check = {"plants": 24, "score": 0.25, "energy": 11.0, "p90": {}}
    _keep_or_replace(rec, gains, "yaw", {"K": 1.0}, start, start_check)
    assert gains == {"yaw": {"K": 1.0}}
    assert (rec["score"], rec["check"]["score"], rec["energy"]) == (0.20, 0.25, 10.0)
    assert rec["file_gains"] == {
        "training_score": 0.20,
        "check_score": 0.25,
        "winner_training_score": 0.15,
        "winner_check_score": 0.30,
        "kept": True,
    }
    # better on both: the winner replaces them
    rec, gains = _winner_record(0.24), {"yaw": {"K": 2.0}}
    _keep_or_replace(rec, gains, "yaw", {"K": 1.0}, start, start_check)
    assert gains == {"yaw": {"K": 2.0}} and rec["score"] == 0.15 and rec["check"]["score"] == 0.24
    assert rec["file_gains"]["kept"] is False


def _file_gains_check(z_m: float) -> dict:
    """The file's gains on the check plants, as an attitude search flies them (depth and yaw beside)."""
    return {"plants": 24, "score": 0.25, "energy": 11.0, "p90": {}, "other_axes_p90": {"z": z_m, "yaw": 0.05}}


def test_an_attitude_winner_that_costs_depth_or_yaw_is_neither_feasible_nor_kept() -> None:
    ref = {"z": 0.100, "yaw": 0.050}

    def excess(z: float, yaw: float) -> dict[str, float]:  # what the search sets on a trial
        return {"other_axes_excess": max(z / ref["z"], yaw / ref["yaw"]) - 1.0 - OTHER_AXES_TOLERANCE}

    # the file's gains (on the reference), 0.9 % more depth, then 1.2 % more yaw
    study = _scored_study(
        (1.0, 0.20, True, excess(0.100, 0.050)),
        (2.0, 0.15, True, excess(0.1009, 0.0504)),
        (3.0, 0.10, False, excess(0.100, 0.0506)),
    )
    assert [_feasible(t) for t in study.trials] == [True, True, False]  # 1.2 % more yaw: out
    assert _best_trial(study).number == 1  # not trial 2, the lowest score
    start = _start_trial(study)

    def winner(check_z_m: float) -> dict:
        return _winner_record(0.20, other_axes_p90={"z": check_z_m, "yaw": 0.05})

    start_check = _file_gains_check(0.2)
    rec, gains = winner(0.203), {"roll": {"K": 2.0}}
    # better roll on the check plants too, but 1.5 % more depth there: the file's gains stay
    _keep_or_replace(rec, gains, "roll", {"K": 1.0}, start, start_check)
    assert gains == {"roll": {"K": 1.0}} and rec["file_gains"]["costs_other_axes"] is True
    assert rec["file_gains"]["kept"] is True
    assert rec["file_gains"]["winner_check_other_axes_p90"] == {"z": 0.203, "yaw": 0.05}
    assert rec["file_gains"]["check_other_axes_p90"] == start_check["other_axes_p90"]
    shipped = json.loads((CONFIG_DIR / "tuning" / "tune-leonard-smc-roll-pitch.json").read_text())
    roll = {**shipped["axes"]["roll"], "file_gains": rec["file_gains"]}
    doc = tuning_doc([{**shipped, "axes": {**shipped["axes"], "roll": roll}}])
    assert "the winner cost depth or yaw on the check plants (z 0.2030 against 0.2000" in doc
    rec, gains = winner(0.2019), {"roll": {"K": 2.0}}  # within the tolerance: the winner replaces them
    _keep_or_replace(rec, gains, "roll", {"K": 1.0}, start, start_check)
    assert gains == {"roll": {"K": 2.0}} and rec["file_gains"]["kept"] is False
    assert rec["file_gains"]["costs_other_axes"] is False


def test_a_repeated_attitude_search_keeps_the_lowest_depth_and_yaw_reference() -> None:
    """Each attitude search may cost depth and yaw up to the tolerance over its reference; a
    search after it with the same depth and yaw gains, plants and seeds keeps the earlier,
    lower reference, so that a series of searches cannot spend the tolerance once each."""
    flown = {
        "family_digest": "abc",
        "train_plants": {"S1-C1": [3]},
        "check_plants": {"S1-C1": [7]},
        "sim_seeds": [1],
    }
    gains = {"z": {"K": 1.0}, "yaw": {"K": 2.0}}
    previous = {
        "date": "2026-12-20",
        **flown,
        "other_axes": {
            "gains": gains,
            "reference": {"z": 0.100, "yaw": 0.050},
            "check_reference": {"z": 0.2, "yaw": 0.06},
        },
    }
    carried = carried_reference(json.loads(json.dumps(previous)), flown, gains)  # as read back
    assert carried == {
        "reference": {"z": 0.100, "yaw": 0.050},
        "check_reference": {"z": 0.2, "yaw": 0.06},
        "date": "2026-12-20",
    }
    # the file's gains now give 0.9 % more depth (a winner took it) and less yaw: the lower of each
    assert lower_of({"z": 0.1009, "yaw": 0.049}, carried["reference"]) == {"z": 0.100, "yaw": 0.049}
    assert lower_of({"z": 0.1009}, None) == {"z": 0.1009}
    # nothing is carried across other depth or yaw gains, plants, seeds or family, nor from a
    # record without one (the z and yaw searches' records, those before this rule)
    assert carried_reference(previous, flown, {"z": {"K": 1.5}, "yaw": {"K": 2.0}}) is None
    for name, other in (("train_plants", {"S1-C1": [4]}), ("sim_seeds", [2]), ("family_digest", "abd")):
        assert carried_reference(previous, {**flown, name: other}, gains) is None
    assert carried_reference({"date": "2026-12-20", **flown, "axes": {}}, flown, gains) is None
    assert carried_reference(None, flown, gains) is None
    # the keep rule on the check plants uses the carried reference where it is lower: a winner
    # 0.9 % above what the file's gains give now, but 1.9 % above the carried 0.200, is refused
    study = _scored_study((1.0, 0.20, True, {}), (2.0, 0.15, True, {}))
    start_check = _file_gains_check(0.202)
    rec, gains = _winner_record(0.20, other_axes_p90={"z": 0.2038, "yaw": 0.05}), {"roll": {"K": 2.0}}
    _keep_or_replace(
        rec, gains, "roll", {"K": 1.0}, _start_trial(study), start_check, {"z": 0.200, "yaw": 0.06}
    )
    assert gains == {"roll": {"K": 1.0}} and rec["file_gains"]["costs_other_axes"] is True
    assert rec["file_gains"]["check_other_axes_reference"] == {"z": 0.200, "yaw": 0.05}
    assert rec["file_gains"]["check_other_axes_p90"] == {"z": 0.202, "yaw": 0.05}
    rec, gains = _winner_record(0.20, other_axes_p90={"z": 0.2038, "yaw": 0.05}), {"roll": {"K": 2.0}}
    _keep_or_replace(rec, gains, "roll", {"K": 1.0}, _start_trial(study), start_check)  # no floor
    assert gains == {"roll": {"K": 2.0}} and "check_other_axes_reference" not in rec["file_gains"]


def test_the_doc_says_which_gains_a_retune_kept(tiny_search: tuple[dict, str]) -> None:
    rec = json.loads(json.dumps(tiny_search[0]))
    rec["axes"]["yaw"]["file_gains"] = {
        "training_score": 0.2,
        "check_score": 0.25,
        "winner_training_score": 0.15,
        "winner_check_score": 0.3,
        "kept": True,
    }
    doc = tuning_doc([rec])
    assert "yaw: **kept the file's gains**" in doc and "check 0.3 against 0.25" in doc
    rec["axes"]["yaw"]["file_gains"].update(kept=False, winner_check_score=0.24)
    assert "yaw: took the winner" in tuning_doc([rec])


def test_zero_trials_on_a_study_without_any_says_what_it_needs(tmp_path: Path) -> None:
    from autopilot.tune import TuneError

    storage = f"sqlite:///{tmp_path / 'empty.sqlite3'}"
    with pytest.raises(TuneError, match=r"--trials 0 re-checks a stored study.*has no finished trial"):
        tune(LEONARD, "smc", FAMILY, trials=0, plants=1, storage=storage, workers=1, progress=False)


def test_roll_and_pitch_are_searched_on_their_own_space_and_budget() -> None:
    """`--axes roll,pitch`: every law's attitude gains, over ranges relative to the attitude
    authority; ArduSub's attitude is an angle P on a rate PID (no acceleration loop), so its
    rate D is searched there instead of the depth cascade's acceleration gains."""
    for law in ("rac", "raci", "smc", "npdgb", "pid"):
        assert set(space_for(law, LEONARD, "roll")) == set(space_for(law, LEONARD, "z"))
    A_roll = axis_authority(LEONARD.thrusters, 3)
    assert space_for("pid", LEONARD, "roll")["kp"].high == pytest.approx(500.0 * A_roll)
    assert set(space_for("ardusub", LEONARD, "pitch")) == {"pos_p", "vel_p", "vel_i", "vel_d"}
    assert "acc_p" in space_for("ardusub", LEONARD, "z")
    # the budget holds the plant's CG shift level, plus the same share of the authority
    row = {"static_roll_nm": "2.5", "static_pitch_nm": "4.0", "duration_s": "60.0"}
    assert run_energy_cap(LEONARD, "roll", row) == pytest.approx((2.5 + BUDGET_FRACTION * A_roll) * 60.0)
    A_pitch = axis_authority(LEONARD.thrusters, 4)
    assert run_energy_cap(LEONARD, "pitch", row) == pytest.approx((4.0 + BUDGET_FRACTION * A_pitch) * 60.0)
    # depth's scenarios; a search leaves out those without a training plant that can be held at
    # depth and level (on Leonard S2: the search below records only paper-reference and S1-C1)
    assert AXIS_SCENARIOS["roll"] == AXIS_SCENARIOS["pitch"] == AXIS_SCENARIOS["z"]


def test_a_gain_the_file_has_off_starts_at_the_bottom_of_its_log_range() -> None:
    no_integral = with_gains(LEONARD, "pid", {"roll": {"ki": 0.0}})
    bounds = space_for("pid", no_integral, "roll")
    low = bounds["ki"].low
    start = file_start("pid", no_integral, "roll", bounds)
    # drawable, and off its edge like any file gain on one: the range widened beneath it, not to 0
    assert start["ki"] == low and bounds["ki"].low == pytest.approx(low / 3.0)
    assert start["kp"] == no_integral.autopilot.pid["roll"].kp


def test_a_threshold_the_file_has_off_starts_at_the_top_where_it_stays_off() -> None:
    off = with_gains(LEONARD, "raci", {"z": {"sigma_fast": 0.0, "Gamma_fast": 0.0}})
    bounds = space_for("raci", off, "z")
    high = bounds["sigma_fast"].high
    start = file_start("raci", off, "z", bounds)
    assert start["sigma_fast"] == high and bounds["sigma_fast"].high == pytest.approx(3.0 * high)
    assert start["Gamma_fast"] == bounds["Gamma_fast"].low * 3.0  # the bottom, widened beneath


def test_a_stage_searches_only_the_gains_named_and_keeps_the_others(tmp_path: Path) -> None:
    """``--gains``: a search from tuned gains over a law's new parameters; the record says which
    were searched and carries the file's others, which its gains block keeps."""
    only = ("sigma_fast", "Gamma_fast", "Lambda_max")
    record = tune(
        LEONARD, "raci", FAMILY, trials=2, plants=1, storage=None, workers=1, progress=False, only=only
    )
    assert record["searched"] == sorted(only)
    for axis in ("z", "yaw"):
        assert set(record["axes"][axis]["bounds"]) == set(only)
        file_gains = LEONARD.autopilot.raci[axis]
        for name in ("beta", "Gamma", "Gamma_b", "leak", "Lambda0"):
            assert record["gains"][axis][name] == getattr(file_gains, name)
    assert "kept (this stage searched only Gamma_fast, Lambda_max, sigma_fast)" in tuning_doc([record])
    # a drawn Λ* under the file's λ lowers the kept λ and Λ(0) to it (Remark 2), as in a full search
    kept = _kept_gains("raci", LEONARD, "yaw", only)
    low = _full_gains("raci", LEONARD, "yaw", {**kept, "Lambda_max": 1.0})
    assert LEONARD.autopilot.raci["yaw"].lambda_min > 1.0 and low["lambda_min"] == low["Lambda0"] == 1.0
    assert gain_names_error("raci", ["sigma_fast"]) is None
    assert "expected gains of pid's search space (kp, ki, kd, i_max)" in (
        gain_names_error("pid", ["beta"]) or ""
    )
    proc = subprocess.run(
        [sys.executable, "-m", "autopilot.cli", "tune", "--controller", "pid", "--gains", "kp,nope",
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 2 and "--gains kp,nope: expected gains of pid's" in proc.stderr, proc.stderr
    assert not (tmp_path / "out" / "optuna.sqlite3").exists()  # refused before any search


def test_the_attitude_record_is_its_own_file_and_the_cli_offers_both_axis_sets(tmp_path: Path) -> None:
    import subprocess
    import sys

    from autopilot.tune import AXIS_SETS, record_stem, write_record

    gains = {"roll": {"kp": 12.0}}
    record = {"vehicle": "leonard", "controller": "pid", "date": "2026-12-21", "gains": gains}
    assert record_stem({**record, "axes": {"z": {}, "yaw": {}}}) == "leonard-pid"
    attitude = {**record, "axes": {"roll": {}, "pitch": {}}}
    rec_path, block_path = write_record(attitude, tmp_path, LEONARD)
    assert rec_path.name == "tune-leonard-pid-roll-pitch.json"
    block = block_path.read_text(encoding="utf-8")
    assert "roll:  {kp: 12, " in block  # the tuned axis from the record, the others from the file
    assert f"kp: {LEONARD.autopilot.pid['z'].kp:.4g}," in block
    out = subprocess.run(
        [sys.executable, "-m", "autopilot.cli", "tune", "--help"], capture_output=True, text=True, check=True
    ).stdout
    assert "--axes " + "|".join(AXIS_SETS) in out
    bad = subprocess.run(
        [sys.executable, "-m", "autopilot.cli", "tune", "--controller", "pid", "--axes", "x,y"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "--axes: invalid choice: 'x,y'" in bad.stderr


def test_a_tiny_attitude_search_scores_the_true_roll_and_pitch(tmp_path: Path) -> None:
    def attitude_search(trials: int, name: str, previous: dict | None = None) -> dict:
        return tune(
            LEONARD,
            "npdgb",
            FAMILY,
            trials=trials,
            plants=1,
            storage=f"sqlite:///{tmp_path / name}",
            workers=1,
            progress=False,
            axes=("roll", "pitch"),
            previous=previous,
        )

    record = attitude_search(2, "att.sqlite3")
    assert list(record["axes"]) == ["roll", "pitch"] and set(record["gains"]) == {"roll", "pitch"}
    # scored on the first training plants its thrusters can hold at depth *and* level: on the
    # others the tilt is what the CG shift forces beyond the authority, whatever the gains
    members = sample_family(FAMILY, LEONARD.plant, TRAIN_FAMILY_N, TRAIN_SEED)
    for sc, train in record["train_plants"].items():
        able = [m for m in members if plant_holds(m.plant, sc) and plant_levels(m.plant, sc)]
        assert train == [able[0].index]
        assert not plant_levels(members[0].plant, sc) or members[0] is able[0]
    assert record["scenarios"]["roll"] == ["paper-reference", "S1-C1"]
    for axis in ("roll", "pitch"):
        a = record["axes"][axis]
        # the true attitude RMSE of one training plant, rad: its CG shift tilts it at rest
        assert 0.0 < min(a["train_p90"].values())
        assert sum(a["train_p90"].values()) == pytest.approx(a["score"])
        assert a["energy"] > 0.0
    # depth and yaw flown beside: the file's gains are the reference, and no winner is above it
    # by more than the tolerance (the first trial, those gains, is always feasible)
    ref = record["axes"]["roll"]["other_axes_reference"]
    assert set(ref) == {"z", "yaw"} and min(ref.values()) > 0.0
    for axis in ("roll", "pitch"):
        a = record["axes"][axis]
        assert a["other_axes_reference"] == ref and a["other_axes_tolerance"] == OTHER_AXES_TOLERANCE
        assert max(v / ref[o] for o, v in a["other_axes_p90"].items()) <= 1.0 + OTHER_AXES_TOLERANCE
    doc = tuning_doc([json.loads(json.dumps(record))])
    assert "## leonard: npdgb, roll and pitch" in doc and "| roll | kp |" in doc
    assert "Depth and yaw on the same flights" in doc and f"the file's gains z {ref['z']:.4f}" in doc
    kept = record["other_axes"]
    assert kept["reference"] == ref == kept["measured"] and kept["carried_from"] is None
    assert kept["gains"] == {o: dataclasses.asdict(LEONARD.autopilot.npdgb[o]) for o in ("z", "yaw")}
    # searched again after it, with the same depth and yaw gains: its reference is kept where it
    # is lower than what the file's gains give now (here lowered by 0.1 %, as if a winner had
    # taken that much), so that the second search cannot spend the tolerance again
    previous = json.loads(json.dumps(record))
    previous["other_axes"]["reference"] = {o: v * 0.999 for o, v in ref.items()}
    again = attitude_search(1, "att2.sqlite3", previous)
    assert again["other_axes"]["measured"] == ref  # the same flights, the same numbers
    assert again["other_axes"]["carried_from"] == record["date"]
    assert again["axes"]["roll"]["other_axes_reference"] == previous["other_axes"]["reference"]
    assert "the reference carried from the search of" in tuning_doc([json.loads(json.dumps(again))])


def test_the_tuning_doc_is_the_one_its_records_generate() -> None:
    """docs/tuning.md is generated (`--doc`); a record changed without regenerating it fails."""
    repo = Path(__file__).resolve().parent.parent
    records = [
        json.loads(p.read_text(encoding="utf-8"))
        for p in sorted((repo / "configs" / "tuning").glob("tune-*.json"))
    ]
    assert len(records) >= 12  # six laws on each of two vehicles
    assert (repo / "docs" / "tuning.md").read_text(encoding="utf-8") == tuning_doc(records)
