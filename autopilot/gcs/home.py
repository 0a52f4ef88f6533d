"""Home, and ArduPilot's mission numbering around it (seq 0 is home, the mission runs from 1).

The vehicle announces ``MAV_AUTOPILOT_ARDUPILOTMEGA``, so QGroundControl (``APMFirmwarePlugin::
sendHomePositionToVehicle`` is true) and MAVProxy put home at seq 0 of every upload and take
seq 0 of every download for home. This module holds the two numberings apart:

- the *flown* mission (``Vehicle.mission``, the runner, ``mission.json``, files once loaded) is
  numbered 0..n−1 and has no home item;
- the *wire* mission (MISSION_COUNT, MISSION_ITEM_INT, MISSION_CURRENT, MISSION_ITEM_REACHED,
  MISSION_SET_CURRENT, MAV_CMD_MISSION_START and DO_JUMP's param1) is numbered as ArduSub numbers
  it: seq 0 is home, flown item k is wire seq k + 1.

Home itself (:class:`HomeTracker`) is known once the vehicle knows where it is: at start when the
vehicle file gives the local frame's ``origin`` (home is then the surface at the start point),
or when a ground station sets it (MAV_CMD_DO_SET_HOME, SET_HOME_POSITION). Without either, home
is unknown, as on an ArduSub without a position source: HOME_POSITION is not sent (a request is
answered MAV_RESULT_FAILED) and a download returns at seq 0 the home item last uploaded.
No clock, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gcs.base import MAVLinkMessage
from autopilot.gcs.mission import MissionItem

HOME_SEQ = 0
"""Wire seq of home (ArduPilot)."""
WIRE_OFFSET = 1
"""Flown item k is wire seq k + WIRE_OFFSET."""

MAX_HOME_ALT_M = 20_000.0
"""|altitude| of a home a ground station may set: beyond any sea or summit, and well inside the
int32 millimetres HOME_POSITION carries (±2,147 km), which a larger one could not be sent in."""

_BLANK_HOME = MissionItem(
    seq=HOME_SEQ, frame=mavlink.MAV_FRAME_GLOBAL, command=mavlink.MAV_CMD_NAV_WAYPOINT, current=0
)


@dataclass(frozen=True)
class Home:
    """Where home is: WGS84 degrees, altitude above mean sea level (the surface is 0 m)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float = 0.0

    def valid(self) -> bool:
        return (
            math.isfinite(self.lat_deg)
            and math.isfinite(self.lon_deg)
            and math.isfinite(self.alt_amsl_m)
            and abs(self.lat_deg) <= 90.0
            and abs(self.lon_deg) <= 180.0
            and abs(self.alt_amsl_m) <= MAX_HOME_ALT_M
        )

    def item(self) -> MissionItem:
        """Home as ArduPilot returns it at seq 0: NAV_WAYPOINT, MAV_FRAME_GLOBAL, degE7, m AMSL."""
        return replace(
            _BLANK_HOME,
            x=round(self.lat_deg * 1e7),
            y=round(self.lon_deg * 1e7),
            z=float(self.alt_amsl_m),
        )


class HomeTracker:
    """Home of one vehicle: unknown, or set at start, or set by a ground station."""

    def __init__(self, origin_lat_lon_deg: tuple[float, float] | None) -> None:
        self.home: Home | None = None
        self.changed = False
        """set when home changes; the owner sends HOME_POSITION and clears it."""
        self._origin = origin_lat_lon_deg
        if origin_lat_lon_deg is not None:
            # The local frame's origin is the start point; the vehicle starts at the surface.
            self.set(Home(origin_lat_lon_deg[0], origin_lat_lon_deg[1], 0.0))

    @property
    def known(self) -> bool:
        return self.home is not None

    def set(self, home: Home) -> bool:
        """Set home; False (and unchanged) for an invalid one."""
        if not home.valid():
            return False
        if home != self.home:
            self.home = home
            self.changed = True
        return True

    def current_location(self, north_m: float, east_m: float, depth_m: float) -> Home | None:
        """The vehicle's own location (DO_SET_HOME "use current"), None without an origin."""
        if self._origin is None:
            return None
        lat0, lon0 = self._origin
        lat = lat0 + math.degrees(north_m / 6_378_137.0)
        lon = lon0 + math.degrees(east_m / (6_378_137.0 * max(math.cos(math.radians(lat0)), 1e-9)))
        return Home(lat, lon, -depth_m)

    def message(self, time_usec: int) -> MAVLinkMessage | None:
        """HOME_POSITION, or None while home is unknown. x/y/z: home in the local NED frame."""
        h = self.home
        if h is None:
            return None
        x = y = 0.0
        if self._origin is not None:
            lat0, lon0 = self._origin
            x = math.radians(h.lat_deg - lat0) * 6_378_137.0
            y = math.radians(h.lon_deg - lon0) * 6_378_137.0 * math.cos(math.radians(lat0))
        return mavlink.MAVLink_home_position_message(
            round(h.lat_deg * 1e7),
            round(h.lon_deg * 1e7),
            round(h.alt_amsl_m * 1000.0),
            x,
            y,
            -h.alt_amsl_m,  # NED z of home: the surface is 0
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            time_usec,
        )


# --- numbering ---------------------------------------------------------------------------------


def _shift_jump(item: MissionItem, shift: int) -> MissionItem:
    if item.command == mavlink.MAV_CMD_DO_JUMP and math.isfinite(item.param1):
        return replace(item, param1=item.param1 + shift)
    return item


def to_wire(item: MissionItem) -> MissionItem:
    """A flown item as it crosses the wire (seq and DO_JUMP target + 1)."""
    return replace(_shift_jump(item, WIRE_OFFSET), seq=item.seq + WIRE_OFFSET)


def from_wire(item: MissionItem) -> MissionItem:
    """A wire item (seq ≥ 1) as it is flown (seq and DO_JUMP target − 1; a jump to home → −1,
    which validation refuses)."""
    return replace(_shift_jump(item, -WIRE_OFFSET), seq=item.seq - WIRE_OFFSET, current=0)


def wire_mission(home: MissionItem | None, flown: Sequence[MissionItem]) -> tuple[MissionItem, ...]:
    """The whole wire mission: home (or a blank home item) at 0, then the flown items."""
    first = replace(home if home is not None else _BLANK_HOME, seq=HOME_SEQ, current=0)
    return (first, *(to_wire(item) for item in flown))


def wire_seq(flown_seq: int) -> int:
    return flown_seq + WIRE_OFFSET


def flown_seq(wire: int) -> int:
    """Wire seq → flown seq; home (0) stands for the first item, as ArduPilot starts at 1."""
    return max(wire - WIRE_OFFSET, 0)
