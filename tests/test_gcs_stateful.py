"""Hypothesis stateful tests of the ground-station machines: missions, parameters, commands and
modes (with arming), each driven through the real ``GroundStation`` of a real ``Vehicle`` that
flies against the emulated firmware between messages (``tests/fuzzing.ClosedLoop``).

Signing is on and the allow-list is [255]: a message is authorised only when it is signed
(``_signed``, what the hub sets on a verified frame), from sysid 255 and addressed to the vehicle.
Invariants after every step: no exception; an unauthorised message changes nothing; everything
kept is in range (parameters, mission, home, the reference); every answer packs as MAVLink 2;
thruster outputs are finite and in range (checked at each control step). Derandomized: CI runs
the same examples every time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule
from pymavlink.dialects.v20 import common as mav

from autopilot.gcs.arming import arm_decision
from autopilot.gcs.base import Peer
from autopilot.gcs.identity import GcsGate
from autopilot.gcs.modes import Mode, request_mode
from tests import fuzzing as F

SETTINGS = settings(
    max_examples=20,
    stateful_step_count=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)

peers = st.sampled_from([F.OWNER, F.STRANGER])
targets = st.sampled_from([(1, 1), (1, 1), (0, 0), (2, 1), (1, 5)])
floats = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -1.0, 1e9, -1e9, 3.4e38, 0.5]),
    st.floats(-1e4, 1e4, allow_nan=False, width=32),
)


class GroundMachine(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.loop = F.ClosedLoop(GcsGate(allowed_sysids=frozenset({255}), signing=True), seed=1)
        self.gs = self.loop.ground
        self.codec = mav.MAVLink(None, srcSystem=1, srcComponent=1)
        self.now = 0.0

    @initialize()
    def link_up(self) -> None:
        self.fly(30)  # the firmware link alive and the depth calibrated: the vehicle can arm

    def deliver(self, msg: Any, peer: Peer, signed: bool) -> tuple[bool, list[Any]]:
        """Hand ``msg`` to the ground station; whether it was authorised, and the answers."""
        msg._signed = signed
        authorised = signed and peer[0] == 255 and not F.targeted_elsewhere(msg, 1, 1)
        before = F.fingerprint(self.gs)
        out = self.gs.handle(msg, peer, self.now)
        for s in out:
            assert self.codec.parse_buffer(s.msg.pack(self.codec)), s.msg
        if not authorised:
            assert F.fingerprint(self.gs) == before, f"unauthorised {msg.get_type()} changed the state"
        return authorised, out

    @rule(n=st.integers(1, 20))
    def fly(self, n: int) -> None:
        for _ in range(n):
            self.loop.sample()  # PWM checked at each step
        self.now = self.loop.sim.time_s

    @invariant()
    def kept_in_range(self) -> None:
        assert F.check_ground(self.gs, self.loop.rated) is None
        assert F.check_params(self.gs.store) is None


class MissionMachine(GroundMachine):
    @rule(n=st.integers(0, 5), peer=peers, signed=st.booleans(), to=targets)
    def count(self, n: int, peer: Peer, signed: bool, to: tuple[int, int]) -> None:
        self._changes_only_by_ack(mav.MAVLink_mission_count_message(*to, n, 0), peer, signed)

    @rule(
        seq=st.integers(0, 5),
        depth=floats,
        command=st.sampled_from([mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_CONDITION_YAW, 65535]),
        peer=peers,
        signed=st.booleans(),
        to=targets,
    )
    def item(
        self, seq: int, depth: float, command: int, peer: Peer, signed: bool, to: tuple[int, int]
    ) -> None:
        msg = mav.MAVLink_mission_item_int_message(
            *to, seq, mav.MAV_FRAME_LOCAL_NED, command, 0, 1, 1.0, 0, 0, math.nan, 0, 0, depth, 0
        )
        self._changes_only_by_ack(msg, peer, signed)

    @rule(peer=peers, signed=st.booleans(), to=targets)
    def clear(self, peer: Peer, signed: bool, to: tuple[int, int]) -> None:
        self._changes_only_by_ack(mav.MAVLink_mission_clear_all_message(*to, 0), peer, signed)

    @rule(peer=peers, signed=st.booleans())
    def cancel(self, peer: Peer, signed: bool) -> None:
        self._changes_only_by_ack(mav.MAVLink_mission_ack_message(1, 1, 0, 0), peer, signed)

    @rule(seq=st.integers(-1, 8), peer=peers, signed=st.booleans())
    def set_current(self, seq: int, peer: Peer, signed: bool) -> None:
        self.deliver(mav.MAVLink_mission_set_current_message(1, 1, max(seq, 0)), peer, signed)

    @rule(peer=peers)
    def download(self, peer: Peer) -> None:
        _, out = self.deliver(mav.MAVLink_mission_request_list_message(1, 1, 0), peer, False)
        counts = [s.msg.count for s in out if s.msg.get_type() == "MISSION_COUNT"]
        if not counts:
            return  # rate-limited (MISSION_REQUEST_LIST: a burst of 20)
        count = counts[0]
        assert count == (len(self.gs.vehicle.mission) + 1 if self.gs.vehicle.mission else 1)
        for seq in range(count):
            _, out = self.deliver(mav.MAVLink_mission_request_int_message(1, 1, seq, 0), peer, False)
            assert [s.msg.seq for s in out if s.msg.get_type() == "MISSION_ITEM_INT"] == [seq]

    @rule(dt=st.floats(0.1, 5.0))
    def wait(self, dt: float) -> None:
        self.now += dt
        self.gs.poll(self.now)

    def _changes_only_by_ack(self, msg: Any, peer: Peer, signed: bool) -> None:
        before = self.gs.vehicle.mission
        authorised, out = self.deliver(msg, peer, signed)
        if self.gs.vehicle.mission != before:
            acks = [s for s in out if s.msg.get_type() == "MISSION_ACK"]
            assert (
                authorised and acks and acks[-1].msg.type == mav.MAV_MISSION_ACCEPTED and acks[-1].to == peer
            )


class ParamMachine(GroundMachine):
    names = st.sampled_from(
        [
            "FS_GCS_ENABLE",
            "MAX_DEPTH",
            "RAC_Z_GAMMA",
            "MOT_PWM_MIN",
            "MOT_PWM_MAX",
            "PILOT_GAIN",
            "SYSID_THISMAV",
            "CTRL_TYPE",
            "NO_SUCH_PARAM",
        ]
    )

    @rule(name=names, value=floats, peer=peers, signed=st.booleans(), to=targets)
    def param_set(self, name: str, value: float, peer: Peer, signed: bool, to: tuple[int, int]) -> None:
        value = float(np.float32(value))  # what PARAM_SET carries
        store = self.gs.store
        valid = name in store and store.check(name, value) is None
        old = store.get(name) if name in store else None
        msg = mav.MAVLink_param_set_message(*to, name.encode(), value, mav.MAV_PARAM_TYPE_REAL32)
        authorised, out = self.deliver(msg, peer, signed)
        if name not in store:
            return
        if authorised and valid:
            assert store.get(name) == store.spec(name).normalise(value)
            answers = [s.msg for s in out if s.msg.get_type() == "PARAM_VALUE"]
            assert answers and answers[-1].param_id == name
        else:
            assert store.get(name) == old

    @rule(name=names, peer=peers)
    def param_read(self, name: str, peer: Peer) -> None:
        self.deliver(mav.MAVLink_param_request_read_message(1, 1, name.encode(), -1), peer, False)

    @rule(peer=peers, dt=st.floats(0.0, 0.2))
    def param_list(self, peer: Peer, dt: float) -> None:
        self.deliver(mav.MAVLink_param_request_list_message(1, 1), peer, False)
        self.now += dt
        self.gs.poll(self.now)


class CommandModeMachine(GroundMachine):
    def _command(self, command: int, *p: float, to: tuple[int, int] = (1, 1)) -> Any:
        q = [*p, *([0.0] * (7 - len(p)))]
        return mav.MAVLink_command_long_message(*to, command, 0, *q)

    @rule(force=st.booleans(), peer=peers, signed=st.booleans(), to=targets)
    def arm(self, force: bool, peer: Peer, signed: bool, to: tuple[int, int]) -> None:
        v = self.gs.vehicle
        was = v.armed
        allowed = arm_decision(self.gs.prearm_inputs(), force=force).accepted
        msg = self._command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196 if force else 0, to=to)
        authorised, _ = self.deliver(msg, peer, signed)
        if v.armed and not was:
            assert authorised and allowed, "armed although the pre-arm checks refuse it"

    @rule(peer=peers, signed=st.booleans(), to=targets)
    def disarm(self, peer: Peer, signed: bool, to: tuple[int, int]) -> None:
        authorised, _ = self.deliver(self._command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, to=to), peer, signed)
        if authorised:
            assert not self.gs.vehicle.armed  # an authorised disarm always works

    @rule(
        number=st.sampled_from([*map(int, Mode), 1, 7, 99, 255]),
        use_command=st.booleans(),
        peer=peers,
        signed=st.booleans(),
        to=targets,
    )
    def set_mode(self, number: int, use_command: bool, peer: Peer, signed: bool, to: tuple[int, int]) -> None:
        v = self.gs.vehicle
        before = v.mode
        facts = self.gs.facts()
        if use_command:
            msg = self._command(mav.MAV_CMD_DO_SET_MODE, 1, float(number), to=to)
        else:
            msg = mav.MAVLink_set_mode_message(to[0], 1, number)
        authorised, _ = self.deliver(msg, peer, signed)
        if v.mode != before:
            assert authorised and number in {int(m) for m in Mode}
            assert request_mode(before, Mode(number), facts).accepted

    @rule(peer=peers, signed=st.booleans())
    def mission_start(self, peer: Peer, signed: bool) -> None:
        self.deliver(self._command(mav.MAV_CMD_MISSION_START, 0, 0), peer, signed)

    @rule(
        x=st.sampled_from([-32768, -1000, 0, 500, 1000, 32767]),
        z=st.sampled_from([-32768, 0, 500, 1000, 32767]),
        r=st.sampled_from([-32768, 0, 1000, 32767]),
        buttons=st.sampled_from([0, 1, 2, 1 << 15, 0xFFFF]),
        peer=peers,
        signed=st.booleans(),
    )
    def sticks(self, x: int, z: int, r: int, buttons: int, peer: Peer, signed: bool) -> None:
        self.deliver(mav.MAVLink_manual_control_message(1, x, x, z, r, buttons), peer, signed)

    @rule(pwm=st.sampled_from([0.0, 1100.0, 1900.0, 5000.0, math.nan]), peer=peers, signed=st.booleans())
    def motor_test(self, pwm: float, peer: Peer, signed: bool) -> None:
        self.deliver(self._command(mav.MAV_CMD_DO_MOTOR_TEST, 1, 1, pwm, 1, 1), peer, signed)

    @rule(dt=st.floats(0.5, 4.0))
    def silence(self, dt: float) -> None:
        """Time passes with no firmware samples: link and sensor failsafes may act."""
        v = self.gs.vehicle
        before = v.mode
        self.now += dt
        self.gs.poll(self.now)
        assert v.mode in (before, Mode.DEPTH_HOLD, Mode.SURFACE)


TestMissionMachine = MissionMachine.TestCase
TestMissionMachine.settings = SETTINGS
TestParamMachine = ParamMachine.TestCase
TestParamMachine.settings = SETTINGS
TestCommandModeMachine = CommandModeMachine.TestCase
TestCommandModeMachine.settings = SETTINGS
