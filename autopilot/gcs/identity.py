"""Who may change the vehicle: the ground-station identity rules and per-peer rate limits, sans-IO.

Fed each accepted ground-station message with its sender, whether its signature verified
(``authenticated``, from ``autopilot.gcs.signing`` via the hub) and ``now_s``; answers whether
the message goes on to the protocols, and what to say when it does not. It keeps only counters
and token buckets; ``autopilot.groundstation`` applies the decision.

The rules (docs/security.md):

- **Writes** (:data:`WRITES`: commands, SET_MODE, PARAM_SET, mission uploads/clear/set-current,
  MANUAL_CONTROL, RC_CHANNELS_OVERRIDE, SET_POSITION_TARGET_*, SET_ATTITUDE_TARGET,
  SET_HOME_POSITION) are taken only from a system id on the allow-list
  (``autopilot.gcs.allowed_sysids``; no list: any), and, with signing on, only when
  authenticated (the hub already drops unsigned writes; this is the second lock).
- **The GCS failsafe's heartbeat**: a MAV_TYPE_GCS HEARTBEAT holds off FS_GCS only from an
  allowed system id and, with signing on, only when authenticated.
- **Reads** (parameter and mission lists, data streams) are open to everyone the hub let in,
  within the per-peer rate limits: PARAM_REQUEST_LIST and MISSION_REQUEST_LIST (each a burst of
  answers) and PARAM_SET bursts (each one a disk write). Beyond the limit a request is dropped
  and counted, and the peer is told by STATUSTEXT at most every :data:`NOTICE_PERIOD_S`.

A refused write is answered the way its protocol answers a refusal: COMMAND_ACK DENIED,
MISSION_ACK MAV_MISSION_DENIED, a STATUSTEXT for PARAM_SET; streamed setpoints (MANUAL_CONTROL,
RC_CHANNELS_OVERRIDE, SET_POSITION_TARGET_*, SET_ATTITUDE_TARGET) get a STATUSTEXT at most every
:data:`NOTICE_PERIOD_S`.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav

from autopilot.gcs.base import MAVLinkMessage, Peer, Send, statustext

__all__ = ["WRITES", "GcsGate", "RateLimit"]

NOTICE_PERIOD_S = 5.0

WRITES: frozenset[str] = frozenset(
    {
        "COMMAND_LONG",
        "COMMAND_INT",
        "SET_MODE",
        "PARAM_SET",
        "PARAM_EXT_SET",
        "MISSION_COUNT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT",
        "MISSION_WRITE_PARTIAL_LIST",
        "MANUAL_CONTROL",
        "RC_CHANNELS_OVERRIDE",
        "SET_POSITION_TARGET_LOCAL_NED",
        "SET_POSITION_TARGET_GLOBAL_INT",
        "SET_ATTITUDE_TARGET",
        "SET_HOME_POSITION",
        "SETUP_SIGNING",
    }
)
_STREAMED = frozenset(
    {
        "MANUAL_CONTROL",
        "RC_CHANNELS_OVERRIDE",
        "SET_POSITION_TARGET_LOCAL_NED",
        "SET_POSITION_TARGET_GLOBAL_INT",
        "SET_ATTITUDE_TARGET",
    }
)
_MISSION_WRITES = frozenset(
    {
        "MISSION_COUNT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT",
        "MISSION_WRITE_PARTIAL_LIST",
    }
)


@dataclass(frozen=True)
class RateLimit:
    """A token bucket: ``burst`` at once, refilled at ``per_s`` a second."""

    burst: float
    per_s: float


RATE_LIMITS: dict[str, RateLimit] = {
    # a full parameter list is ~300 PARAM_VALUEs: a client asks once on connect and retries rarely
    "PARAM_REQUEST_LIST": RateLimit(burst=5, per_s=0.5),
    # one MISSION_COUNT each (the items are asked for one by one): cheap, but a flood is not
    "MISSION_REQUEST_LIST": RateLimit(burst=20, per_s=2.0),
    # `param load` in MAVProxy sends every changed parameter at once; each is a fsync'd save
    "PARAM_SET": RateLimit(burst=100, per_s=50.0),
}


class GcsGate:
    """The identity rules and rate limits for one vehicle (see the module docstring)."""

    def __init__(
        self,
        *,
        allowed_sysids: frozenset[int] | None = None,
        signing: bool = False,
        system_id: int = 1,
        component_id: int = 1,
        rate_limits: dict[str, RateLimit] | None = None,
    ) -> None:
        self.allowed_sysids = allowed_sysids
        self.signing = signing
        self.system_id = system_id
        self.component_id = component_id
        self.rate_limits = RATE_LIMITS if rate_limits is None else rate_limits
        self.refused: Counter[str] = Counter()
        """writes refused, by message type."""
        self.rate_limited: Counter[str] = Counter()
        """requests dropped by the rate limits, by message type."""
        self.warning: str | None = None
        """told once to each ground station that sends a GCS HEARTBEAT (e.g. running unsigned)."""
        self._greeted: set[Peer] = set()
        self._buckets: dict[tuple[Peer, str], tuple[float, float]] = {}  # (tokens, at_s)
        self._noticed_s: dict[tuple[Peer, str], float] = {}

    # ----------------------------------------------------------------- rules

    def may_write(self, peer: Peer, authenticated: bool) -> bool:
        if self.signing and not authenticated:
            return False
        return self.allowed_sysids is None or peer[0] in self.allowed_sysids

    def keeps_gcs_alive(self, msg: MAVLinkMessage, peer: Peer, authenticated: bool) -> bool:
        """A HEARTBEAT that holds off the GCS failsafe."""
        return bool(msg.type == mav.MAV_TYPE_GCS) and self.may_write(peer, authenticated)

    def greet(self, msg: MAVLinkMessage, peer: Peer) -> list[Send]:
        """:attr:`warning`, the first time ``peer`` sends a GCS HEARTBEAT."""
        if self.warning is None or msg.type != mav.MAV_TYPE_GCS or peer in self._greeted:
            return []
        if len(self._greeted) < 1024:
            self._greeted.add(peer)
        return [Send(statustext(self.warning, mav.MAV_SEVERITY_CRITICAL), to=peer)]

    def admit(
        self, msg: MAVLinkMessage, peer: Peer, authenticated: bool, now_s: float
    ) -> tuple[bool, list[Send]]:
        """Whether ``msg`` goes on to the protocols, and what to answer if it does not."""
        kind = msg.get_type()
        if kind in WRITES and not self.may_write(peer, authenticated):
            self.refused[kind] += 1
            return False, self._refusal(msg, kind, peer, now_s)
        limit = self.rate_limits.get(kind)
        if limit is not None and not self._take(peer, kind, limit, now_s):
            self.rate_limited[kind] += 1
            return False, self._notice(peer, kind, now_s, f"{kind} rate limit: dropped")
        return True, []

    # ----------------------------------------------------------------- helpers

    def _take(self, peer: Peer, kind: str, limit: RateLimit, now_s: float) -> bool:
        tokens, at_s = self._buckets.get((peer, kind), (limit.burst, now_s))
        tokens = min(limit.burst, tokens + max(0.0, now_s - at_s) * limit.per_s)
        ok = tokens >= 1.0
        self._buckets[(peer, kind)] = (tokens - 1.0 if ok else tokens, now_s)
        if len(self._buckets) > 4096:  # spoofed sysids must not grow this without bound
            self._buckets.clear()
        return ok

    def _notice(self, peer: Peer, kind: str, now_s: float, text: str) -> list[Send]:
        last = self._noticed_s.get((peer, kind))
        if last is not None and now_s - last < NOTICE_PERIOD_S:
            return []
        if len(self._noticed_s) > 4096:
            self._noticed_s.clear()
        self._noticed_s[(peer, kind)] = now_s
        return [Send(statustext(text, mav.MAV_SEVERITY_WARNING), to=peer)]

    def _why(self, peer: Peer, authenticated: bool) -> str:
        if self.signing and not authenticated:
            return "not signed"
        return f"sysid {peer[0]} not allowed"

    def _refusal(self, msg: MAVLinkMessage, kind: str, peer: Peer, now_s: float) -> list[Send]:
        why = self._why(peer, bool(getattr(msg, "_signed", False)))
        if kind in ("COMMAND_LONG", "COMMAND_INT", "SET_MODE"):
            command = msg.command if kind != "SET_MODE" else mav.MAVLINK_MSG_ID_SET_MODE
            ack = mav.MAVLink_command_ack_message(command, mav.MAV_RESULT_DENIED, 0, 0, peer[0], peer[1])
            return [
                Send(statustext(f"Refused: {why}", mav.MAV_SEVERITY_WARNING), to=peer),
                Send(ack, to=peer),
            ]
        if kind in _MISSION_WRITES:
            mission_type = int(getattr(msg, "mission_type", mav.MAV_MISSION_TYPE_MISSION))
            ack = mav.MAVLink_mission_ack_message(peer[0], peer[1], mav.MAV_MISSION_DENIED, mission_type)
            return [
                Send(statustext(f"Mission refused: {why}", mav.MAV_SEVERITY_WARNING), to=peer),
                Send(ack, to=peer),
            ]
        if kind in _STREAMED:
            return self._notice(peer, kind, now_s, f"{kind[:20]} refused: {why}")
        return [Send(statustext(f"{kind} refused: {why}", mav.MAV_SEVERITY_WARNING), to=peer)]

    def counters(self) -> dict[str, int]:
        return {"refused": sum(self.refused.values()), "rate_limited": sum(self.rate_limited.values())}
