"""Mutation fuzzing of both links in CI (``tests/fuzzing.py``): real captured frames, mutated,
through the real decode path up to the state machines, ≥ 100,000 frames per link per run.

Seeded: every run feeds the same frames. The long campaign (10⁷ frames) is
``bench/fuzz_links.py``; the regressions below are the bugs the fuzzer found.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from autopilot.gcs.identity import GcsGate
from autopilot.gcs.modes import Mode
from autopilot.gcs.params import ParamStore, build_param_table
from autopilot.groundstation import GroundStation
from autopilot.vehicle import Vehicle
from firmware_bridge.link import FirmwareLink, TopsideLink, command_stamp_ms
from firmware_bridge.messages import ThrusterCommand
from sitl.firmware import FirmwareEmulator
from sitl.simulator import Simulator
from tests import fuzzing as F

GCS_SIGNED_FRAMES = 60_000
GCS_OPEN_FRAMES = 45_000
TETHER_FRAMES = 100_000


def _report(name: str, stats: F.FuzzStats) -> None:
    print(
        f"{name}: {stats.frames} frames, {stats.decoded} decoded, {stats.changes} state changes, "
        f"{stats.steps} steps; {dict(sorted(stats.by_mutation.items()))}"
    )


def test_gcs_link_with_signing() -> None:
    stats = F.fuzz_gcs(GCS_SIGNED_FRAMES, seed=1, signing=True)
    _report("gcs signed", stats)
    assert stats.frames == GCS_SIGNED_FRAMES
    # the owner's intact frames get through and change things; the rest must not
    assert stats.changes > 1000 and stats.decoded > 15_000 and stats.steps > 5_000


def test_gcs_link_with_the_allow_list_alone() -> None:
    stats = F.fuzz_gcs(GCS_OPEN_FRAMES, seed=2, signing=False)
    _report("gcs allow-list", stats)
    assert stats.frames == GCS_OPEN_FRAMES
    assert stats.changes > 1000 and stats.decoded > 25_000
    assert GCS_SIGNED_FRAMES + GCS_OPEN_FRAMES >= 100_000


def test_topside_decoder() -> None:
    stats = F.fuzz_topside(TETHER_FRAMES, seed=3)
    _report("topside", stats)
    assert stats.frames == TETHER_FRAMES
    assert stats.decoded > 50_000 and stats.steps > 20_000


def test_firmware_decoder() -> None:
    stats = F.fuzz_firmware(TETHER_FRAMES, seed=4)
    _report("firmware", stats)
    assert stats.frames == TETHER_FRAMES
    assert stats.decoded > 50_000 and stats.steps > 3_000


def test_the_corpus_is_real_frames_of_both_sides() -> None:
    corpus = F.capture_corpus()
    up = {F.decode_frame(f).get_type() for f in corpus.firmware_to_topside}
    down = {F.decode_frame(f).get_type() for f in corpus.topside_to_firmware}
    assert {"SCALED_IMU", "SCALED_PRESSURE", "HEARTBEAT", "SYS_STATUS"} <= up
    assert down == {"SERVO_OUTPUT_RAW", "HEARTBEAT"}


# --------------------------------------------------------------------------- regressions


def _ground() -> GroundStation:
    cfg = F.vehicle_config()
    return GroundStation(
        Vehicle(cfg), ParamStore(build_param_table(cfg.autopilot, cfg.thrusters), None), mission_path=None
    )


def test_a_command_after_71_minutes_still_encodes_and_is_matched() -> None:
    """SERVO_OUTPUT_RAW.time_usec is a uint32: time_boot_ms × 1000 overflowed it after 71.6 min
    (struct.error in encode_command). It wraps now, and the firmware matches the wrapped stamp."""
    cfg = F.vehicle_config()
    sim = Simulator(cfg.plant, seed=1, eta0=[0, 0, 0.2, 0, 0, 0])
    sim.time_s = 4_294_967.296 + 0.05  # just past the wrap of 2³² µs
    emu = FirmwareEmulator(sim, rate_hz=20.0, pwm=cfg.plant.thrusters.pwm, watchdog_s=0.5)
    emu.sample()
    t_ms = round(sim.time_s * 1000)
    frame = TopsideLink(pwm=cfg.thrusters.pwm).encode_command(ThrusterCommand(t_ms, (1500,) * 6))
    (cmd,) = FirmwareLink(output_count=6).receive(frame, 0.0)
    assert cmd.sample_time_ms == command_stamp_ms(t_ms) < 4_294_967
    emu.receive(frame, 0.0)
    assert emu.answered


def test_a_home_altitude_that_home_position_cannot_carry_is_refused() -> None:
    """DO_SET_HOME with alt 3.4e38 m was kept, and HOME_POSITION (int32 mm) then never packed."""
    gs = _ground()
    cmd = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 43.0, 5.0, 3.4e38)
    out = gs.handle(cmd, F.OWNER, 0.0)
    ack = next(s.msg for s in out if s.msg.get_type() == "COMMAND_ACK")
    assert ack.result == mav.MAV_RESULT_DENIED and gs.home.home is None
    assert gs.set_home((43.0, 5.0, 12.5)).name == "ACCEPTED"


def test_set_home_position_is_a_write_for_the_allow_list() -> None:
    """SET_HOME_POSITION was not among the writes: a stranger off the allow-list moved home."""
    from autopilot.gcs.identity import GcsGate

    cfg = F.vehicle_config()
    gs = GroundStation(
        Vehicle(cfg),
        ParamStore(build_param_table(cfg.autopilot, cfg.thrusters), None),
        mission_path=None,
        gate=GcsGate(allowed_sysids=frozenset({255})),
    )
    msg = mav.MAVLink_set_home_position_message(1, 430000000, 50000000, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
    out = gs.handle(msg, F.STRANGER, 0.0)
    assert gs.home.home is None and [s.msg.get_type() for s in out] == ["STATUSTEXT"]
    gs.handle(msg, F.OWNER, 0.0)
    assert gs.home.home is not None and math.isclose(gs.home.home.lat_deg, 43.0)


def test_guided_targets_for_another_component_are_ignored() -> None:
    """SET_POSITION_TARGET_* and a "Go to" MISSION_ITEM (current = 2) addressed to component 255
    (not the autopilot's 1) moved the guided target; only 0 or 1 are for us."""
    gs = _ground()
    v = gs.vehicle
    v.armed, v.mode = True, Mode.GUIDED
    local = mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 255, mav.MAV_FRAME_LOCAL_NED, 0b0000_1111_1111_1000, 0, 0, 0.4, 0, 0, 0, 0, 0, 0, 0, 0
    )
    goto = mav.MAVLink_mission_item_int_message(
        1, 255, 0, mav.MAV_FRAME_LOCAL_NED, mav.MAV_CMD_NAV_WAYPOINT, 2, 1, 0, 0, 0, 0, 0, 0, 0.4, 0
    )
    assert gs.handle(local, F.OWNER, 0.0) == [] and v._queued_guided is None
    assert gs.handle(goto, F.OWNER, 0.0) == [] and v._queued_guided is None
    local.target_component = 1
    gs.handle(local, F.OWNER, 0.0)
    assert v._queued_guided is not None and v._queued_guided.depth_m == 0.4


def test_a_change_speed_of_zero_is_refused_and_a_reposition_at_zero_is_the_default() -> None:
    """DO_CHANGE_SPEED 0 (and DO_REPOSITION speed 0) was taken as a speed of 0 m/s; the next
    GUIDED entry then raised ValueError inside the control step (a move needs a speed above 0)."""
    gs = _ground()
    cmd = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 0.0, -1, 0, 0, 0, 0)
    ack = next(s.msg for s in gs.handle(cmd, F.OWNER, 0.0) if s.msg.get_type() == "COMMAND_ACK")
    assert ack.result == mav.MAV_RESULT_DENIED and gs.vehicle._speed_m_s is None
    loop = F.ClosedLoop(GcsGate(), seed=1)
    for _ in range(30):
        loop.sample()
    v = loop.vehicle
    v.arm()
    v.set_mode(Mode.GUIDED)
    repo = mav.MAVLink_command_int_message(
        1,
        1,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mav.MAV_CMD_DO_REPOSITION,
        0,
        0,
        0.0,
        0,
        0,
        math.nan,
        0,
        0,
        -0.3,
    )
    out = loop.ground.handle(repo, F.OWNER, loop.sim.time_s)
    ack = next(s.msg for s in out if s.msg.get_type() == "COMMAND_ACK")
    assert ack.result == mav.MAV_RESULT_ACCEPTED and v._queued_guided.max_speed_m_s is None
    for _ in range(5):
        loop.sample()  # enters GUIDED with the default speed
    assert v.mode == Mode.GUIDED and v.trajectory is not None
