"""Assembling the service: vehicle, ground-station side, parameter store, mission store, logs.

Shared by `autopilot run` (a serial firmware link) and `autopilot sim` (the SITL on a pty), so
both fly exactly the same code. State that must survive a restart (parameters, the accepted
mission) lives in the state directory; flight logs (.tlog) in its ``logs`` folder unless told.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import AsyncIterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autopilot.config import ConfigError, VehicleConfig
from autopilot.gcs.endpoint import GcsHub
from autopilot.gcs.guard import GcsGuard
from autopilot.gcs.mission import VehicleLimits, load_mission
from autopilot.gcs.params import ParamStore, build_param_table
from autopilot.gcs.security import GcsSecurity
from autopilot.gcs.statefiles import StateReport, clean_stale_tmp
from autopilot.gcs.tlog import TlogWriter
from autopilot.groundstation import COMPONENT_ID, GroundStation
from autopilot.mission_runner import MissionItem
from autopilot.service import FirmwarePump, FlightOptions
from autopilot.vehicle import Vehicle
from firmware_bridge.transport import ByteStream

log = logging.getLogger("autopilot.app")


@dataclass
class ServiceParts:
    vehicle: Vehicle
    ground: GroundStation
    hub: GcsHub
    store: ParamStore
    tlog: TlogWriter | None
    firmware_tlog: TlogWriter | None = None
    """the firmware link's frames, in a .tlog of their own (``--tlog-firmware``)."""
    guard: GcsGuard | None = None
    """signing, the GCS allow-list and rate limits (docs/security.md)."""

    def pump(self, stream: ByteStream, options: FlightOptions, **callbacks: Any) -> FirmwarePump:
        """The firmware pump for these parts (``on_step``, ``on_tick``, ``on_ready`` callbacks)."""
        return FirmwarePump(
            self.vehicle,
            stream,
            options=options,
            ground=self.ground,
            hub=self.hub,
            firmware_tlog=self.firmware_tlog,
            **callbacks,
        )


@contextlib.asynccontextmanager
async def service_parts(
    config: VehicleConfig,
    *,
    state_dir: Path,
    gcs_links: Sequence[str],
    controller: str | None = None,
    mission: Sequence[MissionItem] | None = None,
    tlog_dir: Path | None = None,
    record_tlog: bool = True,
    reference_yaw_rad: float | None = None,
    settle_band: dict[str, float] | None = None,
    firmware_tlog: bool = False,
    security: GcsSecurity | None = None,
    warn_unsigned: bool = False,
) -> AsyncIterator[ServiceParts]:
    """Build, start and finally close the ground-station side around a new vehicle.

    State files are read so that none can stop the start (``autopilot.gcs.statefiles``).
    ``security``: signing and the GCS allow-list (default: off); ``warn_unsigned``: tell each
    ground station by STATUSTEXT when an exposed link runs unsigned (``autopilot run``).
    """
    report = StateReport()
    clean_stale_tmp(state_dir)
    table = build_param_table(config.autopilot, config.thrusters)
    store = ParamStore(table, state_dir / "params.json", report=report)
    mission_path = state_dir / "mission.json"
    limits = VehicleLimits(config.autopilot.max_depth_m, config.autopilot.position_source)
    items = list(mission) if mission else load_mission(mission_path, limits, report)
    if controller is None and store.controller() != config.autopilot.controller:
        controller = store.controller()
    vehicle = Vehicle(
        config,
        controller=controller,
        mission=items,
        reference_yaw_rad=reference_yaw_rad,
        settle_band=settle_band,
    )
    ground = GroundStation(vehicle, store, mission_path=mission_path, state_report=report)
    guard = GcsGuard(
        security or GcsSecurity(),
        state_dir,
        report,
        links=gcs_links,
        system_id=ground.system_id,
        component_id=COMPONENT_ID,
        warn_unsigned=warn_unsigned,
    )
    ground.gate = guard.gate
    tlog = fw_tlog = None
    directory = tlog_dir if tlog_dir is not None else state_dir / "logs"
    try:
        if record_tlog:
            tlog = TlogWriter(directory)
        if firmware_tlog:
            fw_tlog = TlogWriter(directory, prefix="firmware")
    except (OSError, ValueError) as exc:
        expected = f"a writable log directory ({exc})"
        raise ConfigError(config.path, "--log-dir", expected, str(directory)) from None
    try:
        hub = GcsHub(
            gcs_links, system_id=ground.system_id, component_id=COMPONENT_ID, tlog=tlog, **guard.hub_kwargs()
        )
        await hub.start()
    except (OSError, ValueError) as exc:
        for w in (tlog, fw_tlog):
            if w is not None:
                w.close()
        # the links' fault, not the vehicle file's (they come from --gcs or autopilot.gcs.links)
        expected = f"ground-station links that can be opened ({exc})"
        raise ConfigError("--gcs", " ".join(gcs_links), expected) from None
    ground.signing_drops = hub.signing_drops
    try:
        async with guard.keep():
            yield ServiceParts(vehicle, ground, hub, store, tlog, fw_tlog, guard)
    finally:
        if guard.policy.enabled or guard.gate.refused or guard.gate.rate_limited:
            log.warning("%s", guard.summary(hub))
        await hub.close()
        for w in (tlog, fw_tlog):
            if w is not None:
                w.close()
