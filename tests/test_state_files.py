"""State files that never crash the service, end to end (`autopilot sim --serve`, a pymavlink
ground station on loopback UDP).

For each bad file in the table — truncated, garbage, a 400-digit integer, NaN, the wrong shape,
a directory in its place — written as both params.json and mission.json: the service starts,
the first ground station is told by STATUSTEXT, SYS_STATUS health shows it, the bad file is
kept aside as NAME.corrupt-TIMESTAMP, good entries still apply, stale *.tmp files are gone, and
there is no traceback. A mission that cannot be saved (the write fails) is MAV_MISSION_ERROR and
the saved mission stays.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.gcs_helpers import SimService, Station, mav, same_items, texts_of, waypoint
from tests.helpers import free_udp_port

HUGE = "9" * 400
FORMAT = "rac-autopilot-mission"


def mission_doc(item_overrides: str) -> str:
    item = (
        '{"seq": 0, "frame": 1, "command": 16, "current": 0, "autocontinue": 1, "x": 0, "y": 0,'
        ' "mission_type": 0, "param1": 1.0, "param2": 0.0, "param3": 0.0, "param4": null, "z": 0.2'
        + item_overrides
        + "}"
    )
    return f'{{"format": "{FORMAT}", "version": 1, "items": [{item}]}}'


# (params.json, mission.json, whether FS_GCS_TOUT=7 from params.json still applies)
CASES: dict[str, tuple[str | None, str | None, bool]] = {
    "truncated": ('{"version": 1, "params": {"FS_GCS_TOUT": 7.0, "RAC_Z_GA', mission_doc("")[:60], False),
    "garbage": ("\x00\xff garbage \x7f", "<<not json>>", False),
    "huge-integer": (
        f'{{"version": 1, "params": {{"RAC_Z_GAMMA": {HUGE}, "FS_GCS_TOUT": 7.0}}}}',
        mission_doc(f', "x": {HUGE}').replace('"x": 0, ', "", 1),
        True,
    ),
    "nan": (
        '{"version": 1, "params": {"RAC_Z_GAMMA": NaN, "FS_GCS_TOUT": 7.0}}',
        mission_doc("").replace('"z": 0.2', '"z": NaN'),
        True,
    ),
    "wrong-shape": ('[{"FS_GCS_TOUT": 7.0}]', '{"format": "something else", "items": {}}', False),
    "directory": (None, None, False),
}


def test_mission_doc_is_what_save_mission_writes(tmp_path: Path) -> None:
    from autopilot.gcs.mission import load_mission

    path = tmp_path / "mission.json"
    path.write_text(mission_doc(""))
    assert load_mission(path)[0].z == pytest.approx(0.2)
    assert json.loads(mission_doc(""))["format"] == FORMAT


@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_state_file_is_kept_aside_and_told(tmp_path: Path, case: str) -> None:
    state = tmp_path / "state"
    state.mkdir()
    params, mission, good_entry = CASES[case]
    for name, content in (("params.json", params), ("mission.json", mission)):
        if content is None:
            (state / name).mkdir()
            (state / name / "inside").write_text("x")
        else:
            (state / name).write_text(content, encoding="latin-1")
    stale = state / ".params.json.k2j3h4.tmp"
    stale.write_text('{"version": 1, "par')  # a crash in the middle of a save

    sim = SimService(state, free_udp_port())
    gcs = Station(sim.port, 255)
    try:
        sim.wait_for_line("serving leonard", 30.0)
        got = gcs.collect("STATUSTEXT", lambda m: m.text.startswith("mission.json bad"), timeout_s=30.0)
        texts = texts_of(got)
        assert any(t.startswith("params.json bad (kept aside)") for t in texts), texts
        assert any(t.startswith("mission.json bad (kept aside)") for t in texts), texts
        status = gcs.wait_for("SYS_STATUS")
        assert status.onboard_control_sensors_present & mav.MAV_SYS_STATUS_LOGGING
        assert not status.onboard_control_sensors_health & mav.MAV_SYS_STATUS_LOGGING
        gcs.conn.target_system = 1
        tout = gcs.param_read("FS_GCS_TOUT").param_value
        assert tout == pytest.approx(7.0 if good_entry else 5.0)
        assert not any(i.z == pytest.approx(0.2) for i in gcs.download())  # nothing of the bad file
        # the service works: a new mission is taken and saved where the bad file was
        ack, texts = gcs.upload([waypoint(0, 0.25), waypoint(1, 0.25)])
        assert ack.type == mav.MAV_MISSION_ACCEPTED, texts
    finally:
        gcs.close()
        assert sim.stop() == 0
    out = sim.output()
    assert "Traceback" not in out
    assert not stale.exists()
    for name, content in (("params.json", params), ("mission.json", mission)):
        aside = sorted(state.glob(f"{name}.corrupt-*"))
        assert len(aside) == 1, sorted(p.name for p in state.iterdir())
        if content is None:
            assert (aside[0] / "inside").read_text() == "x"
        else:
            assert aside[0].read_text(encoding="latin-1") == content
    saved = json.loads((state / "mission.json").read_text())["items"]
    assert saved and saved[-1]["z"] == pytest.approx(0.25)


def test_a_mission_that_cannot_be_written_is_an_error_and_the_saved_one_stays(tmp_path: Path) -> None:
    state = tmp_path / "state"
    sim = SimService(state, free_udp_port())
    gcs = Station(sim.port, 255)
    try:
        sim.wait_for_line("serving leonard", 30.0)
        gcs.connect()
        saved = [waypoint(0, 0.1), waypoint(1, 0.2)]
        ack, texts = gcs.upload(saved)
        assert ack.type == mav.MAV_MISSION_ACCEPTED, texts
        # the write now fails (os.replace onto a directory that is not empty), as on a full or
        # read-only disk — which root, running these tests, cannot be refused by chmod
        target = state / "mission.json"
        target.unlink()
        target.mkdir()
        (target / "keep").write_text("x")
        ack, texts = gcs.upload([waypoint(0, 0.3), waypoint(1, 0.4)])
        assert ack.type == mav.MAV_MISSION_ERROR
        assert any(t.startswith("Mission: not saved") for t in texts), texts
        assert same_items(gcs.download(), saved)
        ack = gcs.clear_mission()
        assert ack.type == mav.MAV_MISSION_ERROR
        assert same_items(gcs.download(), saved)
    finally:
        gcs.close()
        assert sim.stop() == 0
    assert "Traceback" not in sim.output()
