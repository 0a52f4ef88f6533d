"""Mutation fuzzing of the two links, shared by ``tests/test_fuzz_links.py`` (CI: about 10⁵ frames
per link) and ``bench/fuzz_links.py`` (the long campaign, by hand).

The frames are real: the firmware link's come from a short in-process lockstep flight (the
emulated firmware and ``TopsideLink`` encoding, as ``autopilot.flight`` flies it), the ground
station's from pymavlink's encoders with the messages ground stations send (heartbeats, parameter,
mission and command traffic, signed with the vehicle's key or another, or not at all). Each is
then mutated (random bytes, truncated, bit-flipped, out of order and replayed, re-encoded with
extreme field values or wrong target/source ids, MAVLink 1) and fed through the real decode path
up to the state machines:

- ``gcs``: ``GcsHub`` (pymavlink parser, ``SigningPolicy``) → ``GroundStation`` (identity gate,
  mission/parameter/command/mode protocols) → ``Vehicle``, which flies a real closed loop
  (``FirmwareEmulator`` ↔ ``TopsideLink``) meanwhile;
- ``topside``: ``TopsideLink.receive`` → ``GroundStation.note_firmware`` / ``Vehicle`` (the
  control step, PWM);
- ``firmware``: ``FirmwareLink.receive`` inside ``FirmwareEmulator`` (watchdog, outputs).

Every run asserts: no exception escapes; no state change from a frame the rules refuse (an
unsigned, wrongly signed or replayed frame with signing on, a sysid off the allow-list, a wrong
target, a frame from another system/component on the tether); values kept in state are in range;
thruster outputs are finite and within the PWM range. A failure raises ``FuzzFailure`` naming the
seed, the frame's index and its bytes, so it can be replayed.
"""

from __future__ import annotations

import copy
import math
import os
import random
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mav

from autopilot.config import VehicleConfig, load_vehicle
from autopilot.core import StepResult
from autopilot.flight import Lockstep, LockstepLoop
from autopilot.gcs.endpoint import GcsHub
from autopilot.gcs.home import wire_mission
from autopilot.gcs.identity import GcsGate
from autopilot.gcs.mission import VehicleLimits, item_to_int_msg, validate_mission
from autopilot.gcs.modes import Mode
from autopilot.gcs.params import ParamStore, build_param_table
from autopilot.gcs.signing import SigningPolicy, passphrase_to_key, timestamp_from_unix
from autopilot.groundstation import GroundStation
from autopilot.mission_runner import MissionItem
from autopilot.vehicle import Vehicle
from firmware_bridge.link import (
    FIRMWARE_COMPONENT_ID,
    TOPSIDE_COMPONENT_ID,
    LinkHealth,
    MavlinkFramer,
    TopsideLink,
)
from firmware_bridge.messages import (
    ImuSample,
    PositionSample,
    PressureSample,
    ThrusterCommand,
)
from sitl.firmware import FirmwareEmulator
from sitl.simulator import Simulator

__all__ = [
    "LINKS",
    "FuzzFailure",
    "FuzzStats",
    "fuzz_firmware",
    "fuzz_gcs",
    "fuzz_topside",
]

KEY = passphrase_to_key("fuzz: the vehicle's key")
WRONG_KEY = passphrase_to_key("fuzz: a stranger's key")
NOW_UNIX_S = 1.8e9
"""The vehicle's wall clock at start (fixed: a run is the same every time)."""
SYS = 1
OWNER = (255, 190)
STRANGER = (200, 190)
SAMPLE_PERIOD_S = 0.05


class FuzzFailure(AssertionError):
    """An invariant broke: the message names the seed, the frame index and the bytes."""


@dataclass
class FuzzStats:
    frames: int = 0
    """mutated frames fed to the decoder."""
    decoded: int = 0
    """messages that came out of the decoder (reached the state machines)."""
    changes: int = 0
    """frames after which the guarded state had changed (all of them authorised)."""
    steps: int = 0
    """control steps flown (PWM checked) or plant periods advanced (firmware side)."""
    by_mutation: dict[str, int] = field(default_factory=dict)

    def count(self, mutation: str) -> None:
        self.by_mutation[mutation] = self.by_mutation.get(mutation, 0) + 1


@cache
def vehicle_config() -> VehicleConfig:
    return load_vehicle("leonard")


# --------------------------------------------------------------------------- byte mutations


_INTERESTING = (0x00, 0x01, 0x7F, 0x80, 0xFD, 0xFE, 0xFF)


def flip_bits(rng: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    for _ in range(rng.choice((1, 1, 1, 2, 3, 8))):
        i = rng.randrange(len(b))
        b[i] ^= 1 << rng.randrange(8)
    return bytes(b)


def mutate_bytes(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    """One byte-level mutation of a frame (its CRC or signature then almost always fails);
    the bytes always differ from the frame's, and only a doubled frame still begins with it."""
    kind, out = _mutate_bytes(rng, data)
    if out == data:
        b = bytearray(out)
        b[rng.randrange(len(b))] ^= 0x55
        out = bytes(b)
    return kind, out


def _mutate_bytes(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    r = rng.random()
    if len(data) < 2:
        return "random", rng.randbytes(rng.randrange(2, 64))
    if r < 0.35:
        return "bitflip", flip_bits(rng, data)
    if r < 0.55:
        return "truncated", data[: rng.randrange(len(data))]
    if r < 0.65:
        b = bytearray(data)
        b[rng.randrange(len(b))] = rng.choice(_INTERESTING)
        return "byte", bytes(b)
    if r < 0.75:
        cut = rng.randrange(1, len(data))
        return "spliced", data[:cut] + rng.randbytes(rng.randrange(1, 8)) + data[cut:]
    if r < 0.85:
        return "random", rng.randbytes(rng.randrange(1, 64))
    if r < 0.93:  # a frame start and a plausible header on noise
        return "fake-header", b"\xfd" + rng.randbytes(rng.randrange(9, 60))
    return "doubled", data + data[: rng.randrange(1, len(data))]


# --------------------------------------------------------------------------- field mutations


_INT_RANGE = {
    "int8_t": (-(1 << 7), (1 << 7) - 1),
    "uint8_t": (0, (1 << 8) - 1),
    "int16_t": (-(1 << 15), (1 << 15) - 1),
    "uint16_t": (0, (1 << 16) - 1),
    "int32_t": (-(1 << 31), (1 << 31) - 1),
    "uint32_t": (0, (1 << 32) - 1),
    "int64_t": (-(1 << 63), (1 << 63) - 1),
    "uint64_t": (0, (1 << 64) - 1),
}
_FLOATS = (math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 0.0, -0.0, 1e-45, 1e9, -1e9, 1e4, -1.0)


@cache
def _field_info(cls: type) -> tuple[tuple[str, str, int], ...]:
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    return tuple(
        (name, ftype, lengths[name]) for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True)
    )


def extreme_value(rng: random.Random, ftype: str, length: int, current: Any) -> Any:
    if ftype == "char":
        n = length or 1
        return rng.choice((b"", b"\xff" * n, rng.randbytes(n), b"FS_GCS_ENABLE", b"SYSID_THISMAV", b"A" * n))
    if length:
        lo, hi = _INT_RANGE[ftype] if ftype in _INT_RANGE else (0, 0)
        if ftype in ("float", "double"):
            return [rng.choice(_FLOATS) for _ in range(length)]
        return [rng.choice((lo, hi, 0, rng.randint(lo, hi))) for _ in range(length)]
    if ftype in ("float", "double"):
        return rng.choice(_FLOATS)
    lo, hi = _INT_RANGE[ftype]
    if isinstance(current, int) and rng.random() < 0.3:
        return min(max(current + rng.choice((-1, 1, -1000, 1000)), lo), hi)
    return rng.choice((lo, hi, 0, 1, hi - 1, lo + 1, rng.randint(lo, hi)))


def with_extremes(rng: random.Random, msg: Any, fields: int | None = None) -> Any:
    """A copy of ``msg`` with one to three fields at extreme values (what the wire can carry)."""
    out = copy.copy(msg)
    info = _field_info(type(msg))
    for name, ftype, length in rng.sample(info, min(len(info), fields or rng.choice((1, 1, 2, 3)))):
        setattr(out, name, extreme_value(rng, ftype, length, getattr(msg, name)))
    return out


def with_targets(rng: random.Random, msg: Any) -> Any | None:
    """A copy addressed elsewhere (target system and/or component), or None if it has no target."""
    names = [n for n in ("target_system", "target", "target_component") if n in type(msg).fieldnames]
    if not names:
        return None
    out = copy.copy(msg)
    for name in names:
        if rng.random() < 0.7:
            setattr(out, name, rng.choice((2, 3, 42, 254, 255, rng.randint(2, 255))))
    if all(getattr(out, n) == getattr(msg, n) for n in names):
        setattr(out, names[0], rng.randint(2, 255))
    return out


def _bytesify(msg: Any) -> Any:
    """pymavlink decodes char[] fields to str but packs only bytes."""
    for name, ftype, _ in _field_info(type(msg)):
        if ftype == "char" and isinstance(getattr(msg, name), str):
            setattr(msg, name, getattr(msg, name).encode("latin-1", errors="replace"))
    return msg


def targeted_elsewhere(msg: Any, system_id: int, component_id: int) -> bool:
    """The message names a target that is not this vehicle (system, or its component)."""
    names = type(msg).fieldnames
    for name in ("target_system", "target"):
        if name in names and getattr(msg, name) not in (0, system_id):
            return True
    return "target_component" in names and msg.target_component not in (0, component_id)


class Encoders:
    """pymavlink encoders per (system, component, key): sequence numbers and signing state kept."""

    def __init__(self, now_unix_s: float = NOW_UNIX_S) -> None:
        self._by: dict[tuple[int, int, bytes | None], Any] = {}
        self._ts0 = timestamp_from_unix(now_unix_s) + 1

    def get(self, system_id: int, component_id: int, key: bytes | None = None) -> Any:
        k = (system_id, component_id, key)
        enc = self._by.get(k)
        if enc is None:
            enc = self._by[k] = mav.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
            if key is not None:
                enc.signing.secret_key = key
                enc.signing.sign_outgoing = True
                enc.signing.link_id = 0
                enc.signing.timestamp = self._ts0
        return enc

    def pack(
        self, msg: Any, system_id: int, component_id: int, key: bytes | None = None, v1: bool = False
    ) -> bytes:
        enc = self.get(system_id, component_id, key)
        return bytes(_bytesify(msg).pack(enc, force_mavlink1=v1))


def frame_length(data: bytes) -> int:
    """Length of the MAVLink frame ``data`` starts with (its header's claim)."""
    if len(data) > 2 and data[0] == 0xFD:
        return 12 + data[1] + (13 if data[2] & 1 else 0)
    if len(data) > 1 and data[0] == 0xFE:
        return 8 + data[1]
    return len(data)


def split_frames(data: bytes) -> list[bytes]:
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    return [bytes(m.get_msgbuf()) for m in parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]


def decode_frame(frame: bytes) -> Any:
    parser = mav.MAVLink(None)
    return parser.decode(bytearray(frame))


# --------------------------------------------------------------------------- the captured corpus


@dataclass(frozen=True)
class Corpus:
    firmware_to_topside: tuple[bytes, ...]
    """every frame the emulated firmware sent (heartbeats, status, pressure, IMU), in order."""
    topside_to_firmware: tuple[bytes, ...]
    """every frame TopsideLink sent (heartbeats, SERVO_OUTPUT_RAW), in order."""


@cache
def capture_corpus(seconds: float = 8.0, seed: int = 1) -> Corpus:
    """Fly the paper's reference mission in lockstep for ``seconds`` of plant time
    (``autopilot.flight.LockstepLoop``, what ``fly_scenario`` flies) and keep every frame each
    side sent, the copies a noisy tether carries included."""
    from autopilot.flight import scenario_mission
    from sitl.scenarios import get_scenario

    cfg = vehicle_config()
    sc = get_scenario("paper-reference")
    sim = Simulator(
        cfg.plant, seed=seed, eta0=[0, 0, sc.initial_depth_m, 0, 0, math.radians(sc.initial_yaw_deg)]
    )
    sides: dict[str, list[bytes]] = {"up": [], "down": []}
    LockstepLoop(
        Vehicle(cfg, mission=scenario_mission(sc)),
        sim,
        watchdog_s=5.0,
        tap=lambda side, data: sides[side].extend(split_frames(data)),
    ).run(round(seconds / SAMPLE_PERIOD_S))
    return Corpus(tuple(sides["up"]), tuple(sides["down"]))


def gcs_templates() -> list[Any]:
    """What ground stations send, as pymavlink messages addressed to the vehicle (1, 1)."""
    m = mav
    t, c = SYS, 1
    wp = [
        MissionItem(seq=i, frame=m.MAV_FRAME_LOCAL_NED, command=m.MAV_CMD_NAV_WAYPOINT, param1=1.0, z=z)
        for i, z in enumerate((0.3, 0.2, 0.5))
    ]
    items = [item_to_int_msg(i, t, c) for i in wire_mission(None, wp)]

    def cmd(command: int, *p: float) -> Any:
        q = [*p, *([0.0] * (7 - len(p)))]
        return m.MAVLink_command_long_message(t, c, command, 0, *q)

    return [
        m.MAVLink_heartbeat_message(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
        m.MAVLink_heartbeat_message(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
        m.MAVLink_request_data_stream_message(t, c, 0, 4, 1),
        m.MAVLink_param_request_list_message(t, c),
        m.MAVLink_param_request_read_message(t, c, b"FS_GCS_ENABLE", -1),
        m.MAVLink_param_request_read_message(t, c, b"", 7),
        m.MAVLink_param_set_message(t, c, b"FS_GCS_ENABLE", 0.0, m.MAV_PARAM_TYPE_INT32),
        m.MAVLink_param_set_message(t, c, b"MAX_DEPTH", 0.8, m.MAV_PARAM_TYPE_REAL32),
        m.MAVLink_param_set_message(t, c, b"RAC_Z_GAMMA", 250.0, m.MAV_PARAM_TYPE_REAL32),
        m.MAVLink_param_set_message(t, c, b"MOT_PWM_MIN", 1300, m.MAV_PARAM_TYPE_INT32),
        m.MAVLink_param_set_message(t, c, b"PILOT_GAIN", 0.7, m.MAV_PARAM_TYPE_REAL32),
        m.MAVLink_mission_count_message(t, c, len(items), 0),
        *items,
        m.MAVLink_mission_request_list_message(t, c, 0),
        m.MAVLink_mission_request_int_message(t, c, 1, 0),
        m.MAVLink_mission_ack_message(t, c, 0, 0),
        m.MAVLink_mission_clear_all_message(t, c, 0),
        m.MAVLink_mission_set_current_message(t, c, 1),
        m.MAVLink_mission_item_int_message(
            t, c, 0, m.MAV_FRAME_LOCAL_NED, m.MAV_CMD_NAV_WAYPOINT, 2, 1, 0, 0, 0, 0, 0, 0, 0.4, 0
        ),
        cmd(m.MAV_CMD_COMPONENT_ARM_DISARM, 1),
        cmd(m.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196),
        cmd(m.MAV_CMD_COMPONENT_ARM_DISARM, 0),
        cmd(m.MAV_CMD_DO_SET_MODE, 1, float(Mode.DEPTH_HOLD)),
        cmd(m.MAV_CMD_DO_SET_MODE, 1, float(Mode.GUIDED)),
        cmd(m.MAV_CMD_MISSION_START, 0, 0),
        cmd(m.MAV_CMD_DO_MOTOR_TEST, 1, 1, 1600, 1, 1),
        cmd(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_ATTITUDE, 100000),
        cmd(m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
        cmd(m.MAV_CMD_CONDITION_YAW, 90, 10, 1, 0),
        cmd(m.MAV_CMD_DO_CHANGE_SPEED, 1, 0.2, -1),
        cmd(m.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 1),
        cmd(m.MAV_CMD_DO_SET_HOME, 1),
        m.MAVLink_command_int_message(
            t, c, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, m.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, 0, 0, 0, -0.4
        ),
        m.MAVLink_command_int_message(
            t, c, m.MAV_FRAME_GLOBAL, m.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 0, 430000000, 50000000, 0.0
        ),
        m.MAVLink_set_mode_message(t, 1, int(Mode.MANUAL)),
        m.MAVLink_set_mode_message(t, 1, int(Mode.STABILIZE)),
        m.MAVLink_manual_control_message(t, 0, 0, 700, 0, 0),
        m.MAVLink_manual_control_message(t, 100, -100, 500, 300, 1),
        m.MAVLink_rc_channels_override_message(t, c, 1500, 1500, 1300, 1600, 1700, 0xFFFF, 0, 0),
        m.MAVLink_set_attitude_target_message(
            0, t, c, m.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, [0.92, 0.0, 0.0, 0.38], 0, 0, 0, 0
        ),
        cmd(m.MAV_CMD_NAV_LOITER_UNLIM),
        cmd(m.MAV_CMD_DO_FLIGHTTERMINATION, 1),
        cmd(m.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1),
        m.MAVLink_set_position_target_local_ned_message(
            0, t, c, m.MAV_FRAME_LOCAL_NED, 0b0000_1111_1111_1000, 0, 0, 0.4, 0, 0, 0, 0, 0, 0, 0.5, 0
        ),
        m.MAVLink_set_position_target_global_int_message(
            0,
            t,
            c,
            m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            0b0000_1111_1111_1011,
            0,
            0,
            -0.3,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        ),
        m.MAVLink_set_home_position_message(t, 430000000, 50000000, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0),
        m.MAVLink_timesync_message(0, 12345),
        m.MAVLink_system_time_message(1_700_000_000_000_000, 0),
        m.MAVLink_file_transfer_protocol_message(0, t, c, bytes(251)),
        m.MAVLink_setup_signing_message(t, c, list(WRONG_KEY), 1),
    ]


# --------------------------------------------------------------------------- checks shared


def _fail(link: str, seed: int, index: int, frame: bytes, what: str) -> FuzzFailure:
    return FuzzFailure(f"{link} fuzz, seed {seed}, frame {index} ({frame.hex()}): {what}")


def check_pwm(pwm: tuple[int, ...] | Any, lo: float, hi: float) -> str | None:
    for v in pwm:
        if not (isinstance(v, int | float) and math.isfinite(v) and lo <= v <= hi):
            return f"PWM {tuple(pwm)} outside [{lo}, {hi}] or not finite"
    return None


def check_params(store: ParamStore) -> str | None:
    for name in store.names():
        problem = store.spec(name).check(store.get(name))
        if problem is not None:
            return f"parameter {name} = {store.get(name)!r} kept: {problem}"
    return None


def check_ground(gs: GroundStation, rated: VehicleLimits) -> str | None:
    """Everything the ground station keeps is something the rules allow (the parameters are
    checked by ``check_params``, when they change)."""
    v = gs.vehicle
    if not isinstance(v.mode, Mode):
        return f"mode {v.mode!r}"
    if v.mission:
        result, seq, why = validate_mission(v.mission, rated)
        if result != mav.MAV_MISSION_ACCEPTED:
            return f"mission kept that the rules refuse: item {seq}: {why}"
    home = gs.home.home
    if home is not None and not home.valid():
        return f"home kept out of range: {home}"
    traj = v.trajectory
    if traj is not None:
        ref = traj.sample(v.last.time_s if v.last is not None else 0.0)
        if not all(math.isfinite(float(x)) for x in ref.eta_d):
            return f"reference not finite: {ref.eta_d}"
        z = float(ref.eta_d[2])
        if not -1e-6 <= z <= rated.max_depth_m + 1e-6:
            return f"depth reference {z} outside 0..{rated.max_depth_m}"
    return None


def fingerprint(gs: GroundStation) -> tuple[Any, ...]:
    """The state a write changes: arming, mode, mission, parameters, home, the GCS failsafe's
    clock, pilot input (RC overrides included), guided and DEPTH_HOLD targets, motor tests and a
    restart request."""
    v = gs.vehicle
    traj = v.trajectory
    return (
        v.armed,
        v.mode,
        v.mission,
        tuple(gs.store.values().items()),
        gs.home.home,
        gs.gcs_last_s,
        v._pilot,
        v._motor_test,
        v._queued_guided,
        v._speed_m_s,
        v._start_seq,
        None if traj is None else tuple((a.target, a.t_end) for a in traj._axes),
        v.core.estimator.surface_pressure_pa if not v.armed else None,
        gs.limits,
        tuple(sorted(gs.rc_override.pwm_us.items())),
        v._hold_depth_target_m,
        v._attitude_target,
        gs.restart_requested,
    )


# --------------------------------------------------------------------------- the GCS link


class ClosedLoop:
    """The vehicle and ground station flying against the emulated firmware, in one process,
    one sample period per :meth:`sample` (``autopilot.flight.LockstepLoop``; nothing arms it but
    its ground station), the PWM of every step checked."""

    def __init__(self, gate: GcsGate, seed: int) -> None:
        cfg = vehicle_config()
        self.cfg = cfg
        self.sim = Simulator(cfg.plant, seed=seed, eta0=[0, 0, 0.1, 0, 0, 0])
        self.vehicle = Vehicle(cfg)
        self.rated = VehicleLimits(cfg.autopilot.max_depth_m, cfg.autopilot.position_source)
        self.steps = 0
        self._sends: list[Any] = []
        self._loop = LockstepLoop(
            self.vehicle,
            self.sim,
            watchdog_s=5.0,
            start=None,
            ground=lambda _flight, sends, _now: self._sends.extend(sends),
            gate=gate,
            on_step=[self._check],
        )
        ground = self._loop.flight.ground
        assert ground is not None
        ground.restart_supported = True  # as `autopilot run`: a restart request is a state change
        self.ground: GroundStation = ground

    def _check(self, _flight: Lockstep, result: StepResult, now: float) -> None:
        self.steps += 1
        core = self.vehicle.core
        problem = check_pwm(result.pwm_us, core.pwm_min_us, core.pwm_max_us)
        if problem is not None:
            raise FuzzFailure(f"control step at t={now:.2f} s: {problem}")

    def sample(self) -> list[Any]:
        """One firmware sample through the topside, the control step and the command back;
        the ground station's polls and mission events; returns what it sends."""
        self._loop.period()
        out, self._sends = self._sends, []
        return out


@dataclass
class _Sent:
    frame: bytes
    owner_ts: int | None = None
    """the signing timestamp of an intact frame signed with the vehicle's key by its owner."""


def _signing_ts(frame: bytes) -> int:
    return int.from_bytes(frame[-12:-6], "little")


def fuzz_gcs(
    frames: int, seed: int, *, signing: bool = True, progress: Callable[[int], None] | None = None
) -> FuzzStats:
    """``frames`` mutated ground-station frames into a flying vehicle, through the hub.

    ``signing``: the vehicle has a key and the allow-list [255]; a message may change state only
    if its frame was signed by the owner with that key, newer than every owner frame delivered
    before (so replays and late, out-of-order frames are refused), and addressed to the vehicle.
    Without signing the allow-list alone decides: only sysid 255, addressed to the vehicle.
    """
    rng = random.Random(seed)
    gate = GcsGate(allowed_sysids=frozenset({OWNER[0]}), signing=signing, system_id=SYS, component_id=1)
    loop = ClosedLoop(gate, seed)
    gs = loop.ground
    policy = SigningPolicy(KEY if signing else None, now_unix_s=NOW_UNIX_S)
    hub = GcsHub(
        ["udpin:127.0.0.1:0"],
        system_id=SYS,
        component_id=1,
        signing=policy,
        trusted_sysids=frozenset({OWNER[0]}),
    )
    gs.signing_drops = hub.signing_drops
    link = hub.links[0]
    addrs = [("10.0.0.1", 14550), ("10.0.0.2", 14550), ("10.0.0.3", 40000 + rng.randrange(1000))]
    enc = Encoders()
    templates = gcs_templates()
    mission_templates = [t for t in templates if t.get_type().startswith("MISSION_")]
    stats = FuzzStats()
    sent: list[_Sent] = []
    held: list[_Sent] = []  # frames delayed, delivered out of order
    newest_owner_ts = 0
    now = 0.0

    def make() -> tuple[str, _Sent]:
        """One frame: a template, maybe with extreme fields or another target, from someone."""
        if rng.random() < 0.08 and sent:
            return "replayed", rng.choice(sent[-200:])
        msg = rng.choice(mission_templates if rng.random() < 0.2 else templates)
        label = "template"
        q = rng.random()
        if q < 0.45:
            msg, label = with_extremes(rng, msg), "extreme"
        elif q < 0.6:
            moved = with_targets(rng, msg)
            if moved is not None:
                msg, label = moved, "wrong-target"
        who = rng.random()
        setup = msg.get_type() == "SETUP_SIGNING"
        key: bytes | None
        if who < 0.55:
            src, key, v1, who_label = OWNER, KEY, False, "owner"
        elif who < 0.7:
            src, key, v1, who_label = OWNER, WRONG_KEY, False, "owner-id-wrong-key"
        elif who < 0.8:
            src, key, v1, who_label = OWNER, None, True, "mavlink1"
        elif who < 0.9:
            src, key, v1, who_label = STRANGER, rng.choice((None, WRONG_KEY, KEY)), False, "stranger"
        else:
            src, key, v1, who_label = OWNER, None, False, "owner-id-unsigned"
        if v1 and msg.get_msgId() > 255:
            v1, who_label = False, "owner-id-unsigned"  # MAVLink 1 carries ids up to 255 only
        if key == KEY and (setup or not signing):
            key = None  # never rotate the key under the fuzzer; no key without signing
        frame = enc.pack(msg, src[0], src[1], key, v1)
        owner_signed = signing and key == KEY and src == OWNER and not v1
        item = _Sent(frame, _signing_ts(frame) if owner_signed else None)
        if rng.random() < 0.3:
            kind, mutated = mutate_bytes(rng, frame)
            # a doubled frame still starts with the intact one
            return f"{who_label}/{kind}", _Sent(mutated, item.owner_ts if kind == "doubled" else None)
        return f"{who_label}/{label}", item

    for index in range(frames):
        if held and rng.random() < 0.3:
            item, label = held.pop(rng.randrange(len(held))), "out-of-order"
        else:
            label, item = make()
            if rng.random() < 0.05 and len(item.frame) > 1:  # hold it back; send a piece of it now
                held.append(item)
                if len(held) > 8:
                    held.pop(0)
                cut = rng.randrange(1, min(len(item.frame), frame_length(item.frame)))
                item, label = _Sent(item.frame[:cut]), label + "/cut"
        # with signing, the frame is authorised only if it is an intact owner frame newer than
        # every owner frame delivered so far (the hub keeps one stream per link id and sender)
        frame_ok = not signing
        if item.owner_ts is not None:
            frame_ok = item.owner_ts > newest_owner_ts
            newest_owner_ts = max(newest_owner_ts, item.owner_ts)
        stats.frames += 1
        stats.count(label.split("/")[-1])
        now += SAMPLE_PERIOD_S / 10
        if now >= loop.sim.time_s + SAMPLE_PERIOD_S:
            hub.send(loop.sample())
        try:
            link.datagram(item.frame, rng.choice(addrs))
            while (got := hub.recv_nowait()) is not None:
                msg, peer = got
                stats.decoded += 1
                authorised = frame_ok and peer[0] == OWNER[0] and not targeted_elsewhere(msg, SYS, 1)
                before = fingerprint(gs)
                hub.send(gs.handle(msg, peer, now))
                after = fingerprint(gs)
                if after != before:
                    stats.changes += 1
                    if after[3] != before[3] and (problem := check_params(gs.store)) is not None:
                        raise _fail("gcs", seed, index, item.frame, f"{label}: {problem}")
                    if not authorised:
                        diff = [i for i, (a, b) in enumerate(zip(before, after, strict=True)) if a != b]
                        raise _fail(
                            "gcs",
                            seed,
                            index,
                            item.frame,
                            f"{label}: refused {msg.get_type()} from {peer} changed state fields {diff}",
                        )
        except FuzzFailure:
            raise
        except Exception as exc:
            raise _fail("gcs", seed, index, item.frame, f"{label}: {type(exc).__name__}: {exc}") from exc
        problem = check_ground(gs, loop.rated)
        if problem is None and hub.pack_errors:
            problem = f"{hub.pack_errors} messages the vehicle could not pack"
        if problem is None and policy.key not in (None, KEY):
            problem = "the signing key changed"
        if problem is not None:
            raise _fail("gcs", seed, index, item.frame, f"{label}: {problem}")
        sent.append(item)
        if len(sent) > 400:
            del sent[:200]
        if progress is not None and index % 1000 == 999:
            progress(1000)
    stats.steps = loop.steps
    return stats


# --------------------------------------------------------------------------- the firmware link


def _tether_variant(
    rng: random.Random, frame: bytes, enc: Encoders, src: tuple[int, int], right_src: tuple[int, int]
) -> tuple[str, bytes, bool]:
    """(label, bytes, from the right source intact) for one captured tether frame."""
    r = rng.random()
    if r < 0.35:
        return "clean", frame, True
    if r < 0.65:
        msg = with_extremes(rng, decode_frame(frame))
        return "extreme", enc.pack(msg, *src), True
    if r < 0.72:
        wrong = rng.choice(((src[0] + 1) % 256, src[0]))
        comp = rng.choice((src[1], (src[1] + 1) % 256, 0)) if wrong != src[0] else (src[1] + 1) % 256
        return "wrong-source", enc.pack(decode_frame(frame), wrong, comp), False
    if r < 0.76:
        return "mavlink1", enc.pack(decode_frame(frame), *src, v1=True), False
    if r < 0.8:
        return "signed", enc.pack(decode_frame(frame), *src, key=KEY), True
    kind, data = mutate_bytes(rng, frame)
    return kind, data, kind == "doubled"  # a doubled frame still starts with the intact one


def _tether_stream(
    rng: random.Random,
    captured: Sequence[bytes],
    enc: Encoders,
    src: tuple[int, int],
    frames: int,
    stats: FuzzStats,
) -> Iterator[tuple[int, str, bytes, bool]]:
    """(index, label, bytes, intact) for ``frames`` tether frames: the captured ones in turn,
    each as a :func:`_tether_variant`, and now and then an intact one again, out of order."""
    pos = 0
    window: list[bytes] = []
    for index in range(frames):
        if window and rng.random() < 0.1:
            label, data, intact = "out-of-order", window.pop(rng.randrange(len(window))), True
        else:
            frame = captured[pos]
            pos = (pos + 1) % len(captured)
            label, data, intact = _tether_variant(rng, frame, enc, src, src)
            if intact and rng.random() < 0.1:
                window.append(data)
                if len(window) > 16:
                    window.pop(0)
        stats.frames += 1
        stats.count(label)
        yield index, label, data, intact


def fuzz_topside(frames: int, seed: int, *, progress: Callable[[int], None] | None = None) -> FuzzStats:
    """``frames`` mutated firmware frames into TopsideLink and an armed vehicle in DEPTH_HOLD."""
    rng = random.Random(seed)
    corpus = capture_corpus()
    cfg = vehicle_config()
    top = TopsideLink(system_id=SYS, pwm=cfg.thrusters.pwm)
    vehicle = Vehicle(cfg)
    store = ParamStore(build_param_table(cfg.autopilot, cfg.thrusters), None)
    gs = GroundStation(vehicle, store, mission_path=None)
    gs.firmware_health = top.health
    enc = Encoders()
    src = (SYS, FIRMWARE_COMPONENT_ID)
    stats = FuzzStats()
    up = corpus.firmware_to_topside
    shadow = MavlinkFramer(LinkHealth())  # the same framing, to know which frames a chunk completes
    lo, hi = cfg.thrusters.pwm.min_us, cfg.thrusters.pwm.max_us
    for index, label, data, _intact in _tether_stream(rng, up, enc, src, frames, stats):
        now = index * 0.02
        sensors = (
            vehicle.sensors.pressure,
            vehicle.sensors.last_pressure,
            vehicle.sensors.position,
            vehicle.sensors.status,
        )
        ours = sum(1 for m in shadow.feed(data) if (m.get_srcSystem(), m.get_srcComponent()) == src)
        try:
            msgs = top.receive(data, now)
            for msg in msgs:
                stats.decoded += 1
                if isinstance(msg, PressureSample) and not (
                    math.isfinite(msg.pressure_pa) and msg.pressure_pa >= 0
                ):
                    raise _fail("topside", seed, index, data, f"pressure {msg.pressure_pa} decoded")
                if isinstance(msg, PositionSample) and not all(math.isfinite(x) for x in msg.position_m):
                    raise _fail("topside", seed, index, data, f"position {msg.position_m} decoded")
                if isinstance(msg, ImuSample) and not all(
                    math.isfinite(x) for x in (*msg.accel_m_s2, *msg.gyro_rad_s, *msg.mag_gauss)
                ):
                    raise _fail("topside", seed, index, data, f"IMU {msg} decoded")
                gs.note_firmware(msg, now)
                result = vehicle.on_firmware_message(msg)
                if result is None:
                    continue
                stats.steps += 1
                problem = check_pwm(result.pwm_us, lo, hi)
                if problem is not None:
                    raise _fail("topside", seed, index, data, f"{label}: {problem}")
                top.encode_command(ThrusterCommand(max(0, round(result.time_s * 1000.0)), result.pwm_us))
                gs.after_step(result)
                if not vehicle.armed and vehicle.core.estimator.calibrated:
                    vehicle.arm()
                    vehicle.set_mode(Mode.DEPTH_HOLD)
            if index % 50 == 0:
                gs.poll(now)
                if not vehicle.armed and vehicle.core.estimator.calibrated:
                    vehicle.arm()
                    vehicle.set_mode(Mode.DEPTH_HOLD)
        except FuzzFailure:
            raise
        except Exception as exc:
            raise _fail("topside", seed, index, data, f"{label}: {type(exc).__name__}: {exc}") from exc
        if len(msgs) > ours:
            raise _fail(
                "topside", seed, index, data, f"{label}: decoded {msgs} from {ours} frames of the firmware"
            )
        if not ours and sensors != (
            vehicle.sensors.pressure,
            vehicle.sensors.last_pressure,
            vehicle.sensors.position,
            vehicle.sensors.status,
        ):
            raise _fail("topside", seed, index, data, "a frame from another component changed the sensors")
        if top.sanitised_outputs:
            raise _fail("topside", seed, index, data, f"{top.sanitised_outputs} PWM values out of range")
        if progress is not None and index % 1000 == 999:
            progress(1000)
    return stats


def fuzz_firmware(frames: int, seed: int, *, progress: Callable[[int], None] | None = None) -> FuzzStats:
    """``frames`` mutated topside frames into the emulated firmware (watchdog, clamping, plant)."""
    rng = random.Random(seed)
    corpus = capture_corpus()
    cfg = vehicle_config()
    sim = Simulator(cfg.plant, seed=seed, eta0=[0, 0, 0.2, 0, 0, 0])
    pwm = cfg.plant.thrusters.pwm
    emu = FirmwareEmulator(sim, rate_hz=cfg.plant.sensors.rate_hz, pwm=pwm, watchdog_s=0.5)
    enc = Encoders()
    src = (SYS, TOPSIDE_COMPONENT_ID)
    down = corpus.topside_to_firmware
    shadow = MavlinkFramer(LinkHealth())
    stats = FuzzStats()
    now = 0.0
    for index, label, data, _intact in _tether_stream(rng, down, enc, src, frames, stats):
        now += 0.01
        before = (emu._cmd, emu._cmd_s, emu._hb_armed, emu._hb_s)
        decoded_before = emu.link.health.frames
        ours = [m for m in shadow.feed(data) if (m.get_srcSystem(), m.get_srcComponent()) == src]
        usable = any(m.get_type() == "HEARTBEAT" or getattr(m, "port", 1) == 0 for m in ours)
        try:
            emu.receive(data, now)
            if index % 5 == 4:
                emu.sample()
                outputs = emu.update_outputs(now, lockstep=rng.random() < 0.5)
                problem = check_pwm(outputs.tolist(), pwm.min_us, pwm.max_us)
                if problem is not None:
                    raise _fail("firmware", seed, index, data, f"{label}: {problem}")
                if not emu.topside_armed(now) and any(o != pwm.neutral_us for o in outputs):
                    raise _fail("firmware", seed, index, data, f"outputs {outputs} while not armed")
                if index % 25 == 24:
                    emu.step()
                    stats.steps += 1
        except FuzzFailure:
            raise
        except Exception as exc:
            raise _fail("firmware", seed, index, data, f"{label}: {type(exc).__name__}: {exc}") from exc
        stats.decoded += emu.link.health.frames - decoded_before
        if not usable and (emu._cmd, emu._cmd_s, emu._hb_armed, emu._hb_s) != before:
            raise _fail("firmware", seed, index, data, f"{label}: a refused frame changed the command state")
        cmd = emu._cmd
        if cmd is not None and cmd is not before[0] and len(cmd.pwm_us) != emu.link.output_count:
            raise _fail("firmware", seed, index, data, f"command of {len(cmd.pwm_us)} outputs")
        if progress is not None and index % 1000 == 999:
            progress(1000)
    return stats


LINKS: dict[str, Callable[..., FuzzStats]] = {
    "gcs": fuzz_gcs,
    "topside": fuzz_topside,
    "firmware": fuzz_firmware,
}


def chunks(total: int, size: int) -> Iterator[int]:
    while total > 0:
        yield min(size, total)
        total -= size
